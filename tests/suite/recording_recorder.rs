//! Memory-recorder and oscilloscope CSV exports, headerless time columns,
//! text encodings, line endings and stdin (issue 11, items 1-2). Expected
//! values are the numbers written into each input by hand.

use gearfault::recording::{import_bytes, ImportOptions, Imported, RateSource, RecordingError};
use std::path::Path;

use crate::common;
use common::{assert_exit, channel_names, text};

fn import(name: &str, bytes: &[u8]) -> Result<Imported, RecordingError> {
    import_bytes(Path::new(name), bytes, &ImportOptions::default())
}

/// A Yokogawa/Hioki-style export as in issue 11: quoted key/value
/// preamble, the interval in s, a "DATA" marker, a header with a label
/// column one wider than the data, signed exponents, a space after commas.
const RECORDER: &str = "\"MODEL\", \"DL850\"\r\n\
\"INTERVAL\", 1.953125E-03\r\n\
\"HORZUNITS\", \"S\"\r\n\
\"RECORD LENGTH\", 4\r\n\
\"DATA\"\r\n\
\"SIGNAL\",\"TIME\", \"CH 1\", \"CH 2\", \"CH 3\"\r\n\
+0.000000E+00, +1.250000E-01, -2.500000E+00, 3.000000E-03\r\n\
+1.953125E-03, -1.250000E-01, +2.500000E+00, -3.000000E-03\r\n\
+3.906250E-03,  5.000000E-01,  0.000000E+00, 1.000000E+01\r\n\
+5.859375E-03, -5.000000E-01, 1.000000E+00 , -1.0E+01\r\n";

#[test]
fn recorder_csv_with_quoted_preamble_marker_and_label_column() {
    let r = import("scope.csv", RECORDER.as_bytes()).unwrap();
    assert_eq!(r.recording.sample_rate_hz, 512.0);
    // Time column and preamble agree (both 512 Hz): the time column wins.
    assert_eq!(r.rate_source, RateSource::TimeColumn);
    assert_eq!(channel_names(&r.recording), ["CH 1", "CH 2", "CH 3"]);
    let ch = |k: usize| r.recording.channels[k].samples.clone();
    assert_eq!(ch(0), [0.125, -0.125, 0.5, -0.5]);
    assert_eq!(ch(1), [-2.5, 2.5, 0.0, 1.0]);
    assert_eq!(ch(2), [0.003, -0.003, 10.0, -10.0]);
    assert!(r.format.contains("label column \"SIGNAL\""), "{}", r.format);
    assert!(r.format.contains("data marker"), "{}", r.format);
    let meta = &r.recording.metadata;
    assert!(meta.contains(&("MODEL".into(), "DL850".into())), "{meta:?}");
    assert!(meta.contains(&("INTERVAL".into(), "1.953125E-03".into())));
    assert!(!meta.iter().any(|(k, v)| k == "DATA" || v == "DATA"));
}

#[test]
fn recorder_interval_without_time_column_and_horizontal_units() {
    // No time column: the rate is 1 / INTERVAL, in HORZUNITS (ms here).
    let text = "\"INTERVAL\", 2.0\n\"HORZUNITS\", \"ms\"\n\"DATA\"\n\"SIGNAL\",\"CH1\",\"CH2\"\n 1.0E+00, -2.0E+00\n 3.5E-01, 4.0E+00\n";
    let r = import("rec.csv", text.as_bytes()).unwrap();
    assert_eq!(r.rate_source, RateSource::Preamble);
    assert_eq!(r.recording.sample_rate_hz, 500.0);
    assert_eq!(channel_names(&r.recording), ["CH1", "CH2"]);
    assert_eq!(r.recording.channels[1].samples, [-2.0, 4.0]);
}

#[test]
fn interval_and_rate_keys_under_their_usual_names() {
    for (line, hz) in [
        ("Delta_X\t0.001", 1000.0),
        ("Sample Interval,2e-4", 5000.0),
        ("Sampling Period: 0.5 ms", 2000.0),
        ("\"X Increment\", 1.0E-05", 100_000.0),
        ("XINC = 1e-3", 1000.0),
        ("dt [us]: 100", 10_000.0),
        ("SampleRate = 25.6 kHz", 25_600.0),
        ("Hz: 4096", 4096.0),
        ("Sample Rate, 10 kS/s", 10_000.0),
    ] {
        let text = format!("{line}\nDATA\na,b\n1,2\n3,4\n");
        let r = import("a.csv", text.as_bytes()).unwrap_or_else(|e| panic!("{line}: {e}"));
        let rel = (r.recording.sample_rate_hz - hz).abs() / hz;
        assert!(rel < 1e-12, "{line}: {} Hz", r.recording.sample_rate_hz);
        assert_eq!(r.rate_source, RateSource::Preamble, "{line}");
    }
}

