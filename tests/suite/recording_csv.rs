//! CSV/text import: layouts, sample-rate sources and their precedence,
//! channel selection, gzip, and the real NREL rig recordings.
//! Expected values are the numbers written into each input by hand.

use gearfault::recording::{import_bytes, read_path, ImportOptions, RateSource, RecordingError};
use std::io::Write;
use std::path::Path;

use crate::common;
use common::channel_names;

fn import(
    name: &str,
    text: &str,
    options: &ImportOptions,
) -> Result<gearfault::recording::Imported, RecordingError> {
    import_bytes(Path::new(name), text.as_bytes(), options)
}

fn with_rate(hz: f64) -> ImportOptions {
    ImportOptions {
        sample_rate_hz: Some(hz),
        ..Default::default()
    }
}

fn samples(imported: &gearfault::recording::Imported, k: usize) -> Vec<f64> {
    imported.recording.channels[k].samples.clone()
}

#[test]
fn comma_header_and_preamble_rate() {
    let text =
        "# Sample rate: 12.8 kHz\nOperator = J. Smith\nsensor,ACC-1\nx,y,z\n1,2,3\n-4.5,5e-3,-0\n";
    let r = import("a.csv", text, &ImportOptions::default()).unwrap();
    assert_eq!(r.rate_source, RateSource::Preamble);
    assert_eq!(r.recording.sample_rate_hz, 12800.0);
    let names = channel_names(&r.recording);
    assert_eq!(names, ["x", "y", "z"]);
    assert_eq!(samples(&r, 0), [1.0, -4.5]);
    assert_eq!(samples(&r, 1), [2.0, 0.005]);
    assert!(samples(&r, 2)[1].is_sign_negative());
    assert_eq!(
        r.recording.metadata,
        [
            ("Sample rate".to_string(), "12.8 kHz".to_string()),
            ("Operator".into(), "J. Smith".into()),
            ("sensor".into(), "ACC-1".into()),
        ]
    );
    assert_eq!(r.recording.source, "a.csv");
}

#[test]
fn semicolon_with_decimal_comma() {
    let r = import("a.csv", "x;y\n1,5;-2,25\n3;4\n", &with_rate(100.0)).unwrap();
    assert_eq!(samples(&r, 0), [1.5, 3.0]);
    assert_eq!(samples(&r, 1), [-2.25, 4.0]);
    assert_eq!(r.rate_source, RateSource::Flag);
}

#[test]
fn tab_with_units_row_and_time_column() {
    let text = "time\tx\ty\ns\tm/s^2\t[g]\n0\t1\t2\n0.001\t3\t4\n0.002\t5\t6\n";
    let r = import("a.tsv", text, &ImportOptions::default()).unwrap();
    assert_eq!(r.rate_source, RateSource::TimeColumn);
    assert!((r.recording.sample_rate_hz - 1000.0).abs() < 1e-9);
    assert_eq!(r.recording.channels.len(), 2, "time is not a channel");
    assert_eq!(r.recording.channels[0].unit.as_deref(), Some("m/s^2"));
    // g is read and converted to SI (x 9.80665 m/s^2 per g).
    assert_eq!(r.recording.channels[1].unit.as_deref(), Some("m/s^2"));
    let g = gearfault::recording::units::STANDARD_GRAVITY_M_PER_S2;
    assert_eq!(samples(&r, 1), [2.0 * g, 4.0 * g, 6.0 * g]);
}

#[test]
fn units_in_header_names_and_time_in_ms() {
    let text = "time_ms,acc x [m/s^2],acc y (g)\n0,1,2\n2,3,4\n4,5,6\n";
    let r = import("a.csv", text, &ImportOptions::default()).unwrap();
    assert!((r.recording.sample_rate_hz - 500.0).abs() < 1e-9);
    assert_eq!(r.recording.channels[0].name, "acc x");
    assert_eq!(r.recording.channels[0].unit.as_deref(), Some("m/s^2"));
    // (g) read, converted to SI.
    assert_eq!(r.recording.channels[1].unit.as_deref(), Some("m/s^2"));
    assert!(r
        .recording
        .metadata
        .iter()
        .any(|(k, v)| k == "unit conversion" && v == "acc y: g -> m/s^2 (x 9.80665)"));
}

