"""gearfault: broken-tooth diagnosis of spur gearboxes from vibration recordings.

A thin layer over the Rust library (the extension ``gearfault._gearfault``):
every function computes exactly what the matching ``gearfault`` command
computes. Units are SI and named: ``sample_rate_hz`` (Hz), ``input_rpm``
(r/min), ``duration_s`` (s), ``input_torque_n_m`` (N m); recordings hold
samples in the unit of each channel (``Recording.units``).

Errors raise :class:`GearfaultError` (a subclass per kind) with the CLI's
message: the file, the line or sample, and what was expected.
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _gearfault
from ._gearfault import (
    DenoiseError,
    DiagnoseError,
    GearboxError,
    GearfaultError,
    InputError,
    ModelError,
    RecordingError,
    SpectrumError,
)

__version__: str = _gearfault.__version__
#: ``schema_version`` of the report :func:`diagnose` returns (the CLI's ``--json``).
REPORT_SCHEMA_VERSION: int = _gearfault.REPORT_SCHEMA_VERSION

__all__ = [
    "Recording",
    "read",
    "denoise",
    "spectrum",
    "diagnose",
    "simulate",
    "orbit",
    "bifurcate",
    "GearfaultError",
    "InputError",
    "RecordingError",
    "GearboxError",
    "DenoiseError",
    "SpectrumError",
    "DiagnoseError",
    "ModelError",
    "REPORT_SCHEMA_VERSION",
]

PathLike = Union[str, "os.PathLike[str]"]


class Recording:
    """A uniformly sampled multichannel recording.

    Attributes:
        data: float64 array, samples x channels, in each channel's unit.
        sample_rate_hz: sampling rate, Hz.
        channels: channel names (``x``, ``y``, ``z``, ...).
        units: physical unit per channel (``"m/s^2"``, ``"g"``) or ``None``.
        metadata: ``(key, value)`` pairs from the file's preamble, in file order.
        source: where the data came from (a path, ``"<array>"`` or ``"simulated: ..."``).
    """

    __slots__ = ("data", "sample_rate_hz", "channels", "units", "metadata", "source")

    def __init__(
        self,
        data: np.ndarray,
        sample_rate_hz: float,
        channels: List[str],
        units: List[Optional[str]],
        metadata: List[Tuple[str, str]],
        source: str,
    ) -> None:
        self.data = data
        self.sample_rate_hz = float(sample_rate_hz)
        self.channels = list(channels)
        self.units = list(units)
        self.metadata = [tuple(kv) for kv in metadata]
        self.source = source

    @classmethod
    def from_array(
        cls,
        data: np.ndarray,
        sample_rate_hz: float,
        channels: Optional[Sequence[str]] = None,
        units: Optional[Sequence[Optional[str]]] = None,
        source: str = "<array>",
    ) -> "Recording":
        """A recording of ``data`` (float64, samples or samples x channels) at
        ``sample_rate_hz`` Hz, without copying it (a 1-D array becomes a
        one-column view). Channels default to ``x, y, z`` for three columns,
        else ``ch1..chN`` (the importers' rule); units to ``None``.

        Raises:
            InputError: not float64, not 1-D/2-D, empty, a NaN or infinity,
                a non-positive rate, or names/units not one per column.
        """
        if not isinstance(data, np.ndarray):
            raise InputError(
                f"data: expected a NumPy array of float64 (samples, or samples x channels), found {type(data).__name__}"
            )
        _gearfault.column_addresses(data)  # dtype, shape and finiteness checks
        if not (np.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise InputError(f"sample_rate_hz must be positive, found {sample_rate_hz}")
        view = data.reshape(-1, 1) if data.ndim == 1 else data
        n = view.shape[1]
        names = list(channels) if channels is not None else _gearfault.default_channel_names(n)
        unit_list = list(units) if units is not None else [None] * n
        if len(names) != n or len(unit_list) != n:
            raise InputError(
                f"data has {n} channel(s) but {len(names)} name(s) and {len(unit_list)} unit(s) were given"
            )
        return cls(view, sample_rate_hz, names, unit_list, [], source)

    @property
    def duration_s(self) -> float:
        """Duration, s."""
        return self.data.shape[0] / self.sample_rate_hz

    def __len__(self) -> int:
        return int(self.data.shape[0])

    def __repr__(self) -> str:
        return (
            f"Recording({self.data.shape[0]} samples x {len(self.channels)} channels "
            f"{self.channels} at {self.sample_rate_hz} Hz from {self.source!r})"
        )


def _recording(d: Dict[str, Any]) -> Recording:
    return Recording(d["data"], d["sample_rate_hz"], d["channels"], d["units"], d["metadata"], d["source"])


def read(
    path: PathLike,
    sample_rate_hz: Optional[float] = None,
    channels: Optional[Sequence[Union[str, int]]] = None,
    scale: Optional[float] = None,
) -> Recording:
    """Reads a recording: CSV/text export (optionally ``.gz``) or WAV, as
    ``gearfault info`` and every command read it.

    Args:
        path: the file.
        sample_rate_hz: sampling rate, Hz, for files that carry none; wins
            over a preamble rate (a time column that disagrees is an error).
        channels: channels to keep, by name or 0-based index, in this order.
        scale: WAV only: physical value of digital full scale.

    Returns:
        A :class:`Recording`; ``data`` is column-major (each channel contiguous).

    Raises:
        RecordingError: naming the file and the line, column or byte.
    """
    chans = None if channels is None else [str(c) for c in channels]
    return _recording(_gearfault.read(os.fspath(path), sample_rate_hz, chans, scale))


def denoise(
    x: np.ndarray,
    wavelet: str = _gearfault.DEFAULT_WAVELET,
    level: Optional[int] = _gearfault.DEFAULT_LEVEL,
    threshold: str = "universal",
    mode: str = "soft",
    noise: str = "level-independent",
    extension: str = "symmetric",
) -> np.ndarray:
    """Wavelet-denoises each column of ``x`` (``gearfault denoise``): a
    multilevel DWT equal to PyWavelets' ``wavedec``/``waverec``, details
    thresholded, approximation kept. Output in the unit of ``x``.

    Args:
        x: float64 array, samples or samples x channels.
        wavelet: ``db1``-``db20``, ``sym2``-``sym20``, ``coif1``-``coif5``.
        level: decomposition levels (the CLI's default 5), or ``None`` for
            the deepest useful level (PyWavelets' ``dwt_max_level``).
        threshold: ``universal`` (VisuShrink), ``sure``, ``heursure``,
            ``minimax`` or ``bayes``.
        mode: ``soft`` or ``hard`` thresholding.
        noise: ``level-independent`` (sigma from the finest level) or ``level-dependent``.
        extension: ``symmetric``, ``periodization`` or ``zero``.

    Returns:
        An array of the shape of ``x``.

    Raises:
        InputError: bad dtype, shape or a non-finite sample.
        DenoiseError: unknown wavelet, level too high for the length.
    """
    return _gearfault.denoise(_as_array(x), wavelet, level, threshold, mode, noise, extension)


def spectrum(
    x: np.ndarray,
    sample_rate_hz: float,
    kind: str = "amplitude",
    window: str = "hann",
    nperseg: int = _gearfault.WELCH_DEFAULT_NPERSEG,
) -> Tuple[np.ndarray, np.ndarray]:
    """Spectrum of each column of ``x`` (``gearfault spectrum``).

    Args:
        x: float64 array, samples or samples x channels, in unit U.
        sample_rate_hz: sampling rate, Hz.
        kind: ``amplitude`` (one-sided amplitude spectrum, mean removed, U),
            ``welch`` (power spectral density, U^2/Hz, SciPy's defaults), or
            ``envelope`` (amplitude spectrum of the Hilbert envelope, U).
        window: ``hann``, ``flattop`` or ``rect``.
        nperseg: Welch segment length, samples.

    Returns:
        ``(freq_hz, values)``: bin frequencies in Hz, and values shaped
        (bins,) for 1-D ``x`` or (bins, channels).
    """
    return _gearfault.spectrum(_as_array(x), float(sample_rate_hz), kind, window, int(nperseg))


def _as_array(x: Any) -> Any:
    if isinstance(x, Recording):
        return x.data
    return x


def _gearbox_args(gearbox: Union[None, PathLike, Dict[str, Any]]) -> Tuple[Optional[str], Optional[str]]:
    if gearbox is None:
        return None, None
    if isinstance(gearbox, dict):
        return None, json.dumps(gearbox)
    return os.fspath(gearbox), None


def diagnose(
    source: Union[PathLike, Recording, np.ndarray],
    gearbox: Union[None, PathLike, Dict[str, Any]] = None,
    input_rpm: Optional[float] = None,
    sample_rate_hz: Optional[float] = None,
    input_torque_n_m: Optional[float] = None,
    channels: Optional[Sequence[Union[str, int]]] = None,
    model: bool = True,
    denoise: bool = False,
    baseline: Union[None, PathLike, Sequence[PathLike]] = None,
) -> Dict[str, Any]:
    """Diagnoses one recording: the dict of ``gearfault diagnose FILE --json -``.

    The report (schema ``REPORT_SCHEMA_VERSION``, docs/report-schema.md)
    holds the verdict (``"pass"``/``"fault"``), ``suspected_gears``,
    ``confidence`` (0-1, model only), ``speed`` (r/min), the spectrum
    diagnosis, the condition indicators and the model validation.

    Args:
        source: a recording file (its sidecar ``FILE.gearfault.json`` applies,
            as in the CLI), a :class:`Recording`, or a float64 array
            (samples x channels) with ``sample_rate_hz``.
        gearbox: gearbox file or the same JSON as a dict. ``None``: for a
            file its sidecar's; for an array the built-in seed bench
            (``data/bench-gearbox.json``).
        input_rpm: input shaft speed, r/min; ``None``: the sidecar's, else
            estimated from the spectrum.
        sample_rate_hz: Hz; for a file as ``--sample-rate``, required for an array.
        input_torque_n_m: input torque for the model, N m; ``None``: the
            sidecar's, else the gearbox file's.
        channels: for a file, the channels to use (names or indices).
        model: validate against the gear model (``False``: ``--no-model``).
        denoise: wavelet-denoise first (``--denoise``, db8, level 5).
        baseline: the machine's healthy baseline (``--baseline``): a saved
            baseline file (``gearfault baseline build ... -o m.baseline.json``)
            or healthy recordings (files or folders, read with this call's
            gearbox, rate and channels). The verdict is then the comparison
            with it (``verdict_source == "baseline"``, the ``baseline`` key).

    Raises:
        RecordingError, GearboxError, DiagnoseError, InputError: with the CLI's message.
    """
    gb_path, gb_json = _gearbox_args(gearbox)
    if baseline is None:
        base = []
    elif isinstance(baseline, (str, os.PathLike)):
        base = [os.fspath(baseline)]
    else:
        base = [os.fspath(p) for p in baseline]
    if isinstance(source, (str, os.PathLike)):
        chans = [] if channels is None else [str(c) for c in channels]
        return _gearfault.diagnose_path(
            os.fspath(source), gb_path, gb_json, input_rpm, input_torque_n_m,
            sample_rate_hz, chans, denoise, model, base,
        )
    else:
        if channels is not None:
            raise InputError("channels applies to a file; select the columns of the array instead")
        if isinstance(source, Recording):
            if sample_rate_hz is not None and sample_rate_hz != source.sample_rate_hz:
                raise InputError(
                    f"sample_rate_hz {sample_rate_hz} contradicts the recording's {source.sample_rate_hz} Hz"
                )
            data, rate = source.data, source.sample_rate_hz
            names, units, src = source.channels, source.units, source.source
        else:
            if sample_rate_hz is None:
                raise InputError("diagnose of an array needs sample_rate_hz (Hz)")
            data, rate, names, units, src = source, sample_rate_hz, None, None, "<array>"
        return _gearfault.diagnose_array(
            data, float(rate), names, units, src, gb_path, gb_json, input_rpm,
            input_torque_n_m, denoise, model, base,
        )


def simulate(
    input_rpm: Optional[float] = None,
    fault_degree: float = 0.0,
    duration_s: float = 50.0,
    sample_rate_hz: Optional[float] = None,
    seed: int = 0,
    states: bool = False,
    *,
    omega1: Optional[float] = None,
    fault_gear: Optional[int] = None,
    gearbox: Optional[PathLike] = None,
    preset: Optional[str] = None,
    input_torque_n_m: Optional[float] = None,
    transient_s: float = 0.0,
    stiffness_harmonics: Optional[int] = None,
    rtol: Optional[float] = None,
    force_rate_factor: int = _gearfault.DEFAULT_INTERNAL_RATE_FACTOR,
    noise_rms: Optional[float] = None,
    snr_db: Optional[float] = None,
) -> Union[Recording, Dict[str, Any]]:
    """Simulates the gear model (``gearfault simulate``).

    Args:
        input_rpm: input speed, r/min (default: the gearbox file's operating
            point, 35 r/min on the seed bench); or ``omega1`` (dimensionless
            Omega1 = wm1 / w_h) instead.
        fault_degree: tooth-fault degree alpha, fraction of mesh stiffness lost (0: healthy).
        duration_s: recorded duration, s.
        sample_rate_hz: output rate, Hz (recordings: the gearbox file's
            acquisition rate; states: 64 samples per stage-1 mesh period).
        seed: sensor-noise seed (recordings).
        states: return the model states instead of a recording.
        fault_gear: faulty gear number (default: gear 3 on the bench).
        gearbox: gearbox file (default: the built-in seed bench).
        preset: ``paper-damping``.
        input_torque_n_m: input torque, N m.
        transient_s: simulated before recording, s.
        stiffness_harmonics: rectangular-wave stiffness with this many harmonics.
        rtol: relative integration tolerance.
        force_rate_factor: internal force rate over the recording rate.
        noise_rms: sensor noise rms, m/s^2; or ``snr_db``, dB.

    Returns:
        A :class:`Recording` (acceleration, m/s^2, axes x, y, z); with
        ``states=True`` a dict of arrays: ``t`` (s, model time), ``x1``,
        ``x2`` (m), ``dx1``, ``dx2`` (m/s), ``forces`` (``f12``, ``f34``, N)
        and ``contact`` (``mesh1``, ``mesh2``: contact, separated or backside).
    """
    d = _gearfault.simulate(
        input_rpm, omega1, float(fault_degree), fault_gear,
        None if gearbox is None else os.fspath(gearbox), preset, input_torque_n_m,
        float(duration_s), float(transient_s), sample_rate_hz, stiffness_harmonics, rtol,
        int(force_rate_factor), noise_rms, snr_db, int(seed), bool(states),
    )
    if states:
        d["contact"] = {k: np.asarray(v) for k, v in d["contact"].items()}
        return d
    return _recording(d)


def orbit(
    omega1: Optional[float] = None,
    input_rpm: Optional[float] = None,
    fault_degree: float = 0.0,
    *,
    fault_gear: Optional[int] = None,
    gearbox: Optional[PathLike] = None,
    preset: Optional[str] = None,
    transient_periods: Optional[float] = None,
    record_periods: float = _gearfault.ORBIT_DEFAULT_RECORD_T1,
    strobe: str = "t2",
    strobe_phase: float = 0.0,
    lyapunov: bool = True,
) -> Dict[str, Any]:
    """Classifies one operating point of the model (``gearfault orbit --json -``):
    period, Lyapunov exponent (1/s), 0-1 test K, rms and peak-to-peak of
    x1/b1, x2/b2 (dimensionless).

    Args:
        omega1: dimensionless speed Omega1, or ``input_rpm`` (r/min).
        fault_degree: tooth-fault degree alpha (0: healthy).
        transient_periods: transient, stage-1 mesh periods T1 (default 3000 healthy, 6000 faulty).
        record_periods: recorded length, T1.
        strobe: Poincare strobe ``t2``, ``t1``, ``4t1`` or ``60t1``.
        strobe_phase: fraction of the strobe period in [0, 1).
        lyapunov: compute the Lyapunov exponent (about half the work).

    Returns:
        The CLI's JSON object as a dict (``schema`` ``gearfault-orbit/1``).
    """
    return json.loads(
        _gearfault.orbit(
            omega1, input_rpm, float(fault_degree), fault_gear,
            None if gearbox is None else os.fspath(gearbox), preset, transient_periods,
            float(record_periods), strobe, float(strobe_phase), bool(lyapunov),
        )
    )


def bifurcate(
    start: float = 0.1,
    stop: float = 1.5,
    points: int = 200,
    variable: str = "omega1",
    fault_degree: float = 0.0,
    *,
    fault_gear: Optional[int] = None,
    gearbox: Optional[PathLike] = None,
    preset: Optional[str] = None,
    transient_periods: float = _gearfault.BIFURCATION_TRANSIENT_T1,
    record_periods: float = _gearfault.BIFURCATION_RECORD_T1,
    strobe: str = "t2",
    rtol: float = _gearfault.BIFURCATION_RTOL,
    transient_rtol: float = _gearfault.BIFURCATION_TRANSIENT_RTOL,
    periodic_shortcut: bool = True,
    lockstep: bool = True,
) -> Dict[str, Dict[str, np.ndarray]]:
    """Bifurcation diagram (``gearfault bifurcate``) over ``variable``
    (``omega1``, dimensionless, or ``rpm``, r/min) from ``start`` to
    ``stop`` inclusive, ``points`` values; ``fault_degree > 0`` sweeps a
    faulty model beside the healthy one.

    Returns:
        ``{"strobes": ..., "regimes": ...}``, dicts of arrays with the
        columns of the CLI's two CSV files: strobes (omega1, input_rpm,
        state, strobe_index, x1_over_b1, x2_over_b2) and regimes (omega1,
        input_rpm, state, regime, period, distinct_points, zero_one_k,
        steps, error; a missing value is NaN or ``None``).

    ``periodic_shortcut`` and ``lockstep`` are the sweep's defaults (the
    CLI's ``--no-periodic-shortcut`` and ``--no-lockstep`` set them False):
    with both False the sweep is the reference, one point at a time with
    ``orbit``'s arithmetic and no shortcut (docs/model.md, "Speed").
    """
    d = _gearfault.bifurcate(
        float(start), float(stop), int(points), variable, float(fault_degree), fault_gear,
        None if gearbox is None else os.fspath(gearbox), preset, float(transient_periods),
        float(record_periods), strobe, float(rtol), float(transient_rtol),
        periodic_shortcut=bool(periodic_shortcut), lockstep=bool(lockstep),
    )
    out: Dict[str, Dict[str, np.ndarray]] = {}
    for table, cols in d.items():
        out[table] = {}
        for name, values in cols.items():
            if name in ("period", "zero_one_k"):
                out[table][name] = np.array([np.nan if v is None else v for v in values], dtype=float)
            elif name == "error":
                out[table][name] = np.array(values, dtype=object)
            else:
                out[table][name] = np.asarray(values)
    return out
