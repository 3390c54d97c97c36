//! The real binary on several recordings in a temporary folder: one line
//! per file in input order, a bad file reported while the others go on,
//! exit statuses, JSON Lines, determinism across thread counts, sidecars,
//! `--no-model`, and the HTML reports.
//!
//! Recordings come from the synthetic generator (known fault gear 3, the
//! middle-speed pinion on the intermediate shaft) written here as CSV.

use gearfault::diagnose::synthetic::SyntheticFault;
use std::path::Path;

use crate::common;
use common::{
    assert_exit, bench_gearbox, diagnose_bench_args, json_lines, run_in as run, text,
    write_synthetic_csv, CsvDigits, STRONG_FAULT,
};

/// Writes a synthetic bench recording with six decimals; `header` adds
/// "x,y,z". No time column and no rate line: the rate must come from a flag
/// or a sidecar.
fn write_csv(path: &Path, fault: Option<SyntheticFault>, seed: u64, header: bool) {
    write_synthetic_csv(path, fault, seed, header, CsvDigits::Fixed(6));
}

/// rec/a_healthy.csv, rec/b_faulty.csv, rec/c_bad.csv (header only), and
/// single.csv (faulty) outside the folder.
fn batch_folder() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("rec")).unwrap();
    write_csv(&dir.path().join("rec/a_healthy.csv"), None, 11, true);
    write_csv(
        &dir.path().join("rec/b_faulty.csv"),
        Some(STRONG_FAULT),
        12,
        true,
    );
    std::fs::write(dir.path().join("rec/c_bad.csv"), "x,y,z\n").unwrap();
    std::fs::write(dir.path().join("rec/notes.md"), "not a recording").unwrap();
    write_csv(&dir.path().join("single.csv"), Some(STRONG_FAULT), 13, true);
    dir
}

#[test]
fn batch_lines_exit_status_json_lines_and_determinism() {
    let dir = batch_folder();
    let mut outputs = Vec::new();
    for jobs in ["1", "2"] {
        let json = format!("out{jobs}.jsonl");
        let args = diagnose_bench_args(&["single.csv", "rec"], &["--jobs", jobs, "--json", &json]);
        let out = run(dir.path(), &args);
        assert_exit(&out, 2, "");
        let stdout = text(&out.stdout);
        let stderr = text(&out.stderr);
        let lines: Vec<&str> = stdout.lines().collect();
        assert_eq!(lines.len(), 5, "{stdout}");
        assert!(lines[0].starts_with("FAULT") && lines[0].contains("single.csv"));
        // Gear 3 is named first (the model validation names it alone).
        assert!(
            lines[0].contains("gear 3 ") || lines[0].contains("gears 3,"),
            "{}",
            lines[0]
        );
        assert!(lines[1].starts_with("PASS") && lines[1].contains("a_healthy.csv"));
        assert!(lines[2].starts_with("FAULT") && lines[2].contains("b_faulty.csv"));
        assert!(lines[3].starts_with("ERROR") && lines[3].contains("c_bad.csv"));
        assert_eq!(lines[4], "summary: 4 recordings: 1 pass, 2 fault, 1 error");
        // The error names the file; no progress bar when stderr is a pipe.
        assert!(
            stderr.contains("gearfault: error:") && stderr.contains("c_bad.csv"),
            "{stderr}"
        );
        assert!(!stderr.contains("recordings "), "{stderr}");
        let jsonl = std::fs::read_to_string(dir.path().join(&json)).unwrap();
        let records = json_lines(&jsonl);
        assert_eq!(records.len(), 4);
        let status: Vec<&str> = records
            .iter()
            .map(|r| r["status"].as_str().unwrap())
            .collect();
        assert_eq!(status, ["ok", "ok", "ok", "error"]);
        assert!(records.iter().all(|r| r["schema_version"] == 2));
        assert_eq!(records[0]["verdict"], "fault");
        assert_eq!(records[0]["suspected_gears"][0], 3);
        assert_eq!(records[1]["verdict"], "pass");
        assert!(records[3]["error"].as_str().unwrap().contains("c_bad.csv"));
        // Everything in one object: spectrum, indicators, settings.
        assert_eq!(records[0]["spectrum"]["schema_version"], 2);
        assert_eq!(
            records[0]["indicators"]["gears"].as_array().unwrap().len(),
            4
        );
        assert_eq!(records[0]["settings"]["sample_rate_hz"], 512.0);
        outputs.push((stdout, jsonl));
    }
    assert_eq!(outputs[0], outputs[1], "--jobs 1 and --jobs 2 differ");
}

