"""What the CLI writes is readable by the stack users have: `pandas.read_csv`
with its defaults, and `numpy.loadtxt` with the comma delimiter and the one
header row (issue 11: metadata goes in the JSON sidecar, not in the CSV)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

import gearfault
from conftest import EXAMPLES, run_cli

HEALTHY = EXAMPLES / "bench-healthy.csv.gz"


def outputs(cli, tmp_path):
    """(kind, path) of every CSV output command."""
    den = tmp_path / "denoised.csv"
    run_cli(cli, ["denoise", HEALTHY, "-o", den], ok_codes=(0,))
    spec = tmp_path / "spectrum.csv"
    run_cli(cli, ["spectrum", HEALTHY, "-o", spec], ok_codes=(0,))
    sim = tmp_path / "simulated.csv"
    run_cli(cli, ["simulate", "--input-rpm", "35", "--duration", "2", "-o", sim], ok_codes=(0,))
    return [("denoise", den), ("spectrum", spec), ("simulate", sim)]


def test_outputs_read_with_pandas_and_numpy_defaults(cli, tmp_path):
    for kind, path in outputs(cli, tmp_path):
        frame = pd.read_csv(path)
        table = np.loadtxt(path, delimiter=",", skiprows=1)
        meta = json.loads(path.with_name(path.name + ".meta.json").read_text())
        assert frame.shape == table.shape == (meta["rows"], len(meta["columns"])), kind
        assert all(np.issubdtype(t, np.floating) for t in frame.dtypes), (kind, frame.dtypes)
        # Same doubles both ways (shortest round-trip decimals).
        np.testing.assert_array_equal(frame.to_numpy(), table, err_msg=kind)
        # The first column is the axis (time or frequency), evenly spaced.
        step = np.diff(table[:, 0])
        np.testing.assert_allclose(step, step[0], rtol=1e-9, err_msg=kind)
        assert frame.columns[0] in ("time_s", "freq_hz"), kind


def test_a_denoised_output_holds_the_library_result(cli, tmp_path):
    den = tmp_path / "denoised.csv"
    run_cli(cli, ["denoise", HEALTHY, "-o", den], ok_codes=(0,))
    frame = pd.read_csv(den)
    rec = gearfault.read(HEALTHY)
    want = gearfault.denoise(rec.data, level=5)
    np.testing.assert_array_equal(frame.to_numpy()[:, 1:], want)
    np.testing.assert_allclose(frame["time_s"].to_numpy(), np.arange(len(want)) / rec.sample_rate_hz, rtol=0, atol=1e-12)
    # Channel names and units travel in the header as `name [unit]`.
    assert list(frame.columns[1:]) == [f"{c} [{u}]" if u else c for c, u in zip(rec.channels, rec.units)]