#[test]
fn whitespace_bom_crlf_headerless() {
    let text = "\u{feff}  1.0   2.0  3.0\r\n4 5 6\r\n\r\n";
    let r = import("a.txt", text, &with_rate(512.0)).unwrap();
    let names = channel_names(&r.recording);
    assert_eq!(
        names,
        ["x", "y", "z"],
        "three headerless channels are x, y, z"
    );
    assert_eq!(samples(&r, 2), [3.0, 6.0]);
    let r = import("a.dat", "1 2\n3 4\n", &with_rate(512.0)).unwrap();
    assert_eq!(r.recording.channels[1].name, "ch2");
}

#[test]
fn trailing_delimiter_is_tolerated() {
    let r = import("a.csv", "x,y,\n1,2,\n3,4,\n", &with_rate(1.0)).unwrap();
    assert_eq!(r.recording.channels.len(), 2);
    assert_eq!(samples(&r, 1), [2.0, 4.0]);
    let r = import("a.csv", "x;y;\n1,5;2;\n", &with_rate(1.0)).unwrap();
    assert_eq!(samples(&r, 0), [1.5]);
}

#[test]
fn rate_keys_in_other_forms() {
    for (line, hz) in [
        ("采样频率: 2 kHz", 2000.0),
        ("fs = 4096", 4096.0),
        ("Sampling frequency,25600", 25600.0),
        ("# sample_rate_hz: 512", 512.0),
        ("SAMPLING RATE [kHz]: 1,5", 1500.0),
    ] {
        let r = import(
            "a.csv",
            &format!("{line}\nx,y\n1,2\n"),
            &ImportOptions::default(),
        )
        .unwrap_or_else(|e| panic!("{line}: {e}"));
        assert_eq!(r.recording.sample_rate_hz, hz, "{line}");
    }
}

