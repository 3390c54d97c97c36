//! `gearfault diagnose PATHS... [--gearbox G.json] [--input-rpm R]
//! [--input-torque NM] [--sample-rate HZ] [--channels ..] [--denoise]
//! [--json PATH|-] [--report OUT.html|DIR] [--no-model] [--jobs N]
//! [--tacho CHANNEL --pulses-per-rev N] [--baseline HEALTHY...]`
//!
//! One file given as the only path: the single-recording table on stdout
//! (or only the pretty JSON object with `--json -`), errors exit 2 as usual.
//! Otherwise (several paths, or a directory): the recordings run in
//! parallel with a progress bar on stderr (drawn only on a terminal), one
//! line per recording on stdout in input order, then a summary line; a bad
//! recording is reported on stderr and the others go on. With `--json -`
//! stdout carries only JSON Lines and the lines go to stderr.
//!
//! Exit status: 2 if any recording failed, else 1 if any fault, else 0.
//! Per-recording settings: a flag typed on the command line wins over the
//! recording's sidecar, the sidecar over the built-in default; in a batch a
//! flag applies to every recording ([`crate::diagnose::batch`]). None of
//! these flags has a clap default, so an absent flag never hides a sidecar
//! value.

use crate::diagnose::batch::{
    plan_jobs, run_batch, run_job, BatchFlags, FileResult, Job, Outcome, Workspace,
};
use crate::diagnose::validate::ModelCache;
use crate::diagnose::Verdict;
use crate::error::{Error, ExitStatus};
use crate::report::diagnosis_html::{build_report, render_index, IndexEntry};
use crate::report::html::write_html;
use crate::report::json::{write_line, write_pretty, ErrorRecord};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `gearfault diagnose`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recordings (CSV/text, optionally .gz, or WAV) and directories of
    /// recordings (not recursive).
    #[arg(required = true, value_name = "PATHS")]
    pub paths: Vec<PathBuf>,
    /// Gearbox file (JSON), e.g. data/bench-gearbox.json; optional when
    /// every recording's sidecar names one. When given it applies to every
    /// recording and wins over each sidecar's "gearbox".
    #[arg(long)]
    pub gearbox: Option<PathBuf>,
    /// Input shaft speed, r/min. When given it applies to every recording
    /// and wins over each sidecar's "input_speed_rpm"; when absent, the
    /// sidecar's, else estimated from the spectrum.
    #[arg(long)]
    pub input_rpm: Option<f64>,
    /// Input torque for the model, N m. When given it applies to every
    /// recording and wins over each sidecar's "input_torque_n_m"; when
    /// absent, the sidecar's, else the gearbox file's.
    #[arg(long)]
    pub input_torque: Option<f64>,
    /// Write the JSON report to PATH, or to stdout with '-' (one pretty
    /// object for a single file, JSON Lines otherwise).
    #[arg(long)]
    pub json: Option<String>,
    /// Write the HTML report: a .html file (single recording) or a
    /// directory (one report per recording plus index.html).
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Sampling rate, Hz. When given it applies to every recording and
    /// wins over each sidecar's "sample_rate_hz" and over a rate line in
    /// the file (a time column that disagrees is an error); when absent,
    /// the sidecar's, else the file's own.
    #[arg(long)]
    pub sample_rate: Option<f64>,
    /// Channels to keep, by name or 0-based index (comma-separated). When
    /// given they apply to every recording and win over each sidecar's
    /// "channels"; when absent, the sidecar's, else all.
    #[arg(long, value_delimiter = ',')]
    pub channels: Vec<String>,
    /// Wavelet-denoise each channel first.
    #[arg(long)]
    pub denoise: bool,
    /// Spectrum-only verdict: skip the model validation.
    #[arg(long)]
    pub no_model: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Tachometer channel (name, or 0-based index): its pulse edges give the
    /// input-shaft angle, the recording is resampled to it when the speed
    /// varies, and the channel is left out of the vibration channels.
    #[arg(long, value_name = "CHANNEL", requires = "pulses_per_rev")]
    pub tacho: Option<String>,
    /// Tachometer pulses per input-shaft revolution (with --tacho).
    #[arg(long, value_name = "N", requires = "tacho")]
    pub pulses_per_rev: Option<u32>,
    /// Healthy baseline of the machine: a saved baseline
    /// (`gearfault baseline build ... -o machine.baseline.json`), or healthy
    /// recordings and directories of them. The verdict is then the
    /// comparison with it at a 1 % false-alarm rate.
    #[arg(long, value_name = "HEALTHY", num_args = 1..)]
    pub baseline: Vec<PathBuf>,
}

/// `name` given and not a positive finite number: a usage error.
pub(crate) fn check_positive(name: &str, v: Option<f64>) -> Result<(), Error> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => {
            Err(Error::Usage(format!("{name} must be positive, found {x}")))
        }
        _ => Ok(()),
    }
}