#[test]
fn a_time_column_disagreeing_with_the_interval_is_an_error() {
    // INTERVAL says 1 kHz, the time column 512 Hz.
    let text = RECORDER.replace("1.953125E-03\r\n\"HORZ", "1.0E-03\r\n\"HORZ");
    let e = import("scope.csv", text.as_bytes()).unwrap_err();
    assert!(
        matches!(e, RecordingError::SampleRateConflict { .. }),
        "{e}"
    );
    assert!(e.to_string().contains("line 2"), "{e}");
}

#[test]
fn headerless_time_column_gives_the_rate_and_is_dropped() {
    // 7 significant digits, as printed by %g-style exports, 100 Hz.
    let mut text = String::new();
    for i in 0..50 {
        let t = i as f64 * 0.01;
        text.push_str(&format!("{t:.7e},{},{}\n", i % 3, -(i as f64)));
    }
    let r = import("t.csv", text.as_bytes()).unwrap();
    assert_eq!(r.rate_source, RateSource::TimeColumn);
    assert!((r.recording.sample_rate_hz - 100.0).abs() < 1e-9);
    assert_eq!(channel_names(&r.recording), ["ch1", "ch2"]);
    assert_eq!(r.recording.channels[0].samples[..4], [0.0, 1.0, 2.0, 0.0]);
    assert_eq!(r.recording.channels[1].samples[49], -49.0);
    assert!(r.format.contains("headerless time column"), "{}", r.format);
    // Channel selection applies to the channels after the time column.
    let opts = ImportOptions {
        channels: vec!["1".into()],
        ..Default::default()
    };
    let r = import_bytes(Path::new("t.csv"), text.as_bytes(), &opts).unwrap();
    assert_eq!(r.recording.channels.len(), 1);
    assert_eq!(r.recording.channels[0].samples[49], -49.0);
}

#[test]
fn rising_columns_that_are_not_time_stay_channels() {
    // A sample counter: kept, with a note; the rate must then come from elsewhere.
    let counter = "0 5\n1 6\n2 4\n3 5\n4 5\n";
    let e = import("c.txt", counter.as_bytes()).unwrap_err();
    assert!(matches!(e, RecordingError::MissingSampleRate { .. }), "{e}");
    let opts = ImportOptions {
        sample_rate_hz: Some(10.0),
        ..Default::default()
    };
    let r = import_bytes(Path::new("c.txt"), counter.as_bytes(), &opts).unwrap();
    assert_eq!(r.recording.channels.len(), 2);
    assert!(r
        .recording
        .metadata
        .iter()
        .any(|(_, v)| v.contains("sample index")));
    // Rising with an uneven step (a signal, or jittery time): a channel, with a note.
    let uneven = "0.0,1\n0.1,2\n0.2,3\n0.31,4\n0.4,5\n";
    let r = import_bytes(Path::new("u.csv"), uneven.as_bytes(), &opts).unwrap();
    assert_eq!(r.recording.channels.len(), 2);
    assert!(r
        .recording
        .metadata
        .iter()
        .any(|(_, v)| v.contains("not with a constant step")));
    // Off the line by 2e-6 of |t| at one sample: not time.
    let off = "0,1\n1,2\n2,3\n3.000006,4\n4,5\n5,6\n";
    let r = import_bytes(Path::new("o.csv"), off.as_bytes(), &opts).unwrap();
    assert_eq!(r.recording.channels.len(), 2);
    // Three rows are too few to tell.
    let short = "0.0,1\n0.1,2\n0.2,3\n";
    let r = import_bytes(Path::new("s.csv"), short.as_bytes(), &opts).unwrap();
    assert_eq!(r.recording.channels.len(), 2);
}

#[test]
fn headerless_time_conflicting_with_the_flag_is_an_error() {
    let text = "0,1\n0.5,2\n1,3\n1.5,4\n";
    let opts = ImportOptions {
        sample_rate_hz: Some(100.0),
        ..Default::default()
    };
    let e = import_bytes(Path::new("t.csv"), text.as_bytes(), &opts).unwrap_err();
    assert!(
        matches!(e, RecordingError::SampleRateConflict { .. }),
        "{e}"
    );
}

