"""Every function against the CLI on the same input (equal numbers, equal
report JSON), denoise against PyWavelets, Welch against SciPy, the errors,
zero-copy input and the GIL release."""

from __future__ import annotations

import csv
import json
import pathlib
import threading

import numpy as np
import pytest

import gearfault
from conftest import BENCH_GEARBOX, EXAMPLES, REPO, cli_error, cli_json, run_cli

FAULTY = EXAMPLES / "bench-faulty.csv.gz"
HEALTHY = EXAMPLES / "bench-healthy.csv.gz"
NREL = EXAMPLES / "h30hz0.csv.gz"


def read_csv_columns(path: pathlib.Path):
    """Header and float columns of a CLI output CSV (shortest round-trip
    decimals, so parsing gives back the exact doubles)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    return header, body


def numeric(body, j):
    return np.array([float(r[j]) for r in body])


# ---------------------------------------------------------------- read


@pytest.mark.parametrize("path,rate_hz", [(FAULTY, None), (NREL, 12905.0)])
def test_read_matches_info(cli, path, rate_hz):
    flags = [] if rate_hz is None else ["--sample-rate", rate_hz]
    info = cli_json(cli, ["info", path, "--json", *flags])
    rec = gearfault.read(path, sample_rate_hz=rate_hz)
    assert rec.sample_rate_hz == info["sample_rate_hz"]
    assert rec.data.shape == (info["samples"], len(info["channels"]))
    assert rec.data.dtype == np.float64 and rec.data.flags.f_contiguous
    assert [list(kv) for kv in rec.metadata] == info["metadata"]
    assert rec.source == info["path"]
    for j, ch in enumerate(info["channels"]):
        col = rec.data[:, j]
        assert rec.channels[j] == ch["name"]
        assert rec.units[j] == ch["unit"]
        assert col.min() == ch["min"] and col.max() == ch["max"]
        # Summation order differs (NumPy pairwise, the CLI sequential).
        assert np.isclose(col.mean(), ch["mean"], rtol=1e-12, atol=1e-15 * abs(col).max())
        assert np.isclose(np.sqrt(np.mean(col**2)), ch["rms"], rtol=1e-12)


def test_read_options_match_info(cli):
    info = cli_json(cli, ["info", FAULTY, "--json", "--channels", "z,0", "--sample-rate", "512"])
    rec = gearfault.read(FAULTY, sample_rate_hz=512, channels=["z", 0])
    assert rec.channels == [c["name"] for c in info["channels"]] == ["z", "x"]
    assert rec.sample_rate_hz == info["sample_rate_hz"]


# ---------------------------------------------------------------- denoise

DENOISE_CASES = [
    {},
    {"wavelet": "sym4", "level": None, "threshold": "sure", "mode": "hard",
     "noise": "level-dependent", "extension": "periodization"},
    {"wavelet": "coif2", "level": 3, "threshold": "bayes", "extension": "zero"},
]


def cli_denoise_flags(kw):
    flags = []
    for name, value in kw.items():
        if name == "level":
            value = "max" if value is None else value
        flags += [f"--{name}", str(value)]
    return flags


@pytest.mark.parametrize("kw", DENOISE_CASES)
def test_denoise_matches_cli(cli, tmp_path, kw):
    out = tmp_path / "den.csv"
    run_cli(cli, ["denoise", FAULTY, "-o", out, *cli_denoise_flags(kw)])
    rec = gearfault.read(FAULTY)
    got = gearfault.denoise(rec.data, **kw)
    assert got.shape == rec.data.shape
    want = gearfault.read(out).data
    np.testing.assert_array_equal(got, want)
    # 1-D in, 1-D out, same numbers as the column.
    np.testing.assert_array_equal(gearfault.denoise(rec.data[:, 1].copy(), **kw), want[:, 1])


def pywt_universal_soft(x, wavelet, level, mode):
    """The module docs' PyWavelets recipe (VisuShrink, level-independent)."""
    import pywt

    coeffs = pywt.wavedec(x, wavelet, mode=mode, level=level)
    sigma = np.median(np.abs(coeffs[-1])) / 0.6745
    thr = sigma * np.sqrt(2.0 * np.log(len(x)))
    den = [coeffs[0]] + [pywt.threshold(d, thr, "soft") for d in coeffs[1:]]
    return pywt.waverec(den, wavelet, mode=mode)[: len(x)]


