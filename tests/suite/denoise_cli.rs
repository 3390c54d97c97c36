//! `gearfault denoise` run as a real binary in a temporary folder.

use crate::common;
use common::{assert_exit, channel_names, run_in};

#[test]
fn unknown_wavelet_is_a_usage_error_listing_valid_names() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_in(
        dir.path(),
        &["denoise", "in.csv", "-o", "out.csv", "--wavelet", "db99"],
    );
    assert_exit(&out, 2, "");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("unknown wavelet 'db99'") && stderr.contains("coif5"),
        "{stderr}"
    );
    assert!(out.stdout.is_empty());
    assert!(!dir.path().join("out.csv").exists());
}

#[test]
fn bad_flag_values_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    for args in [
        &["denoise", "in.csv", "-o", "o.csv", "--level", "deep"][..],
        &["denoise", "in.csv", "-o", "o.csv", "--threshold", "magic"][..],
        &["denoise", "in.csv", "-o", "o.csv", "--extension", "wrap"][..],
        &["denoise", "in.csv", "-o", "o.csv", "--sample-rate", "0"][..],
        &["denoise", "in.csv"][..],
    ] {
        let out = run_in(dir.path(), args);
        assert_exit(&out, 2, &format!("{args:?}"));
        assert!(!out.stderr.is_empty(), "{args:?}");
    }
}

/// Writes a headerless-time CSV of two channels.
fn write_input(path: &std::path::Path, n: usize) {
    let mut text = String::from("x,y\n");
    for i in 0..n {
        let t = i as f64 / 512.0;
        let noise = ((i * 7919) % 101) as f64 / 101.0 - 0.5;
        text.push_str(&format!(
            "{},{}\n",
            (2.0 * std::f64::consts::PI * 14.58 * t).sin() + 0.3 * noise,
            0.5 * noise
        ));
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn denoises_a_csv_recording_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    write_input(&dir.path().join("in.csv"), 4096);
    for output in ["out.csv", "out.wav"] {
        let out = run_in(
            dir.path(),
            &["denoise", "in.csv", "-o", output, "--sample-rate", "512"],
        );
        assert_exit(&out, 0, output);
        assert!(
            String::from_utf8_lossy(&out.stdout).contains("denoised 2 channel(s) x 4096 samples")
        );
        let opts = gearfault::recording::ImportOptions {
            sample_rate_hz: Some(512.0),
            ..Default::default()
        };
        let input = gearfault::recording::read_path(&dir.path().join("in.csv"), &opts).unwrap();
        let rec = gearfault::recording::read_path(&dir.path().join(output), &opts).unwrap();
        assert_eq!(rec.sample_rate_hz, 512.0);
        assert_eq!(rec.channels.len(), 2);
        assert_eq!(rec.len_samples(), 4096);
        if output.ends_with(".csv") {
            let names = channel_names(&rec);
            assert_eq!(names, ["x", "y"]);
            let want = gearfault::denoise::denoise(&input.channels[0].samples, &Default::default())
                .unwrap();
            let err = rec.channels[0]
                .samples
                .iter()
                .zip(&want)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            // CSV text round trip: bounded by the printed precision (at least
            // 7 significant digits of signals of amplitude ~1.3).
            assert!(err < 1e-6, "{err}");
        }
    }
    // Level too high for the record: exit 2 naming the maximum, no output.
    write_input(&dir.path().join("short.csv"), 100);
    let out = run_in(
        dir.path(),
        &[
            "denoise",
            "short.csv",
            "-o",
            "s.csv",
            "--sample-rate",
            "512",
        ],
    );
    assert_exit(&out, 2, "");
    assert!(String::from_utf8_lossy(&out.stderr).contains("maximum is 2"));
    assert!(!dir.path().join("s.csv").exists());
}
