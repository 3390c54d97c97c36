//! Batch diagnosis: many recordings, each with its own settings, in
//! parallel, results in input order.
//!
//! # Inputs
//! [`expand_inputs`] turns the command line's paths into recordings: a file
//! is taken as it is (whatever its extension), a directory contributes the
//! recordings directly inside it (not recursive: a report directory or an
//! archive folder below it is not swept in), those with a recording
//! extension ([`RECORDING_EXTENSIONS`], case-insensitive), sorted by file
//! name, hidden files skipped. Sidecar files (`*.gearfault.json`) are never
//! recordings, even when named on the command line (a shell glob over a
//! folder names them too).
//!
//! # Sidecars
//! `REC.gearfault.json` beside a recording `REC` (e.g.
//! `h30hz0.csv.gz.gearfault.json`, format in [`crate::recording::sidecar`])
//! sets that recording's gearbox file, sample rate, input speed, input
//! torque and channels (a batch mixes gearboxes and rates); its note
//! becomes the report's label. Paths are relative to the sidecar's folder;
//! unknown keys are an error.
//!
//! Precedence, field by field ([`resolve_settings`], the same rule as the
//! import path): **a flag typed explicitly on the command line wins over
//! the sidecar; the sidecar wins over the built-in default** (the file's
//! own rate, the estimated speed, the gearbox file's torque, all channels).
//! A flag applies to every recording of the batch and wins over each one's
//! sidecar; leave it out to let the sidecars decide. Where each value came
//! from is in [`FileSettings::sources`].
//!
//! # Running
//! [`run_batch`] runs the recordings on a rayon pool (one
//! [`Workspace`] of FFT plans per worker), shares one [`ModelCache`] so
//! simulations of one operating point are computed once, and reports each
//! result to the caller in input order as soon as all earlier ones are done,
//! whatever the number of threads. A failed recording is a [`FileFailure`];
//! the others go on.

use super::indicators::{gear_indicators, IndicatorTable};
use super::validate::{validate, ModelCache, ValidationOptions};
use super::{DiagnoseOptions, Verdict};
use crate::gearbox::Gearbox;
use crate::indicators::IndicatorEngine;
use crate::recording::{read_path, ImportOptions, Recording};
use crate::report::json::{FileReport, FinalVerdict, RunSettings, VerdictSource, SCHEMA_VERSION};
use crate::spectrum::SpectrumPlanner;
use rayon::iter::{ParallelBridge, ParallelIterator};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// File-name endings of recordings found in a directory (lower case).
pub const RECORDING_EXTENSIONS: [&str; 9] = [
    ".csv", ".txt", ".tsv", ".dat", ".wav", ".csv.gz", ".txt.gz", ".tsv.gz", ".dat.gz",
];

pub use crate::recording::sidecar::{
    read_sidecar, resolve_settings, sidecar_path, RecordingSettings, SettingSource, SettingSources,
    Sidecar, SIDECAR_SUFFIX,
};

/// Errors of the batch set-up, each naming the file.
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    #[error("{path}: no such file or directory")]
    Missing { path: PathBuf },
    #[error("{path}: cannot read directory: {source}")]
    ReadDir {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: no recordings in this directory (expected files ending in .csv, .txt, .tsv, .dat, .wav, or .gz of the text ones)")]
    EmptyDirectory { path: PathBuf },
    #[error("{recording}: no gearbox: give --gearbox or put \"gearbox\" in its sidecar {sidecar}")]
    NoGearbox {
        recording: PathBuf,
        sidecar: PathBuf,
    },
}

/// Whether `path` names a sidecar file.
pub fn is_sidecar(path: &Path) -> bool {
    path.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.to_ascii_lowercase().ends_with(SIDECAR_SUFFIX))
}

fn has_recording_extension(path: &Path) -> bool {
    path.file_name()
        .and_then(|n| n.to_str())
        .map(str::to_ascii_lowercase)
        .is_some_and(|n| RECORDING_EXTENSIONS.iter().any(|e| n.ends_with(e)))
}

