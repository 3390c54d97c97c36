//! Python bindings: the extension module `gearfault._gearfault` (cargo
//! feature `python`, built by maturin from `pyproject.toml`). The public,
//! documented API is the thin package in `python/gearfault/`; this module
//! only moves arrays and settings across the boundary and calls the same
//! library functions the CLI calls (`src/cli/`), so the numbers are the
//! CLI's.
//!
//! - Arrays in: float64 NumPy arrays, 1-D (samples) or 2-D (samples x
//!   channels). A 1-D contiguous array, and each column of a column-major
//!   (Fortran-order) 2-D array, is read in place: no copy. A row-major 2-D
//!   array has each column gathered into its own buffer (the library works
//!   per channel on contiguous samples). [`column_addresses`] exposes which,
//!   for the zero-copy test. `diagnose` on an array builds the library's
//!   owned [`Recording`] (one copy of the samples).
//! - Arrays out: built from the library's `Vec`s without a copy; 2-D
//!   results are column-major (samples x channels, each channel contiguous).
//! - Long calls run with the GIL released (`Python::detach`) and inside
//!   `catch_unwind`: a panic becomes a `GearfaultError`, never a Python
//!   `PanicException`.
//! - Errors raise a subclass of `GearfaultError` by kind, with the message
//!   the CLI prints after `gearfault: error: ` ([`crate::cli::error_message`]).
//! - One process-wide [`ModelCache`]: simulations of an operating point are
//!   computed once per process (per Dask worker process).

use crate::cli;
use crate::diagnose::batch::{
    diagnose_recording, expand_inputs, plan_jobs_preloaded, BatchFlags, FileFailure, FileSettings,
    SettingSource, SettingSources, Workspace,
};
use crate::diagnose::validate::ModelCache;
use crate::error::Error;
use crate::gearbox::Gearbox;
use crate::recording::{Channel, ImportOptions, Recording};
use numpy::ndarray::Axis;
use numpy::{
    PyArray1, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::borrow::Cow;
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::{Arc, LazyLock};

create_exception!(
    _gearfault,
    GearfaultError,
    PyException,
    "Any gearfault error; the message is the CLI's (file, line or sample, what was expected)."
);
create_exception!(
    _gearfault,
    InputError,
    GearfaultError,
    "Bad arguments or arrays: wrong dtype, shape, a NaN, a non-positive rate."
);
create_exception!(
    _gearfault,
    RecordingError,
    GearfaultError,
    "A recording or its sidecar could not be read."
);
create_exception!(
    _gearfault,
    GearboxError,
    GearfaultError,
    "A gearbox file or dict is invalid."
);
create_exception!(
    _gearfault,
    DenoiseError,
    GearfaultError,
    "Wavelet denoising failed (unknown wavelet, level too high, ...)."
);
create_exception!(
    _gearfault,
    SpectrumError,
    GearfaultError,
    "A spectrum could not be computed."
);
create_exception!(
    _gearfault,
    DiagnoseError,
    GearfaultError,
    "A recording could not be diagnosed."
);
create_exception!(
    _gearfault,
    ModelError,
    GearfaultError,
    "The gear model could not be built or run."
);

/// The process-wide simulation cache (module docs).
static CACHE: LazyLock<ModelCache> = LazyLock::new(ModelCache::new);

thread_local! {
    /// FFT plans per thread, reused across calls.
    static WORKSPACE: RefCell<Workspace> = RefCell::new(Workspace::new());
    /// Seconds the last `diagnose_array` of this thread spent in the
    /// library call itself (scripts/bench_python.py: binding overhead).
    static LAST_LIBRARY_S: std::cell::Cell<f64> = const { std::cell::Cell::new(f64::NAN) };
}

/// Seconds the calling thread's last `diagnose_array` spent inside
/// `diagnose_recording` (NaN before any call); the rest of the call is the
/// binding's own work (array checks and copy, JSON).
#[pyfunction]
fn last_library_seconds() -> f64 {
    LAST_LIBRARY_S.with(|t| t.get())
}

/// The Python exception of a library error, with the CLI's message.
fn py_err(err: &Error) -> PyErr {
    py_err_with(err, cli::error_message(err))
}

/// The exception class of `err`'s kind, with `message`.
fn py_err_with(err: &Error, message: String) -> PyErr {
    match err {
        Error::Recording(_) | Error::Sidecar(_) => RecordingError::new_err(message),
        Error::Gearbox(_) => GearboxError::new_err(message),
        Error::Denoise(_) => DenoiseError::new_err(message),
        Error::Spectrum(_) => SpectrumError::new_err(message),
        Error::Diagnose(_) | Error::Indicator(_) | Error::Batch(_) | Error::Baseline(_) => {
            DiagnoseError::new_err(message)
        }
        Error::Model(_) | Error::Synthesis(_) | Error::Analysis(_) | Error::Orbit(_) => {
            ModelError::new_err(message)
        }
        Error::Usage(_) => InputError::new_err(message),
        Error::Plot(_) | Error::Output { .. } => GearfaultError::new_err(message),
    }
}

/// Runs `f` with the GIL released and any panic caught.
fn detached<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> Result<T, PyErrLater> + Send,
) -> PyResult<T> {
    match py.detach(|| catch_unwind(AssertUnwindSafe(f))) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(e.into_py_err()),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(GearfaultError::new_err(format!(
                "internal error (please report it): {what}"
            )))
        }
    }
}

