//! Helpers shared by the integration tests (declared once in `main.rs`;
//! `use crate::common;` in each test file): running the gearfault binary
//! and checking its exit status, paths in the repository, gzip files, JSON
//! Lines output, synthetic bench recordings as CSV, channel names, and the
//! full-simulation recordings of the model-validation tests. Each test file
//! uses only some of them, hence the module-wide `dead_code` allowance.
#![allow(dead_code)]

use gearfault::diagnose::synthetic::{synthetic_recording, SyntheticFault, SyntheticOptions};
use gearfault::gearbox::Gearbox;
use gearfault::model::recording::{BenchRecordingOptions, RecordingPlan};
use gearfault::model::synthesis::{NoiseSpec, SynthesisOptions};
use gearfault::model::{GearModel, ModelParams, Speed, ToothFault};
use gearfault::recording::Recording;
use std::ffi::OsStr;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

// ---- The binary ----

/// The gearfault binary Cargo built for this test run, ready for arguments.
pub fn gearfault() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gearfault"))
}

/// Runs the binary with `args` in the working directory `dir`.
pub fn run_in<S: AsRef<OsStr>>(dir: &Path, args: &[S]) -> Output {
    gearfault()
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run gearfault")
}

/// Runs `cmd` and asserts that it exits 0; returns what it printed.
pub fn output_ok(cmd: &mut Command) -> Output {
    let out = cmd.output().expect("run gearfault");
    assert_exit(&out, 0, "");
    out
}

/// Asserts that `out` exited with `code`; the message shows `context`,
/// stdout and stderr.
pub fn assert_exit(out: &Output, code: i32, context: &str) {
    assert_eq!(
        out.status.code(),
        Some(code),
        "{context}\nstdout: {}\nstderr: {}",
        text(&out.stdout),
        text(&out.stderr)
    );
}