@pytest.mark.parametrize("wavelet,level,mode", [("db8", 5, "symmetric"), ("sym6", 4, "periodization"), ("db2", None, "zero")])
def test_denoise_matches_pywavelets(wavelet, level, mode):
    rng = np.random.default_rng(7)
    n = 3001
    t = np.arange(n) / 512.0
    x = np.sin(2 * np.pi * 13.0 * t) + 0.3 * rng.standard_normal(n)
    if level is None:
        import pywt

        level_ref = pywt.dwt_max_level(n, pywt.Wavelet(wavelet).dec_len)
    else:
        level_ref = level
    want = pywt_universal_soft(x, wavelet, level_ref, mode)
    got = gearfault.denoise(x, wavelet=wavelet, level=level, extension=mode)
    assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(x))


# ---------------------------------------------------------------- spectrum


@pytest.mark.parametrize("kind,flags", [("amplitude", []), ("welch", ["--welch"]), ("envelope", ["--envelope"])])
@pytest.mark.parametrize("window", ["hann", "flattop"])
def test_spectrum_matches_cli(cli, tmp_path, kind, flags, window):
    out = tmp_path / "spec.csv"
    run_cli(cli, ["spectrum", HEALTHY, "-o", out, "--window", window, *flags])
    header, body = read_csv_columns(out)
    rec = gearfault.read(HEALTHY)
    freq, values = gearfault.spectrum(rec.data, rec.sample_rate_hz, kind=kind, window=window)
    # Channel columns are `name [unit]` (a PSD's unit is (unit)^2/Hz).
    unit_of = (lambda u: f"({u})^2/Hz") if kind == "welch" else (lambda u: u)
    labels = [f"{c} [{unit_of(u)}]" if u else c for c, u in zip(rec.channels, rec.units)]
    assert header == ["freq_hz", *labels]
    np.testing.assert_array_equal(freq, numeric(body, 0))
    assert values.shape == (len(body), len(rec.channels))
    for j in range(len(rec.channels)):
        np.testing.assert_array_equal(values[:, j], numeric(body, j + 1))


def test_welch_matches_scipy():
    from scipy.signal import welch

    rng = np.random.default_rng(3)
    x = rng.standard_normal(5000)
    f_ref, p_ref = welch(x, fs=512.0, nperseg=256)
    freq, psd = gearfault.spectrum(x, 512.0, kind="welch", nperseg=256)
    np.testing.assert_allclose(freq, f_ref, rtol=1e-13)
    np.testing.assert_allclose(psd, p_ref, rtol=1e-10, atol=1e-16)


# ---------------------------------------------------------------- diagnose


@pytest.mark.parametrize("path,flags,kw", [
    (FAULTY, [], {}),
    (HEALTHY, ["--denoise"], {"denoise": True}),
    (NREL, ["--no-model"], {"model": False}),
    (FAULTY, ["--no-model", "--input-rpm", "35.5", "--gearbox", BENCH_GEARBOX],
     {"model": False, "input_rpm": 35.5, "gearbox": BENCH_GEARBOX}),
])
def test_diagnose_path_equals_cli_json(cli, path, flags, kw):
    want = cli_json(cli, ["diagnose", path, "--json", "-", *flags])
    got = gearfault.diagnose(str(path), **kw)
    assert got == want
    assert got["schema_version"] == gearfault.REPORT_SCHEMA_VERSION


def strip_origin(report):
    """A report without what says where the samples came from."""
    out = {k: v for k, v in report.items() if k not in ("file", "settings", "label")}
    out["spectrum"] = dict(out["spectrum"], recording=dict(out["spectrum"]["recording"], source=None))
    return out


def test_diagnose_recording_and_array_equal_cli(cli):
    want = cli_json(cli, ["diagnose", FAULTY, "--json", "-"])
    rec = gearfault.read(FAULTY)
    # The sidecar gives the gearbox and 35 r/min; in memory they are explicit.
    got_rec = gearfault.diagnose(rec, gearbox=BENCH_GEARBOX, input_rpm=35.0)
    assert strip_origin(got_rec) == strip_origin(want)
    assert got_rec["file"] == rec.source
    got_arr = gearfault.diagnose(np.ascontiguousarray(rec.data), sample_rate_hz=rec.sample_rate_hz, input_rpm=35.0)
    assert strip_origin(got_arr) == strip_origin(want)
    assert got_arr["file"] == "<array>"