/// Expands command-line paths into recordings, in order (module docs): one
/// entry per recording, or an error entry for a missing path, an unreadable
/// or empty directory.
pub fn expand_inputs(paths: &[PathBuf]) -> Vec<Result<PathBuf, BatchError>> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let entries = match std::fs::read_dir(p) {
                Ok(e) => e,
                Err(source) => {
                    out.push(Err(BatchError::ReadDir {
                        path: p.clone(),
                        source,
                    }));
                    continue;
                }
            };
            let mut found: Vec<PathBuf> = entries
                .filter_map(Result::ok)
                .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
                .map(|e| e.path())
                .filter(|f| f.is_file() && has_recording_extension(f) && !is_sidecar(f))
                .collect();
            found.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
            if found.is_empty() {
                out.push(Err(BatchError::EmptyDirectory { path: p.clone() }));
            }
            out.extend(found.into_iter().map(Ok));
        } else if is_sidecar(p) {
            continue;
        } else if p.exists() {
            out.push(Ok(p.clone()));
        } else {
            out.push(Err(BatchError::Missing { path: p.clone() }));
        }
    }
    out
}

/// What the command line gave for every recording. The per-recording
/// settings are only what the user typed (`None`/empty: flag absent); each
/// wins over every recording's sidecar ([`resolve_settings`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BatchFlags {
    /// Gearbox file (`--gearbox`); required unless every sidecar names one.
    pub gearbox: Option<PathBuf>,
    /// `--sample-rate`, Hz.
    pub sample_rate_hz: Option<f64>,
    /// `--input-rpm`, r/min.
    pub input_rpm: Option<f64>,
    /// `--input-torque`, N m.
    pub input_torque_n_m: Option<f64>,
    /// `--channels`.
    pub channels: Vec<String>,
    /// `--denoise`.
    pub denoise: bool,
    /// Model validation (not `--no-model`).
    pub model: bool,
    /// `--tacho CHANNEL --pulses-per-rev N`.
    pub tacho: Option<crate::tracking::TachoChannel>,
    /// `--baseline`: the healthy population of the machine.
    pub baseline: Option<Arc<crate::baseline::Baseline>>,
}

impl BatchFlags {
    /// The per-recording settings typed on the command line.
    pub fn typed(&self) -> RecordingSettings {
        RecordingSettings {
            gearbox: self.gearbox.clone(),
            sample_rate_hz: self.sample_rate_hz,
            input_speed_rpm: self.input_rpm,
            input_torque_n_m: self.input_torque_n_m,
            channels: self.channels.clone(),
        }
    }
}

/// One recording's resolved settings.
#[derive(Debug, Clone)]
pub struct FileSettings {
    /// Gearbox file.
    pub gearbox_path: PathBuf,
    /// The gearbox, loaded once per file path.
    pub gearbox: Arc<Gearbox>,
    /// Import options.
    pub import: ImportOptions,
    /// Input speed, r/min; `None`: estimated.
    pub input_rpm: Option<f64>,
    /// Input torque, N m; `None`: the gearbox file's.
    pub input_torque_n_m: Option<f64>,
    /// Label.
    pub label: Option<String>,
    /// Sidecar read, if any.
    pub sidecar: Option<PathBuf>,
    /// Where the gearbox, rate, speed, torque and channels came from.
    pub sources: SettingSources,
    /// Denoise first.
    pub denoise: bool,
    /// Run the model validation.
    pub model: bool,
    /// Tachometer channel.
    pub tacho: Option<crate::tracking::TachoChannel>,
    /// Healthy baseline of the machine: when given, the verdict is the
    /// comparison with it ([`crate::baseline`]).
    pub baseline: Option<Arc<crate::baseline::Baseline>>,
}

/// One recording to diagnose, with its settings or why they failed.
#[derive(Debug)]
pub struct Job {
    /// The recording (or the path that failed to expand).
    pub path: PathBuf,
    /// Settings, or the set-up error (reported as this file's failure).
    pub settings: Result<FileSettings, crate::Error>,
}