/// Bytes the binary printed as (lossy) UTF-8 text.
pub fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// One JSON value per line (JSON Lines output); panics on a bad line.
pub fn json_lines(text: &str) -> Vec<serde_json::Value> {
    text.lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// `diagnose INPUTS... --gearbox data/bench-gearbox.json --sample-rate 512
/// EXTRA...`: the arguments of a diagnosis of bench recordings that carry
/// no rate of their own.
pub fn diagnose_bench_args(inputs: &[&str], extra: &[&str]) -> Vec<String> {
    let gearbox = bench_gearbox().to_str().unwrap().to_owned();
    let mut args = vec!["diagnose".to_owned()];
    args.extend(inputs.iter().map(|s| s.to_string()));
    args.extend(["--gearbox".to_owned(), gearbox]);
    args.extend(["--sample-rate".to_owned(), "512".to_owned()]);
    args.extend(extra.iter().map(|s| s.to_string()));
    args
}

// ---- Files of the repository ----

/// `rel` below the crate root.
pub fn repo_path(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// data/bench-gearbox.json: the reference bench's gearbox file.
pub fn bench_gearbox() -> PathBuf {
    repo_path("data/bench-gearbox.json")
}

/// The `$GF simulate ...` lines of a generate.sh script (`script` below the
/// crate root) as argument lists without `$GF`, with `$B` expanded to
/// `--gearbox data/bench-gearbox.json` and `$OUT` to `out_dir`, each with
/// the file name of its output (the last argument).
pub fn simulate_commands(script: &str, out_dir: &Path) -> Vec<(String, Vec<String>)> {
    let text = std::fs::read_to_string(repo_path(script)).unwrap();
    text.lines()
        .filter(|l| l.starts_with("$GF simulate"))
        .map(|l| {
            let args: Vec<String> = l
                .split_whitespace()
                .skip(1)
                .flat_map(|w| match w {
                    "$B" => vec![
                        "--gearbox".to_string(),
                        bench_gearbox().display().to_string(),
                    ],
                    w => vec![w.replace("$OUT", &out_dir.display().to_string())],
                })
                .collect();
            let out = args.last().unwrap();
            let name = Path::new(out)
                .file_name()
                .unwrap()
                .to_string_lossy()
                .to_string();
            (name, args)
        })
        .collect()
}

/// The decompressed bytes of a gzip file.
pub fn gunzip(path: &Path) -> Vec<u8> {
    let mut out = Vec::new();
    let file = std::fs::File::open(path).unwrap();
    std::io::Read::read_to_end(&mut flate2::read::GzDecoder::new(file), &mut out).unwrap();
    out
}

// ---- Recordings ----

/// The channel names of a recording, in order.
pub fn channel_names(rec: &Recording) -> Vec<&str> {
    rec.channels.iter().map(|c| c.name.as_str()).collect()
}

/// A broken tooth on gear 3 (the intermediate shaft's pinion) strong enough
/// for every detector: full-depth amplitude and 1 rad phase modulation.
pub const STRONG_FAULT: SyntheticFault = SyntheticFault {
    gear: 3,
    am_depth: 1.0,
    pm_rad: 1.0,
};

/// How [`write_synthetic_csv`] prints a sample.
#[derive(Debug, Clone, Copy)]
pub enum CsvDigits {
    /// Shortest round-trip decimal (`f64::to_string`).
    RoundTrip,
    /// Fixed number of decimals (`{:.N}`).
    Fixed(usize),
}

/// Writes a synthetic bench recording (`diagnose::synthetic`, noise rms
/// 0.05) as CSV: "x,y,z" first if `header`, then one row per sample, no
/// time column and no rate line (the rate must come from a flag or a
/// sidecar).
pub fn write_synthetic_csv(
    path: &Path,
    fault: Option<SyntheticFault>,
    seed: u64,
    header: bool,
    digits: CsvDigits,
) {
    let rec = synthetic_recording(
        &Gearbox::seed_bench(),
        &SyntheticOptions {
            noise_rms: 0.05,
            fault,
            seed,
            ..Default::default()
        },
    )
    .unwrap();
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    if header {
        writeln!(f, "x,y,z").unwrap();
    }
    for j in 0..rec.len_samples() {
        let row: Vec<String> = rec
            .channels
            .iter()
            .map(|c| match digits {
                CsvDigits::RoundTrip => c.samples[j].to_string(),
                CsvDigits::Fixed(n) => format!("{:.n$}", c.samples[j]),
            })
            .collect();
        writeln!(f, "{}", row.join(",")).unwrap();
    }
}

// ---- Model-validation recordings (validate_model, validate_rates) ----

/// Test operating point of the validation tests: short records keep them fast.
pub const SPEED_RPM: f64 = 60.0;
/// Recording rate of the validation tests, Hz.
pub const FS_HZ: f64 = 512.0;
/// Recorded duration of the validation tests, s.
pub const DURATION_S: f64 = 20.0;
/// Force rate: 8 x 512 Hz, as the populations use.
pub const FORCE_RATE_HZ: f64 = 4096.0;
/// Transient before the record of the reference simulations, s (hundreds of
/// decay times of the slowest mode).
pub const TRANSIENT_S: f64 = 1.5;

/// One recording of [`model_recording`].
pub struct Spec {
    pub fault: Option<ToothFault>,
    pub speed: Speed,
    pub fs_hz: f64,
    pub duration_s: f64,
    pub noise: NoiseSpec,
    pub seed: u64,
}

/// The bench recording path ([`RecordingPlan`], as `gearfault simulate`
/// and the shipped examples: a full simulation from static equilibrium at
/// t = 0 with the pulse edges band-limited), starting at [`TRANSIENT_S`],
/// force rate the first multiple of `fs_hz` at or above [`FORCE_RATE_HZ`]
/// (at least 4x), `fs_hz * duration_s` samples.
pub fn model_recording(gb: &Gearbox, s: &Spec) -> Recording {
    let params = ModelParams::from_gearbox(gb).unwrap();
    let model = GearModel::new(params, s.speed, s.fault).unwrap();
    let factor = ((FORCE_RATE_HZ / s.fs_hz).ceil() as usize).max(4);
    let plan = RecordingPlan::new(
        gb.sensor.as_ref().unwrap(),
        &BenchRecordingOptions {
            duration_s: s.duration_s,
            transient_s: TRANSIENT_S,
            internal_rate_factor: factor,
            synthesis: SynthesisOptions {
                output_rate_hz: Some(s.fs_hz),
                noise: s.noise,
                seed: s.seed,
                ..Default::default()
            },
            ..Default::default()
        },
    )
    .unwrap();
    plan.run(&model, "test recording").unwrap().recording
}