def test_diagnose_gearbox_dict_equals_file(cli):
    want = cli_json(cli, ["diagnose", HEALTHY, "--json", "-", "--no-model", "--gearbox", BENCH_GEARBOX])
    got = gearfault.diagnose(HEALTHY, gearbox=json.loads(BENCH_GEARBOX.read_text()), model=False)
    assert got["settings"]["gearbox"] == "<dict>"
    got["settings"]["gearbox"] = want["settings"]["gearbox"]
    assert got == want


# ---------------------------------------------------------------- simulate, orbit, bifurcate


def test_simulate_recording_matches_cli(cli, tmp_path):
    out = tmp_path / "sim.csv"
    run_cli(cli, ["simulate", "--input-rpm", "40", "--fault-degree", "0.3", "--duration", "4", "--seed", "5", "-o", out])
    rec = gearfault.simulate(input_rpm=40, fault_degree=0.3, duration_s=4, seed=5)
    want = gearfault.read(out)
    assert rec.channels == want.channels and rec.units == want.units
    assert rec.sample_rate_hz == want.sample_rate_hz
    np.testing.assert_array_equal(rec.data, want.data)


def test_simulate_states_match_cli(cli, tmp_path):
    out = tmp_path / "states.csv"
    run_cli(cli, ["simulate", "--omega1", "0.31", "--fault-degree", "0.4", "--duration", "0.5", "--states", out])
    st = gearfault.simulate(omega1=0.31, fault_degree=0.4, duration_s=0.5, states=True)
    header, body = read_csv_columns(out)
    cols = [st["t"], st["x1"], st["dx1"], st["x2"], st["dx2"], st["forces"]["f12"], st["forces"]["f34"]]
    for j, col in enumerate(cols):
        np.testing.assert_array_equal(col, numeric(body, j), err_msg=header[j])
    assert list(st["contact"]["mesh1"]) == [r[7] for r in body]
    assert list(st["contact"]["mesh2"]) == [r[8] for r in body]


def test_orbit_matches_cli(cli):
    args = ["--omega1", "0.5", "--fault-degree", "0.4", "--transient-periods", "300", "--record-periods", "600", "--no-lyapunov"]
    want = json.loads(run_cli(cli, ["orbit", *args, "--json", "-"]).stdout)
    got = gearfault.orbit(omega1=0.5, fault_degree=0.4, transient_periods=300, record_periods=600, lyapunov=False)
    assert got == want


def test_bifurcate_matches_cli(cli, tmp_path):
    out = tmp_path / "bif.csv"
    args = ["--from", "0.3", "--to", "0.9", "--points", "3", "--transient-periods", "100", "--record-periods", "60", "--fault-degree", "0.4"]
    run_cli(cli, ["bifurcate", *args, "-o", out])
    got = gearfault.bifurcate(0.3, 0.9, 3, fault_degree=0.4, transient_periods=100, record_periods=60)
    header, body = read_csv_columns(out)
    s = got["strobes"]
    assert len(s["omega1"]) == len(body) > 0
    for j, name in enumerate(header):
        if name == "state":
            assert list(s[name]) == [r[j] for r in body]
        else:
            np.testing.assert_array_equal(s[name], numeric(body, j), err_msg=name)
    header, body = read_csv_columns(tmp_path / "bif-regimes.csv")
    r = got["regimes"]
    for j, name in enumerate(header):
        cells = [row[j] for row in body]
        if name in ("state", "regime"):
            assert list(r[name]) == cells
        elif name == "error":
            assert [e or "" for e in r[name]] == [c.strip('"') for c in cells]
        else:
            want = np.array([float(c) if c else np.nan for c in cells])
            np.testing.assert_array_equal(np.asarray(r[name], dtype=float), want, err_msg=name)


# ---------------------------------------------------------------- errors


def test_missing_file_raises_the_cli_message(cli, tmp_path):
    missing = tmp_path / "nope.csv"
    with pytest.raises(gearfault.RecordingError) as e:
        gearfault.read(missing)
    assert str(e.value) == cli_error(cli, ["info", missing])
    with pytest.raises(gearfault.GearfaultError) as e:
        gearfault.diagnose(missing, gearbox=BENCH_GEARBOX)
    assert str(e.value) == cli_error(cli, ["diagnose", missing, "--gearbox", BENCH_GEARBOX])


