//! Command-line interface: clap lives here and only here. One file per
//! subcommand, each with its `Args` and a `run` that calls the library.
//!
//! Exit codes: 0 pass (no fault), 1 fault found, 2 error (bad input, failed run).

use crate::error::{Error, ExitStatus};
use clap::{Parser, Subcommand};

pub mod baseline;
pub mod bifurcate;
pub mod denoise;
pub mod diagnose;
pub mod info;
pub mod input_args;
pub mod model_args;
pub mod orbit;
pub mod simulate;
pub mod spectrum;

/// Broken-tooth diagnosis of spur gearboxes from vibration recordings,
/// validated against a two-stage torsional gear model.
#[derive(Debug, Parser)]
#[command(name = "gearfault", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print what was read from a recording.
    Info(info::Args),
    /// Wavelet-denoise a recording.
    Denoise(denoise::Args),
    /// Amplitude, Welch PSD or envelope spectrum of a recording.
    Spectrum(spectrum::Args),
    /// Diagnose recordings: pass (exit 0) or fault (exit 1).
    Diagnose(diagnose::Args),
    /// Build a machine's healthy baseline (for `diagnose --baseline`).
    Baseline(baseline::Args),
    /// Simulate the gearbox model: states or a synthetic recording.
    Simulate(simulate::Args),
    /// Classify one operating point of the model: period, Lyapunov, 0-1 test.
    Orbit(orbit::Args),
    /// Bifurcation diagram of the model over Omega1 or input speed.
    Bifurcate(bifurcate::Args),
}

/// Parses the command line, runs it and maps the outcome to an exit code.
pub fn main() -> std::process::ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // clap prints help/version to stdout (exit 0) and usage errors to stderr.
            let _ = e.print();
            return std::process::ExitCode::from(if e.use_stderr() {
                ExitStatus::Error as u8
            } else {
                0
            });
        }
    };
    let status = match run(cli.command) {
        Ok(status) => status,
        Err(err) => {
            report_error(&err);
            err.exit_status()
        }
    };
    std::process::ExitCode::from(status as u8)
}

fn run(command: Command) -> Result<ExitStatus, Error> {
    match command {
        Command::Info(args) => info::run(args),
        Command::Denoise(args) => denoise::run(args),
        Command::Spectrum(args) => spectrum::run(args),
        Command::Diagnose(args) => diagnose::run(args),
        Command::Baseline(args) => baseline::run(args),
        Command::Simulate(args) => simulate::run(args),
        Command::Orbit(args) => orbit::run(args),
        Command::Bifurcate(args) => bifurcate::run(args),
    }
}

/// Prints an error and its cause chain on stderr with the program prefix.
pub fn report_error(err: &Error) {
    eprintln!("gearfault: error: {}", error_message(err));
}

/// The message [`report_error`] prints after its prefix: the error, then
/// each cause not already in the text on a "caused by" line (the Python
/// bindings raise with it).
pub fn error_message(err: &Error) -> String {
    let mut message = err.to_string();
    let mut source = std::error::Error::source(err);
    while let Some(cause) = source {
        let text = cause.to_string();
        if !message.contains(&text) {
            message.push_str(&format!("\n  caused by: {text}"));
        }
        source = cause.source();
    }
    message
}
