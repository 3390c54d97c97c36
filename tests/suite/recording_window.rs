//! `--start`/`--duration` windows (cut while parsing plain CSV, after
//! decoding elsewhere) and the streamed CSV import, which must give the
//! same recording and the same errors as reading the file whole.

use gearfault::recording::{import_bytes, import_path, read_path, ImportOptions, RecordingError};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::common;
use common::{assert_exit, run_in, text};

fn window(rate: Option<f64>, start: Option<f64>, duration: Option<f64>) -> ImportOptions {
    ImportOptions {
        sample_rate_hz: rate,
        start_s: start,
        duration_s: duration,
        ..Default::default()
    }
}

/// `rows` rows of `x,y` with x = row index, y = -2 * index.
fn table(rows: usize, time: bool) -> String {
    let mut s = String::from(if time { "time,x,y\n" } else { "x,y\n" });
    for i in 0..rows {
        if time {
            let _ = write!(s, "{},", i as f64 / 10.0);
        }
        let _ = writeln!(s, "{i},{}", -2.0 * i as f64);
    }
    s
}

fn write(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p
}

fn xs(rec: &gearfault::recording::Recording) -> Vec<f64> {
    rec.channels[0].samples.clone()
}

#[test]
fn csv_window_is_cut_while_parsing_and_stops_early() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "a.csv", &table(20, false));
    let r = import_path(&f, &window(Some(10.0), Some(0.5), Some(1.0))).unwrap();
    let want: Vec<f64> = (5..15).map(|i| i as f64).collect();
    assert_eq!(xs(&r.recording), want);
    assert_eq!(r.recording.channels[1].samples[0], -10.0);
    let note = &r
        .recording
        .metadata
        .iter()
        .find(|(k, _)| k == "window")
        .unwrap()
        .1;
    assert!(
        note.contains("samples 5..15") && note.contains("stopped"),
        "{note}"
    );
    // To the end (no duration): rows 18 and 19.
    let r = read_path(&f, &window(Some(10.0), Some(1.8), None)).unwrap();
    assert_eq!(xs(&r), [18.0, 19.0]);
    // A bad row after the window is never reached: reading stopped.
    let mut body = table(20, false);
    body.push_str("oops,1\n");
    let f2 = write(dir.path(), "b.csv", &body);
    assert!(read_path(&f2, &window(Some(10.0), Some(0.0), Some(1.0))).is_ok());
    assert!(read_path(
        &f2,
        &ImportOptions {
            sample_rate_hz: Some(10.0),
            ..Default::default()
        }
    )
    .is_err());
}

#[test]
fn windows_out_of_range_name_the_samples() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "a.csv", &table(20, false));
    let e = read_path(&f, &window(Some(10.0), Some(1.5), Some(1.0))).unwrap_err();
    let m = e.to_string();
    assert!(matches!(e, RecordingError::InvalidWindow { .. }), "{m}");
    assert!(
        m.contains("ends at sample 25") && m.contains("samples 0..20"),
        "{m}"
    );
    let m = read_path(&f, &window(Some(10.0), Some(2.0), None))
        .unwrap_err()
        .to_string();
    assert!(
        m.contains("starts at sample 20") && m.contains("samples 0..20"),
        "{m}"
    );
    let m = read_path(&f, &window(Some(10.0), Some(-1.0), None))
        .unwrap_err()
        .to_string();
    assert!(m.contains("--start -1 s"), "{m}");
    // Through the CLI: exit 2, stderr names the file.
    let out = run_in(
        dir.path(),
        &["info", "a.csv", "--sample-rate", "10", "--start", "3"],
    );
    assert_exit(&out, 2, "window past the end");
    assert!(
        text(&out.stderr).contains("a.csv: the window starts at sample 30"),
        "{}",
        text(&out.stderr)
    );
    let out = run_in(
        dir.path(),
        &[
            "info",
            "a.csv",
            "--sample-rate",
            "10",
            "--start",
            "0.2",
            "--duration",
            "0.5",
            "--json",
        ],
    );
    assert_exit(&out, 0, "window");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["samples"], 5, "{v}");
    assert_eq!(v["channels"][0]["min"], 2.0, "{v}");
}

#[test]
fn time_column_and_other_formats_are_cut_after_decoding() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "t.csv", &table(20, true));
    let r = read_path(&f, &window(None, Some(0.5), Some(0.3))).unwrap();
    assert_eq!(xs(&r), [5.0, 6.0, 7.0]);
    assert_eq!(r.sample_rate_hz, 10.0);
    let mat = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/formats/mat_v5_512hz_3ch.mat");
    let whole = read_path(&mat, &ImportOptions::default()).unwrap();
    let r = read_path(&mat, &window(None, Some(16.0 / 512.0), Some(8.0 / 512.0))).unwrap();
    assert_eq!(xs(&r), whole.channels[0].samples[16..24]);
    let e = read_path(&mat, &window(None, Some(0.1), Some(0.1)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("ends at sample 104") && e.contains("samples 0..64"),
        "{e}"
    );
}

/// A table several stream blocks long, with lines of varying length.
fn long_table(rows: usize) -> String {
    let mut s = String::from("# Sample rate: 1000 Hz\nx [g],y,z\n");
    for i in 0..rows {
        let v = (i as f64 * 0.37).sin();
        let _ = writeln!(s, "{v},{},{}", -(i as f64), i % 7);
    }
    s
}

#[test]
fn streamed_csv_equals_whole_file_read() {
    let dir = tempfile::tempdir().unwrap();
    let body = long_table(150_000); // ~5 MB: the head and several blocks
    assert!(body.len() > 3 << 20);
    let f = write(dir.path(), "long.csv", &body);
    let streamed = import_path(&f, &ImportOptions::default()).unwrap();
    let whole = import_bytes(
        Path::new("long.csv"),
        body.as_bytes(),
        &ImportOptions::default(),
    )
    .unwrap();
    assert_eq!(streamed.recording.channels, whole.recording.channels);
    assert_eq!(streamed.recording.sample_rate_hz, 1000.0);
    assert_eq!(streamed.recording.len_samples(), 150_000);
    // A window deep in the file.
    let r = read_path(&f, &window(None, Some(120.0), Some(0.5))).unwrap();
    assert_eq!(
        r.channels[1].samples,
        whole.recording.channels[1].samples[120_000..120_500]
    );
    // An error far past the head names the same line as the whole read.
    let bad_line = 140_000 + 3; // 2 preamble/header lines, 1-based
    let mut lines: Vec<&str> = body.lines().collect();
    lines[bad_line - 1] = "1,2";
    let bad = lines.join("\n");
    let fb = write(dir.path(), "bad.csv", &bad);
    let e1 = read_path(&fb, &ImportOptions::default())
        .unwrap_err()
        .to_string();
    let e2 = import_bytes(Path::new(&fb), bad.as_bytes(), &ImportOptions::default())
        .unwrap_err()
        .to_string();
    assert_eq!(e1, e2);
    assert!(
        e1.contains(&format!("line {bad_line}: expected 3 fields")),
        "{e1}"
    );
    // Cut mid-line at the end: the last row is short, an error.
    let cut = &body[..body.len() - 4];
    let fc = write(dir.path(), "cut.csv", cut);
    let e = read_path(&fc, &ImportOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("expected 3 fields") || e.contains("expected a number"),
        "{e}"
    );
}