/// A JSON value as the Python objects `json.loads` would give for its
/// text (dict, list, str, int, float, bool, None), built directly: the
/// report's text round trip cost 8 ms in `json.loads` (about 260 kB,
/// mostly floats), 18 % of a cached diagnosis. Keys come in serde_json's
/// map order (sorted); the values are the CLI's, bit for bit (the same
/// f64, and a non-finite float is `null` in both).
fn value_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => pyo3::types::PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any()
            } else {
                // A Number is an integer or a finite f64.
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(t) => pyo3::types::PyString::new(py, t).into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(value_to_py(py, item)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (k, item) in map {
                dict.set_item(k, value_to_py(py, item)?)?;
            }
            dict.into_any()
        }
    })
}

/// An error made without the GIL, turned into a Python exception after.
/// Boxed: the library's `Error` is large, and this travels in `Result`s.
enum PyErrLater {
    Library(Box<Error>),
    /// A failed recording of `diagnose`: its kind and its message.
    Failure(Box<Error>, String),
}

impl From<Error> for PyErrLater {
    fn from(e: Error) -> Self {
        PyErrLater::Library(Box::new(e))
    }
}

impl PyErrLater {
    fn into_py_err(self) -> PyErr {
        match self {
            PyErrLater::Library(e) => py_err(&e),
            PyErrLater::Failure(kind, message) => py_err_with(&kind, message),
        }
    }
}

fn input_err(message: String) -> PyErr {
    InputError::new_err(message)
}

/// Borrows `x` as a float64 array, or says what it is instead.
fn readonly_f64<'py>(x: &Bound<'py, PyAny>, what: &str) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    let Ok(untyped) = x.cast::<PyUntypedArray>() else {
        return Err(input_err(format!(
            "{what}: expected a NumPy array of float64 (samples, or samples x channels), found {}",
            x.get_type().name()?
        )));
    };
    let py = x.py();
    if !untyped.dtype().is_equiv_to(&numpy::dtype::<f64>(py)) {
        return Err(input_err(format!(
            "{what}: expected dtype float64, found {}",
            untyped.dtype()
        )));
    }
    let typed = x
        .cast::<PyArrayDyn<f64>>()
        .map_err(|e| input_err(format!("{what}: {e}")))?;
    typed
        .try_readonly()
        .map_err(|e| input_err(format!("{what}: {e}")))
}

/// The channels of an input array, each borrowed when contiguous.
struct Columns<'a> {
    cols: Vec<Cow<'a, [f64]>>,
    /// Given as a 1-D array (one channel).
    one_d: bool,
}

impl Columns<'_> {
    fn len_samples(&self) -> usize {
        self.cols.first().map_or(0, |c| c.len())
    }
}

/// Splits a 1-D or 2-D (samples x channels) array into channels and checks
/// it: at least one sample and one channel, every value finite.
fn columns<'a>(ro: &'a PyReadonlyArrayDyn<'_, f64>, what: &str) -> PyResult<Columns<'a>> {
    let view = ro.as_array();
    let shape = view.shape().to_vec();
    let (one_d, cols): (bool, Vec<Cow<'a, [f64]>>) = match shape.len() {
        1 => {
            let col = match view.to_slice() {
                Some(s) => Cow::Borrowed(s),
                None => Cow::Owned(view.iter().copied().collect()),
            };
            (true, vec![col])
        }
        2 => {
            let cols = (0..shape[1])
                .map(|j| {
                    let c = view.clone().index_axis_move(Axis(1), j);
                    match c.to_slice() {
                        Some(s) => Cow::Borrowed(s),
                        None => Cow::Owned(c.iter().copied().collect()),
                    }
                })
                .collect();
            (false, cols)
        }
        _ => {
            return Err(input_err(format!(
                "{what}: expected a 1-D array (samples) or a 2-D array (samples x channels), found shape {shape:?}"
            )))
        }
    };
    if cols.is_empty() || cols[0].is_empty() {
        return Err(input_err(format!(
            "{what}: expected at least one sample and one channel, found shape {shape:?}"
        )));
    }
    for (j, c) in cols.iter().enumerate() {
        if let Some(i) = c.iter().position(|v| !v.is_finite()) {
            let at = if one_d {
                format!("sample {i}")
            } else {
                format!("column {j}, sample {i}")
            };
            return Err(input_err(format!(
                "{what}: {at}: expected a finite number, found {}",
                c[i]
            )));
        }
    }
    Ok(Columns { cols, one_d })
}

/// `(address, borrowed)` of each channel the bindings read from `x`: the
/// address is the first sample's; `borrowed` is false when the column was
/// gathered into a new buffer. For the zero-copy test.
#[pyfunction]
fn column_addresses(x: &Bound<'_, PyAny>) -> PyResult<Vec<(usize, bool)>> {
    let ro = readonly_f64(x, "x")?;
    let cols = columns(&ro, "x")?;
    Ok(cols
        .cols
        .iter()
        .map(|c| (c.as_ptr() as usize, matches!(c, Cow::Borrowed(_))))
        .collect())
}