/// `--tacho CHANNEL --pulses-per-rev N` (clap requires both or neither).
pub(crate) fn tacho_flag(
    tacho: &Option<String>,
    pulses_per_rev: Option<u32>,
) -> Option<crate::tracking::TachoChannel> {
    tacho
        .clone()
        .zip(pulses_per_rev)
        .map(|(channel, pulses_per_rev)| crate::tracking::TachoChannel {
            channel,
            pulses_per_rev,
        })
}

/// Where each recording's HTML report goes.
#[derive(Debug, Clone)]
enum ReportTarget {
    None,
    /// Single recording to this file.
    File(PathBuf),
    /// One file per recording in this directory, names by job index.
    Dir(PathBuf, Vec<String>),
}

/// Report file names in a directory: the recording's file name plus
/// ".html", made unique with "-2", "-3"... when two recordings share a name.
fn report_names(jobs: &[Job]) -> Vec<String> {
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    jobs.iter()
        .map(|j| {
            let base = j
                .path
                .file_name()
                .map_or("recording".into(), |n| n.to_string_lossy().into_owned());
            let n = seen.entry(base.clone()).or_insert(0);
            *n += 1;
            if *n == 1 {
                format!("{base}.html")
            } else {
                format!("{base}-{n}.html")
            }
        })
        .collect()
}

/// Runs `gearfault diagnose`.
///
/// # Errors
/// Usage errors, a broken `--gearbox`, output errors; in single-file mode
/// also the recording's own error. Per-recording errors of a batch are
/// reported and counted in the exit status instead.
pub fn run(args: Args) -> Result<ExitStatus, Error> {
    check_positive("--input-rpm", args.input_rpm)?;
    check_positive("--sample-rate", args.sample_rate)?;
    if let Some(t) = args.input_torque.filter(|t| !t.is_finite()) {
        return Err(Error::Usage(format!(
            "--input-torque must be finite, found {t}"
        )));
    }
    if args.pulses_per_rev == Some(0) {
        return Err(Error::Usage("--pulses-per-rev must be at least 1".into()));
    }
    if args.jobs == Some(0) {
        return Err(Error::Usage("--jobs must be at least 1".into()));
    }
    let single = args.paths.len() == 1 && !args.paths[0].is_dir();
    // Only what was typed: every setting field is an Option (or an empty
    // list) without a clap default, so the sidecar decides the rest.
    let flags = BatchFlags {
        gearbox: args.gearbox.clone(),
        sample_rate_hz: args.sample_rate,
        input_rpm: args.input_rpm,
        input_torque_n_m: args.input_torque,
        channels: args.channels.clone(),
        denoise: args.denoise,
        model: !args.no_model,
        tacho: tacho_flag(&args.tacho, args.pulses_per_rev),
        baseline: None,
    };
    let flags = crate::cli::baseline::with_baseline(flags, &args.baseline)?;
    let jobs = plan_jobs(&args.paths, &flags)?;
    let target = match &args.report {
        None => ReportTarget::None,
        Some(p) if single && !p.is_dir() => ReportTarget::File(p.clone()),
        Some(p)
            if !p.is_dir()
                && p
                    .extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case("html")) =>
        {
            return Err(Error::Usage(format!(
                "--report {}: several recordings need a directory (one report each plus index.html)",
                p.display()
            )))
        }
        Some(p) => {
            std::fs::create_dir_all(p).map_err(|e| Error::Output {
                path: p.clone(),
                message: format!("cannot create the report directory: {e}"),
            })?;
            ReportTarget::Dir(p.clone(), report_names(&jobs))
        }
    };
    let index_of = |job: &Job| jobs.iter().position(|j| std::ptr::eq(j, job));
    let per_file = |job: &Job, outcome: &Outcome| -> Result<(), Error> {
        let path = match &target {
            ReportTarget::None => return Ok(()),
            ReportTarget::File(p) => p.clone(),
            ReportTarget::Dir(dir, names) => {
                dir.join(&names[index_of(job).expect("job from this batch")])
            }
        };
        let extra = outcome
            .report
            .validation
            .as_ref()
            .map_or_else(Vec::new, |v| {
                crate::report::validation_html::validation_sections(
                    v,
                    &outcome.recording,
                    &outcome.report.spectrum,
                )
            });
        let html = build_report(&outcome.report, &outcome.recording, &outcome.gearbox, extra)?;
        write_html(&html, &path)
    };
    let cache = ModelCache::new();
    let json_stdout = args.json.as_deref() == Some("-");

    if single {
        let job = &jobs[0];
        if let Err(e) = &job.settings {
            return Err(Error::Usage(crate::diagnose::batch::error_chain(e)));
        }
        let report = run_job(job, &cache, &mut Workspace::new(), &per_file)
            .map_err(|f| Error::Usage(f.message))?;
        if let Some(path) = args.json.as_deref().filter(|p| *p != "-") {
            crate::output::write_atomically(Path::new(path), |w| write_pretty(w, &report))?;
        }
        let mut stdout = std::io::stdout().lock();
        let printed = if json_stdout {
            write_pretty(&mut stdout, &report)
        } else {
            write!(
                stdout,
                "{}",
                crate::report::terminal::render_report(&report)
            )
        };
        stdout_ok(printed)?;
        return Ok(match report.final_verdict.verdict {
            Verdict::Pass => ExitStatus::Pass,
            Verdict::Fault => ExitStatus::Fault,
        });
    }

    let bar = indicatif::ProgressBar::with_draw_target(
        Some(jobs.len() as u64),
        indicatif::ProgressDrawTarget::stderr(),
    );
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{bar:40} {pos}/{len} recordings {elapsed_precise} (eta {eta})",
    ) {
        bar.set_style(style);
    }
    let width = jobs
        .iter()
        .map(|j| j.path.display().to_string().chars().count())
        .max()
        .unwrap_or(0);
    let mut stdout = std::io::stdout().lock();
    let mut print_error: Option<std::io::Error> = None;
    let results = run_batch(
        &jobs,
        args.jobs.unwrap_or(0),
        &cache,
        per_file,
        |_, _| bar.inc(1),
        |_, result: &FileResult| {
            let line = crate::report::terminal::file_line(result, width);
            bar.suspend(|| {
                if let Err(f) = result {
                    eprintln!("gearfault: error: {}", f.message);
                }
                let written = if json_stdout {
                    writeln!(std::io::stderr(), "{line}")
                } else {
                    writeln!(stdout, "{line}").and_then(|_| stdout.flush())
                };
                if let Err(e) = written {
                    print_error.get_or_insert(e);
                }
            });
        },
    )?;
    bar.finish_and_clear();
    let summary = crate::report::terminal::summary_line(&results);
    let written = if json_stdout {
        writeln!(std::io::stderr(), "{summary}")
    } else {
        writeln!(stdout, "{summary}")
    };
    if let Some(e) = print_error {
        stdout_ok(Err(e))?;
    }
    stdout_ok(written)?;

    if let Some(json) = args.json.as_deref() {
        let write_all = |w: &mut dyn Write| -> std::io::Result<()> {
            for (job, r) in jobs.iter().zip(&results) {
                match r {
                    Ok(report) => write_line(w, report)?,
                    Err(f) => write_line(
                        w,
                        &ErrorRecord::new(
                            &job.path.display().to_string(),
                            f.label.clone(),
                            f.message.clone(),
                        ),
                    )?,
                }
            }
            Ok(())
        };
        if json == "-" {
            stdout_ok(write_all(&mut stdout))?;
        } else {
            crate::output::write_atomically(Path::new(json), write_all)?;
        }
    }
    if let ReportTarget::Dir(dir, names) = &target {
        let entries: Vec<IndexEntry> = jobs
            .iter()
            .zip(&results)
            .zip(names)
            .map(|((job, r), name)| index_entry(job, r, name))
            .collect();
        let html = render_index(
            "Gearbox diagnosis: batch",
            &entries,
            &format!("gearfault {}", env!("CARGO_PKG_VERSION")),
        );
        crate::output::write_atomically(&dir.join("index.html"), |w| w.write_all(html.as_bytes()))?;
    }
    let any_error = results.iter().any(Result::is_err);
    let any_fault = results
        .iter()
        .any(|r| matches!(r, Ok(r) if r.final_verdict.verdict == Verdict::Fault));
    Ok(if any_error {
        ExitStatus::Error
    } else if any_fault {
        ExitStatus::Fault
    } else {
        ExitStatus::Pass
    })
}

