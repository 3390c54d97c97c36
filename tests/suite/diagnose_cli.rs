//! The real binary in a temporary folder: `gearfault diagnose` and
//! `gearfault spectrum` exit codes, stdout and stderr.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common;
use common::{
    assert_exit, bench_gearbox, diagnose_bench_args, gearfault, text, write_synthetic_csv,
    CsvDigits, STRONG_FAULT,
};

/// Writes a synthetic bench recording (seed 7) as "x,y,z" then numbers
/// (no time column).
fn write_csv(
    dir: &Path,
    name: &str,
    fault: Option<gearfault::diagnose::synthetic::SyntheticFault>,
) -> PathBuf {
    let path = dir.join(name);
    write_synthetic_csv(&path, fault, 7, true, CsvDigits::RoundTrip);
    path
}

fn run<S: AsRef<OsStr>>(args: &[S]) -> Output {
    gearfault().args(args).output().unwrap()
}

#[test]
fn missing_gearbox_file_is_exit_2_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.json");
    let out = run(&[
        "diagnose",
        "rec.csv",
        "--gearbox",
        missing.to_str().unwrap(),
    ]);
    assert_exit(&out, 2, "");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("gearfault: error:") && err.contains("nope.json"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
}

#[test]
fn negative_speed_is_exit_2() {
    let out = run(&[
        "diagnose",
        "rec.csv",
        "--gearbox",
        bench_gearbox().to_str().unwrap(),
        "--input-rpm=-5",
    ]);
    assert_exit(&out, 2, "");
    assert!(String::from_utf8_lossy(&out.stderr).contains("--input-rpm"));
}

#[test]
fn bad_window_is_a_usage_error() {
    let out = run(&["spectrum", "rec.csv", "--window", "kaiser", "-o", "out.csv"]);
    assert_exit(&out, 2, "");
}

#[test]
fn healthy_passes_and_faulty_fails_naming_gear_3() {
    let dir = tempfile::tempdir().unwrap();
    let healthy = write_csv(dir.path(), "healthy.csv", None);
    let out = run(&diagnose_bench_args(
        &[healthy.to_str().unwrap()],
        &["--input-rpm", "35"],
    ));
    assert_exit(&out, 0, "");
    let stdout = text(&out.stdout);
    assert!(stdout.contains("verdict: PASS"), "{stdout}");

    let faulty = write_csv(dir.path(), "faulty.csv", Some(STRONG_FAULT));
    let faulty = faulty.to_str().unwrap();
    let json = dir.path().join("report.json");
    let out = run(&diagnose_bench_args(
        &[faulty],
        &["--json", json.to_str().unwrap()],
    ));
    assert_exit(&out, 1, "");
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("FAULT  suspected gear") && stdout.contains("intermediate"),
        "{stdout}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["schema_version"], gearfault::report::json::SCHEMA_VERSION);
    assert_eq!(v["verdict"], "fault");
    // The test signal (diagnose::synthetic) modulates stage 2 at the
    // intermediate shaft's rate without following the torsional model, so
    // the model-validated ranking may pick either gear on that shaft.
    let first = v["suspected_gears"][0].as_u64();
    assert!(matches!(first, Some(2) | Some(3)), "{first:?}");
    assert_eq!(v["spectrum"]["suspected_gears"][0], 3);
    assert_eq!(v["speed"]["source"], "estimated");

    // --json - puts only JSON on stdout.
    let out = run(&diagnose_bench_args(
        &[faulty],
        &["--input-rpm", "35", "--json", "-"],
    ));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["speed"]["source"], "given");
    assert_exit(&out, 1, "");
}

#[test]
fn spectrum_writes_freq_and_channel_columns() {
    let dir = tempfile::tempdir().unwrap();
    let rec = write_csv(dir.path(), "rec.csv", None);
    let out_csv = dir.path().join("spec.csv");
    let out = run(&[
        "spectrum",
        rec.to_str().unwrap(),
        "--sample-rate",
        "512",
        "--window",
        "flattop",
        "-o",
        out_csv.to_str().unwrap(),
    ]);
    assert_exit(&out, 0, "");
    let spectrum = std::fs::read_to_string(&out_csv).unwrap();
    let mut lines = spectrum.lines();
    assert_eq!(lines.next(), Some("freq_hz,x,y,z"));
    assert_eq!(lines.count(), 25_600 / 2 + 1);
}

/// The spectrum path runs its stages side by side (rayon): the report must
/// not depend on how many threads there are, byte for byte.
#[test]
fn the_report_is_the_same_with_one_thread_or_several() {
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/examples/bench-faulty.csv.gz");
    let report = |threads: &str| {
        let out = gearfault()
            .env("RAYON_NUM_THREADS", threads)
            .args([
                OsStr::new("diagnose"),
                example.as_os_str(),
                OsStr::new("--no-model"),
                OsStr::new("--json"),
                OsStr::new("-"),
            ])
            .output()
            .unwrap();
        assert_exit(&out, 1, "the shipped faulty recording is a FAULT");
        out.stdout
    };
    let one = report("1");
    assert!(one.len() > 1000, "a JSON report");
    assert!(one == report("2"), "1 and 2 threads differ");
    assert!(one == report("3"), "1 and 3 threads differ");
}