/// A (samples,) or column-major (samples, channels) array owning `data`
/// (channels concatenated), without a copy.
fn array_out<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    samples: usize,
    channels: usize,
    one_d: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let flat = PyArray1::from_vec(py, data);
    if one_d {
        return Ok(flat.into_any());
    }
    Ok(flat
        .reshape_with_order(
            [samples, channels],
            numpy::npyffi::NPY_ORDER::NPY_FORTRANORDER,
        )?
        .into_any())
}

fn positive(name: &str, v: Option<f64>) -> PyResult<()> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => {
            Err(input_err(format!("{name} must be positive, found {x}")))
        }
        _ => Ok(()),
    }
}

/// A recording's parts as a dict: data (samples x channels, column-major),
/// sample_rate_hz, channels, units, metadata, source.
fn recording_dict<'py>(py: Python<'py>, rec: Recording) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = rec.len_samples();
    let c = rec.channels.len();
    let mut data = Vec::with_capacity(n * c);
    let mut names = Vec::with_capacity(c);
    let mut units = Vec::with_capacity(c);
    for ch in rec.channels {
        data.extend_from_slice(&ch.samples);
        names.push(ch.name);
        units.push(ch.unit);
    }
    d.set_item("data", array_out(py, data, n, c, false)?)?;
    d.set_item("sample_rate_hz", rec.sample_rate_hz)?;
    d.set_item("channels", names)?;
    d.set_item("units", units)?;
    d.set_item("metadata", rec.metadata)?;
    d.set_item("source", rec.source)?;
    Ok(d)
}

/// Reads a recording file as `gearfault info` / the importers do.
#[pyfunction]
#[pyo3(signature = (path, sample_rate_hz=None, channels=None, scale=None, unit=None, var=None, group=None, start_s=None, duration_s=None))]
#[allow(clippy::too_many_arguments)]
fn read<'py>(
    py: Python<'py>,
    path: PathBuf,
    sample_rate_hz: Option<f64>,
    channels: Option<Vec<String>>,
    scale: Option<f64>,
    unit: Option<String>,
    var: Option<String>,
    group: Option<String>,
    start_s: Option<f64>,
    duration_s: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    // `scale` multiplies every sample (for WAV: the physical value of
    // digital full scale, as before), as the CLI's --scale does.
    let options = ImportOptions {
        sample_rate_hz,
        channels: channels.unwrap_or_default(),
        wav_full_scale: None,
        var,
        group,
        scale,
        unit,
        start_s,
        duration_s,
    };
    let imported = detached(py, move || {
        Ok(crate::recording::import_path(&path, &options).map_err(Error::from)?)
    })?;
    let format = imported.format.clone();
    let rate_source = imported.rate_source;
    let d = recording_dict(py, imported.recording)?;
    d.set_item("format", format)?;
    d.set_item(
        "rate_source",
        serde_json::to_value(rate_source)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string)),
    )?;
    Ok(d)
}

/// The CLI's `denoise` flags by name (clap's value names).
fn denoise_config(
    wavelet: String,
    level: Option<usize>,
    threshold: &str,
    mode: &str,
    noise: &str,
    extension: &str,
) -> PyResult<crate::denoise::DenoiseConfig> {
    use clap::ValueEnum;
    fn parse<T: ValueEnum>(what: &str, s: &str) -> PyResult<T> {
        T::from_str(s, false).map_err(|_| {
            let valid: Vec<String> = T::value_variants()
                .iter()
                .filter_map(|v| v.to_possible_value().map(|p| p.get_name().to_string()))
                .collect();
            input_err(format!(
                "{what} '{s}': expected one of {}",
                valid.join(", ")
            ))
        })
    }
    let args = cli::denoise::Args {
        file: PathBuf::new(),
        output: PathBuf::new(),
        sample_rate: None,
        channels: Vec::new(),
        scale: None,
        wavelet,
        level: match level {
            Some(l) => cli::denoise::LevelArg::Levels(l),
            None => cli::denoise::LevelArg::Max,
        },
        threshold: parse("threshold", threshold)?,
        mode: parse("mode", mode)?,
        noise: parse("noise", noise)?,
        extension: parse("extension", extension)?,
    };
    Ok(args.config())
}

/// Wavelet-denoises each column of `x` (the CLI's `denoise`).
#[pyfunction]
#[pyo3(signature = (x, wavelet, level, threshold, mode, noise, extension))]
#[allow(clippy::too_many_arguments)]
fn denoise<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    wavelet: String,
    level: Option<usize>,
    threshold: &str,
    mode: &str,
    noise: &str,
    extension: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let config = denoise_config(wavelet, level, threshold, mode, noise, extension)?;
    let ro = readonly_f64(x, "x")?;
    let cols = columns(&ro, "x")?;
    let (n, c, one_d) = (cols.len_samples(), cols.cols.len(), cols.one_d);
    let out = detached(py, || {
        let mut plan = crate::denoise::Denoiser::new(&config).map_err(Error::from)?;
        let mut out = Vec::with_capacity(n * c);
        for (j, col) in cols.cols.iter().enumerate() {
            let y = plan.denoise(col).map_err(|e| {
                Error::from(if one_d {
                    e
                } else {
                    crate::denoise::DenoiseError::InChannel {
                        channel: format!("column {j}"),
                        source: Box::new(e),
                    }
                })
            })?;
            out.extend_from_slice(&y);
        }
        Ok(out)
    })?;
    array_out(py, out, n, c, one_d)
}

