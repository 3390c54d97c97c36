//! The precedence of per-recording settings through the real binary: an
//! explicit flag wins over the sidecar, the sidecar over the built-in
//! default, and in a batch a flag wins over every file's sidecar.
//!
//! The recording is a sum of sines written here: the two mesh lines of the
//! seed bench (teeth 25/60, 45/60) at [`SPEED_RPM`], sampled at
//! [`RATE_HZ`] for [`DURATION_S`]. The checks are against these analytic
//! values: the imposed rate, the duration `samples / rate`, and the
//! measured stage-1 mesh line at `25 * rpm / 60` Hz, which moves by the
//! ratio of the rates when the wrong rate is applied.

use serde_json::Value;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Rate the recording was sampled at, Hz.
const RATE_HZ: f64 = 512.0;
/// A wrong rate a sidecar states, Hz (half: every line would move to half
/// its frequency).
const WRONG_RATE_HZ: f64 = 256.0;
/// Input speed of the recording, r/min (the bench's nominal speed, inside
/// the default speed search).
const SPEED_RPM: f64 = 35.0;
/// A wrong speed a sidecar states, r/min.
const WRONG_SPEED_RPM: f64 = 30.0;
/// Recording length, s: 0.125 Hz resolution, enough to separate the mesh
/// lines (14.58 and 10.94 Hz) from their half-rate images.
const DURATION_S: f64 = 8.0;
/// Teeth of the input pinion and of the stage-2 pinion, and the
/// intermediate gear (data/bench-gearbox.json).
const TEETH_1: f64 = 25.0;
const TEETH_2: f64 = 60.0;
const TEETH_3: f64 = 45.0;
/// Relative tolerance on the measured mesh line (dimensionless): the
/// speed refinement on a signal without sidebands moves it by well under
/// 1 %; the wrong rate would move it by 50 %.
const MESH_TOL_REL: f64 = 0.02;

fn bench_gearbox() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/bench-gearbox.json")
}

fn stage1_mesh_hz(rpm: f64) -> f64 {
    TEETH_1 * rpm / 60.0
}

/// Writes the three-channel recording (x, y, z without a header). With
/// `rate_line` the file states its rate in a preamble; without, the rate
/// must come from a flag or a sidecar.
fn write_recording(path: &Path, rate_line: bool) {
    let f_mesh1 = stage1_mesh_hz(SPEED_RPM);
    let f_mesh2 = TEETH_3 * (SPEED_RPM / 60.0) * TEETH_1 / TEETH_2;
    let n = (RATE_HZ * DURATION_S) as usize;
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    if rate_line {
        writeln!(f, "Sample rate: {RATE_HZ}").unwrap();
    }
    for i in 0..n {
        let t = i as f64 / RATE_HZ;
        let w1 = 2.0 * std::f64::consts::PI * f_mesh1 * t;
        let w2 = 2.0 * std::f64::consts::PI * f_mesh2 * t;
        let x = w1.sin() + 0.5 * w2.sin();
        let y = 0.7 * (w1 + 1.0).sin() + 0.4 * (w2 + 2.0).sin();
        let z = 0.3 * (w1 + 0.5).sin() + 0.2 * (w2 + 1.5).sin();
        writeln!(f, "{x:.6},{y:.6},{z:.6}").unwrap();
    }
    f.flush().unwrap();
}

fn write_sidecar(recording: &Path, json: &str) {
    let mut name = recording.as_os_str().to_owned();
    name.push(".gearfault.json");
    std::fs::write(PathBuf::from(name), json).unwrap();
}

