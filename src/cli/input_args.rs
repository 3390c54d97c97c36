//! The input flags every subcommand that reads a recording shares, and
//! their mapping onto [`ImportOptions`]. Flatten [`InputArgs`] into a
//! subcommand's `Args` (`#[command(flatten)]`).

use crate::recording::ImportOptions;
use std::path::PathBuf;

/// Recording to read and how to read it.
#[derive(Debug, Clone, clap::Args)]
pub struct InputArgs {
    /// Recording: .csv .txt .tsv .dat (optionally .gz), .wav, .mat, .lvm,
    /// .uff/.unv, .tdms; `-` reads standard input, its format sniffed from
    /// the content.
    pub file: PathBuf,
    /// Sample rate, Hz, for files that carry none (overrides the preamble/WAV header).
    #[arg(long, value_name = "HZ", allow_hyphen_values = true)]
    pub sample_rate: Option<f64>,
    /// Channels to keep, by name or 0-based index, comma-separated.
    #[arg(long, value_name = "A,B", value_delimiter = ',')]
    pub channels: Vec<String>,
    /// Multiply every sample by this factor (a sensor sensitivity, or for
    /// WAV the physical value of digital full scale), before the SI
    /// conversion of the unit.
    #[arg(long, value_name = "FACTOR", allow_hyphen_values = true)]
    pub scale: Option<f64>,
    /// Unit of channels the file gives none (g, m/s^2, mm/s, mV, V, ...);
    /// with --scale, the unit of the scaled values. Physical units are
    /// converted to SI (g -> m/s^2 with 9.80665 m/s^2 per g).
    #[arg(long, value_name = "UNIT")]
    pub unit: Option<String>,
    /// MAT only: the variable holding the samples (when there are several arrays).
    #[arg(long, value_name = "NAME")]
    pub var: Option<String>,
    /// TDMS only: the group to read (when several groups hold channels).
    #[arg(long, value_name = "NAME")]
    pub group: Option<String>,
    /// Read from this time on, s after the first sample.
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub start: Option<f64>,
    /// Read this many seconds (from --start, or the beginning).
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub duration: Option<f64>,
}

impl InputArgs {
    /// The import options these flags ask for.
    pub fn import_options(&self) -> ImportOptions {
        ImportOptions {
            sample_rate_hz: self.sample_rate,
            channels: self.channels.clone(),
            wav_full_scale: None,
            scale: self.scale,
            unit: self.unit.clone(),
            var: self.var.clone(),
            group: self.group.clone(),
            start_s: self.start,
            duration_s: self.duration,
        }
    }
}