/// Amplitude, Welch or envelope spectrum of each column (the CLI's
/// `spectrum`): `(freq_hz, values)`.
#[pyfunction]
#[pyo3(signature = (x, sample_rate_hz, kind, window, nperseg))]
fn spectrum<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    sample_rate_hz: f64,
    kind: &str,
    window: &str,
    nperseg: usize,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    positive("sample_rate_hz", Some(sample_rate_hz))?;
    let window: crate::spectrum::Window = window
        .parse()
        .map_err(|e: String| input_err(format!("window: {e}")))?;
    #[derive(Clone, Copy)]
    enum Kind {
        Amplitude,
        Welch,
        Envelope,
    }
    let kind = match kind {
        "amplitude" => Kind::Amplitude,
        "welch" => Kind::Welch,
        "envelope" => Kind::Envelope,
        other => {
            return Err(input_err(format!(
                "kind '{other}': expected amplitude, welch or envelope"
            )))
        }
    };
    let ro = readonly_f64(x, "x")?;
    let cols = columns(&ro, "x")?;
    let (c, one_d) = (cols.cols.len(), cols.one_d);
    let (step_hz, bins, values) = detached(py, || {
        let mut planner = crate::spectrum::SpectrumPlanner::new();
        let opts = crate::spectrum::AmplitudeOptions {
            window,
            ..Default::default()
        };
        let mut values = Vec::new();
        let (mut step_hz, mut bins) = (0.0, 0);
        for col in &cols.cols {
            let s = match kind {
                Kind::Welch => planner.welch_psd(
                    col,
                    sample_rate_hz,
                    &crate::spectrum::WelchOptions {
                        window,
                        nperseg,
                        noverlap: None,
                    },
                ),
                Kind::Envelope => planner.envelope_spectrum(col, sample_rate_hz, &opts),
                Kind::Amplitude => planner.amplitude_spectrum(col, sample_rate_hz, &opts),
            }
            .map_err(Error::from)?;
            step_hz = s.freq_step_hz;
            bins = s.values.len();
            values.extend_from_slice(&s.values);
        }
        Ok((step_hz, bins, values))
    })?;
    // As the CLI writes its freq_hz column: bin index times the step.
    let freq: Vec<f64> = (0..bins).map(|k| k as f64 * step_hz).collect();
    Ok((
        PyArray1::from_vec(py, freq).into_any(),
        array_out(py, values, bins, c, one_d)?,
    ))
}

/// The gearbox given as a path or as JSON text (a dict, dumped by the
/// Python side), loaded under the name the report shows.
fn gearbox_arg(
    gearbox_path: Option<PathBuf>,
    gearbox_json: Option<String>,
) -> Result<Option<(PathBuf, Arc<Gearbox>)>, Error> {
    match (gearbox_path, gearbox_json) {
        (_, Some(text)) => {
            let name = PathBuf::from("<dict>");
            let g = Gearbox::from_json_str(&text, &name)?;
            Ok(Some((name, Arc::new(g))))
        }
        (Some(p), None) => {
            let g = Gearbox::from_path(&p)?;
            Ok(Some((p, Arc::new(g))))
        }
        (None, None) => Ok(None),
    }
}

/// Diagnoses one recording file exactly as `gearfault diagnose FILE --json -`
/// does (same flags, same sidecar rules); returns the report as a dict.
#[pyfunction]
#[pyo3(signature = (path, gearbox_path, gearbox_json, input_rpm, input_torque_n_m, sample_rate_hz, channels, denoise, model, baseline))]
#[allow(clippy::too_many_arguments)]
fn diagnose_path(
    py: Python<'_>,
    path: PathBuf,
    gearbox_path: Option<PathBuf>,
    gearbox_json: Option<String>,
    input_rpm: Option<f64>,
    input_torque_n_m: Option<f64>,
    sample_rate_hz: Option<f64>,
    channels: Vec<String>,
    denoise: bool,
    model: bool,
    baseline: Vec<PathBuf>,
) -> PyResult<Py<PyAny>> {
    positive("input_rpm", input_rpm)?;
    positive("sample_rate_hz", sample_rate_hz)?;
    if let Some(t) = input_torque_n_m.filter(|t| !t.is_finite()) {
        return Err(input_err(format!(
            "input_torque_n_m must be finite, found {t}"
        )));
    }
    let report = detached(py, move || {
        let gearbox = gearbox_arg(gearbox_path, gearbox_json)?;
        let flags = BatchFlags {
            gearbox: gearbox.as_ref().map(|(p, _)| p.clone()),
            sample_rate_hz,
            input_rpm,
            input_torque_n_m,
            channels,
            denoise,
            model,
            tacho: None,
            baseline: None,
        };
        let flags = cli::baseline::with_baseline(flags, &baseline)?;
        let preloaded: BTreeMap<PathBuf, Arc<Gearbox>> = gearbox.into_iter().collect();
        let jobs = plan_jobs_preloaded(std::slice::from_ref(&path), &flags, preloaded);
        // One path that is not a directory: one job (a directory is the
        // Python side's diagnose_many).
        let [job] = <[_; 1]>::try_from(jobs).map_err(|jobs| {
            Error::Usage(format!(
                "{}: expected one recording, found {} (use gearfault.dask.diagnose_many for folders)",
                path.display(),
                jobs.len()
            ))
        })?;
        let settings = match job.settings {
            Ok(s) => s,
            Err(e) => {
                let message = FileFailure::new(&job.path, None, &e).message;
                return Err(PyErrLater::Failure(Box::new(e), message));
            }
        };
        let outcome = WORKSPACE.with_borrow_mut(|ws| {
            crate::diagnose::batch::diagnose_file(&job.path, &settings, &CACHE, ws)
        });
        match outcome {
            Ok(o) => Ok(serde_json::to_value(&o.report)
                .map_err(|e| Error::Usage(format!("cannot serialise the report: {e}")))?),
            Err(e) => {
                let message = FileFailure::new(&job.path, settings.label.clone(), &e).message;
                Err(PyErrLater::Failure(Box::new(e), message))
            }
        }
    })?;
    Ok(value_to_py(py, &report)?.unbind())
}

