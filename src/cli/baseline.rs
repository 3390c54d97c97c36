//! `gearfault baseline build HEALTHY... -o machine.baseline.json
//! [--gearbox G.json] [--sample-rate HZ] [--channels ..] [--input-rpm R]
//! [--tacho CHANNEL --pulses-per-rev N] [--denoise]`
//!
//! Healthy recordings of one machine (files or directories) become its
//! baseline ([`crate::baseline`]): every window's features, saved as JSON
//! (written to a temporary file, then renamed). `gearfault diagnose FILE
//! --baseline machine.baseline.json` reuses it; `--baseline HEALTHY...`
//! builds it on the fly with [`load_baseline`].

use crate::baseline::{Baseline, BaselineBuilder};
use crate::cli::diagnose::{check_positive, tacho_flag};
use crate::diagnose::batch::{error_chain, is_sidecar, plan_jobs, BatchFlags};
use crate::diagnose::DiagnoseOptions;
use crate::error::{Error, ExitStatus};
use crate::recording::read_path;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `gearfault baseline`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: BaselineCommand,
}

/// What to do with a baseline.
#[derive(Debug, clap::Subcommand)]
pub enum BaselineCommand {
    /// Build a machine's baseline from healthy recordings and save it.
    Build(BuildArgs),
}

/// Arguments of `gearfault baseline build`.
#[derive(Debug, clap::Args)]
pub struct BuildArgs {
    /// Healthy recordings of the machine, and directories of them.
    #[arg(required = true, value_name = "HEALTHY")]
    pub paths: Vec<PathBuf>,
    /// Where to save the baseline (JSON), e.g. machine.baseline.json.
    #[arg(short, long, value_name = "PATH")]
    pub output: PathBuf,
    /// Gearbox file (JSON); optional when every recording's sidecar names one.
    #[arg(long)]
    pub gearbox: Option<PathBuf>,
    /// Sampling rate, Hz, for files that carry none.
    #[arg(long)]
    pub sample_rate: Option<f64>,
    /// Channels to keep, by name or 0-based index (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub channels: Vec<String>,
    /// Input shaft speed of every recording, r/min (default: each sidecar's,
    /// else estimated).
    #[arg(long)]
    pub input_rpm: Option<f64>,
    /// Wavelet-denoise each channel first (then diagnose with --denoise too).
    #[arg(long)]
    pub denoise: bool,
    /// Tachometer channel (name, or 0-based index).
    #[arg(long, value_name = "CHANNEL", requires = "pulses_per_rev")]
    pub tacho: Option<String>,
    /// Tachometer pulses per input-shaft revolution (with --tacho).
    #[arg(long, value_name = "N", requires = "tacho")]
    pub pulses_per_rev: Option<u32>,
}

/// Runs `gearfault baseline`.
///
/// # Errors
/// Usage, import and diagnosis errors of any recording; the output file.
pub fn run(args: Args) -> Result<ExitStatus, Error> {
    match args.command {
        BaselineCommand::Build(a) => build(a),
    }
}

fn build(args: BuildArgs) -> Result<ExitStatus, Error> {
    if args.pulses_per_rev == Some(0) {
        return Err(Error::Usage("--pulses-per-rev must be at least 1".into()));
    }
    check_positive("--input-rpm", args.input_rpm)?;
    check_positive("--sample-rate", args.sample_rate)?;
    let flags = BatchFlags {
        gearbox: args.gearbox.clone(),
        sample_rate_hz: args.sample_rate,
        input_rpm: args.input_rpm,
        input_torque_n_m: None,
        channels: args.channels.clone(),
        denoise: args.denoise,
        model: false,
        tacho: tacho_flag(&args.tacho, args.pulses_per_rev),
        baseline: None,
    };
    let baseline = build_from_recordings(&args.paths, &flags)?;
    let text = serde_json::to_string_pretty(&baseline).map_err(|e| Error::Output {
        path: args.output.clone(),
        message: format!("cannot serialise the baseline: {e}"),
    })?;
    crate::output::write_atomically(&args.output, |w| {
        w.write_all(text.as_bytes())?;
        w.write_all(b"\n")
    })?;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{}", summary(&baseline, &args.output));
    Ok(ExitStatus::Pass)
}