def test_bad_csv_raises_the_cli_message(cli, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("# sample_rate_hz: 512\nx,y\n1,2\n3,oops\n")
    with pytest.raises(gearfault.RecordingError) as e:
        gearfault.read(bad)
    assert str(e.value) == cli_error(cli, ["info", bad])
    assert "line 4" in str(e.value)
    with pytest.raises(gearfault.GearfaultError) as e:
        gearfault.diagnose(bad, gearbox=BENCH_GEARBOX)
    assert str(e.value) == cli_error(cli, ["diagnose", bad, "--gearbox", BENCH_GEARBOX])


def test_unknown_wavelet_raises_the_cli_message(cli, tmp_path):
    with pytest.raises(gearfault.DenoiseError) as e:
        gearfault.denoise(np.zeros(1024), wavelet="db99")
    assert str(e.value) == cli_error(cli, ["denoise", FAULTY, "-o", tmp_path / "o.csv", "--wavelet", "db99"])


@pytest.mark.parametrize("bad,match", [
    (np.arange(1024), "expected dtype float64, found int64"),
    (np.zeros(1024, dtype=np.float32), "expected dtype float64, found float32"),
    (np.zeros((4, 4, 4)), r"expected a 1-D array \(samples\) or a 2-D array \(samples x channels\), found shape \[4, 4, 4\]"),
    (np.zeros((0, 3)), "expected at least one sample and one channel"),
    ([1.0, 2.0], "expected a NumPy array of float64"),
])
def test_bad_arrays_raise_input_error(bad, match):
    for call in (lambda: gearfault.denoise(bad), lambda: gearfault.spectrum(bad, 512.0),
                 lambda: gearfault.diagnose(bad, sample_rate_hz=512.0)):
        with pytest.raises(gearfault.InputError, match=match):
            call()


def test_nan_names_the_sample():
    x = np.zeros((2048, 3), order="F")
    x[17, 2] = np.nan
    with pytest.raises(gearfault.InputError, match="column 2, sample 17: expected a finite number, found NaN"):
        gearfault.denoise(x)
    with pytest.raises(gearfault.InputError, match="column 2, sample 17"):
        gearfault.Recording.from_array(x, 512.0)
    with pytest.raises(gearfault.InputError, match="sample 17: expected a finite"):
        gearfault.spectrum(x[:, 2].copy(), 512.0)


def test_bad_settings_raise_input_error():
    with pytest.raises(gearfault.InputError, match="input_rpm must be positive, found -3"):
        gearfault.diagnose(FAULTY, input_rpm=-3.0)
    with pytest.raises(gearfault.InputError, match="kind 'cepstrum'"):
        gearfault.spectrum(np.zeros(64), 512.0, kind="cepstrum")
    with pytest.raises(gearfault.InputError, match="threshold 'big'"):
        gearfault.denoise(np.zeros(64), threshold="big")
    assert issubclass(gearfault.InputError, gearfault.GearfaultError)


# ---------------------------------------------------------------- zero copy and GIL


def test_contiguous_float64_is_read_in_place():
    x = np.random.default_rng(1).standard_normal(4096)
    [(addr, borrowed)] = gearfault._gearfault.column_addresses(x)
    assert borrowed and addr == x.ctypes.data
    f = np.asfortranarray(np.random.default_rng(2).standard_normal((4096, 3)))
    cols = gearfault._gearfault.column_addresses(f)
    assert cols == [(f.ctypes.data + j * 4096 * 8, True) for j in range(3)]
    # A row-major array has its columns gathered; the numbers are the same.
    c = np.ascontiguousarray(f)
    assert [b for _, b in gearfault._gearfault.column_addresses(c)] == [False] * 3
    np.testing.assert_array_equal(gearfault.denoise(c), gearfault.denoise(f))
    # Recording.from_array and read() hand out views, not copies.
    rec = gearfault.Recording.from_array(f, 512.0)
    assert np.shares_memory(rec.data, f) and rec.channels == ["x", "y", "z"]
    one = gearfault.Recording.from_array(x, 512.0)
    assert np.shares_memory(one.data, x) and one.data.shape == (4096, 1)


def test_long_calls_release_the_gil():
    rec = gearfault.read(FAULTY)
    data = np.asfortranarray(np.tile(rec.data, (8, 1)))
    done = threading.Event()
    started = threading.Event()

    def work():
        started.set()
        for _ in range(3):
            gearfault.denoise(data, level=None, threshold="sure")
        done.set()

    t = threading.Thread(target=work)
    t.start()
    started.wait()
    ticks = 0
    while not done.is_set():
        ticks += 1
    t.join()
    # With the GIL held the loop could not run during the Rust call at all.
    assert ticks > 1000
