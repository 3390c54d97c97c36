"""bifurcate()'s sweep options reach the library: ``periodic_shortcut`` and
``lockstep`` (the CLI's ``--no-periodic-shortcut`` / ``--no-lockstep``),
each setting equal to the CLI's run with the same flags."""

from __future__ import annotations

import csv
import pathlib

import numpy as np
import pytest

import gearfault
from conftest import run_cli

# Periodic points at low speed (the shortcut ends their transient early),
# a short sweep so that the reference stays cheap.
ARGS = ["--from", "0.2", "--to", "0.35", "--points", "2", "--transient-periods", "200",
        "--record-periods", "120", "--fault-degree", "0.4"]
KW = dict(fault_degree=0.4, transient_periods=200, record_periods=120)


def regimes_csv(path: pathlib.Path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def cli_regimes(cli, tmp_path, flags, name):
    out = tmp_path / f"{name}.csv"
    run_cli(cli, ["bifurcate", *ARGS, *flags, "-o", out])
    return regimes_csv(tmp_path / f"{name}-regimes.csv")


@pytest.mark.parametrize(
    "kw, flags",
    [
        ({}, []),
        ({"periodic_shortcut": False}, ["--no-periodic-shortcut"]),
        ({"lockstep": False}, ["--no-lockstep"]),
        ({"periodic_shortcut": False, "lockstep": False}, ["--no-periodic-shortcut", "--no-lockstep"]),
    ],
)
def test_sweep_options_equal_the_cli_flags(cli, tmp_path, kw, flags):
    header, body = cli_regimes(cli, tmp_path, flags, "bif")
    got = gearfault.bifurcate(0.2, 0.35, 2, **KW, **kw)["regimes"]
    steps = header.index("steps")
    np.testing.assert_array_equal(got["steps"], [int(r[steps]) for r in body])
    assert list(got["regime"]) == [r[header.index("regime")] for r in body]


def test_reference_and_default_differ_in_work_not_in_class():
    default = gearfault.bifurcate(0.2, 0.35, 2, **KW)["regimes"]
    reference = gearfault.bifurcate(0.2, 0.35, 2, **KW, periodic_shortcut=False, lockstep=False)["regimes"]
    # These points are periodic (period 3 healthy, 45 faulty) either way;
    # the shortcut ends the healthy ones' runs early (the faulty forcing
    # period, 60 T1, leaves no room for it in this short record).
    assert list(default["regime"]) == list(reference["regime"])
    assert set(default["regime"]) == {"period-3", "period-45"}
    healthy = default["state"] == "healthy"
    # The default never does materially more work per point: the
    # transient's tightening probe (docs/model.md "Speed", fourth session)
    # may restart a point that never confirms a period at the record's
    # tolerance, which costs it a step or so (7109 against 7108 here), and
    # saves far more on the points that do confirm.
    assert np.all(default["steps"] <= reference["steps"] * 1.01)
    assert default["steps"].sum() < reference["steps"].sum()
    assert np.all(default["steps"][healthy] * 3 < reference["steps"][healthy] * 2)
    no_shortcut = gearfault.bifurcate(0.2, 0.35, 2, **KW, periodic_shortcut=False)["regimes"]
    assert np.all(no_shortcut["steps"][healthy] > default["steps"][healthy])