impl Job {
    /// The label, when settings were resolved.
    pub fn label(&self) -> Option<&str> {
        self.settings.as_ref().ok().and_then(|s| s.label.as_deref())
    }
}

/// Resolves every input's settings ([`resolve_settings`]: explicit flag
/// over sidecar over default), loading each gearbox file once.
///
/// # Errors
/// Only a broken `--gearbox` (used by every recording) is fatal; every
/// per-file problem is in its [`Job::settings`].
pub fn plan_jobs(paths: &[PathBuf], flags: &BatchFlags) -> Result<Vec<Job>, crate::Error> {
    let mut gearboxes: BTreeMap<PathBuf, Arc<Gearbox>> = BTreeMap::new();
    if let Some(g) = &flags.gearbox {
        gearboxes.insert(g.clone(), Arc::new(Gearbox::from_path(g)?));
    }
    Ok(plan_jobs_preloaded(paths, flags, gearboxes))
}

/// [`plan_jobs`] with gearboxes already loaded, by the path the flags or
/// sidecars name (the Python bindings pass a gearbox given as a dict).
pub fn plan_jobs_preloaded(
    paths: &[PathBuf],
    flags: &BatchFlags,
    mut gearboxes: BTreeMap<PathBuf, Arc<Gearbox>>,
) -> Vec<Job> {
    let mut jobs = Vec::new();
    for input in expand_inputs(paths) {
        let path = match input {
            Ok(p) => p,
            Err(e) => {
                let path = match &e {
                    BatchError::Missing { path }
                    | BatchError::ReadDir { path, .. }
                    | BatchError::EmptyDirectory { path } => path.clone(),
                    _ => PathBuf::new(),
                };
                jobs.push(Job {
                    path,
                    settings: Err(e.into()),
                });
                continue;
            }
        };
        let settings = resolve(&path, flags, &mut gearboxes);
        jobs.push(Job { path, settings });
    }
    jobs
}

/// One recording's settings: its sidecar read and resolved against `flags`.
fn resolve(
    path: &Path,
    flags: &BatchFlags,
    gearboxes: &mut BTreeMap<PathBuf, Arc<Gearbox>>,
) -> Result<FileSettings, crate::Error> {
    let sc_path = sidecar_path(path);
    // read_sidecar resolves a relative gearbox path against the sidecar's folder.
    let sidecar = read_sidecar(path)?;
    let resolved = resolve_settings(&flags.typed(), sidecar.as_ref());
    let values = resolved.values;
    let Some(gearbox_path) = values.gearbox else {
        return Err(BatchError::NoGearbox {
            recording: path.to_path_buf(),
            sidecar: sc_path,
        }
        .into());
    };
    let gearbox = match gearboxes.get(&gearbox_path) {
        Some(g) => g.clone(),
        None => {
            let g = Arc::new(Gearbox::from_path(&gearbox_path)?);
            gearboxes.insert(gearbox_path.clone(), g.clone());
            g
        }
    };
    Ok(FileSettings {
        gearbox_path,
        gearbox,
        import: ImportOptions {
            sample_rate_hz: values.sample_rate_hz,
            // A channel selection keeps the tachometer too.
            channels: match &flags.tacho {
                Some(t) if !values.channels.is_empty() && !values.channels.contains(&t.channel) => {
                    let mut c = values.channels;
                    c.push(t.channel.clone());
                    c
                }
                _ => values.channels,
            },
            ..ImportOptions::default()
        },
        input_rpm: values.input_speed_rpm,
        input_torque_n_m: values.input_torque_n_m,
        label: sidecar
            .as_ref()
            .map(|s| s.note.clone())
            .filter(|n| !n.is_empty()),
        sidecar: sidecar.as_ref().map(|_| sc_path),
        sources: resolved.sources,
        denoise: flags.denoise,
        model: flags.model,
        tacho: flags.tacho.clone(),
        baseline: flags.baseline.clone(),
    })
}

/// Per-worker set-up reused across recordings.
#[derive(Debug, Default)]
pub struct Workspace {
    /// Spectrum FFT plans.
    pub planner: SpectrumPlanner,
    /// Indicator FFT plans.
    pub engine: IndicatorEngine,
}

