//! Tachometer channel: pulse edges with noise to angle and speed; errors.

use crate::tracking_support;

use gearfault::recording::{Channel, Recording};
use gearfault::tracking::{split_tacho, tacho_profile, ProfileSource, TachoChannel, TrackingError};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::PI;
use tracking_support::{AngleLaw, FS_HZ};

/// Pulse height, V; noise rms on the tacho, V (the hysteresis gap is 20 %
/// of the range: 1 V, over 6 noise rms).
const PULSE_V: f64 = 5.0;
const NOISE_V: f64 = 0.15;
/// Mark width, revolutions; rise time of an edge, revolutions.
const MARK_REV: f64 = 0.05;
const RISE_REV: f64 = 0.004;
/// Per-revolution speed accuracy asked: 0.05 % rms (the edge instants are
/// interpolated to a small fraction of a sample).
const SPEED_REL_RMS_TOL: f64 = 5e-4;

fn tacho_signal(law: &AngleLaw, ppr: u32, duration_s: f64, seed: u64) -> Vec<f64> {
    let n = (duration_s * FS_HZ) as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, NOISE_V).unwrap();
    (0..n)
        .map(|k| {
            // Position within the mark period, revolutions of the mark;
            // marks start 0.3 of a period after angle zero.
            let u = ((law.angle_rev(k as f64 / FS_HZ) * ppr as f64 + 0.7).fract()) / ppr as f64;
            let edge = |x: f64| {
                if x <= 0.0 {
                    0.0
                } else if x >= RISE_REV {
                    1.0
                } else {
                    0.5 * (1.0 - (PI * x / RISE_REV).cos())
                }
            };
            PULSE_V * (edge(u) - edge(u - MARK_REV)) + noise.sample(&mut rng)
        })
        .collect()
}

#[test]
fn noisy_pulses_on_a_ramp_give_the_speed_and_angle() {
    let law = AngleLaw::Ramp {
        from_rpm: 30.0,
        to_rpm: 40.0,
        duration_s: 50.0,
    };
    for ppr in [1u32, 4] {
        let x = tacho_signal(&law, ppr, 50.0, 7 + ppr as u64);
        let p = tacho_profile(&x, FS_HZ, ppr, "ramp.csv", "tach").unwrap();
        assert_eq!(p.source, ProfileSource::Tachometer);
        assert!(p.varies);
        let rms = (p
            .time_s
            .iter()
            .zip(&p.speed_rpm)
            .map(|(&t, &v)| ((v - law.speed_rpm(t)) / law.speed_rpm(t)).powi(2))
            .sum::<f64>()
            / p.time_s.len() as f64)
            .sqrt();
        // Angle against the law, up to the constant of the first mark.
        let off = p.angle_rev[0] - law.angle_rev(0.0);
        let worst = p
            .angle_rev
            .iter()
            .enumerate()
            .map(|(k, a)| (a - off - law.angle_rev(k as f64 / FS_HZ)).abs())
            .fold(0.0, f64::max);
        eprintln!("ppr {ppr}: speed rel rms {rms:.2e}, angle max err {worst:.2e} rev");
        assert!(rms < SPEED_REL_RMS_TOL, "ppr {ppr}: {rms}");
        // Worst at the ends, where the angle goes on at the nearest
        // interval's speed: before the first and after the last mark (up to
        // one revolution, 1.7 s at 35 r/min) the ramp's 0.2 r/min/s adds
        // a t^2 / 2 = 0.0033 rev/s^2 * 1.7^2 / 2 = 4.8e-3 rev.
        assert!(worst < 6e-3, "ppr {ppr}: {worst}");
    }
}

#[test]
fn constant_speed_tacho_does_not_vary() {
    let law = AngleLaw::Constant { rpm: 35.0 };
    let x = tacho_signal(&law, 2, 50.0, 3);
    let p = tacho_profile(&x, FS_HZ, 2, "c.csv", "tach").unwrap();
    assert!(!p.varies, "pp {}", p.peak_to_peak_rel);
    assert!((p.mean_rpm - 35.0).abs() < 0.01, "{}", p.mean_rpm);
}

fn recording_with(tacho: Vec<f64>) -> Recording {
    let n = tacho.len();
    let ch = |name: &str, samples: Vec<f64>| Channel {
        name: name.into(),
        unit: None,
        samples,
    };
    Recording {
        sample_rate_hz: FS_HZ,
        channels: vec![
            ch("x", (0..n).map(|k| (k as f64 * 0.3).sin()).collect()),
            ch("tach", tacho),
        ],
        source: "bench-run.csv".into(),
        metadata: vec![],
    }
}

#[test]
fn split_removes_the_tacho_channel() {
    let law = AngleLaw::Constant { rpm: 35.0 };
    let rec = recording_with(tacho_signal(&law, 1, 20.0, 5));
    let t = TachoChannel {
        channel: "tach".into(),
        pulses_per_rev: 1,
    };
    let (rest, p) = split_tacho(&rec, &t).unwrap();
    assert_eq!(rest.channels.len(), 1);
    assert_eq!(rest.channels[0].name, "x");
    assert!((p.mean_rpm - 35.0).abs() < 0.02);
    // By index as well.
    let t = TachoChannel {
        channel: "1".into(),
        pulses_per_rev: 1,
    };
    assert_eq!(split_tacho(&rec, &t).unwrap().0.channels[0].name, "x");
}

#[test]
fn errors_name_the_file_the_channel_and_what_was_expected() {
    let law = AngleLaw::Constant { rpm: 35.0 };
    let rec = recording_with(tacho_signal(&law, 1, 20.0, 5));
    let missing = TachoChannel {
        channel: "rpm".into(),
        pulses_per_rev: 1,
    };
    let e = split_tacho(&rec, &missing).unwrap_err();
    assert!(matches!(e, TrackingError::TachoChannelMissing { .. }));
    let msg = e.to_string();
    assert!(
        msg.contains("bench-run.csv") && msg.contains("'rpm'") && msg.contains("1 'tach'"),
        "{msg}"
    );

    // A flat channel has no pulses.
    let e = tacho_profile(&vec![0.25; 4096], FS_HZ, 1, "flat.csv", "tach").unwrap_err();
    assert!(matches!(e, TrackingError::NoPulses { .. }), "{e}");
    assert!(e.to_string().contains("flat.csv") && e.to_string().contains("no pulses"));

    // 20 s at 35 r/min is 11.7 revolutions: at 1 pulse/rev enough, but a
    // 2 s record holds one edge.
    let short = tacho_signal(&law, 1, 2.0, 6);
    let e = tacho_profile(&short, FS_HZ, 1, "short.csv", "tach").unwrap_err();
    match &e {
        TrackingError::TooFewPulses { found, needed, .. } => {
            assert!(*found < *needed, "{e}");
            assert_eq!(*needed, 3);
        }
        other => panic!("expected too few pulses, got {other}"),
    }
    assert!(
        e.to_string().contains("short.csv") && e.to_string().contains("need at least 3"),
        "{e}"
    );

    let e = tacho_profile(&short, FS_HZ, 0, "short.csv", "tach").unwrap_err();
    assert!(matches!(e, TrackingError::InvalidPulsesPerRev(0)));
    let mut bad = short.clone();
    bad[17] = f64::NAN;
    let e = tacho_profile(&bad, FS_HZ, 1, "nan.csv", "tach").unwrap_err();
    assert!(e.to_string().contains("sample 17"), "{e}");
}
