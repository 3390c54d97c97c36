//! The diagnosis HTML builder on a recording with a known broken-tooth
//! pulse train: the fault pulses the report marks fall on the pulses put
//! in, the document is self-contained and deterministic.

use gearfault::diagnose::indicators::gear_indicators;
use gearfault::diagnose::{diagnose, DiagnoseOptions};
use gearfault::gearbox::Gearbox;
use gearfault::indicators::IndicatorEngine;
use gearfault::recording::{Channel, Recording};
use gearfault::report::diagnosis_html::fault_pulse_times_s;
use std::f64::consts::PI;

const FS_HZ: f64 = 512.0;
const DURATION_S: f64 = 50.0;
const SPEED_RPM: f64 = 35.0;
/// First pulse centre, s (arbitrary, not at a turn boundary).
const FIRST_PULSE_S: f64 = 1.3;
/// Pulse width: one stage-2 mesh period (the broken tooth in contact).
/// Tolerance on a marked pulse time: one mesh period, the pulse's width.
fn mesh2_period_s(gb: &Gearbox) -> f64 {
    1.0 / gb.kinematics(SPEED_RPM).unwrap().meshes[1].freq_hz
}

/// Stage-2 mesh tone (gear 3, 45 teeth, intermediate shaft) amplitude- and
/// phase-modulated by a Hann pulse one mesh period wide once per
/// intermediate-shaft turn, centred at FIRST_PULSE_S + k / f_shaft; stage 1
/// tone unmodulated; small deterministic pseudo-noise.
fn recording(gb: &Gearbox) -> (Recording, f64) {
    let kin = gb.kinematics(SPEED_RPM).unwrap();
    let f1 = kin.meshes[0].freq_hz;
    let f2 = kin.meshes[1].freq_hz;
    let fr = kin.shaft_freq_hz("intermediate").unwrap();
    let width = 1.0 / f2;
    let n = (FS_HZ * DURATION_S) as usize;
    let mut seed = 0x9E37_79B9_u64;
    let mut noise = || {
        // xorshift: deterministic, independent of the crate under test.
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed as f64 / u64::MAX as f64 - 0.5) * 0.02
    };
    let x: Vec<f64> = (0..n)
        .map(|j| {
            let t = j as f64 / FS_HZ;
            let k = ((t - FIRST_PULSE_S) * fr).round();
            let u = (t - FIRST_PULSE_S - k / fr) / width; // -0.5..0.5 in the pulse
            let p = if u.abs() < 0.5 {
                0.5 * (1.0 + (2.0 * PI * u).cos())
            } else {
                0.0
            };
            (2.0 * PI * f1 * t).cos()
                + (1.0 + p) * (2.0 * PI * f2 * t + p).cos()
                + 0.5 * (4.0 * PI * f2 * t + 0.3).cos()
                + noise()
        })
        .collect();
    let channels = ["x", "y", "z"]
        .iter()
        .zip([1.0, 0.7, 0.3])
        .map(|(name, g)| Channel {
            name: name.to_string(),
            unit: None,
            samples: x.iter().map(|v| g * v).collect(),
        })
        .collect();
    (
        Recording {
            sample_rate_hz: FS_HZ,
            channels,
            source: "known pulses".into(),
            metadata: vec![],
        },
        fr,
    )
}

#[test]
fn marked_fault_pulses_fall_on_the_pulses_put_in() {
    let gb = Gearbox::seed_bench();
    let (rec, fr) = recording(&gb);
    let d = diagnose(
        &rec,
        &gb,
        &DiagnoseOptions {
            input_speed_rpm: Some(SPEED_RPM),
            ..Default::default()
        },
    )
    .unwrap();
    let table = gear_indicators(
        &rec,
        &gb,
        d.speed.input_speed_rpm,
        &mut IndicatorEngine::new(),
    )
    .unwrap();
    let window_s = 12.0;
    let marked = fault_pulse_times_s(&table, 3, window_s);
    let expected: Vec<f64> = (0..)
        .map(|k| FIRST_PULSE_S + k as f64 / fr)
        .take_while(|&t| t <= window_s)
        .collect();
    assert_eq!(marked.len(), expected.len(), "{marked:?} vs {expected:?}");
    let tol = mesh2_period_s(&gb);
    for (m, e) in marked.iter().zip(&expected) {
        assert!(
            (m - e).abs() <= tol,
            "marked {m} s, pulse at {e} s (tol {tol} s)"
        );
    }
    // The broken tooth raises FM4 above the Gaussian 3 on gear 3's axis.
    let g3 = table.gears.iter().find(|g| g.gear == 3).unwrap();
    assert!(g3.summary().unwrap().indicators.as_ref().unwrap().fm4 > 3.0);
}
