//! # gearfault
//!
//! Tells whether a spur gear has a broken tooth from a vibration recording,
//! and backs the verdict with a physical model of the gearbox.
//!
//! The pipeline, one module per stage:
//!
//! 1. [`recording`]: import CSV/text exports and WAV into a [`recording::Recording`].
//! 2. [`denoise`]: multilevel wavelet denoising (PyWavelets-compatible DWT).
//! 3. [`spectrum`]: amplitude spectra, Welch PSD, Hilbert envelope spectra.
//! 4. [`gearbox`]: geometry and kinematics: shaft and mesh frequencies.
//! 5. [`sidebands`]: mesh lines and the sideband families around them.
//! 6. [`indicators`]: time-synchronous averaging and condition indicators.
//! 7. [`model`]: the two-stage torsional gear model, its integrator, its
//!    nonlinear-dynamics analysis and synthetic recordings.
//! 8. [`diagnose`]: the verdict, validated against the model.
//! 9. [`report`]: terminal, JSON, HTML and plots.
//!
//! [`cli`] is the thin command-line shell over all of it.

pub mod baseline;
pub mod cli;
pub mod denoise;
pub mod diagnose;
pub mod dsp;
pub mod error;
pub mod evidence;
pub mod gearbox;
pub mod indicators;
pub mod model;
pub mod output;
#[cfg(feature = "python")]
pub mod python;
pub mod recording;
pub mod report;
pub mod sidebands;
pub mod spectrum;
pub mod tracking;

pub use error::{Error, ExitStatus};