#[test]
fn json_lines_to_stdout_keep_lines_on_stderr() {
    let dir = batch_folder();
    let out = run(
        dir.path(),
        &diagnose_bench_args(
            &["rec/a_healthy.csv", "rec/b_faulty.csv"],
            &["--no-model", "--json", "-"],
        ),
    );
    assert_exit(&out, 1, "");
    let records = json_lines(&text(&out.stdout));
    assert_eq!(records.len(), 2);
    assert!(text(&out.stderr).contains("summary: 2 recordings: 1 pass, 1 fault, 0 error"));
}

#[test]
fn sidecars_set_gearbox_rate_speed_and_label() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir_all(d.join("rec")).unwrap();
    std::fs::create_dir_all(d.join("boxes")).unwrap();
    std::fs::copy(bench_gearbox(), d.join("boxes/bench.json")).unwrap();
    // Headerless, no time column: the rate must come from the sidecar.
    write_csv(
        &d.join("rec/with_sidecar.csv"),
        Some(STRONG_FAULT),
        21,
        false,
    );
    std::fs::write(
        d.join("rec/with_sidecar.csv.gearfault.json"),
        r#"{"format_version": 1, "gearbox": "../boxes/bench.json", "sample_rate_hz": 512, "input_speed_rpm": 35, "note": "bench run A"}"#,
    )
    .unwrap();
    write_csv(&d.join("rec/without.csv"), None, 22, true);
    // No --gearbox: the file with a sidecar runs, the other is an error
    // naming it. No --input-rpm: the sidecar's 35 is used (a typed flag
    // would win: tests/suite/sidecar_precedence.rs).
    let out = run(d, &["diagnose", "rec", "--no-model", "--json", "out.jsonl"]);
    assert_exit(&out, 2, "");
    let stdout = text(&out.stdout);
    let stderr = text(&out.stderr);
    let lines: Vec<&str> = stdout.lines().collect();
    // Sorted by name: "with_" before "witho".
    assert!(
        lines[0].starts_with("FAULT") && lines[0].contains("with_sidecar.csv"),
        "{stdout}"
    );
    assert!(
        lines[1].starts_with("ERROR") && lines[1].contains("without.csv"),
        "{stdout}"
    );
    assert!(
        stderr.contains("without.csv") && stderr.contains("--gearbox"),
        "{stderr}"
    );
    let records = json_lines(&std::fs::read_to_string(d.join("out.jsonl")).unwrap());
    let r = &records[0];
    assert_eq!(r["label"], "bench run A");
    assert_eq!(r["speed"]["source"], "given");
    assert_eq!(r["speed"]["given_rpm"], 35.0);
    assert_eq!(r["settings"]["sample_rate_hz"], 512.0);
    assert!(r["settings"]["gearbox"]
        .as_str()
        .unwrap()
        .ends_with("bench.json"));
    assert!(r["settings"]["sidecar"]
        .as_str()
        .unwrap()
        .ends_with("with_sidecar.csv.gearfault.json"));
    assert_eq!(r["suspected_gears"][0], 3);
}

