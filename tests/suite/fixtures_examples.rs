//! data/examples/: every example imports through its sidecar, the synthetic
//! ones are what data/examples/generate.sh produces, and the sidecar
//! format's errors are typed.

use gearfault::gearbox::Gearbox;
use gearfault::recording::sidecar::{read_sidecar, sidecar_path, Sidecar, SidecarError};
use gearfault::recording::{read_path, ImportOptions};
use std::path::{Path, PathBuf};

use crate::common;
use common::{gearfault, gunzip, output_ok, repo_path, simulate_commands};

fn examples() -> PathBuf {
    repo_path("data/examples")
}

#[test]
fn every_example_imports_through_its_sidecar() {
    for (name, channels, rate_hz) in [
        ("bench-healthy.csv.gz", 3, 512.0),
        ("bench-faulty.csv.gz", 3, 512.0),
        ("h30hz0.csv.gz", 4, 12905.0),
        ("b30hz0.csv.gz", 4, 12905.0),
    ] {
        let path = examples().join(name);
        let sidecar = read_sidecar(&path).unwrap().expect(name);
        let gearbox = Gearbox::from_path(sidecar.gearbox.as_ref().unwrap()).unwrap();
        assert!(!gearbox.stages.is_empty(), "{name}");
        let r = read_path(&path, &sidecar.import_options(&ImportOptions::default())).unwrap();
        assert_eq!(r.channels.len(), channels, "{name}");
        assert_eq!(r.sample_rate_hz, rate_hz, "{name}");
        assert!(sidecar.input_speed_rpm.is_some(), "{name}");
        // The real files carry no rate: without the sidecar they are refused.
        if channels == 4 {
            assert!(
                read_path(&path, &ImportOptions::default()).is_err(),
                "{name}"
            );
        }
    }
}

/// Evidence for the sidecar's rate hypothesis, checked on the file: at
/// 12905 Hz the strongest line of b30hz0's a1 is the 32-tooth input
/// pinion's mesh at 32 x 30 Hz = 960 Hz (within 1 %).
#[test]
fn real_faulty_file_mesh_line_at_the_sidecar_rate() {
    const REL_TOL: f64 = 0.01;
    let path = examples().join("b30hz0.csv.gz");
    let sidecar = read_sidecar(&path).unwrap().unwrap();
    let r = read_path(&path, &sidecar.import_options(&ImportOptions::default())).unwrap();
    let x = &r.channels[0].samples;
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let mut input: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(i, v)| {
            (v - mean) * (0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos())
        })
        .collect();
    let fft = realfft::RealFftPlanner::<f64>::new().plan_fft_forward(n);
    let mut spectrum = fft.make_output_vec();
    fft.process(&mut input, &mut spectrum).unwrap();
    let peak = (1..spectrum.len())
        .max_by(|&a, &b| spectrum[a].norm().total_cmp(&spectrum[b].norm()))
        .unwrap();
    let peak_hz = peak as f64 * r.sample_rate_hz / n as f64;
    let mesh_hz = 32.0 * sidecar.input_speed_rpm.unwrap() / 60.0;
    assert!(
        (peak_hz / mesh_hz - 1.0).abs() < REL_TOL,
        "{peak_hz} Hz vs {mesh_hz} Hz"
    );
}

/// The committed synthetic examples are what generate.sh's commands give.
#[test]
fn synthetic_examples_regenerate_byte_identically() {
    let dir = tempfile::tempdir().unwrap();
    let commands = simulate_commands("data/examples/generate.sh", dir.path());
    for (name, args) in &commands {
        output_ok(gearfault().args(args));
        assert!(
            gunzip(&dir.path().join(name)) == gunzip(&examples().join(name)),
            "{name:?} differs from the committed example"
        );
    }
    assert_eq!(commands.len(), 2);
}

#[test]
fn sidecar_path_appends_to_the_whole_file_name() {
    assert_eq!(
        sidecar_path(Path::new("d/a.wav")),
        Path::new("d/a.wav.gearfault.json")
    );
}

#[test]
fn missing_sidecar_is_none_and_relative_gearbox_resolves() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("r.csv");
    assert!(read_sidecar(&rec).unwrap().is_none());
    std::fs::write(
        sidecar_path(&rec),
        r#"{"format_version": 1, "gearbox": "g/box.json", "channels": ["y"]}"#,
    )
    .unwrap();
    let s = read_sidecar(&rec).unwrap().unwrap();
    assert_eq!(s.gearbox.unwrap(), dir.path().join("g/box.json"));
    assert_eq!(s.sample_rate_hz, None);
}

#[test]
fn flags_win_over_the_sidecar() {
    let s = Sidecar::from_json_str(
        r#"{"format_version": 1, "sample_rate_hz": 100, "channels": ["x"]}"#,
        Path::new("s.json"),
    )
    .unwrap();
    let none = s.import_options(&ImportOptions::default());
    assert_eq!(none.sample_rate_hz, Some(100.0));
    assert_eq!(none.channels, ["x"]);
    let flags = ImportOptions {
        sample_rate_hz: Some(200.0),
        channels: vec!["z".into()],
        wav_full_scale: Some(2.0),
        ..ImportOptions::default()
    };
    assert_eq!(s.import_options(&flags), flags);
}

#[test]
fn bad_sidecars_are_typed_errors_naming_the_file() {
    let p = Path::new("x.csv.gearfault.json");
    let cases: [(&str, &str); 6] = [
        (r#"{"format_version": 2}"#, "format_version"),
        (
            r#"{"format_version": 1, "sample_rate_hz": 0}"#,
            "sample_rate_hz",
        ),
        (
            r#"{"format_version": 1, "sample_rate_hz": -5}"#,
            "sample_rate_hz",
        ),
        (
            r#"{"format_version": 1, "input_speed_rpm": 0}"#,
            "input_speed_rpm",
        ),
        (r#"{"format_version": 1, "rate": 5}"#, "unknown field"),
        ("{\"format_version\": 1,\n \"gearbox\": }", "line 2"),
    ];
    for (text, needle) in cases {
        let e = Sidecar::from_json_str(text, p).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("x.csv.gearfault.json: "), "{msg}");
        assert!(msg.contains(needle), "{text}: {msg}");
        match (needle, &e) {
            ("unknown field" | "line 2", SidecarError::Json { .. }) => {}
            (_, SidecarError::Invalid { .. }) => {}
            _ => panic!("{text}: {e:?}"),
        }
    }
    // An unreadable sidecar (a directory in its place) is an I/O error.
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("r.csv");
    std::fs::create_dir(sidecar_path(&rec)).unwrap();
    assert!(matches!(read_sidecar(&rec), Err(SidecarError::Io { .. })));
}
