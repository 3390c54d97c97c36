//! Whole spectrum-only diagnosis (library call) of a 50 s, 512 Hz triaxial
//! synthetic bench recording, speed given and estimated, and of the same
//! recording with a 1 % speed wobble (order tracking, the profile check and
//! the resampling included).
use criterion::{criterion_group, criterion_main, Criterion};
use gearfault::diagnose::synthetic::{synthetic_recording, SyntheticFault, SyntheticOptions};
use gearfault::diagnose::{diagnose_with, DiagnoseOptions};
use gearfault::gearbox::Gearbox;
use gearfault::recording::Recording;
use gearfault::spectrum::SpectrumPlanner;
use gearfault::tracking::{resample_channels, ProfileSource, SpeedProfile};

fn bench(c: &mut Criterion) {
    let gearbox = Gearbox::seed_bench();
    let rec = synthetic_recording(
        &gearbox,
        &SyntheticOptions {
            fault: Some(SyntheticFault {
                gear: 3,
                am_depth: 0.5,
                pm_rad: 0.5,
            }),
            ..Default::default()
        },
    )
    .unwrap();
    let mut planner = SpectrumPlanner::new();
    let given = DiagnoseOptions {
        input_speed_rpm: Some(35.0),
        ..Default::default()
    };
    c.bench_function("diagnose_512hz_50s_xyz_speed_given", |b| {
        b.iter(|| diagnose_with(&rec, &gearbox, &given, None, &mut planner).unwrap())
    });
    let estimated = DiagnoseOptions::default();
    c.bench_function("diagnose_512hz_50s_xyz_speed_estimated", |b| {
        b.iter(|| diagnose_with(&rec, &gearbox, &estimated, None, &mut planner).unwrap())
    });
    let wobbled = wobble(&rec);
    let check = diagnose_with(&wobbled, &gearbox, &given, None, &mut planner).unwrap();
    assert!(
        check.speed.profile.as_ref().is_some_and(|p| p.varies),
        "the wobbled recording must be order-tracked"
    );
    c.bench_function("diagnose_512hz_50s_xyz_wobble_1pct_speed_given", |b| {
        b.iter(|| diagnose_with(&wobbled, &gearbox, &given, None, &mut planner).unwrap())
    });
}

/// Relative amplitude and rate (Hz) of the benchmark's speed wobble.
const WOBBLE_REL: f64 = 0.01;
const WOBBLE_HZ: f64 = 0.2;

/// `rec` played at a speed `1 + WOBBLE_REL cos(2 pi WOBBLE_HZ t)` times its
/// own: sample `i` of the result is `rec` at time `tau(t_i)`,
/// `tau(t) = t + WOBBLE_REL sin(2 pi WOBBLE_HZ t) / (2 pi WOBBLE_HZ)`,
/// interpolated by the tracker's resampling (its "angle" is `tau^-1`, to
/// first order in `WOBBLE_REL`).
fn wobble(rec: &Recording) -> Recording {
    let fs = rec.sample_rate_hz;
    let n = rec.channels[0].samples.len();
    let w = std::f64::consts::TAU * WOBBLE_HZ;
    let angle_rev: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            t - WOBBLE_REL * (w * t).sin() / w
        })
        .collect();
    let profile = SpeedProfile {
        source: ProfileSource::Tachometer,
        varies: true,
        mean_rpm: 60.0,
        min_rpm: 60.0 * (1.0 - WOBBLE_REL),
        max_rpm: 60.0 * (1.0 + WOBBLE_REL),
        peak_to_peak_rel: 2.0 * WOBBLE_REL,
        harmonics_used: 0,
        time_s: vec![],
        speed_rpm: vec![],
        angle_rev,
        sample_rate_hz: fs,
    };
    let mut out = rec.clone();
    let resampled = resample_channels(
        &rec.channels
            .iter()
            .map(|c| c.samples.as_slice())
            .collect::<Vec<_>>(),
        &profile,
        "bench",
    )
    .unwrap();
    for (c, x) in out.channels.iter_mut().zip(resampled) {
        c.samples = x;
    }
    out
}

criterion_group!(benches, bench);
criterion_main!(benches);
