//! What a saved baseline adds to the spectrum-only diagnosis (issue 10:
//! at most 10 ms): the window features of the recording and the
//! comparison, and reading the saved baseline, beside the spectrum path
//! itself. 50 s, 512 Hz, triaxial synthetic bench recording, speed given;
//! the baseline is four healthy recordings of the same kind (other seeds).
use criterion::{criterion_group, criterion_main, Criterion};
use gearfault::baseline::{feature_axes, features_of_diagnosed, Baseline, BaselineBuilder};
use gearfault::diagnose::synthetic::{synthetic_recording, SyntheticFault, SyntheticOptions};
use gearfault::diagnose::{diagnose_with, DiagnoseOptions};
use gearfault::gearbox::Gearbox;
use gearfault::spectrum::SpectrumPlanner;

/// Healthy recordings in the benchmark's baseline.
const BASELINE_RECORDINGS: u64 = 4;

fn bench(c: &mut Criterion) {
    let gearbox = Gearbox::seed_bench();
    let given = DiagnoseOptions {
        input_speed_rpm: Some(35.0),
        ..Default::default()
    };
    let mut builder = BaselineBuilder::new();
    for seed in 0..BASELINE_RECORDINGS {
        let healthy = synthetic_recording(
            &gearbox,
            &SyntheticOptions {
                seed: 100 + seed,
                ..Default::default()
            },
        )
        .unwrap();
        builder.add(&healthy, &gearbox, &given).unwrap();
    }
    let json = serde_json::to_string(&builder.finish(&gearbox).unwrap()).unwrap();
    let baseline = Baseline::from_json_str(&json, "bench.baseline.json").unwrap();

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
    let diagnosis = diagnose_with(&rec, &gearbox, &given, None, &mut planner).unwrap();

    c.bench_function("spectrum_path_512hz_50s_xyz", |b| {
        b.iter(|| diagnose_with(&rec, &gearbox, &given, None, &mut planner).unwrap())
    });
    c.bench_function("baseline_added_features_and_compare", |b| {
        b.iter(|| {
            let f = features_of_diagnosed(&rec, &diagnosis, &gearbox, None).unwrap();
            baseline
                .compare(
                    &f,
                    &feature_axes(&f.keys),
                    &gearbox,
                    given.false_alarm_rate,
                    &rec.source,
                    Some(&diagnosis.fusion),
                )
                .unwrap()
        })
    });
    c.bench_function("baseline_read_saved_json", |b| {
        b.iter(|| Baseline::from_json_str(&json, "bench.baseline.json").unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