fn utf16(s: &str, little: bool) -> Vec<u8> {
    let mut v: Vec<u8> = if little {
        vec![0xFF, 0xFE]
    } else {
        vec![0xFE, 0xFF]
    };
    for u in s.encode_utf16() {
        v.extend_from_slice(&if little {
            u.to_le_bytes()
        } else {
            u.to_be_bytes()
        });
    }
    v
}

/// A spreadsheet "Unicode text" export: tab-delimited, CRLF.
const SHEET: &str = "Sample rate\t2 kHz\r\nZeit [s]\tBeschl. [m/s²]\tKraft [N]\r\n0\t1,5\t-2\r\n0,0005\t2,5\t-3\r\n0,001\t-1\t4\r\n";

fn check_sheet(r: &Imported) {
    assert_eq!(r.recording.sample_rate_hz, 2000.0);
    assert_eq!(channel_names(&r.recording), ["Beschl.", "Kraft"]);
    // m/s² is m/s^2, the SI spelling gearfault uses.
    assert_eq!(r.recording.channels[0].unit.as_deref(), Some("m/s^2"));
    assert_eq!(r.recording.channels[0].samples, [1.5, 2.5, -1.0]);
    assert_eq!(r.recording.channels[1].samples, [-2.0, -3.0, 4.0]);
}

#[test]
fn encodings_and_line_endings_read_alike() {
    let cr_only = SHEET.replace("\r\n", "\r");
    let lf = SHEET.replace("\r\n", "\n");
    let mut bom = b"\xEF\xBB\xBF".to_vec();
    bom.extend_from_slice(SHEET.as_bytes());
    let inputs: Vec<(&str, Vec<u8>, Option<&str>)> = vec![
        ("crlf", SHEET.as_bytes().to_vec(), None),
        ("lf", lf.as_bytes().to_vec(), None),
        ("cr", cr_only.as_bytes().to_vec(), Some("CR line ends")),
        ("utf8 bom", bom, Some("UTF-8 BOM")),
        ("utf16le", utf16(SHEET, true), Some("UTF-16 LE")),
        ("utf16be", utf16(SHEET, false), Some("UTF-16 BE")),
        ("utf16le cr", utf16(&cr_only, true), Some("UTF-16 LE")),
    ];
    for (what, bytes, tag) in &inputs {
        // With the .txt extension and sniffed (no extension, as stdin).
        for name in ["sheet.txt", "sheet"] {
            let r = import(name, bytes).unwrap_or_else(|e| panic!("{what} {name}: {e}"));
            check_sheet(&r);
            if let Some(t) = tag {
                assert!(r.format.contains(t), "{what}: {}", r.format);
            }
        }
    }
}

#[test]
fn errors_in_utf16_and_cr_only_files_name_the_right_line() {
    let bad = SHEET.replace("2,5", "2,x");
    for bytes in [utf16(&bad, true), bad.replace("\r\n", "\r").into_bytes()] {
        let e = import("s.txt", &bytes).unwrap_err();
        assert!(e.to_string().contains("line 4, column 2"), "{e}");
    }
    let mut odd = utf16(SHEET, false);
    odd.pop();
    let e = import("s.txt", &odd).unwrap_err();
    assert!(e.to_string().contains("byte"), "{e}");
    assert!(e.to_string().starts_with("s.txt: "), "{e}");
}

#[test]
fn stdin_is_dash_and_sniffed() {
    use std::io::Write;
    use std::process::Stdio;
    let dir = tempfile::tempdir().unwrap();
    let mut child = common::gearfault()
        .current_dir(dir.path())
        .args(["info", "-", "--json"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(&utf16(SHEET, true))
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert_exit(&out, 0, "info -");
    let v: serde_json::Value = serde_json::from_str(&text(&out.stdout)).unwrap();
    assert_eq!(v["sample_rate_hz"], 2000.0);
    assert_eq!(v["path"], "<stdin>");
    assert_eq!(v["channels"][1]["name"], "Kraft");

    // Bad input on stdin: exit 2, named <stdin>, with the line.
    let mut child = common::gearfault()
        .current_dir(dir.path())
        .args(["info", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"x,y\n1,2\n3,oops\n")
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert_exit(&out, 2, "info - (bad)");
    let err = text(&out.stderr);
    assert!(err.contains("<stdin>: line 3, column 2"), "{err}");
    assert!(out.stdout.is_empty());
}

#[test]
fn recorder_export_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("scope.csv"), RECORDER).unwrap();
    let out = common::run_in(dir.path(), &["info", "scope.csv"]);
    assert_exit(&out, 0, "info scope.csv");
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("sample rate: 512 Hz (from time column)"),
        "{stdout}"
    );
    assert!(stdout.contains("CH 3"), "{stdout}");
}