/// Diagnoses an in-memory recording (samples x channels) as
/// [`diagnose_path`] would the same samples in a file; returns a dict.
#[pyfunction]
#[pyo3(signature = (x, sample_rate_hz, names, units, source, gearbox_path, gearbox_json, input_rpm, input_torque_n_m, denoise, model, baseline))]
#[allow(clippy::too_many_arguments)]
fn diagnose_array(
    py: Python<'_>,
    x: &Bound<'_, PyAny>,
    sample_rate_hz: f64,
    names: Option<Vec<String>>,
    units: Option<Vec<Option<String>>>,
    source: String,
    gearbox_path: Option<PathBuf>,
    gearbox_json: Option<String>,
    input_rpm: Option<f64>,
    input_torque_n_m: Option<f64>,
    denoise: bool,
    model: bool,
    baseline: Vec<PathBuf>,
) -> PyResult<Py<PyAny>> {
    positive("input_rpm", input_rpm)?;
    positive("sample_rate_hz", Some(sample_rate_hz))?;
    if let Some(t) = input_torque_n_m.filter(|t| !t.is_finite()) {
        return Err(input_err(format!(
            "input_torque_n_m must be finite, found {t}"
        )));
    }
    let ro = readonly_f64(x, "data")?;
    let cols = columns(&ro, "data")?;
    let rec = owned_recording(&cols, sample_rate_hz, names, units, &source)?;
    let report = detached(py, move || {
        let (gearbox_path, gearbox) = match gearbox_arg(gearbox_path, gearbox_json)? {
            Some(g) => g,
            None => (
                PathBuf::from(BUILT_IN_GEARBOX),
                Arc::new(Gearbox::seed_bench()),
            ),
        };
        let settings = FileSettings {
            gearbox_path,
            gearbox,
            import: ImportOptions::default(),
            input_rpm,
            input_torque_n_m,
            label: None,
            sidecar: None,
            sources: SettingSources {
                gearbox: SettingSource::Flag,
                sample_rate_hz: SettingSource::Default,
                input_speed_rpm: if input_rpm.is_some() {
                    SettingSource::Flag
                } else {
                    SettingSource::Default
                },
                input_torque_n_m: if input_torque_n_m.is_some() {
                    SettingSource::Flag
                } else {
                    SettingSource::Default
                },
                channels: SettingSource::Default,
            },
            denoise,
            model,
            tacho: None,
            baseline: cli::baseline::with_baseline(
                BatchFlags {
                    gearbox: None,
                    denoise,
                    ..BatchFlags::default()
                },
                &baseline,
            )?
            .baseline,
        };
        let started = std::time::Instant::now();
        let outcome =
            WORKSPACE.with_borrow_mut(|ws| diagnose_recording(rec, &source, &settings, &CACHE, ws));
        LAST_LIBRARY_S.with(|t| t.set(started.elapsed().as_secs_f64()));
        match outcome {
            Ok(o) => Ok(serde_json::to_value(&o.report)
                .map_err(|e| Error::Usage(format!("cannot serialise the report: {e}")))?),
            Err(e) => {
                let message = FileFailure::new(Path::new(&source), None, &e).message;
                Err(PyErrLater::Failure(Box::new(e), message))
            }
        }
    })?;
    Ok(value_to_py(py, &report)?.unbind())
}

/// The report's gearbox name for an array diagnosed without one: the
/// compiled-in seed bench, the content of `data/bench-gearbox.json`.
const BUILT_IN_GEARBOX: &str = "data/bench-gearbox.json (built in)";

/// The library's recording of checked columns (copies the samples).
fn owned_recording(
    cols: &Columns<'_>,
    sample_rate_hz: f64,
    names: Option<Vec<String>>,
    units: Option<Vec<Option<String>>>,
    source: &str,
) -> PyResult<Recording> {
    let c = cols.cols.len();
    let names = names.unwrap_or_else(|| default_names(c));
    let units = units.unwrap_or_else(|| vec![None; c]);
    if names.len() != c || units.len() != c {
        return Err(input_err(format!(
            "data has {c} channel(s) but {} name(s) and {} unit(s) were given",
            names.len(),
            units.len()
        )));
    }
    Ok(Recording {
        sample_rate_hz,
        channels: cols
            .cols
            .iter()
            .zip(names)
            .zip(units)
            .map(|((s, name), unit)| Channel {
                name,
                unit,
                samples: s.to_vec(),
            })
            .collect(),
        source: source.to_string(),
        metadata: Vec::new(),
    })
}