fn index_entry(job: &Job, result: &FileResult, name: &str) -> IndexEntry {
    let file = job.path.display().to_string();
    match result {
        Ok(r) => IndexEntry {
            file,
            label: r.label.clone(),
            status: match r.final_verdict.verdict {
                Verdict::Pass => "PASS".into(),
                Verdict::Fault => "FAULT".into(),
            },
            gears: r
                .final_verdict
                .suspected_gears
                .iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(", "),
            confidence: r
                .final_verdict
                .confidence
                .map_or("spectrum only".into(), |c| {
                    let low = if r.final_verdict.low_confidence {
                        " (low)"
                    } else {
                        ""
                    };
                    format!("{:.0} %{low}", 100.0 * c)
                }),
            speed: format!("{:.3} r/min", r.speed.input_speed_rpm),
            href: Some(name.to_string()),
            message: None,
        },
        Err(f) => IndexEntry {
            file,
            label: f.label.clone(),
            status: "ERROR".into(),
            gears: String::new(),
            confidence: String::new(),
            speed: String::new(),
            href: None,
            message: Some(f.message.clone()),
        },
    }
}

/// A closed pipe (e.g. `| head`) is not an error.
fn stdout_ok(result: std::io::Result<()>) -> Result<(), Error> {
    match result {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(Error::Usage(format!("cannot write to stdout: {e}")))
        }
        _ => Ok(()),
    }
}
