//! Order tracking inside the diagnosis: constant-speed recordings are not
//! resampled (bit-identical diagnosis), a +-15 % ramp's mean speed is found
//! within 1 %, a tachometer channel is used and removed.

use crate::tracking_support;

use gearfault::diagnose::{diagnose, DiagnoseError, DiagnoseOptions, SpeedTracking};
use gearfault::gearbox::Gearbox;
use gearfault::recording::{read_path, Channel, ImportOptions, Recording};
use gearfault::tracking::{ProfileSource, TachoChannel, TrackingError};
use tracking_support::{AngleLaw, Synth};

fn recording(channels: Vec<Vec<f64>>, fs: f64, name: &str) -> Recording {
    Recording {
        sample_rate_hz: fs,
        channels: channels
            .into_iter()
            .enumerate()
            .map(|(i, samples)| Channel {
                name: ["x", "y", "z", "tach"][i].into(),
                unit: None,
                samples,
            })
            .collect(),
        source: name.into(),
        metadata: vec![],
    }
}

/// The diagnosis as JSON without the profile (the only field tracking adds).
fn without_profile(d: &gearfault::diagnose::Diagnosis) -> serde_json::Value {
    let mut v = serde_json::to_value(d).unwrap();
    v["speed"].as_object_mut().unwrap().remove("profile");
    v
}

#[test]
fn constant_speed_recordings_are_not_resampled_and_diagnose_bit_identically() {
    let gb = Gearbox::seed_bench();
    for file in [
        "data/examples/bench-healthy.csv.gz",
        "data/examples/bench-faulty.csv.gz",
    ] {
        let rec = read_path(std::path::Path::new(file), &ImportOptions::default()).unwrap();
        for given in [None, Some(35.0)] {
            let on = DiagnoseOptions {
                input_speed_rpm: given,
                ..Default::default()
            };
            let off = DiagnoseOptions {
                speed_tracking: SpeedTracking::Off,
                ..on.clone()
            };
            let a = diagnose(&rec, &gb, &on).unwrap();
            let b = diagnose(&rec, &gb, &off).unwrap();
            let p = a
                .speed
                .profile
                .as_ref()
                .expect("the bench's mesh lines are strong");
            assert!(!p.varies, "{file}: pp {}", p.peak_to_peak_rel);
            assert_eq!(
                p.source,
                if given.is_some() {
                    ProfileSource::Given
                } else {
                    ProfileSource::Estimated
                }
            );
            assert!(b.speed.profile.is_none());
            assert_eq!(without_profile(&a), without_profile(&b), "{file} {given:?}");
        }
    }
}

#[test]
fn ramps_of_15_percent_give_the_mean_speed_within_1_percent_in_23_of_24() {
    let gb = Gearbox::seed_bench();
    let mut good = 0;
    let mut worst = 0.0f64;
    for case in 0..24u64 {
        let mean = 30.0 + 10.0 * (case % 8) as f64 / 7.0;
        let up = case % 2 == 0;
        let (from, to) = if up {
            (0.85 * mean, 1.15 * mean)
        } else {
            (1.15 * mean, 0.85 * mean)
        };
        let law = AngleLaw::Ramp {
            from_rpm: from,
            to_rpm: to,
            duration_s: 50.0,
        };
        let mut s = Synth::new(law, 100 + case);
        // SNR from about 6 dB down to -4 dB on the stage-1 fundamental.
        s.noise_rms = [0.35, 0.7, 1.1][(case / 8) as usize];
        let rec = recording(s.channels(), s.fs_hz, "ramp");
        let d = diagnose(&rec, &gb, &DiagnoseOptions::default()).unwrap();
        let n = s.samples();
        let t_end = (n - 1) as f64 / s.fs_hz;
        let true_mean = law.angle_rev(t_end) / t_end * 60.0;
        let err = (d.speed.input_speed_rpm - true_mean).abs() / true_mean;
        worst = worst.max(err);
        let p = d.speed.profile.as_ref().unwrap();
        eprintln!(
            "case {case}: mean {true_mean:.3} got {:.3} (profile {:.3}, varies {})",
            d.speed.input_speed_rpm, p.mean_rpm, p.varies
        );
        good += (err < 0.01 && p.varies) as usize;
    }
    eprintln!("{good} of 24 within 1 %, worst {worst:.2e}");
    assert!(good >= 23, "{good} of 24");
}

#[test]
fn tachometer_channel_gives_the_profile_and_is_left_out() {
    let law = AngleLaw::Ramp {
        from_rpm: 32.0,
        to_rpm: 38.0,
        duration_s: 50.0,
    };
    let s = Synth::new(law, 9);
    let mut ch = s.channels();
    let tach: Vec<f64> = (0..s.samples())
        .map(|k| {
            if (law.angle_rev(k as f64 / s.fs_hz) + 0.5).fract() < 0.05 {
                5.0
            } else {
                0.0
            }
        })
        .collect();
    ch.push(tach);
    let rec = recording(ch, s.fs_hz, "with-tach.csv");
    let opts = DiagnoseOptions {
        tacho: Some(TachoChannel {
            channel: "tach".into(),
            pulses_per_rev: 1,
        }),
        ..Default::default()
    };
    let d = diagnose(&rec, &Gearbox::seed_bench(), &opts).unwrap();
    assert_eq!(d.recording.channels, vec!["x", "y", "z"]);
    let p = d.speed.profile.as_ref().unwrap();
    assert_eq!(p.source, ProfileSource::Tachometer);
    assert!(p.varies);
    assert!(
        (d.speed.input_speed_rpm - 35.0).abs() / 35.0 < 0.005,
        "{}",
        d.speed.input_speed_rpm
    );

    let missing = DiagnoseOptions {
        tacho: Some(TachoChannel {
            channel: "rpm".into(),
            pulses_per_rev: 1,
        }),
        ..Default::default()
    };
    let e = diagnose(&rec, &Gearbox::seed_bench(), &missing).unwrap_err();
    assert!(
        matches!(
            e,
            DiagnoseError::Tracking(TrackingError::TachoChannelMissing { .. })
        ),
        "{e}"
    );
    assert!(e.to_string().contains("with-tach.csv"), "{e}");
}
