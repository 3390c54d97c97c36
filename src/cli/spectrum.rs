//! `gearfault spectrum FILE [--envelope | --welch] [--window W] [--denoise] -o OUT.csv`

use crate::error::{Error, ExitStatus};
use crate::output::{ColumnMeta, OutputMeta};
use crate::recording::{read_path, ImportOptions, Recording};
use crate::spectrum::{AmplitudeOptions, SpectrumPlanner, WelchOptions, Window};
use std::path::PathBuf;

/// Arguments of `gearfault spectrum`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recording (CSV/text, optionally .gz, or WAV).
    pub file: PathBuf,
    /// Amplitude spectrum of the Hilbert envelope (mean removed).
    #[arg(long, conflicts_with = "welch")]
    pub envelope: bool,
    /// Welch power spectral density (SciPy defaults: Hann, 256 samples, 50 % overlap).
    #[arg(long)]
    pub welch: bool,
    /// Window: hann, flattop or rect.
    #[arg(long, default_value = "hann")]
    pub window: Window,
    /// Welch segment length, samples.
    #[arg(long, default_value_t = crate::spectrum::WELCH_DEFAULT_NPERSEG)]
    pub nperseg: usize,
    /// Wavelet-denoise each channel first (crate::denoise defaults).
    #[arg(long)]
    pub denoise: bool,
    /// Channels to keep, by name or 0-based index (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub channels: Vec<String>,
    /// Sampling rate, Hz, for files that do not carry one.
    #[arg(long)]
    pub sample_rate: Option<f64>,
    /// Output CSV: freq_hz then one `name [unit]` column per channel (a
    /// plain table pandas reads), metadata in OUT.csv.meta.json.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// `--denoise`: wavelet-denoises every channel with the
/// [`crate::denoise::DenoiseConfig`] defaults (db8, level 5, universal soft
/// threshold), or returns the recording unchanged.
///
/// # Errors
/// [`crate::denoise::DenoiseError`] (e.g. a record too short for level 5).
pub fn denoise_if(recording: Recording, enabled: bool) -> Result<Recording, Error> {
    if enabled {
        Ok(crate::denoise::denoise_recording(
            &recording,
            &crate::denoise::DenoiseConfig::default(),
        )?)
    } else {
        Ok(recording)
    }
}

/// Runs `gearfault spectrum`.
///
/// # Errors
/// Import, spectrum and output errors, each naming the file.
pub fn run(args: Args) -> Result<ExitStatus, Error> {
    let rec = read_path(
        &args.file,
        &ImportOptions {
            sample_rate_hz: args.sample_rate,
            channels: args.channels.clone(),
            ..ImportOptions::default()
        },
    )?;
    let rec = denoise_if(rec, args.denoise)?;
    let mut planner = SpectrumPlanner::new();
    let opts = AmplitudeOptions {
        window: args.window,
        ..Default::default()
    };
    let mut columns = Vec::with_capacity(rec.channels.len());
    let mut step_hz = 0.0;
    for c in &rec.channels {
        let x = &c.samples;
        let s = if args.welch {
            planner.welch_psd(
                x,
                rec.sample_rate_hz,
                &WelchOptions {
                    window: args.window,
                    nperseg: args.nperseg,
                    noverlap: None,
                },
            )?
        } else if args.envelope {
            planner.envelope_spectrum(x, rec.sample_rate_hz, &opts)?
        } else {
            planner.amplitude_spectrum(x, rec.sample_rate_hz, &opts)?
        };
        step_hz = s.freq_step_hz;
        columns.push(s.values);
    }
    let (kind, unit_of): (&str, fn(&str) -> String) = if args.welch {
        ("welch power spectral density", |u| format!("({u})^2/Hz"))
    } else if args.envelope {
        ("envelope amplitude spectrum", |u| u.to_string())
    } else {
        ("amplitude spectrum", |u| u.to_string())
    };
    let mut meta_columns = vec![ColumnMeta {
        name: "freq_hz".into(),
        unit: None,
    }];
    meta_columns.extend(rec.channels.iter().map(|c| ColumnMeta {
        name: c.name.clone(),
        unit: c.unit.as_deref().map(unit_of),
    }));
    let mut metadata = rec.metadata.clone();
    metadata.push(("window".into(), format!("{:?}", args.window).to_lowercase()));
    if args.welch {
        metadata.push(("nperseg".into(), args.nperseg.to_string()));
    }
    if args.denoise {
        metadata.push(("denoised".into(), "crate::denoise defaults".into()));
    }
    let meta = OutputMeta {
        schema: crate::output::OUTPUT_META_SCHEMA,
        file: args
            .output
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default(),
        kind: kind.into(),
        sample_rate_hz: None,
        freq_step_hz: Some(step_hz),
        rows: columns.first().map_or(0, Vec::len),
        columns: meta_columns,
        source: rec.source.clone(),
        metadata,
    };
    let data: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
    crate::output::write_csv_table(&args.output, &|k| k as f64 * step_hz, &data, &meta)?;
    Ok(ExitStatus::Pass)
}
