//! Whole-process `gearfault diagnose` timings, spawning the bench-profile
//! binary (what a user runs):
//! - one 50 s, 512 Hz triaxial CSV, `--no-model` (target < 30 ms) and with
//!   the model;
//! - a batch of 100 such files in one folder, `--no-model` and with the
//!   model (target < 5 s with the model on 2 cores).
//!
//! Run: `cargo bench --features bench --bench batch`. Prints min and median wall time.
//! Criterion's command-line options are accepted and ignored.
use gearfault::diagnose::synthetic::{synthetic_recording, SyntheticFault, SyntheticOptions};
use gearfault::gearbox::Gearbox;
use std::io::Write;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// Spawns of the single-file case timed.
const SINGLE_RUNS: usize = 30;
/// Runs of the 100-file batch timed.
const BATCH_RUNS: usize = 3;
/// Files in the batch.
const BATCH_FILES: usize = 100;

fn write_csv(path: &Path, seed: u64) {
    let rec = synthetic_recording(
        &Gearbox::seed_bench(),
        &SyntheticOptions {
            noise_rms: 0.05,
            fault: (seed % 2 == 1).then_some(SyntheticFault {
                gear: 3,
                am_depth: 0.5,
                pm_rad: 0.5,
            }),
            seed,
            ..Default::default()
        },
    )
    .unwrap();
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    writeln!(f, "x,y,z").unwrap();
    for j in 0..rec.len_samples() {
        let row: Vec<String> = rec
            .channels
            .iter()
            .map(|c| format!("{:.6}", c.samples[j]))
            .collect();
        writeln!(f, "{}", row.join(",")).unwrap();
    }
}

fn time_runs(runs: usize, args: &[&str]) -> (Duration, Duration) {
    let mut times: Vec<Duration> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            let out = Command::new(env!("CARGO_BIN_EXE_gearfault"))
                .args(args)
                .output()
                .unwrap();
            let dt = t.elapsed();
            assert!(
                matches!(out.status.code(), Some(0 | 1)),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            dt
        })
        .collect();
    times.sort();
    (times[0], times[runs / 2])
}

fn report(name: &str, (min, median): (Duration, Duration)) {
    println!(
        "{name:<48} min {:>9.2} ms   median {:>9.2} ms",
        min.as_secs_f64() * 1e3,
        median.as_secs_f64() * 1e3
    );
}

fn main() {
    let dir = tempfile::tempdir().unwrap();
    let gb = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/bench-gearbox.json");
    let gb = gb.to_str().unwrap();
    let batch = dir.path().join("batch");
    std::fs::create_dir(&batch).unwrap();
    for i in 0..BATCH_FILES {
        write_csv(&batch.join(format!("rec{i:03}.csv")), i as u64);
    }
    let one = batch.join("rec001.csv");
    let one = one.to_str().unwrap();
    let common = ["--gearbox", gb, "--sample-rate", "512"];
    let mut args = vec!["diagnose", one, "--no-model"];
    args.extend(common);
    report(
        "diagnose 1 file 50 s 512 Hz xyz --no-model",
        time_runs(SINGLE_RUNS, &args),
    );
    let mut args = vec!["diagnose", one];
    args.extend(common);
    report(
        "diagnose 1 file 50 s 512 Hz xyz (model)",
        time_runs(SINGLE_RUNS, &args),
    );
    let b = batch.to_str().unwrap();
    let mut args = vec!["diagnose", b, "--no-model"];
    args.extend(common);
    report(
        "diagnose 100 files --no-model",
        time_runs(BATCH_RUNS, &args),
    );
    let mut args = vec!["diagnose", b];
    args.extend(common);
    report("diagnose 100 files (model)", time_runs(BATCH_RUNS, &args));
}