/// One line: what the baseline holds.
pub fn summary(b: &Baseline, path: &Path) -> String {
    let window_s = b
        .recordings
        .first()
        .map_or(f64::NAN, |r| r.window_samples as f64 / r.sample_rate_hz);
    format!(
        "{}: baseline of '{}' from {} recording{}, {} windows of {:.3} s, {} features on channels {}",
        path.display(),
        b.gearbox_name,
        b.recordings.len(),
        if b.recordings.len() == 1 { "" } else { "s" },
        b.window_count(),
        window_s,
        b.features.len(),
        b.channels.join(",")
    )
}

/// A baseline from `--baseline PATHS`: one saved baseline (a `.json` file
/// that is not a sidecar), or healthy recordings and directories, read and
/// built with `flags` (the speed each recording's own: sidecar or estimate).
///
/// # Errors
/// A saved baseline mixed with recordings; any read or build error.
pub fn load_baseline(paths: &[PathBuf], flags: &BatchFlags) -> Result<Baseline, Error> {
    let is_saved = |p: &PathBuf| {
        p.is_file()
            && !is_sidecar(p)
            && p.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    };
    match paths {
        [one] if is_saved(one) => Ok(Baseline::from_path(one)?),
        _ if paths.iter().any(is_saved) => Err(Error::Usage(
            "--baseline: give one saved baseline (.json) or healthy recordings, not both".into(),
        )),
        _ => build_from_recordings(
            paths,
            &BatchFlags {
                input_rpm: None,
                model: false,
                baseline: None,
                ..flags.clone()
            },
        ),
    }
}

/// `flags` with the machine's baseline from `paths` ([`load_baseline`]);
/// unchanged when `paths` is empty (no `--baseline`).
///
/// # Errors
/// [`load_baseline`]'s.
pub fn with_baseline(flags: BatchFlags, paths: &[PathBuf]) -> Result<BatchFlags, Error> {
    if paths.is_empty() {
        return Ok(flags);
    }
    let b = load_baseline(paths, &flags)?;
    Ok(BatchFlags {
        baseline: Some(std::sync::Arc::new(b)),
        ..flags
    })
}

fn build_from_recordings(paths: &[PathBuf], flags: &BatchFlags) -> Result<Baseline, Error> {
    let jobs = plan_jobs(paths, flags)?;
    let mut builder = BaselineBuilder::new();
    let mut gearbox = None;
    for job in &jobs {
        let settings = job
            .settings
            .as_ref()
            .map_err(|e| Error::Usage(format!("baseline: {}", error_chain(e))))?;
        match &gearbox {
            None => gearbox = Some(settings.gearbox.clone()),
            Some(g) if g.name != settings.gearbox.name => {
                return Err(Error::Usage(format!(
                    "baseline: {} is of the gearbox '{}', the first recording of '{}': a baseline is of one machine",
                    job.path.display(),
                    settings.gearbox.name,
                    g.name
                )))
            }
            Some(_) => {}
        }
        let raw = read_path(&job.path, &settings.import)?;
        let rec = if settings.denoise {
            crate::denoise::denoise_recording(&raw, &crate::denoise::DenoiseConfig::default())?
        } else {
            raw
        };
        let options = DiagnoseOptions {
            input_speed_rpm: settings.input_rpm,
            tacho: settings.tacho.clone(),
            ..Default::default()
        };
        builder.add(&rec, &settings.gearbox, &options)?;
    }
    let gearbox = gearbox.ok_or_else(|| Error::Usage("baseline: no recording given".into()))?;
    builder.finish(&gearbox)
}