/// Runs `gearfault diagnose ARGS --no-model --json -` in `dir`; returns the
/// JSON records (one for a single file, JSON Lines for a batch).
fn diagnose_json(dir: &Path, args: &[&str]) -> Vec<Value> {
    let out = Command::new(env!("CARGO_BIN_EXE_gearfault"))
        .current_dir(dir)
        .arg("diagnose")
        .args(args)
        .args(["--no-model", "--json", "-"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr);
    // 0 pass or 1 fault: a verdict was reached; 2 would be an error.
    assert!(
        matches!(out.status.code(), Some(0 | 1)),
        "status {:?}\n{stdout}\n{stderr}",
        out.status.code()
    );
    match serde_json::from_str::<Value>(&stdout) {
        Ok(v) => vec![v],
        Err(_) => stdout
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect(),
    }
}

fn f64_at(v: &Value, pointer: &str) -> f64 {
    v.pointer(pointer)
        .and_then(Value::as_f64)
        .unwrap_or_else(|| panic!("{pointer} not a number in {v}"))
}

/// The recording was read at `RATE_HZ` and its stage-1 mesh line is
/// where `SPEED_RPM` puts it.
fn assert_read_at_the_true_rate(r: &Value) {
    assert_eq!(f64_at(r, "/spectrum/recording/sample_rate_hz"), RATE_HZ);
    let samples = f64_at(r, "/spectrum/recording/samples");
    assert_eq!(
        f64_at(r, "/spectrum/recording/duration_s"),
        samples / RATE_HZ
    );
    let measured = f64_at(r, "/spectrum/stages/0/measured_mesh_hz");
    let expected = stage1_mesh_hz(SPEED_RPM);
    assert!(
        (measured - expected).abs() <= MESH_TOL_REL * expected,
        "stage-1 mesh line at {measured} Hz, expected {expected} Hz"
    );
}

#[test]
fn explicit_flags_win_over_a_wrong_sidecar() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_recording(&d.join("r.csv"), false);
    // Every setting wrong in the sidecar, the gearbox one missing.
    write_sidecar(
        &d.join("r.csv"),
        &format!(
            r#"{{"format_version": 1, "gearbox": "no-such-gearbox.json",
                "sample_rate_hz": {WRONG_RATE_HZ}, "input_speed_rpm": {WRONG_SPEED_RPM},
                "input_torque_n_m": 99, "channels": ["z"], "note": "wrong settings"}}"#
        ),
    );
    let gb = bench_gearbox();
    let (rate, rpm) = (RATE_HZ.to_string(), SPEED_RPM.to_string());
    let r = &diagnose_json(
        d,
        &[
            "r.csv",
            "--gearbox",
            gb.to_str().unwrap(),
            "--sample-rate",
            &rate,
            "--input-rpm",
            &rpm,
            "--input-torque",
            "0",
            "--channels",
            "x,y",
        ],
    )[0];
    assert_read_at_the_true_rate(r);
    assert_eq!(r["settings"]["sample_rate_hz"], RATE_HZ);
    assert_eq!(r["settings"]["gearbox"], gb.to_str().unwrap());
    assert_eq!(r["speed"]["source"], "given");
    assert_eq!(r["speed"]["given_rpm"], SPEED_RPM);
    // The expected mesh line is the reported speed's (to rounding: the
    // kinematics divide before they multiply).
    let (expected, at_speed) = (
        f64_at(r, "/spectrum/stages/0/expected_mesh_hz"),
        stage1_mesh_hz(f64_at(r, "/speed/input_speed_rpm")),
    );
    assert!(
        (expected - at_speed).abs() <= 1e-12 * at_speed,
        "{expected} vs {at_speed}"
    );
    assert_eq!(r["settings"]["input_torque_n_m"], 0.0);
    assert_eq!(
        r["spectrum"]["recording"]["channels"],
        serde_json::json!(["x", "y"])
    );
    // The sidecar was still read: its note is the label.
    assert_eq!(r["label"], "wrong settings");
}

#[test]
fn the_sidecar_is_used_where_no_flag_is_typed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("boxes")).unwrap();
    std::fs::copy(bench_gearbox(), d.join("boxes/bench.json")).unwrap();
    // No rate in the file: without the sidecar's the import would fail.
    write_recording(&d.join("r.csv"), false);
    write_sidecar(
        &d.join("r.csv"),
        &format!(
            r#"{{"format_version": 1, "gearbox": "boxes/bench.json",
                "sample_rate_hz": {RATE_HZ}, "input_speed_rpm": {SPEED_RPM},
                "input_torque_n_m": 1.5, "channels": ["y"]}}"#
        ),
    );
    let r = &diagnose_json(d, &["r.csv"])[0];
    assert_read_at_the_true_rate(r);
    assert_eq!(r["settings"]["sample_rate_hz"], RATE_HZ);
    assert!(r["settings"]["gearbox"]
        .as_str()
        .unwrap()
        .ends_with("boxes/bench.json"));
    assert_eq!(r["speed"]["source"], "given");
    assert_eq!(r["speed"]["given_rpm"], SPEED_RPM);
    assert_eq!(r["settings"]["input_torque_n_m"], 1.5);
    assert_eq!(
        r["spectrum"]["recording"]["channels"],
        serde_json::json!(["y"])
    );
}

