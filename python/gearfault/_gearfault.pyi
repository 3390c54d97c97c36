"""Type stubs of the extension module (src/python.rs). The documented API
is the package ``gearfault``; these are its building blocks."""

from typing import Any, Dict, List, Optional, Tuple

import numpy as np
import numpy.typing as npt

__version__: str
REPORT_SCHEMA_VERSION: int
BUILT_IN_GEARBOX: str
DEFAULT_WAVELET: str
DEFAULT_LEVEL: int
WELCH_DEFAULT_NPERSEG: int
DEFAULT_INTERNAL_RATE_FACTOR: int
ORBIT_DEFAULT_RECORD_T1: float
BIFURCATION_TRANSIENT_T1: float
BIFURCATION_RECORD_T1: float
BIFURCATION_RTOL: float
BIFURCATION_TRANSIENT_RTOL: float

class GearfaultError(Exception): ...
class InputError(GearfaultError): ...
class RecordingError(GearfaultError): ...
class GearboxError(GearfaultError): ...
class DenoiseError(GearfaultError): ...
class SpectrumError(GearfaultError): ...
class DiagnoseError(GearfaultError): ...
class ModelError(GearfaultError): ...

FloatArray = npt.NDArray[np.float64]

def read(
    path: str,
    sample_rate_hz: Optional[float] = None,
    channels: Optional[List[str]] = None,
    scale: Optional[float] = None,
) -> Dict[str, Any]: ...
def denoise(
    x: FloatArray,
    wavelet: str,
    level: Optional[int],
    threshold: str,
    mode: str,
    noise: str,
    extension: str,
) -> FloatArray: ...
def spectrum(
    x: FloatArray, sample_rate_hz: float, kind: str, window: str, nperseg: int
) -> Tuple[FloatArray, FloatArray]: ...
def diagnose_path(
    path: str,
    gearbox_path: Optional[str],
    gearbox_json: Optional[str],
    input_rpm: Optional[float],
    input_torque_n_m: Optional[float],
    sample_rate_hz: Optional[float],
    channels: List[str],
    denoise: bool,
    model: bool,
    baseline: List[str],
) -> Dict[str, Any]: ...
def diagnose_array(
    x: FloatArray,
    sample_rate_hz: float,
    names: Optional[List[str]],
    units: Optional[List[Optional[str]]],
    source: str,
    gearbox_path: Optional[str],
    gearbox_json: Optional[str],
    input_rpm: Optional[float],
    input_torque_n_m: Optional[float],
    denoise: bool,
    model: bool,
    baseline: List[str],
) -> Dict[str, Any]: ...
def simulate(
    input_rpm: Optional[float],
    omega1: Optional[float],
    fault_degree: float,
    fault_gear: Optional[int],
    gearbox: Optional[str],
    preset: Optional[str],
    input_torque_n_m: Optional[float],
    duration_s: float,
    transient_s: float,
    sample_rate_hz: Optional[float],
    stiffness_harmonics: Optional[int],
    rtol: Optional[float],
    force_rate_factor: int,
    noise_rms: Optional[float],
    snr_db: Optional[float],
    seed: int,
    states: bool,
) -> Dict[str, Any]: ...
def orbit(
    omega1: Optional[float],
    input_rpm: Optional[float],
    fault_degree: float,
    fault_gear: Optional[int],
    gearbox: Optional[str],
    preset: Optional[str],
    transient_periods: Optional[float],
    record_periods: float,
    strobe: str,
    strobe_phase: float,
    lyapunov: bool,
) -> str: ...
def bifurcate(
    start: float,
    stop: float,
    points: int,
    variable: str,
    fault_degree: float,
    fault_gear: Optional[int],
    gearbox: Optional[str],
    preset: Optional[str],
    transient_periods: float,
    record_periods: float,
    strobe: str,
    rtol: float,
    transient_rtol: float,
    periodic_shortcut: bool = ...,
    lockstep: bool = ...,
) -> Dict[str, Dict[str, List[Any]]]: ...
def expand(paths: List[str]) -> List[Tuple[str, Optional[str]]]: ...
def column_addresses(x: FloatArray) -> List[Tuple[int, bool]]: ...
def default_channel_names(channels: int) -> List[str]: ...
def cache_simulations() -> int: ...
def last_library_seconds() -> float: ...
