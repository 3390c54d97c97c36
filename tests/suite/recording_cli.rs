//! `gearfault info` end to end: the real binary in a temporary folder,
//! checking stdout, stderr and the exit code for good and bad files.

use std::path::Path;

use crate::common;
use common::{assert_exit, run_in, text};

#[test]
fn info_prints_what_was_read() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("rec.csv"),
        "# Sample rate: 4 Hz\ntime,x [g],y [g]\n0,1,-1\n0.25,3,1\n0.5,1,-1\n0.75,3,1\n",
    )
    .unwrap();
    let out = run_in(dir.path(), &["info", "rec.csv"]);
    let stdout = text(&out.stdout);
    assert_exit(&out, 0, "");
    assert!(out.stderr.is_empty());
    assert!(stdout.contains("path:        rec.csv"), "{stdout}");
    assert!(
        stdout.contains("sample rate: 4 Hz (from time column)"),
        "{stdout}"
    );
    assert!(stdout.contains("samples:     4"), "{stdout}");
    assert!(stdout.contains("duration:    1.000000 s"), "{stdout}");
    // x: 1,3,1,3 g -> in m/s^2 (x 9.80665): min 1 g, max 3 g, mean 2 g,
    // rms sqrt(5) g, printed to 7 significant digits.
    let x = stdout.lines().find(|l| l.starts_with("x ")).unwrap();
    let cols: Vec<&str> = x.split_whitespace().collect();
    assert_eq!(cols[1], "m/s^2");
    let nums: Vec<f64> = cols[2..].iter().map(|c| c.parse().unwrap()).collect();
    let g = gearfault::recording::units::STANDARD_GRAVITY_M_PER_S2;
    for (got, want_g) in nums.iter().zip([1.0, 3.0, 2.0, 5f64.sqrt()]) {
        assert!((got - want_g * g).abs() <= 1e-6 * want_g * g, "{x}");
    }
    assert!(
        stdout.contains("unit conversion: x: g -> m/s^2 (x 9.80665)"),
        "{stdout}"
    );
}

#[test]
fn info_json_is_one_object_on_stdout() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("r.txt"), "1 2 3\n-1 -2 -3\n").unwrap();
    let out = run_in(
        dir.path(),
        &[
            "info",
            "r.txt",
            "--sample-rate",
            "512",
            "--channels",
            "z,0",
            "--json",
        ],
    );
    assert_exit(&out, 0, "");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["schema"], "gearfault.info/1");
    assert_eq!(v["sample_rate_hz"], 512.0);
    assert_eq!(v["sample_rate_source"], "flag");
    assert_eq!(v["samples"], 2);
    assert_eq!(v["channels"][0]["name"], "z");
    assert_eq!(v["channels"][0]["min"], -3.0);
    assert_eq!(v["channels"][1]["name"], "x");
    assert_eq!(v["channels"][1]["rms"], 1.0);
}

#[test]
fn info_reads_wav_with_scale() {
    let dir = tempfile::tempdir().unwrap();
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 1000,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(dir.path().join("a.wav"), spec).unwrap();
    for s in [16384i16, -16384] {
        w.write_sample(s).unwrap();
    }
    w.finalize().unwrap();
    let out = run_in(dir.path(), &["info", "a.wav", "--scale", "10", "--json"]);
    assert_exit(&out, 0, "");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["sample_rate_source"], "wav_header");
    assert_eq!(v["channels"][0]["max"], 5.0);
    assert_eq!(v["channels"][0]["min"], -5.0);
}

#[test]
fn bad_files_exit_2_with_located_message_on_stderr() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("ragged.csv"), "fs: 10\nx,y\n1,2\n3\n").unwrap();
    std::fs::write(dir.path().join("norate.csv"), "x,y\n1,2\n").unwrap();
    std::fs::write(dir.path().join("empty.wav"), "").unwrap();
    for (args, fragment) in [
        (
            vec!["info", "ragged.csv"],
            "ragged.csv: line 4: expected 2 fields",
        ),
        (
            vec!["info", "norate.csv"],
            "norate.csv: the sample rate is unknown",
        ),
        (
            vec!["info", "norate.csv", "--sample-rate", "0"],
            "invalid sample rate 0 Hz from --sample-rate",
        ),
        (
            vec!["info", "norate.csv", "--sample-rate", "-2"],
            "invalid sample rate -2 Hz",
        ),
        (
            vec![
                "info",
                "norate.csv",
                "--sample-rate",
                "9",
                "--channels",
                "w",
            ],
            "no channel \"w\"",
        ),
        (vec!["info", "missing.csv"], "missing.csv: cannot read"),
        (vec!["info", "empty.wav"], "empty.wav: the file is empty"),
    ] {
        let out = run_in(dir.path(), &args);
        let stderr = text(&out.stderr);
        assert_exit(&out, 2, &format!("{args:?}"));
        assert!(out.stdout.is_empty(), "{args:?}: nothing on stdout");
        assert!(stderr.starts_with("gearfault: error: "), "{stderr}");
        assert!(stderr.contains(fragment), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

#[test]
fn info_reads_the_real_rig_recordings() {
    let dir = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/nrel-gfd"
    ));
    for (file, rows) in [("h30hz0.csv.gz", 88_832), ("b30hz0.csv.gz", 88_320)] {
        let path = dir.join(file);
        if !path.exists() {
            eprintln!("note: {} absent, skipping", path.display());
            return;
        }
        let p = path.to_str().unwrap();
        let out = run_in(Path::new("."), &["info", p]);
        assert_exit(&out, 2, "");
        assert!(text(&out.stderr).contains("--sample-rate"));
        let out = run_in(
            Path::new("."),
            &["info", p, "--sample-rate", "12800", "--json"],
        );
        assert_exit(&out, 0, "");
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["samples"], rows);
        let names: Vec<&str> = v["channels"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["name"].as_str().unwrap())
            .collect();
        assert_eq!(names, ["a1", "a2", "a3", "a4"]);
        // README: "standard deviation 3-6", zero-mean sensor output.
        for c in v["channels"].as_array().unwrap() {
            let rms = c["rms"].as_f64().unwrap();
            assert!((2.5..7.0).contains(&rms), "{file}: rms {rms}");
        }
    }
}
