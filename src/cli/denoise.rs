//! `gearfault denoise FILE -o OUT`: wavelet-denoise every channel of a
//! recording and write it as CSV or WAV (by the output's extension), same
//! channels and sample rate, atomically.

use crate::denoise::{
    self, DenoiseConfig, Denoiser, Extension, NoiseEstimate, ThresholdRule, Thresholding,
};
use crate::error::{Error, ExitStatus};
use crate::recording::{self, ImportOptions};
use std::path::PathBuf;

/// Arguments of `gearfault denoise`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recording to denoise: CSV/text export (optionally .gz) or WAV.
    pub file: PathBuf,
    /// Output file; CSV or WAV by its extension.
    #[arg(short = 'o', long = "output", value_name = "OUT")]
    pub output: PathBuf,
    /// Sampling rate, Hz, for files that do not carry one.
    #[arg(long, value_name = "HZ")]
    pub sample_rate: Option<f64>,
    /// Channels to keep, by name or 0-based index (comma-separated).
    #[arg(long, value_delimiter = ',', value_name = "NAMES")]
    pub channels: Vec<String>,
    /// WAV input: physical value of digital full scale.
    #[arg(long, value_name = "FULL_SCALE")]
    pub scale: Option<f64>,
    /// Wavelet: db1-db20, sym2-sym20, coif1-coif5.
    #[arg(long, default_value = denoise::DEFAULT_WAVELET)]
    pub wavelet: String,
    /// Decomposition level, or `max` for the deepest useful level.
    #[arg(long, default_value = "5", value_parser = parse_level)]
    pub level: LevelArg,
    /// Threshold rule.
    #[arg(long, value_enum, default_value_t = RuleArg::Universal)]
    pub threshold: RuleArg,
    /// Thresholding function.
    #[arg(long, value_enum, default_value_t = ModeArg::Soft)]
    pub mode: ModeArg,
    /// Noise estimate: once from the finest level, or per level.
    #[arg(long, value_enum, default_value_t = NoiseArg::LevelIndependent)]
    pub noise: NoiseArg,
    /// Boundary extension of the transform.
    #[arg(long, value_enum, default_value_t = ExtensionArg::Symmetric)]
    pub extension: ExtensionArg,
}

/// `--level`: a number or `max`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LevelArg {
    /// This many levels.
    Levels(usize),
    /// `dwt_max_level` of the recording.
    Max,
}

fn parse_level(s: &str) -> Result<LevelArg, String> {
    if s == "max" {
        return Ok(LevelArg::Max);
    }
    s.parse()
        .map(LevelArg::Levels)
        .map_err(|_| format!("expected a level (0, 1, 2, ...) or 'max', found '{s}'"))
}

/// `--threshold`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RuleArg {
    /// VisuShrink, sigma sqrt(2 ln N).
    Universal,
    /// SureShrink per level.
    Sure,
    /// Hybrid SureShrink.
    Heursure,
    /// Donoho-Johnstone minimax.
    Minimax,
    /// BayesShrink.
    Bayes,
}

/// `--mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModeArg {
    /// Soft thresholding.
    Soft,
    /// Hard thresholding.
    Hard,
}

/// `--noise`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum NoiseArg {
    /// sigma from the finest detail level.
    LevelIndependent,
    /// sigma per level.
    LevelDependent,
}

/// `--extension`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExtensionArg {
    /// Half-sample symmetric.
    Symmetric,
    /// Periodic, non-redundant.
    Periodization,
    /// Zero padding.
    Zero,
}

impl Args {
    /// The validated library configuration these flags describe.
    pub fn config(&self) -> DenoiseConfig {
        DenoiseConfig {
            wavelet: self.wavelet.clone(),
            level: match self.level {
                LevelArg::Levels(l) => Some(l),
                LevelArg::Max => None,
            },
            mode: match self.extension {
                ExtensionArg::Symmetric => Extension::Symmetric,
                ExtensionArg::Periodization => Extension::Periodization,
                ExtensionArg::Zero => Extension::Zero,
            },
            threshold: match self.threshold {
                RuleArg::Universal => ThresholdRule::Universal,
                RuleArg::Sure => ThresholdRule::Sure,
                RuleArg::Heursure => ThresholdRule::HeuristicSure,
                RuleArg::Minimax => ThresholdRule::Minimax,
                RuleArg::Bayes => ThresholdRule::Bayes,
            },
            thresholding: match self.mode {
                ModeArg::Soft => Thresholding::Soft,
                ModeArg::Hard => Thresholding::Hard,
            },
            noise: match self.noise {
                NoiseArg::LevelIndependent => NoiseEstimate::LevelIndependent,
                NoiseArg::LevelDependent => NoiseEstimate::LevelDependent,
            },
        }
    }
}

/// Runs `gearfault denoise`.
///
/// # Errors
/// Bad flags ([`Error::Usage`], [`Error::Denoise`]) before anything is read;
/// then import, denoising (naming the channel) and output errors.
pub fn run(args: Args) -> Result<ExitStatus, Error> {
    if let Some(rate) = args.sample_rate {
        if !(rate.is_finite() && rate > 0.0) {
            return Err(Error::Usage(format!(
                "--sample-rate must be a positive number of Hz, found {rate}"
            )));
        }
    }
    let config = args.config();
    // Validate the wavelet before reading anything.
    Denoiser::new(&config)?;
    let options = ImportOptions {
        sample_rate_hz: args.sample_rate,
        channels: args.channels.clone(),
        wav_full_scale: args.scale,
        ..ImportOptions::default()
    };
    let input = recording::read_path(&args.file, &options)?;
    let output = denoise::denoise_recording(&input, &config)?;
    recording::write_output(&args.output, &output)?;
    println!(
        "denoised {} channel(s) x {} samples at {} Hz ({}) -> {}",
        output.channels.len(),
        output.len_samples(),
        output.sample_rate_hz,
        denoise::describe(&config),
        args.output.display()
    );
    Ok(ExitStatus::Pass)
}