/// Channel names of an unnamed array: the importers' rule (x, y, z for
/// three channels, else ch1..chN).
fn default_names(c: usize) -> Vec<String> {
    if c == 3 {
        ["x", "y", "z"].map(String::from).to_vec()
    } else {
        (1..=c).map(|i| format!("ch{i}")).collect()
    }
}

/// `default_names` for the Python `Recording.from_array`.
#[pyfunction]
#[pyo3(name = "default_channel_names")]
fn default_channel_names(channels: usize) -> Vec<String> {
    default_names(channels)
}

/// Expands paths as `gearfault diagnose` does (directories: their
/// recordings, sorted; sidecars skipped): `(path, error)` pairs, one of
/// them `None`.
#[pyfunction]
fn expand(paths: Vec<PathBuf>) -> Vec<(String, Option<String>)> {
    expand_inputs(&paths)
        .into_iter()
        .map(|r| match r {
            Ok(p) => (p.display().to_string(), None),
            Err(e) => {
                let path = match &e {
                    crate::diagnose::batch::BatchError::Missing { path }
                    | crate::diagnose::batch::BatchError::ReadDir { path, .. }
                    | crate::diagnose::batch::BatchError::EmptyDirectory { path } => {
                        path.display().to_string()
                    }
                    _ => String::new(),
                };
                (path, Some(cli::error_message(&Error::from(e))))
            }
        })
        .collect()
}

/// Noise-free simulations held by the process-wide cache.
#[pyfunction]
fn cache_simulations() -> usize {
    CACHE.simulations()
}

/// The shared model flags (`--fault-degree`, `--fault-gear`, `--gearbox`, `--preset`).
fn model_args(
    fault_degree: f64,
    fault_gear: Option<u32>,
    gearbox: Option<PathBuf>,
    preset: Option<String>,
) -> cli::model_args::ModelArgs {
    cli::model_args::ModelArgs {
        fault_degree,
        fault_gear,
        gearbox,
        preset,
    }
}

/// `gearfault simulate`: a synthetic recording (dict as `read`'s), or with
/// `states` the model states (dict of arrays).
#[pyfunction]
#[pyo3(signature = (input_rpm, omega1, fault_degree, fault_gear, gearbox, preset, input_torque_n_m, duration_s, transient_s, sample_rate_hz, stiffness_harmonics, rtol, force_rate_factor, noise_rms, snr_db, seed, states))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    input_rpm: Option<f64>,
    omega1: Option<f64>,
    fault_degree: f64,
    fault_gear: Option<u32>,
    gearbox: Option<PathBuf>,
    preset: Option<String>,
    input_torque_n_m: Option<f64>,
    duration_s: f64,
    transient_s: f64,
    sample_rate_hz: Option<f64>,
    stiffness_harmonics: Option<usize>,
    rtol: Option<f64>,
    force_rate_factor: usize,
    noise_rms: Option<f64>,
    snr_db: Option<f64>,
    seed: u64,
    states: bool,
) -> PyResult<Bound<'py, PyDict>> {
    if input_rpm.is_some() && omega1.is_some() {
        return Err(input_err(
            "give input_rpm or omega1, not both (as --input-rpm and --omega1)".into(),
        ));
    }
    if noise_rms.is_some() && snr_db.is_some() {
        return Err(input_err(
            "give noise_rms or snr_db, not both (as --noise-rms and --snr-db)".into(),
        ));
    }
    let flags = cli::simulate::Flags {
        states: None,
        output: None,
        input_rpm,
        omega1,
        input_torque: input_torque_n_m,
        model: model_args(fault_degree, fault_gear, gearbox, preset),
        duration: duration_s,
        transient: transient_s,
        rate: sample_rate_hz,
        stiffness_harmonics,
        rtol,
        force_rate_factor,
        noise_rms,
        snr_db,
        seed,
        no_periodic_shortcut: false,
    };
    enum Out {
        Recording(Recording),
        States(crate::model::Trajectory),
    }
    let out = detached(py, move || {
        let gearbox = flags.model.load_gearbox()?;
        let model = cli::simulate::build_model(&flags, &gearbox)?;
        if states {
            // As `simulate --states`.
            let options = crate::model::SimulationOptions {
                duration: crate::model::Span::Seconds(flags.duration),
                transient: crate::model::Span::Seconds(flags.transient),
                output_rate_hz: flags.rate,
                rtol: flags.rtol.unwrap_or(crate::model::simulate::DEFAULT_RTOL),
                ..crate::model::SimulationOptions::default()
            };
            let traj = crate::model::simulate(&model, &options).map_err(Error::from)?;
            Ok(Out::States(traj))
        } else {
            let plan = cli::simulate::recording_plan(&flags, &gearbox)?;
            let synthetic = plan.run(&model, &cli::simulate::describe(&model))?;
            Ok(Out::Recording(synthetic.recording))
        }
    })?;
    match out {
        Out::Recording(rec) => recording_dict(py, rec),
        Out::States(t) => {
            let d = PyDict::new(py);
            let col =
                |f: &dyn Fn(usize) -> f64| -> Vec<f64> { (0..t.time_s.len()).map(f).collect() };
            d.set_item("t", PyArray1::from_vec(py, t.time_s.clone()))?;
            for (i, name) in ["x1", "dx1", "x2", "dx2"].iter().enumerate() {
                d.set_item(*name, PyArray1::from_vec(py, col(&|k| t.states[k][i])))?;
            }
            let forces = PyDict::new(py);
            forces.set_item("f12", PyArray1::from_vec(py, col(&|k| t.forces_n[k][0])))?;
            forces.set_item("f34", PyArray1::from_vec(py, col(&|k| t.forces_n[k][1])))?;
            d.set_item("forces", forces)?;
            let contact = PyDict::new(py);
            for m in 0..2 {
                let names: Vec<&str> = t.contact.iter().map(|c| c[m].name()).collect();
                contact.set_item(format!("mesh{}", m + 1), PyList::new(py, names)?)?;
            }
            d.set_item("contact", contact)?;
            Ok(d)
        }
    }
}