#[test]
fn time_jitter_names_the_line() {
    // Lines: 1 header, 2..5 data; the interval ending on line 5 is 1.5x the others.
    let text = "t,x\n0,1\n1,2\n2,3\n3.5,4\n";
    let err = import("j.csv", text, &ImportOptions::default()).unwrap_err();
    assert!(
        matches!(err, RecordingError::TimeJitter { line: 5, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("j.csv: line 5"), "{err}");
    // 0.5 % jitter is accepted.
    let ok = "t,x\n0,1\n1,2\n2.005,3\n3,4\n";
    assert!(import("j.csv", ok, &ImportOptions::default()).is_ok());
}

#[test]
fn non_monotonic_time_names_the_line() {
    let text = "# comment\ntime,x\n0,1\n0.1,2\n0.1,3\n";
    let err = import("m.csv", text, &ImportOptions::default()).unwrap_err();
    assert!(
        matches!(err, RecordingError::TimeNotMonotonic { line: 5, .. }),
        "{err}"
    );
}

#[test]
fn flag_overrides_preamble_with_a_note_but_must_match_time() {
    let r = import("a.csv", "fs: 500\nx\n1\n2\n", &with_rate(1000.0)).unwrap();
    assert_eq!(r.recording.sample_rate_hz, 1000.0);
    assert!(r
        .recording
        .metadata
        .iter()
        .any(|(k, v)| k == "note" && v.contains("overrides")));
    let timed = "time,x\n0,1\n0.001,2\n0.002,3\n";
    assert!(
        import("a.csv", timed, &with_rate(1005.0)).is_ok(),
        "0.5 % agrees"
    );
    let err = import("a.csv", timed, &with_rate(1100.0)).unwrap_err();
    assert!(
        matches!(err, RecordingError::SampleRateConflict { .. }),
        "{err}"
    );
    let err = import(
        "a.csv",
        &format!("fs: 2000\n{timed}"),
        &ImportOptions::default(),
    )
    .unwrap_err();
    assert!(
        matches!(err, RecordingError::SampleRateConflict { .. }),
        "{err}"
    );
}

#[test]
fn missing_and_invalid_rates() {
    let err = import("n.csv", "x,y\n1,2\n", &ImportOptions::default()).unwrap_err();
    assert!(matches!(err, RecordingError::MissingSampleRate { .. }));
    assert!(err.to_string().contains("--sample-rate"), "{err}");
    for bad in [0.0, -5.0, f64::NAN, f64::INFINITY] {
        let err = import("n.csv", "x\n1\n", &with_rate(bad)).unwrap_err();
        assert!(
            matches!(err, RecordingError::InvalidSampleRate { .. }),
            "{bad}: {err}"
        );
    }
    let err = import(
        "z.csv",
        "x\n# Sample rate: 0 Hz\n",
        &ImportOptions::default(),
    );
    assert!(err.is_err());
    let err = import(
        "z.csv",
        "Sample rate: 0 Hz\nx\n1\n",
        &ImportOptions::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("line 1"), "{err}");
}

#[test]
fn channel_selection_by_name_and_index() {
    let options = ImportOptions {
        sample_rate_hz: Some(10.0),
        channels: vec!["z".into(), "0".into()],
        ..Default::default()
    };
    let r = import("a.csv", "time,x,y,z\n0,1,2,3\n0.1,4,5,6\n", &options).unwrap();
    let names = channel_names(&r.recording);
    assert_eq!(
        names,
        ["z", "x"],
        "index 0 is the first channel after the time column"
    );
    assert_eq!(samples(&r, 0), [3.0, 6.0]);
    let options = ImportOptions {
        channels: vec!["q".into()],
        ..with_rate(10.0)
    };
    let err = import("a.csv", "x,y\n1,2\n", &options).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("\"q\"") && msg.contains("x, y"), "{msg}");
    // An unselected text column does not stop the import.
    let options = ImportOptions {
        channels: vec!["x".into()],
        ..with_rate(10.0)
    };
    let r = import("a.csv", "x,status\n1,ok\n2,ok\n", &options);
    assert!(
        r.is_err(),
        "a text cell in row 2 makes the first row non-numeric"
    );
    let r = import("a.csv", "x,status\n1,0\n2,bad\n", &options).unwrap();
    assert_eq!(samples(&r, 0), [1.0, 2.0]);
}

#[test]
fn quoted_and_numeric_header_names() {
    let r = import("a.csv", "\"1\",\"a, b\"\n1,2\n", &with_rate(1.0)).unwrap();
    assert_eq!(r.recording.channels[0].name, "1");
    assert_eq!(r.recording.channels[1].name, "a, b");
    let r = import("q.csv", "\"x\",\"y\"\n\"1.5\",\"2\"\n", &with_rate(1.0)).unwrap();
    assert_eq!(samples(&r, 0), [1.5]);
}

#[test]
fn data_errors_name_line_and_column() {
    let cases: &[(&str, &str, &str)] = &[
        (
            "x,y\n1,2\n3\n",
            "line 3: expected 2 fields (as in line 2), found 1",
            "ragged",
        ),
        ("x,y\n1,2\n3,4,5\n", "line 3: expected 2 fields", "too many"),
        (
            "x,y\n1,2\n3,NaN\n",
            "line 3, column 2 (y): expected a finite number",
            "nan",
        ),
        (
            "x,y\n1,2\n\n3,abc\n",
            "line 4, column 2 (y): expected a number, found \"abc\"",
            "text",
        ),
        ("x,y\n", "no data rows after line 1", "header only"),
        ("", "empty", "empty"),
        ("\n \n", "empty", "blank"),
    ];
    for (text, fragment, what) in cases {
        let err = import("bad.csv", text, &with_rate(1.0)).unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with("bad.csv: "), "{what}: {msg}");
        assert!(msg.contains(fragment), "{what}: {msg}");
    }
}

