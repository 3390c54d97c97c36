//! The diagnosis library on in-memory recordings: frequencies against the
//! gearbox kinematics, the report, determinism and typed errors.

use gearfault::diagnose::synthetic::{synthetic_recording, SyntheticFault, SyntheticOptions};
use gearfault::diagnose::{
    diagnose, DiagnoseError, DiagnoseOptions, Verdict, REPORT_SCHEMA_VERSION,
};
use gearfault::gearbox::Gearbox;
use gearfault::recording::Recording;

/// Interpolated mesh frequency vs truth: Grandke on a clean line, a few
/// thousandths of a bin; allow 0.01 bin.
const MESH_FREQ_TOL_BINS: f64 = 0.01;

fn faulty() -> Recording {
    synthetic_recording(
        &Gearbox::seed_bench(),
        &SyntheticOptions {
            noise_rms: 0.03,
            fault: Some(SyntheticFault {
                gear: 3,
                am_depth: 0.5,
                pm_rad: 0.5,
            }),
            seed: 42,
            ..Default::default()
        },
    )
    .unwrap()
}

#[test]
fn bench_mesh_lines_and_intermediate_sidebands_at_35_rpm() {
    let gb = Gearbox::seed_bench();
    let d = diagnose(&faulty(), &gb, &DiagnoseOptions::default()).unwrap();
    // Speed estimated from the spectrum, 35 r/min.
    assert!(
        (d.speed.input_speed_rpm - 35.0).abs() < 1e-3,
        "{:?}",
        d.speed
    );
    let df = d.recording.freq_resolution_hz;
    assert!((df - 0.02).abs() < 1e-12);
    // MODEL.md: 14.583 and 10.9375 Hz.
    for (st, f) in d
        .stages
        .iter()
        .zip([35.0 / 60.0 * 25.0, 35.0 / 60.0 * 25.0 / 60.0 * 45.0])
    {
        let m = st.measured_mesh_hz.unwrap();
        assert!(
            (m - f).abs() < MESH_FREQ_TOL_BINS * df,
            "{}: {m} vs {f}",
            st.name
        );
    }
    // Intermediate shaft 0.243 Hz: ~12 bins between sidebands.
    let fam = d
        .families
        .iter()
        .find(|f| f.stage_index == 1 && f.harmonic == 1 && f.shaft == "intermediate")
        .unwrap();
    assert!((fam.spacing_hz / df - 12.15).abs() < 0.01);
    assert_eq!(d.verdict, Verdict::Fault);
    // Gear 3 first; gear 2 (same shaft, stage 1) may follow: the fault's
    // high-order sidebands around 10.94 Hz reach the 14.58 Hz families.
    assert_eq!(d.suspected_gears[0], 3, "{:?}", d.suspected_gears);
    assert!(d.suspected_gears.iter().all(|g| [2, 3].contains(g)));
    assert_eq!(d.suspected_shaft.as_deref(), Some("intermediate"));
    // SER of a family with 12 lines of about A sqrt(d^2+b^2)/(2Z) each, Z = 45.
    let per_line = (0.5f64.powi(2) + 0.5f64.powi(2)).sqrt() / 90.0;
    let ser = fam.metrics.sideband_energy_ratio;
    assert!(
        ser > 0.5 * 12.0 * per_line && ser < 2.0 * 12.0 * per_line,
        "SER {ser}"
    );
    let text = gearfault::report::terminal::render(&d);
    assert!(
        text.contains("FAULT  suspected gear") && text.contains("intermediate"),
        "{text}"
    );
}

#[test]
fn report_is_versioned_and_deterministic() {
    let gb = Gearbox::seed_bench();
    let rec = faulty();
    let opts = DiagnoseOptions {
        input_speed_rpm: Some(35.0),
        ..Default::default()
    };
    let a = serde_json::to_string(&diagnose(&rec, &gb, &opts).unwrap()).unwrap();
    let b = serde_json::to_string(&diagnose(&rec, &gb, &opts).unwrap()).unwrap();
    assert_eq!(a, b);
    let v: serde_json::Value = serde_json::from_str(&a).unwrap();
    assert_eq!(v["schema_version"], REPORT_SCHEMA_VERSION);
    assert_eq!(v["speed"]["source"], "given");
    assert!(v["families"][0]["spacing_hz"].is_number());
    assert!(v["families"][0]["metrics"]["sideband_energy_ratio"].is_number());
}

#[test]
fn bad_recordings_are_typed_errors() {
    let gb = Gearbox::seed_bench();
    let mut rec = faulty();
    for c in &mut rec.channels {
        c.samples.truncate(100);
    }
    assert!(matches!(
        diagnose(&rec, &gb, &DiagnoseOptions::default()),
        Err(DiagnoseError::TooShort { found: 100, .. })
    ));
    rec.channels.clear();
    assert!(matches!(
        diagnose(&rec, &gb, &DiagnoseOptions::default()),
        Err(DiagnoseError::NoChannels { .. })
    ));
    let mut rec = faulty();
    rec.channels[1].samples[7] = f64::NAN;
    let err = diagnose(&rec, &gb, &DiagnoseOptions::default()).unwrap_err();
    assert!(
        err.to_string().contains("'y'") && err.to_string().contains("index 7"),
        "{err}"
    );
    let pure_noise = synthetic_recording(
        &gb,
        &SyntheticOptions {
            harmonic_amplitudes: vec![0.0],
            noise_rms: 1.0,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(matches!(
        diagnose(&pure_noise, &gb, &DiagnoseOptions::default()),
        Err(DiagnoseError::SpeedNotFound { .. }) | Ok(_)
    ));
}