#[test]
fn defaults_apply_when_neither_flag_nor_sidecar_gives_a_value() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The file states its own rate; the sidecar carries only a note.
    write_recording(&d.join("r.csv"), true);
    write_sidecar(&d.join("r.csv"), r#"{"format_version": 1, "note": "n"}"#);
    let gb = bench_gearbox();
    let r = &diagnose_json(d, &["r.csv", "--gearbox", gb.to_str().unwrap()])[0];
    assert_read_at_the_true_rate(r);
    // Rate from the file, speed estimated, the gearbox file's torque, all
    // channels.
    assert!(r["settings"]["sample_rate_hz"].is_null());
    assert_eq!(r["speed"]["source"], "estimated");
    assert!(r["speed"]["given_rpm"].is_null());
    assert!(r["settings"]["input_torque_n_m"].is_null());
    assert_eq!(
        r["spectrum"]["recording"]["channels"],
        serde_json::json!(["x", "y", "z"])
    );
}

#[test]
fn in_a_batch_a_flag_wins_over_every_sidecar() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("rec")).unwrap();
    // Two sidecars, both wrong and different; one also gives a speed (no
    // flag for it, so that one is used).
    for (name, json) in [
        (
            "a.csv",
            format!(r#"{{"format_version": 1, "sample_rate_hz": {WRONG_RATE_HZ}}}"#),
        ),
        (
            "b.csv",
            format!(
                r#"{{"format_version": 1, "sample_rate_hz": {}, "input_speed_rpm": {SPEED_RPM}}}"#,
                2.0 * RATE_HZ
            ),
        ),
    ] {
        write_recording(&d.join("rec").join(name), false);
        write_sidecar(&d.join("rec").join(name), &json);
    }
    let gb = bench_gearbox();
    let rate = RATE_HZ.to_string();
    let records = diagnose_json(
        d,
        &[
            "rec",
            "--gearbox",
            gb.to_str().unwrap(),
            "--sample-rate",
            &rate,
        ],
    );
    assert_eq!(records.len(), 2);
    for r in &records {
        assert_read_at_the_true_rate(r);
        assert_eq!(r["settings"]["sample_rate_hz"], RATE_HZ);
    }
    assert_eq!(records[0]["speed"]["source"], "estimated");
    assert_eq!(records[1]["speed"]["source"], "given");
    assert_eq!(records[1]["speed"]["given_rpm"], SPEED_RPM);
}

#[test]
fn help_states_the_rule_for_every_setting_flag() {
    let out = Command::new(env!("CARGO_BIN_EXE_gearfault"))
        .args(["diagnose", "--help"])
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    for (flag, key) in [
        ("--gearbox", "\"gearbox\""),
        ("--sample-rate", "\"sample_rate_hz\""),
        ("--input-rpm", "\"input_speed_rpm\""),
        ("--input-torque", "\"input_torque_n_m\""),
        ("--channels", "\"channels\""),
    ] {
        // The flag's help (one line in short help, or a block in long
        // help up to the next flag) says it applies to every recording and
        // wins over the sidecar's key.
        let start = help
            .find(&format!("{flag} <"))
            .unwrap_or_else(|| panic!("{flag} not in\n{help}"));
        let rest = &help[start + flag.len()..];
        let text = &rest[..rest.find("\n      --").unwrap_or(rest.len())];
        let text = text.split_whitespace().collect::<Vec<_>>().join(" ");
        assert!(
            text.contains("every recording")
                && (text.contains(&format!("wins over each sidecar's {key}"))
                    || text.contains(&format!("win over each sidecar's {key}"))),
            "{flag}: {text}"
        );
    }
}