#[test]
fn sidecar_typo_is_an_error_naming_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_csv(&d.join("r.csv"), None, 31, true);
    std::fs::write(
        d.join("r.csv.gearfault.json"),
        "{\n \"sample_rate\": 512\n}\n",
    )
    .unwrap();
    let gb = bench_gearbox();
    let out = run(
        d,
        &[
            "diagnose",
            "r.csv",
            "r.csv.gearfault.json",
            "--gearbox",
            gb.to_str().unwrap(),
        ],
    );
    // The sidecar named on the command line is not a recording: one line.
    let stdout = text(&out.stdout);
    assert_eq!(stdout.lines().count(), 2, "{stdout}");
    assert_exit(&out, 2, "");
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("r.csv.gearfault.json") && stderr.contains("line 2"),
        "{stderr}"
    );
    assert!(stderr.contains("sample_rate"), "{stderr}");
}

#[test]
fn no_model_single_file_json_is_the_spectrum_verdict() {
    let dir = batch_folder();
    let out = run(
        dir.path(),
        &diagnose_bench_args(&["single.csv"], &["--no-model", "--json", "-"]),
    );
    assert_exit(&out, 1, "");
    // One pretty object, not JSON Lines.
    let stdout = text(&out.stdout);
    assert!(stdout.lines().count() > 10);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["verdict_source"], "spectrum");
    assert_eq!(v["settings"]["model"], false);
    assert!(v["validation"].is_null());
    assert!(v["confidence"].is_null());
    assert_eq!(v["verdict"], v["spectrum"]["verdict"]);
    assert_eq!(v["suspected_gears"][0], 3);

    // The table: verdict, speed, mesh lines, indicators, model line.
    let out = run(
        dir.path(),
        &diagnose_bench_args(&["single.csv"], &["--no-model"]),
    );
    let table = text(&out.stdout);
    for needle in [
        "verdict: FAULT  suspected gear",
        "intermediate",
        "spectrum only",
        "mesh exp Hz",
        "FM4",
        "model:   not run (--no-model)",
    ] {
        assert!(table.contains(needle), "{needle}: {table}");
    }
}

#[test]
fn html_reports_are_self_contained_with_verdict_plots_and_index() {
    let dir = batch_folder();
    let out = run(
        dir.path(),
        &diagnose_bench_args(&["single.csv"], &["--report", "one.html"]),
    );
    assert_exit(&out, 1, "");
    let html = std::fs::read_to_string(dir.path().join("one.html")).unwrap();
    assert!(!html.contains("http:") && !html.contains("https:"));
    assert!(!html.contains("<script") && !html.contains(" src="));
    assert!(html.contains("class=\"verdict verdict-fault"));
    assert!(html.contains("gear 3 (45 teeth, intermediate shaft)"));
    // Zoomed spectra (2 stages, at least the fundamentals), envelope, time series.
    assert!(html.matches("<svg").count() >= 4);
    assert!(html.contains("Envelope spectrum") && html.contains("Time series"));
    assert!(html.contains("fault pulse"));
    assert!(html.contains("Condition indicators") && html.contains("FM4"));
    // Same input, same bytes.
    let again = run(
        dir.path(),
        &diagnose_bench_args(&["single.csv"], &["--report", "two.html"]),
    );
    assert_exit(&again, 1, "");
    assert_eq!(
        std::fs::read_to_string(dir.path().join("two.html")).unwrap(),
        html
    );

    let out = run(
        dir.path(),
        &diagnose_bench_args(&["rec"], &["--no-model", "--report", "reports"]),
    );
    assert_exit(&out, 2, "");
    let index = std::fs::read_to_string(dir.path().join("reports/index.html")).unwrap();
    assert!(index.contains("href=\"a_healthy.csv.html\""));
    assert!(index.contains("href=\"b_faulty.csv.html\""));
    assert!(index.contains(">PASS<") && index.contains(">FAULT<") && index.contains(">ERROR<"));
    assert!(!dir.path().join("reports/c_bad.csv.html").exists());
    let healthy = std::fs::read_to_string(dir.path().join("reports/a_healthy.csv.html")).unwrap();
    assert!(healthy.contains("class=\"verdict verdict-pass"));
    assert!(!healthy.contains("fault pulse at"));
}
