"""`gearfault.diagnose(..., baseline=...)`: the same comparison with the
machine's healthy baseline as `gearfault diagnose FILE --baseline ...`."""

from __future__ import annotations

import gearfault
import pytest

from conftest import EXAMPLES, cli_error, cli_json, run_cli

HEALTHY = EXAMPLES / "h30hz0.csv.gz"
BROKEN = EXAMPLES / "b30hz0.csv.gz"


@pytest.mark.parametrize("saved", [False, True])
def test_diagnose_against_a_baseline_equals_cli(cli, tmp_path, saved):
    base = HEALTHY
    if saved:
        base = tmp_path / "rig.baseline.json"
        run_cli(cli, ["baseline", "build", HEALTHY, "-o", base], ok_codes=(0,))
    want = cli_json(cli, ["diagnose", BROKEN, "--no-model", "--json", "-", "--baseline", base])
    got = gearfault.diagnose(BROKEN, model=False, baseline=base)
    assert got == want
    assert got["verdict"] == "fault" and got["verdict_source"] == "baseline"
    assert got["baseline"]["fault"] is True


def test_a_bad_baseline_raises_the_cli_message(cli, tmp_path):
    bad = tmp_path / "bad.baseline.json"
    bad.write_text("[]")
    want = cli_error(cli, ["diagnose", BROKEN, "--no-model", "--baseline", bad])
    with pytest.raises(gearfault.DiagnoseError) as e:
        gearfault.diagnose(BROKEN, model=False, baseline=[bad])
    assert str(e.value) == want
