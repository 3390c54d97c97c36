//! `gearfault simulate -o`: the real binary in a temporary folder.

use gearfault::gearbox::Gearbox;
use gearfault::model::recording::{BenchRecordingOptions, RecordingPlan};
use gearfault::model::synthesis::{NoiseSpec, SynthesisOptions};
use gearfault::model::{GearModel, ModelParams, Speed, ToothFault};

use crate::common;
use common::{assert_exit, gearfault, output_ok};

/// What the binary writes equals the library's recording for the same
/// case, sample for sample (CSV round-trips f64 exactly), and `info` reads it.
#[test]
fn csv_output_equals_the_library_recording_and_info_reads_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let run = output_ok(
        gearfault()
            .args(["simulate", "--input-rpm", "40", "--fault-degree", "0.3"])
            .args([
                "--duration",
                "3",
                "--noise-rms",
                "0.004",
                "--seed",
                "9",
                "-o",
            ])
            .arg(&out),
    );
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        stdout.contains("1536 samples x 3 axes at 512 Hz"),
        "{stdout}"
    );

    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let m = GearModel::new(p, Speed::InputRpm(40.0), Some(ToothFault::new(3, 0.3))).unwrap();
    let o = BenchRecordingOptions {
        duration_s: 3.0,
        synthesis: SynthesisOptions {
            noise: NoiseSpec::Rms(0.004),
            seed: 9,
            ..SynthesisOptions::default()
        },
        ..BenchRecordingOptions::default()
    };
    let sensor = Gearbox::seed_bench().sensor.unwrap();
    let expected = RecordingPlan::new(&sensor, &o)
        .unwrap()
        .run(&m, "x")
        .unwrap()
        .recording;
    let back = gearfault::recording::read_path(&out, &Default::default()).unwrap();
    assert_eq!(back.sample_rate_hz, 512.0);
    assert_eq!(back.channels, expected.channels);

    let info = output_ok(gearfault().arg("info").arg(&out));
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(text.contains("samples:     1536"), "{text}");
    // The metadata is in the JSON file beside the plain table.
    let meta = std::fs::read_to_string(gearfault::output::meta_path(&out)).unwrap();
    let meta: serde_json::Value = serde_json::from_str(&meta).unwrap();
    assert_eq!(meta["sample_rate_hz"], 512.0);
    assert!(
        meta["metadata"]
            .as_array()
            .unwrap()
            .iter()
            .any(|kv| kv[0] == "fault_degree" && kv[1] == "0.3"),
        "{meta}"
    );
}

/// Same arguments, same bytes (CSV and WAV); another seed, other bytes.
#[test]
fn same_arguments_give_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    for ext in ["csv", "wav", "csv.gz"] {
        let mut files = Vec::new();
        for (i, seed) in ["1", "1", "2"].iter().enumerate() {
            let out = dir.path().join(format!("r{i}.{ext}"));
            output_ok(
                gearfault()
                    .args([
                        "simulate",
                        "--duration",
                        "2",
                        "--fault-degree",
                        "0.4",
                        "--seed",
                        seed,
                    ])
                    .arg("-o")
                    .arg(&out),
            );
            files.push(std::fs::read(&out).unwrap());
        }
        assert!(files[0] == files[1], "{ext}: two runs differ");
        assert!(files[0] != files[2], "{ext}: the seed changes nothing");
    }
    // WAV reads back as f32 of the same recording.
    let wav =
        gearfault::recording::read_path(&dir.path().join("r0.wav"), &Default::default()).unwrap();
    let csv =
        gearfault::recording::read_path(&dir.path().join("r0.csv"), &Default::default()).unwrap();
    assert_eq!(wav.sample_rate_hz, csv.sample_rate_hz);
    for (w, c) in wav.channels.iter().zip(&csv.channels) {
        assert_eq!(w.name, c.name);
        assert!(w
            .samples
            .iter()
            .zip(&c.samples)
            .all(|(a, b)| *a == (*b as f32) as f64));
    }
}

/// --states and -o together: both files, from one model.
#[test]
fn states_and_recording_together() {
    let dir = tempfile::tempdir().unwrap();
    let (s, r) = (dir.path().join("s.csv"), dir.path().join("r.csv"));
    output_ok(
        gearfault()
            .args(["simulate", "--duration", "1", "--states"])
            .arg(&s)
            .arg("-o")
            .arg(&r),
    );
    assert!(s.exists() && r.exists());
    let rec = gearfault::recording::read_path(&r, &Default::default()).unwrap();
    assert_eq!(rec.len_samples(), 512);
}

#[test]
fn bad_recording_flags_exit_2_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    // The bench gearbox without its sensor section.
    let mut no_sensor = Gearbox::seed_bench();
    no_sensor.sensor = None;
    let no_sensor_path = dir.path().join("no-sensor.json");
    std::fs::write(&no_sensor_path, serde_json::to_string(&no_sensor).unwrap()).unwrap();
    let no_sensor_path = no_sensor_path.display().to_string();
    for (args, needle) in [
        (vec!["--noise-rms=-1"], "noise"),
        (vec!["--rate", "0"], "rate"),
        (vec!["--duration", "0"], "duration"),
        (vec!["--force-rate-factor", "0"], "internal_rate_factor"),
        (vec!["--rtol=-1"], "rtol"),
        (vec!["--gearbox", no_sensor_path.as_str()], "sensor"),
        (vec!["--fault-degree", "1"], "fault_degree"),
    ] {
        let run = gearfault()
            .args(["simulate", "-o"])
            .arg(&out)
            .args(&args)
            .output()
            .unwrap();
        assert_exit(&run, 2, &format!("{args:?}"));
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(run.stdout.is_empty(), "{args:?}");
        assert!(!out.exists(), "{args:?}");
    }
    let run = gearfault()
        .args(["simulate", "--duration", "1", "-o"])
        .arg(dir.path().join("r.xyz"))
        .output()
        .unwrap();
    assert_exit(&run, 2, "");
    assert!(String::from_utf8_lossy(&run.stderr).contains("extension"));
}
