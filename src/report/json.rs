//! The combined JSON report of `gearfault diagnose` (schema in
//! docs/report-schema.md): the final verdict, the spectrum diagnosis, the
//! condition indicators and the model validation of one recording.
//!
//! One file given as a single path: one pretty-printed object. Several
//! paths or a directory: JSON Lines, one compact object per recording in
//! input order, failed recordings included as `"status": "error"` objects.

use crate::diagnose::indicators::IndicatorTable;
use crate::diagnose::validate::ModelValidation;
use crate::diagnose::{Diagnosis, SpeedReport, Verdict};
use serde::Serialize;
use std::io::Write;

/// Version of the combined report schema; bumped on any incompatible change.
/// Version 1 was the spectrum-only [`Diagnosis`] at the top level; since
/// version 2 it sits under `spectrum` (still carrying its own
/// [`crate::diagnose::REPORT_SCHEMA_VERSION`]).
pub const SCHEMA_VERSION: u32 = 2;

/// Where the final verdict comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum VerdictSource {
    /// The model-validated verdict ([`crate::diagnose::validate`]).
    Model,
    /// The spectrum-only verdict (`--no-model`, or the model could not run).
    Spectrum,
    /// The comparison with a healthy baseline of the machine (`--baseline`).
    Baseline,
}

/// The verdict a technician acts on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FinalVerdict {
    /// Pass or fault.
    pub verdict: Verdict,
    /// Suspected gear numbers, most likely first (empty on pass).
    pub suspected_gears: Vec<u32>,
    /// Estimated fault degree (dimensionless stiffness loss), model only.
    pub severity: Option<f64>,
    /// Confidence 0-1 (dimensionless), model only: the spectrum-only rule
    /// controls false alarms but gives no calibrated confidence.
    pub confidence: Option<f64>,
    /// The verdict decides, but the evidence is weak (e.g. chaotic regime).
    pub low_confidence: bool,
    /// Model or spectrum.
    pub verdict_source: VerdictSource,
    /// One or two sentences a technician understands.
    pub reasons: Vec<String>,
}

/// The settings a recording was diagnosed with (after its sidecar).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSettings {
    /// Gearbox file used.
    pub gearbox: String,
    /// The gearbox's name.
    pub gearbox_name: String,
    /// Sidecar file read, if any.
    pub sidecar: Option<String>,
    /// Sample rate imposed (`--sample-rate` or sidecar), Hz; `null`: from the file.
    pub sample_rate_hz: Option<f64>,
    /// Input speed given (flag or sidecar), r/min; `null`: estimated.
    pub input_rpm: Option<f64>,
    /// Input torque given, N m; `null`: the gearbox file's.
    pub input_torque_n_m: Option<f64>,
    /// Channels selected (empty: all).
    pub channels: Vec<String>,
    /// Wavelet denoising applied first.
    pub denoise: bool,
    /// Model validation requested (not `--no-model`).
    pub model: bool,
}

/// One recording's report: the JSON object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FileReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// gearfault version.
    pub tool_version: String,
    /// `"ok"` (errors are [`ErrorRecord`]s).
    pub status: &'static str,
    /// Recording path as given or found.
    pub file: String,
    /// The sidecar's note (provenance, hypotheses), if any.
    pub label: Option<String>,
    /// The final verdict (flattened: `verdict`, `suspected_gears`, ...).
    #[serde(flatten)]
    pub final_verdict: FinalVerdict,
    /// Speed used (same as `spectrum.speed`).
    pub speed: SpeedReport,
    /// Settings used.
    pub settings: RunSettings,
    /// The spectrum-only diagnosis (its own schema version 1).
    pub spectrum: Diagnosis,
    /// The comparison with the machine's healthy baseline (`--baseline`);
    /// absent without one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub baseline: Option<crate::baseline::BaselineComparison>,
    /// Condition indicators per gear and axis.
    pub indicators: IndicatorTable,
    /// The model validation, when it ran.
    pub validation: Option<ModelValidation>,
    /// Why the model validation did not run although requested.
    pub validation_error: Option<String>,
}

/// A recording that could not be diagnosed (JSON Lines only).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorRecord {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// gearfault version.
    pub tool_version: String,
    /// `"error"`.
    pub status: &'static str,
    /// Recording path.
    pub file: String,
    /// The sidecar's note, if it was read.
    pub label: Option<String>,
    /// The error message, naming the file and line.
    pub error: String,
}

impl ErrorRecord {
    /// An error record for `file`.
    pub fn new(file: &str, label: Option<String>, error: String) -> Self {
        Self {
            schema_version: SCHEMA_VERSION,
            tool_version: env!("CARGO_PKG_VERSION").to_string(),
            status: "error",
            file: file.to_string(),
            label,
            error,
        }
    }
}

/// Writes `report` as one pretty-printed object and a newline.
///
/// # Errors
/// I/O errors of `w`.
pub fn write_pretty(w: &mut dyn Write, report: &FileReport) -> std::io::Result<()> {
    serde_json::to_writer_pretty(&mut *w, report).map_err(std::io::Error::other)?;
    writeln!(w)
}

/// Writes one compact JSON object and a newline (a JSON Lines record).
///
/// # Errors
/// I/O errors of `w`.
pub fn write_line<T: Serialize>(w: &mut dyn Write, record: &T) -> std::io::Result<()> {
    serde_json::to_writer(&mut *w, record).map_err(std::io::Error::other)?;
    writeln!(w)
}
