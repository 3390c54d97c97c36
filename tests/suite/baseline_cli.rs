//! `gearfault baseline build` and `gearfault diagnose --baseline` on the
//! shipped NREL pair: exit codes a script can trust, the saved file, the
//! JSON report's `baseline` object, and bad baselines as clear exit-2
//! errors that leave the user's files untouched.

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common;
use common::{assert_exit, gearfault, text};

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data/examples")
        .join(name)
}

fn run(args: &[&str]) -> Output {
    gearfault().args(args).output().unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn build_then_diagnose_against_the_saved_baseline() {
    let dir = tempfile::tempdir().unwrap();
    let saved = dir.path().join("rig.baseline.json");
    let healthy = example("h30hz0.csv.gz");
    let out = run(&["baseline", "build", s(&healthy), "-o", s(&saved)]);
    assert_exit(&out, 0, "build");
    assert!(
        text(&out.stdout).contains("1 recording, 15 windows"),
        "{}",
        text(&out.stdout)
    );
    let b: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&saved).unwrap()).unwrap();
    assert_eq!(b["format"], "gearfault-baseline");
    assert_eq!(b["recordings"][0]["windows"].as_array().unwrap().len(), 15);

    let broken = example("b30hz0.csv.gz");
    let out = run(&[
        "diagnose",
        s(&broken),
        "--no-model",
        "--json",
        "-",
        "--baseline",
        s(&saved),
    ]);
    assert_exit(&out, 1, "broken against the healthy baseline");
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["verdict"], "fault");
    assert_eq!(r["verdict_source"], "baseline");
    assert_eq!(r["baseline"]["fault"], true);
    assert_eq!(r["baseline"]["noise_null_holds"], false);
    assert!(!r["baseline"]["features"].as_array().unwrap().is_empty());

    // The same from the recording itself (built on the fly) gives the same verdict.
    let out = run(&[
        "diagnose",
        s(&broken),
        "--no-model",
        "--baseline",
        s(&healthy),
    ]);
    assert_exit(&out, 1, "on-the-fly baseline");
    assert!(text(&out.stdout).contains("against the machine's baseline"));
}

#[test]
fn the_html_report_shows_every_feature_against_the_baseline_range() {
    let dir = tempfile::tempdir().unwrap();
    let html = dir.path().join("b30hz0.html");
    let json = dir.path().join("b30hz0.json");
    let healthy = example("h30hz0.csv.gz");
    let out = run(&[
        "diagnose",
        s(&example("b30hz0.csv.gz")),
        "--no-model",
        "--baseline",
        s(&healthy),
        "--report",
        s(&html),
        "--json",
        s(&json),
    ]);
    assert_exit(&out, 1, "broken against the healthy baseline");
    let page = std::fs::read_to_string(&html).unwrap();
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(page.contains("Against the machine&#39;s healthy baseline"));
    let features = r["baseline"]["features"].as_array().unwrap();
    // One row per feature, each with its baseline range as the JSON has it.
    for f in features {
        let range = format!(
            "{:.1} to {:.1}",
            f["baseline_min_db"].as_f64().unwrap(),
            f["baseline_max_db"].as_f64().unwrap()
        );
        assert!(page.contains(&range), "no range {range} in the HTML");
    }
    assert_eq!(
        page.matches("CHANGED").count(),
        features.iter().filter(|f| f["significant"] == true).count()
    );
}

#[test]
fn the_healthy_recording_passes_against_itself() {
    let healthy = example("h30hz0.csv.gz");
    let out = run(&[
        "diagnose",
        s(&healthy),
        "--no-model",
        "--baseline",
        s(&healthy),
    ]);
    assert_exit(&out, 0, "healthy against itself");
}

#[test]
fn a_broken_baseline_file_is_exit_2_naming_it_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.baseline.json");
    std::fs::write(&bad, "{\"format\": \"something else\"}").unwrap();
    let report = dir.path().join("out.json");
    let out = run(&[
        "diagnose",
        s(&example("b30hz0.csv.gz")),
        "--no-model",
        "--json",
        s(&report),
        "--baseline",
        s(&bad),
    ]);
    assert_exit(&out, 2, "bad baseline");
    let err = text(&out.stderr);
    assert!(
        err.contains("bad.baseline.json") && err.contains("gearfault-baseline"),
        "{err}"
    );
    assert!(!report.exists());

    // Values that are not numbers are refused with the recording and window.
    std::fs::write(
        &bad,
        r#"{"format":"gearfault-baseline","format_version":1,"tool_version":"x","gearbox_name":"g","window_revolutions":4.0,"channels":["a"],"features":[{"kind":"kurtosis","axis":"a"}],"recordings":[{"source":"s","sample_rate_hz":1.0,"input_speed_rpm":1.0,"window_samples":4,"windows":[[1.0],[1.0, 2.0]],"noise_min_corrected_p_value":1.0,"noise_null_fault":false}]}"#,
    )
    .unwrap();
    let out = run(&[
        "diagnose",
        s(&example("b30hz0.csv.gz")),
        "--no-model",
        "--baseline",
        s(&bad),
    ]);
    assert_exit(&out, 2, "wrong window length");
    assert!(
        text(&out.stderr).contains("recording 0 window 1 has 2 values"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn a_failed_build_leaves_an_existing_output_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let saved = dir.path().join("rig.baseline.json");
    std::fs::write(&saved, "keep me").unwrap();
    let short = dir.path().join("short.csv");
    // 100 samples: shorter than one window (4 turns of the 9 Hz output shaft).
    let mut csv = String::from("a1,a2,a3,a4\n");
    for i in 0..100 {
        csv.push_str(&format!("{},{},{},{}\n", i % 7, i % 5, i % 3, i % 2));
    }
    std::fs::write(&short, csv).unwrap();
    let gearbox = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/nrel-gfd-gearbox.json");
    let out = run(&[
        "baseline",
        "build",
        s(&short),
        "--gearbox",
        s(&gearbox),
        "--sample-rate",
        "12905",
        "--input-rpm",
        "1800",
        "-o",
        s(&saved),
    ]);
    assert_exit(&out, 2, "too short");
    assert!(
        text(&out.stderr).contains("short.csv"),
        "{}",
        text(&out.stderr)
    );
    assert_eq!(std::fs::read_to_string(&saved).unwrap(), "keep me");
}