/// A large file (parsed as two halves side by side): every value in
/// order, and an error in either half named on its physical line, the
/// first half's winning when both have one.
#[test]
fn large_files_keep_order_and_name_error_lines_in_either_half() {
    // Header on line 1, a comment every 1000 rows (so that lines and rows
    // differ), 60,000 rows of "i,-i": about 1 MB.
    let rows = 60_000usize;
    let mut text = String::from("x,y\n");
    let mut line_of_row = Vec::with_capacity(rows);
    let mut line = 2usize;
    for i in 0..rows {
        if i % 1000 == 500 {
            text.push_str("# a comment line\n");
            line += 1;
        }
        line_of_row.push(line);
        text.push_str(&format!("{i},{}\n", -(i as i64)));
        line += 1;
    }
    let ok = import("big.csv", &text, &with_rate(1.0)).unwrap();
    let x = samples(&ok, 0);
    let y = samples(&ok, 1);
    assert_eq!(x.len(), rows);
    assert!(x.iter().enumerate().all(|(i, v)| *v == i as f64));
    assert!(y.iter().enumerate().all(|(i, v)| *v == -(i as f64)));
    let corrupt = |text: &str, row: usize| {
        let needle = format!("\n{row},{}\n", -(row as i64));
        text.replacen(&needle, &format!("\n{row},oops\n"), 1)
    };
    for row in [100usize, 45_000] {
        let bad = corrupt(&text, row);
        let err = import("big.csv", &bad, &with_rate(1.0))
            .unwrap_err()
            .to_string();
        let want = format!("line {}, column 2 (y): expected a number", line_of_row[row]);
        assert!(err.contains(&want), "row {row}: {err}");
    }
    let both = corrupt(&corrupt(&text, 45_000), 100);
    let err = import("big.csv", &both, &with_rate(1.0))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains(&format!("line {},", line_of_row[100])),
        "{err}"
    );
}

#[test]
fn gzip_and_sniffing() {
    let text = "# fs: 256\nx,y\n1,2\n3,4\n";
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    enc.write_all(text.as_bytes()).unwrap();
    let gz = enc.finish().unwrap();
    let plain = import("a.csv", text, &ImportOptions::default()).unwrap();
    for name in ["a.csv.gz", "a.txt.gz", "a.bin"] {
        let r = import_bytes(Path::new(name), &gz, &ImportOptions::default()).unwrap();
        assert_eq!(r.recording.channels, plain.recording.channels, "{name}");
        assert!(r.format.contains("gzip"));
    }
    let r = import("noext", text, &ImportOptions::default()).unwrap();
    assert_eq!(r.recording.channels, plain.recording.channels);
    let err = import_bytes(
        Path::new("a.bin"),
        &[0u8, 1, 2, 3, 0, 0],
        &ImportOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(err, RecordingError::UnknownFormat { .. }), "{err}");
    let err = import_bytes(
        Path::new("a.csv.gz"),
        b"not gzip",
        &ImportOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(err, RecordingError::Gzip { .. }), "{err}");
}

#[test]
fn missing_file_is_an_io_error() {
    let err = read_path(
        Path::new("/nonexistent/dir/rec.csv"),
        &ImportOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(err, RecordingError::Io { .. }));
    assert!(
        err.to_string()
            .starts_with("/nonexistent/dir/rec.csv: cannot read"),
        "{err}"
    );
}

/// Row counts and first rows from the dataset README and `zcat | head`.
#[test]
fn real_nrel_rig_recordings_import() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/nrel-gfd");
    for (file, rows, first) in [
        (
            "h30hz0.csv.gz",
            88_832,
            [4.63671, 0.516978, -3.20594, 1.82241],
        ),
        ("b30hz0.csv.gz", 88_320, [f64::NAN; 4]),
    ] {
        let path = Path::new(dir).join(file);
        if !path.exists() {
            eprintln!(
                "note: {} absent, skipping the real-data test",
                path.display()
            );
            return;
        }
        let err = read_path(&path, &ImportOptions::default()).unwrap_err();
        assert!(
            matches!(err, RecordingError::MissingSampleRate { .. }),
            "{err}"
        );
        let r = read_path(&path, &with_rate(12_800.0)).unwrap();
        let names = channel_names(&r);
        assert_eq!(names, ["a1", "a2", "a3", "a4"]);
        assert_eq!(r.len_samples(), rows, "{file}");
        if !first[0].is_nan() {
            for (c, v) in r.channels.iter().zip(first) {
                assert_eq!(c.samples[0], v);
            }
        }
    }
}