/// `gearfault orbit --json -`: the JSON text.
#[pyfunction]
#[pyo3(signature = (omega1, input_rpm, fault_degree, fault_gear, gearbox, preset, transient_periods, record_periods, strobe, strobe_phase, lyapunov))]
#[allow(clippy::too_many_arguments)]
fn orbit(
    py: Python<'_>,
    omega1: Option<f64>,
    input_rpm: Option<f64>,
    fault_degree: f64,
    fault_gear: Option<u32>,
    gearbox: Option<PathBuf>,
    preset: Option<String>,
    transient_periods: Option<f64>,
    record_periods: f64,
    strobe: String,
    strobe_phase: f64,
    lyapunov: bool,
) -> PyResult<String> {
    match (omega1, input_rpm) {
        (None, None) => return Err(input_err("orbit: give omega1 or input_rpm".into())),
        (Some(_), Some(_)) => {
            return Err(input_err(
                "orbit: give omega1 or input_rpm, not both".into(),
            ))
        }
        _ => {}
    }
    let args = model_args(fault_degree, fault_gear, gearbox, preset);
    detached(py, move || {
        // As cli::orbit::run, without the printing and plots.
        let strobe = cli::model_args::parse_strobe(&strobe)?;
        let gearbox = args.load_gearbox()?;
        let model = cli::model_args::build_model_from(
            &cli::model_args::ModelChoice {
                model: &args,
                input_torque_n_m: None,
                input_rpm,
                omega1,
                stiffness_harmonics: None,
            },
            &gearbox,
        )?;
        let options = crate::model::orbit::OrbitOptions {
            transient: transient_periods.map(crate::model::Span::MeshPeriods),
            record: crate::model::Span::MeshPeriods(record_periods),
            strobe,
            strobe_phase,
            lyapunov,
            keep_series: false,
            ..crate::model::orbit::OrbitOptions::default()
        };
        let analysis = crate::model::orbit::analyse_orbit(&model, &options).map_err(Error::from)?;
        Ok(cli::orbit::json_report(&analysis))
    })
}

