//! What gearfault writes: denoise, simulate and spectrum CSV outputs are
//! plain tables (one header row, numeric rows, no comment or units lines:
//! what `pandas.read_csv` reads with its defaults) with a time or frequency
//! column and the input's channel names and units in the header, and the
//! metadata in a JSON file beside them; WAV outputs are 32-bit float.

use gearfault::recording::{read_path, ImportOptions};
use std::path::Path;

use crate::common;
use common::{assert_exit, run_in};

/// Checks the plain-table layout and returns (header cells, rows).
fn plain_table(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows: Vec<Vec<f64>> = lines
        .enumerate()
        .map(|(i, l)| {
            assert!(!l.starts_with('#'), "line {}: {l}", i + 2);
            let cells: Vec<f64> = l
                .split(',')
                .map(|c| {
                    c.parse::<f64>()
                        .unwrap_or_else(|_| panic!("line {}: {l}", i + 2))
                })
                .collect();
            assert_eq!(cells.len(), header.len(), "line {}", i + 2);
            cells
        })
        .collect();
    assert!(text.ends_with('\n'));
    (header, rows)
}

fn meta(path: &Path) -> serde_json::Value {
    let mut p = path.as_os_str().to_os_string();
    p.push(".meta.json");
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn input(dir: &Path) {
    let mut s = String::from("# sample rate: 512 Hz\nx [g],y [mm/s]\n");
    for i in 0..1024 {
        let t = i as f64 / 512.0;
        s.push_str(&format!(
            "{},{}\n",
            (2.0 * std::f64::consts::PI * 40.0 * t).sin() + 0.01 * ((i * 7919) % 13) as f64,
            (i % 5) as f64
        ));
    }
    std::fs::write(dir.join("in.csv"), s).unwrap();
}

#[test]
fn denoise_csv_is_a_plain_table_with_names_units_and_a_sidecar() {
    let dir = tempfile::tempdir().unwrap();
    input(dir.path());
    let out = run_in(dir.path(), &["denoise", "in.csv", "-o", "out.csv"]);
    assert_exit(&out, 0, "denoise");
    let (header, rows) = plain_table(&dir.path().join("out.csv"));
    assert_eq!(header, ["time_s", "x [m/s^2]", "y [m/s]"]);
    assert_eq!(rows.len(), 1024);
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r[0], i as f64 / 512.0, "row {i}");
    }
    let m = meta(&dir.path().join("out.csv"));
    assert_eq!(m["schema"], "gearfault.output/1");
    assert_eq!(m["kind"], "recording");
    assert_eq!(m["sample_rate_hz"], 512.0);
    assert_eq!(m["rows"], 1024);
    assert_eq!(m["columns"][1]["name"], "x");
    assert_eq!(m["columns"][1]["unit"], "m/s^2");
    // gearfault reads it back: rate from the time column, names and units.
    let rec = read_path(&dir.path().join("out.csv"), &ImportOptions::default()).unwrap();
    assert!(
        (rec.sample_rate_hz - 512.0).abs() <= 1e-9,
        "{}",
        rec.sample_rate_hz
    );
    assert_eq!(rec.channels[0].name, "x");
    assert_eq!(rec.channels[0].unit.as_deref(), Some("m/s^2"));
    assert_eq!(rec.channels[1].unit.as_deref(), Some("m/s"));
    assert_eq!(
        rec.channels[0].samples,
        rows.iter().map(|r| r[1]).collect::<Vec<_>>()
    );
}

#[test]
fn spectrum_csv_keeps_a_frequency_column_and_units() {
    let dir = tempfile::tempdir().unwrap();
    input(dir.path());
    let out = run_in(dir.path(), &["spectrum", "in.csv", "-o", "s.csv"]);
    assert_exit(&out, 0, "spectrum");
    let (header, rows) = plain_table(&dir.path().join("s.csv"));
    assert_eq!(header, ["freq_hz", "x [m/s^2]", "y [m/s]"]);
    let m = meta(&dir.path().join("s.csv"));
    assert_eq!(m["kind"], "amplitude spectrum");
    let step = m["freq_step_hz"].as_f64().unwrap();
    assert_eq!(step, 0.5);
    assert_eq!(rows.len(), 513);
    assert_eq!(rows[80][0], 40.0);
    let out = run_in(
        dir.path(),
        &["spectrum", "in.csv", "--welch", "-o", "w.csv"],
    );
    assert_exit(&out, 0, "spectrum --welch");
    let (header, _) = plain_table(&dir.path().join("w.csv"));
    assert_eq!(header, ["freq_hz", "x [(m/s^2)^2/Hz]", "y [(m/s)^2/Hz]"]);
}

#[test]
fn wav_output_is_float32() {
    let dir = tempfile::tempdir().unwrap();
    input(dir.path());
    let out = run_in(dir.path(), &["denoise", "in.csv", "-o", "out.wav"]);
    assert_exit(&out, 0, "denoise wav");
    let spec = hound::WavReader::open(dir.path().join("out.wav"))
        .unwrap()
        .spec();
    assert_eq!(spec.sample_format, hound::SampleFormat::Float);
    assert_eq!(spec.bits_per_sample, 32);
    assert_eq!(spec.channels, 2);
}

#[test]
fn failed_output_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    input(dir.path());
    let out = run_in(dir.path(), &["denoise", "in.csv", "-o", "missing/out.csv"]);
    assert_exit(&out, 2, "unwritable");
    assert!(!dir.path().join("missing").exists());
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(leftovers, ["in.csv"]);
}
