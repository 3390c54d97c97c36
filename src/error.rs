//! The crate-wide error: every module's error, wrapped, with the exit code.

use std::path::PathBuf;

/// Exit status of the command-line tool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExitStatus {
    /// No fault found (0).
    Pass = 0,
    /// A fault was found (1).
    Fault = 1,
    /// Bad input or a failed run (2).
    Error = 2,
}

/// Any error gearfault reports.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Gearbox(#[from] crate::gearbox::GearboxError),
    #[error(transparent)]
    Recording(#[from] crate::recording::RecordingError),
    #[error(transparent)]
    Plot(#[from] crate::report::plots::PlotError),
    #[error(transparent)]
    Denoise(#[from] crate::denoise::DenoiseError),
    #[error(transparent)]
    Indicator(#[from] crate::indicators::IndicatorError),
    #[error(transparent)]
    Synthesis(#[from] crate::model::synthesis::SynthesisError),
    #[error(transparent)]
    Analysis(#[from] crate::model::analysis::AnalysisError),
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    #[error(transparent)]
    Spectrum(#[from] crate::spectrum::SpectrumError),
    #[error(transparent)]
    Baseline(#[from] crate::baseline::BaselineError),
    #[error(transparent)]
    Diagnose(#[from] crate::diagnose::DiagnoseError),
    #[error(transparent)]
    Batch(#[from] crate::diagnose::batch::BatchError),
    #[error(transparent)]
    Orbit(#[from] crate::model::orbit::OrbitError),
    #[error(transparent)]
    Sidecar(#[from] crate::recording::sidecar::SidecarError),
    #[error("{path}: {message}")]
    Output { path: PathBuf, message: String },
    #[error("{0}")]
    Usage(String),
}

impl Error {
    /// Every error exits with [`ExitStatus::Error`].
    pub fn exit_status(&self) -> ExitStatus {
        ExitStatus::Error
    }
}