impl Workspace {
    /// Empty plans.
    pub fn new() -> Self {
        Self::default()
    }
}

/// A diagnosed recording: the report and what it was made from (for the
/// HTML report).
#[derive(Debug)]
pub struct Outcome {
    /// The report.
    pub report: FileReport,
    /// The recording as analysed (after denoising).
    pub recording: Recording,
    /// The gearbox.
    pub gearbox: Arc<Gearbox>,
}

/// A recording that failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct FileFailure {
    /// The recording.
    pub path: PathBuf,
    /// Its label, when known.
    pub label: Option<String>,
    /// The message with its cause chain, naming the file (and the line
    /// where it applies).
    pub message: String,
}

impl FileFailure {
    /// The failure of `path`: the error's chain, prefixed with the path
    /// unless it already names it.
    pub fn new(path: &Path, label: Option<String>, error: &crate::Error) -> Self {
        let text = error_chain(error);
        let shown = path.display().to_string();
        let message = if shown.is_empty() || text.contains(&shown) {
            text
        } else {
            format!("{shown}: {text}")
        };
        Self {
            path: path.to_path_buf(),
            label,
            message,
        }
    }
}

/// An error and its causes, "a: b" (causes already in the text are skipped).
pub fn error_chain(err: &dyn std::error::Error) -> String {
    let mut message = err.to_string();
    let mut source = err.source();
    while let Some(cause) = source {
        let text = cause.to_string();
        if !message.contains(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
        source = cause.source();
    }
    message
}

/// Diagnoses one recording: import, (denoise), spectrum diagnosis,
/// indicators, (model validation), final verdict.
///
/// # Errors
/// Import, denoising and diagnosis errors. A failed model validation is not
/// an error: the verdict falls back to the spectrum's and
/// [`FileReport::validation_error`] says why.
pub fn diagnose_file(
    path: &Path,
    settings: &FileSettings,
    cache: &ModelCache,
    ws: &mut Workspace,
) -> Result<Outcome, crate::Error> {
    let raw = read_path(path, &settings.import)?;
    diagnose_recording(raw, &path.display().to_string(), settings, cache, ws)
}

/// [`diagnose_file`] of a recording already in memory (the Python
/// bindings' arrays); `file` is the report's `file` field.
///
/// # Errors
/// As [`diagnose_file`], less the import.
pub fn diagnose_recording(
    raw: Recording,
    file: &str,
    settings: &FileSettings,
    cache: &ModelCache,
    ws: &mut Workspace,
) -> Result<Outcome, crate::Error> {
    let denoise = settings
        .denoise
        .then(crate::denoise::DenoiseConfig::default);
    let denoised = match &denoise {
        Some(config) => Some(crate::denoise::denoise_recording(&raw, config)?),
        None => None,
    };
    let rec = denoised.as_ref().unwrap_or(&raw);
    let gearbox = &*settings.gearbox;
    let options = DiagnoseOptions {
        input_speed_rpm: settings.input_rpm,
        tacho: settings.tacho.clone(),
        ..Default::default()
    };
    // The indicators see what the spectra saw: no tachometer channel, and
    // the recording resampled to the input-shaft angle when the speed
    // varies; computed beside the evidence.
    let engine = &mut ws.engine;
    let (spectrum, indicators) = super::diagnose_with_beside(
        rec,
        gearbox,
        &options,
        None,
        &mut ws.planner,
        |speed_rpm, profile| -> Result<IndicatorTable, crate::Error> {
            let tracked = crate::tracking::tracked_recording(rec, settings.tacho.as_ref(), profile)
                .map_err(super::DiagnoseError::from)?;
            Ok(gear_indicators(
                tracked.as_ref().unwrap_or(rec),
                gearbox,
                speed_rpm,
                engine,
            )?)
        },
    )?;
    let indicators = indicators?;
    let (validation, validation_error) = if settings.model {
        let vopts = ValidationOptions {
            input_torque_n_m: settings.input_torque_n_m,
            diagnose: options.clone(),
            denoise,
            ..Default::default()
        };
        // The raw recording: its noise level is what the simulations get
        // before they are denoised like it.
        match validate(&raw, gearbox, &spectrum, cache, &vopts) {
            Ok(v) => (Some(v), None),
            Err(e) => (None, Some(e.to_string())),
        }
    } else {
        (None, None)
    };
    let baseline = match &settings.baseline {
        Some(b) => {
            let features = crate::baseline::features_of_diagnosed(
                rec,
                &spectrum,
                gearbox,
                settings.tacho.as_ref(),
            )?;
            let names = crate::baseline::feature_axes(&features.keys);
            Some(b.compare(
                &features,
                &names,
                gearbox,
                crate::evidence::fuse::RECORDING_FALSE_ALARM_RATE,
                file,
                Some(&spectrum.fusion),
            )?)
        }
        None => None,
    };
    let final_verdict = match (&baseline, &validation, &validation_error) {
        (Some(c), v, err) => {
            // The machine's own healthy population is the null: the
            // comparison decides. The noise-only evidence and the model
            // (which may not describe this machine) are reported beside it.
            let mut reasons = vec![c.reason.clone()];
            if let Some(v) = v {
                reasons.push(format!(
                    "The model validation says {} (reported, not deciding: a baseline of the machine is given).",
                    match v.verdict.verdict {
                        Verdict::Pass => "PASS",
                        Verdict::Fault => "FAULT",
                    }
                ));
            } else if let Some(e) = err {
                reasons.push(format!("Model validation could not run ({e})."));
            }
            FinalVerdict {
                verdict: if c.fault {
                    Verdict::Fault
                } else {
                    Verdict::Pass
                },
                suspected_gears: c.suspected_gears.clone(),
                severity: None,
                confidence: None,
                low_confidence: false,
                verdict_source: VerdictSource::Baseline,
                reasons,
            }
        }
        (None, Some(v), _) => FinalVerdict {
            verdict: v.verdict.verdict,
            suspected_gears: v.verdict.suspected_gears.clone(),
            severity: v.verdict.severity,
            confidence: Some(v.verdict.confidence),
            low_confidence: v.verdict.low_confidence,
            verdict_source: VerdictSource::Model,
            reasons: v.verdict.reasons.clone(),
        },
        (None, None, err) => {
            let mut reasons = vec![spectrum.reason.clone()];
            if let Some(e) = err {
                reasons.push(format!(
                    "Model validation could not run ({e}); this is the spectrum-only verdict."
                ));
            }
            FinalVerdict {
                verdict: spectrum.verdict,
                suspected_gears: spectrum.suspected_gears.clone(),
                severity: None,
                confidence: None,
                low_confidence: false,
                verdict_source: VerdictSource::Spectrum,
                reasons,
            }
        }
    };
    let report = FileReport {
        schema_version: SCHEMA_VERSION,
        tool_version: env!("CARGO_PKG_VERSION").to_string(),
        status: "ok",
        file: file.to_string(),
        label: settings.label.clone(),
        final_verdict,
        speed: spectrum.speed.clone(),
        settings: RunSettings {
            gearbox: settings.gearbox_path.display().to_string(),
            gearbox_name: gearbox.name.clone(),
            sidecar: settings.sidecar.as_ref().map(|p| p.display().to_string()),
            sample_rate_hz: settings.import.sample_rate_hz,
            input_rpm: settings.input_rpm,
            input_torque_n_m: settings.input_torque_n_m,
            channels: settings.import.channels.clone(),
            denoise: settings.denoise,
            model: settings.model,
        },
        spectrum,
        baseline,
        indicators,
        validation,
        validation_error,
    };
    Ok(Outcome {
        report,
        recording: denoised.unwrap_or(raw),
        gearbox: settings.gearbox.clone(),
    })
}

/// A recording's result.
pub type FileResult = Result<FileReport, FileFailure>;

/// Runs `jobs` on `threads` workers (0: all cores), sharing `cache`.
///
/// `per_file` runs on the worker right after a recording is diagnosed, with
/// the recording still in memory (the HTML report); its error fails that
/// recording. `on_any` is called on the calling thread as each recording
/// finishes (progress), `on_ordered` in input order as soon as all earlier
/// recordings are done (the per-file lines). Returns the results in input
/// order.
///
/// # Errors
/// [`crate::Error::Usage`] when the thread pool cannot be built.
pub fn run_batch<H, A, O>(
    jobs: &[Job],
    threads: usize,
    cache: &ModelCache,
    per_file: H,
    mut on_any: A,
    mut on_ordered: O,
) -> Result<Vec<FileResult>, crate::Error>
where
    H: Fn(&Job, &Outcome) -> Result<(), crate::Error> + Sync,
    A: FnMut(usize, &FileResult),
    O: FnMut(usize, &FileResult),
{
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| crate::Error::Usage(format!("cannot start {threads} worker threads: {e}")))?;
    let (tx, rx) = std::sync::mpsc::channel::<(usize, FileResult)>();
    let mut results: Vec<Option<FileResult>> = (0..jobs.len()).map(|_| None).collect();
    let mut next = 0;
    std::thread::scope(|scope| {
        let per_file = &per_file;
        scope.spawn(move || {
            pool.install(|| {
                // par_bridge hands the jobs out in input order, so the
                // ordered output streams instead of waiting for the end.
                jobs.iter().enumerate().par_bridge().for_each_init(
                    Workspace::new,
                    |ws, (i, job)| {
                        let result = run_job(job, cache, ws, per_file);
                        // The receiver lives until every sender is gone.
                        let _ = tx.send((i, result));
                    },
                );
            });
        });
        for (i, result) in rx {
            on_any(i, &result);
            results[i] = Some(result);
            while next < results.len() {
                match &results[next] {
                    Some(r) => {
                        on_ordered(next, r);
                        next += 1;
                    }
                    None => break,
                }
            }
        }
    });
    Ok(results
        .into_iter()
        .map(|r| r.expect("every job sends exactly one result"))
        .collect())
}