/// `gearfault bifurcate`: the strobe points and the regimes, as dicts of
/// lists (the Python side makes arrays).
#[pyfunction]
#[pyo3(signature = (start, stop, points, variable, fault_degree, fault_gear, gearbox, preset, transient_periods, record_periods, strobe, rtol, transient_rtol, periodic_shortcut=true, lockstep=true))]
#[allow(clippy::too_many_arguments)]
fn bifurcate<'py>(
    py: Python<'py>,
    start: f64,
    stop: f64,
    points: usize,
    variable: String,
    fault_degree: f64,
    fault_gear: Option<u32>,
    gearbox: Option<PathBuf>,
    preset: Option<String>,
    transient_periods: f64,
    record_periods: f64,
    strobe: String,
    rtol: f64,
    transient_rtol: f64,
    periodic_shortcut: bool,
    lockstep: bool,
) -> PyResult<Bound<'py, PyDict>> {
    use crate::model::bifurcation::{bifurcation_sweep, BifurcationOptions, SweepVariable};
    let args = model_args(fault_degree, fault_gear, gearbox, preset);
    let result = detached(py, move || {
        // As cli::bifurcate::run, without the files.
        let variable = match variable.as_str() {
            "omega1" => SweepVariable::Omega1,
            "rpm" => SweepVariable::InputRpm,
            other => {
                return Err(
                    Error::Usage(format!("variable '{other}': expected omega1 or rpm")).into(),
                )
            }
        };
        let strobe = cli::model_args::parse_strobe(&strobe)?;
        let gearbox = args.load_gearbox()?;
        let params = cli::model_args::params_with_preset(&gearbox, args.preset.as_deref())?;
        let options = BifurcationOptions {
            from: start,
            to: stop,
            points,
            variable,
            transient: crate::model::Span::MeshPeriods(transient_periods),
            record: crate::model::Span::MeshPeriods(record_periods),
            strobe,
            fault: (args.fault_degree > 0.0).then(|| args.fault(&params)),
            rtol,
            transient_rtol,
            periodic_shortcut,
            lockstep,
            ..BifurcationOptions::default()
        };
        Ok(bifurcation_sweep(&params, &options, || ()).map_err(Error::from)?)
    })?;
    let strobes = PyDict::new(py);
    let regimes = PyDict::new(py);
    let state = |p: &crate::model::bifurcation::BifurcationPoint| {
        if p.faulty {
            "faulty"
        } else {
            "healthy"
        }
    };
    macro_rules! column {
        ($dict:expr, $name:expr, $iter:expr) => {
            $dict.set_item($name, $iter.collect::<Vec<_>>())?
        };
    }
    let per_strobe = || {
        result
            .iter()
            .flat_map(|p| (0..p.x1_over_b1.len()).map(move |k| (p, k)))
    };
    column!(strobes, "omega1", per_strobe().map(|(p, _)| p.omega1));
    column!(
        strobes,
        "input_rpm",
        per_strobe().map(|(p, _)| p.input_speed_rpm)
    );
    column!(strobes, "state", per_strobe().map(|(p, _)| state(p)));
    column!(strobes, "strobe_index", per_strobe().map(|(_, k)| k));
    column!(
        strobes,
        "x1_over_b1",
        per_strobe().map(|(p, k)| p.x1_over_b1[k])
    );
    column!(
        strobes,
        "x2_over_b2",
        per_strobe().map(|(p, k)| p.x2_over_b2[k])
    );
    column!(regimes, "omega1", result.iter().map(|p| p.omega1));
    column!(
        regimes,
        "input_rpm",
        result.iter().map(|p| p.input_speed_rpm)
    );
    column!(regimes, "state", result.iter().map(state));
    let cells: Vec<(String, Option<usize>)> =
        result.iter().map(cli::bifurcate::regime_of).collect();
    column!(regimes, "regime", cells.iter().map(|c| c.0.clone()));
    column!(regimes, "period", cells.iter().map(|c| c.1));
    column!(
        regimes,
        "distinct_points",
        result.iter().map(|p| p.distinct_points)
    );
    column!(regimes, "zero_one_k", result.iter().map(|p| p.zero_one_k));
    column!(regimes, "steps", result.iter().map(|p| p.steps));
    column!(regimes, "error", result.iter().map(|p| p.error.clone()));
    let d = PyDict::new(py);
    d.set_item("strobes", strobes)?;
    d.set_item("regimes", regimes)?;
    Ok(d)
}

/// The extension module.
#[pymodule]
fn _gearfault(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("REPORT_SCHEMA_VERSION", crate::report::json::SCHEMA_VERSION)?;
    m.add("BUILT_IN_GEARBOX", BUILT_IN_GEARBOX)?;
    m.add("DEFAULT_WAVELET", crate::denoise::DEFAULT_WAVELET)?;
    m.add("DEFAULT_LEVEL", crate::denoise::DEFAULT_LEVEL)?;
    m.add(
        "WELCH_DEFAULT_NPERSEG",
        crate::spectrum::WELCH_DEFAULT_NPERSEG,
    )?;
    m.add(
        "DEFAULT_INTERNAL_RATE_FACTOR",
        crate::model::recording::DEFAULT_INTERNAL_RATE_FACTOR,
    )?;
    m.add(
        "ORBIT_DEFAULT_RECORD_T1",
        crate::model::orbit::DEFAULT_RECORD_T1,
    )?;
    use crate::model::bifurcation as b;
    m.add(
        "BIFURCATION_TRANSIENT_T1",
        b::DEFAULT_BIFURCATION_TRANSIENT_T1,
    )?;
    m.add("BIFURCATION_RECORD_T1", b::DEFAULT_BIFURCATION_RECORD_T1)?;
    m.add("BIFURCATION_RTOL", b::DEFAULT_BIFURCATION_RTOL)?;
    m.add(
        "BIFURCATION_TRANSIENT_RTOL",
        b::DEFAULT_BIFURCATION_TRANSIENT_RTOL,
    )?;
    m.add("GearfaultError", py.get_type::<GearfaultError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("RecordingError", py.get_type::<RecordingError>())?;
    m.add("GearboxError", py.get_type::<GearboxError>())?;
    m.add("DenoiseError", py.get_type::<DenoiseError>())?;
    m.add("SpectrumError", py.get_type::<SpectrumError>())?;
    m.add("DiagnoseError", py.get_type::<DiagnoseError>())?;
    m.add("ModelError", py.get_type::<ModelError>())?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(denoise, m)?)?;
    m.add_function(wrap_pyfunction!(spectrum, m)?)?;
    m.add_function(wrap_pyfunction!(diagnose_path, m)?)?;
    m.add_function(wrap_pyfunction!(diagnose_array, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(orbit, m)?)?;
    m.add_function(wrap_pyfunction!(bifurcate, m)?)?;
    m.add_function(wrap_pyfunction!(expand, m)?)?;
    m.add_function(wrap_pyfunction!(column_addresses, m)?)?;
    m.add_function(wrap_pyfunction!(default_channel_names, m)?)?;
    m.add_function(wrap_pyfunction!(cache_simulations, m)?)?;
    m.add_function(wrap_pyfunction!(last_library_seconds, m)?)?;
    Ok(())
}