/// Runs one job in the calling thread (the single-file path and the workers).
///
/// # Errors
/// As [`diagnose_file`] and `per_file`, wrapped in a [`FileFailure`].
pub fn run_job<H>(job: &Job, cache: &ModelCache, ws: &mut Workspace, per_file: &H) -> FileResult
where
    H: Fn(&Job, &Outcome) -> Result<(), crate::Error>,
{
    let label = job.label().map(str::to_string);
    let fail = |e: crate::Error| FileFailure::new(&job.path, label.clone(), &e);
    let settings = match &job.settings {
        Ok(s) => s,
        Err(e) => return Err(FileFailure::new(&job.path, None, e)),
    };
    let outcome = diagnose_file(&job.path, settings, cache, ws).map_err(fail)?;
    per_file(job, &outcome).map_err(fail)?;
    Ok(outcome.report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sidecar_path_appends_to_the_full_name() {
        assert_eq!(
            sidecar_path(Path::new("d/h30hz0.csv.gz")),
            PathBuf::from("d/h30hz0.csv.gz.gearfault.json")
        );
        assert!(is_sidecar(Path::new("d/h30hz0.csv.gz.gearfault.json")));
        assert!(!is_sidecar(Path::new("d/bench-gearbox.json")));
    }

    /// A folder with `a.csv` (sidecar: a missing gearbox, 256 Hz, 30 r/min)
    /// and `b.csv` (sidecar: 1024 Hz, channel y, a note). plan_jobs does
    /// not read the recordings, so their content is irrelevant.
    fn two_recordings_with_sidecars() -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::write(d.join("a.csv"), "x").unwrap();
        std::fs::write(d.join("b.csv"), "x").unwrap();
        std::fs::write(
            d.join("a.csv.gearfault.json"),
            r#"{"format_version": 1, "gearbox": "missing.json", "sample_rate_hz": 256, "input_speed_rpm": 30}"#,
        )
        .unwrap();
        std::fs::write(
            d.join("b.csv.gearfault.json"),
            r#"{"format_version": 1, "sample_rate_hz": 1024, "channels": ["y"], "note": "run B"}"#,
        )
        .unwrap();
        dir
    }

    fn bench_gearbox() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("data/bench-gearbox.json")
    }

    #[test]
    fn batch_flags_win_over_every_sidecar() {
        let dir = two_recordings_with_sidecars();
        let flags = BatchFlags {
            gearbox: Some(bench_gearbox()),
            sample_rate_hz: Some(512.0),
            ..Default::default()
        };
        let jobs = plan_jobs(&[dir.path().to_path_buf()], &flags).unwrap();
        assert_eq!(jobs.len(), 2);
        for job in &jobs {
            // a.csv's sidecar gearbox does not exist: the flag's is used.
            let s = job.settings.as_ref().unwrap();
            assert_eq!(s.gearbox_path, bench_gearbox());
            assert_eq!(s.sources.gearbox, SettingSource::Flag);
            assert_eq!(s.import.sample_rate_hz, Some(512.0));
            assert_eq!(s.sources.sample_rate_hz, SettingSource::Flag);
        }
        let a = jobs[0].settings.as_ref().unwrap();
        assert_eq!(a.input_rpm, Some(30.0));
        assert_eq!(a.sources.input_speed_rpm, SettingSource::Sidecar);
        assert!(a.import.channels.is_empty());
        assert_eq!(a.sources.channels, SettingSource::Default);
        let b = jobs[1].settings.as_ref().unwrap();
        assert_eq!(b.input_rpm, None);
        assert_eq!(b.sources.input_speed_rpm, SettingSource::Default);
        assert_eq!(b.import.channels, ["y"]);
        assert_eq!(b.sources.channels, SettingSource::Sidecar);
        assert_eq!(b.label.as_deref(), Some("run B"));
        assert_eq!(b.input_torque_n_m, None);
        assert_eq!(b.sources.input_torque_n_m, SettingSource::Default);
    }

    #[test]
    fn without_flags_each_sidecar_decides() {
        let dir = two_recordings_with_sidecars();
        let flags = BatchFlags::default();
        let jobs = plan_jobs(&[dir.path().to_path_buf()], &flags).unwrap();
        // a.csv: its sidecar's gearbox is used, and it does not exist.
        let err = jobs[0].settings.as_ref().unwrap_err();
        assert!(error_chain(err).contains("missing.json"), "{err}");
        // b.csv: no gearbox anywhere.
        assert!(matches!(
            jobs[1].settings,
            Err(crate::Error::Batch(BatchError::NoGearbox { .. }))
        ));
        let flags = BatchFlags {
            gearbox: Some(bench_gearbox()),
            ..Default::default()
        };
        let jobs = plan_jobs(&[dir.path().join("b.csv")], &flags).unwrap();
        let b = jobs[0].settings.as_ref().unwrap();
        assert_eq!(b.import.sample_rate_hz, Some(1024.0));
        assert_eq!(b.sources.sample_rate_hz, SettingSource::Sidecar);
    }

    #[test]
    fn directories_list_recordings_sorted_without_sidecars() {
        let dir = tempfile::tempdir().unwrap();
        for name in [
            "b.csv",
            "a.TXT",
            "c.csv.gz",
            "b.csv.gearfault.json",
            "notes.md",
            ".hidden.csv",
        ] {
            std::fs::write(dir.path().join(name), "x").unwrap();
        }
        std::fs::create_dir(dir.path().join("sub")).unwrap();
        std::fs::write(dir.path().join("sub/d.csv"), "x").unwrap();
        let got: Vec<String> = expand_inputs(&[dir.path().to_path_buf()])
            .into_iter()
            .map(|r| {
                r.unwrap()
                    .file_name()
                    .unwrap()
                    .to_string_lossy()
                    .into_owned()
            })
            .collect();
        assert_eq!(got, ["a.TXT", "b.csv", "c.csv.gz"]);
        let empty = tempfile::tempdir().unwrap();
        assert!(matches!(
            expand_inputs(&[empty.path().to_path_buf()])[0],
            Err(BatchError::EmptyDirectory { .. })
        ));
    }
}
