//! Bad input to the averaging and the indicators: typed errors, no panics.

use gearfault::indicators::{
    condition_indicators, time_synchronous_average, time_synchronous_average_profile,
    IndicatorEngine, IndicatorError, MeshOrders, TsaOptions,
};
use std::f64::consts::PI;

fn sine(n: usize, fs: f64, f: f64) -> Vec<f64> {
    (0..n)
        .map(|k| (2.0 * PI * f * k as f64 / fs).sin())
        .collect()
}

#[test]
fn too_few_revolutions() {
    // 1.5 revolutions of a 1 Hz shaft at 100 Hz
    let x = sine(150, 100.0, 3.0);
    match time_synchronous_average(&x, 100.0, 1.0, &TsaOptions::default()) {
        Err(IndicatorError::TooFewRevolutions { available, minimum }) => {
            assert_eq!(minimum, 2);
            assert!((available - 1.5).abs() < 0.02, "{available}");
        }
        other => panic!("{other:?}"),
    }
    let opts = TsaOptions {
        min_revolutions: 10,
        ..TsaOptions::default()
    };
    let x = sine(500, 100.0, 3.0);
    assert!(matches!(
        time_synchronous_average(&x, 100.0, 1.0, &opts),
        Err(IndicatorError::TooFewRevolutions { minimum: 10, .. })
    ));
    assert!(matches!(
        time_synchronous_average(&[], 100.0, 1.0, &TsaOptions::default()),
        Err(IndicatorError::TooFewRevolutions { .. })
    ));
}

#[test]
fn non_finite_samples_are_named_by_index() {
    let mut x = sine(1000, 100.0, 3.0);
    x[417] = f64::NAN;
    match time_synchronous_average(&x, 100.0, 1.0, &TsaOptions::default()) {
        Err(IndicatorError::NonFinite { index: 417, value }) => assert!(value.is_nan()),
        other => panic!("{other:?}"),
    }
    x[417] = f64::INFINITY;
    x[3] = f64::NEG_INFINITY;
    assert!(matches!(
        time_synchronous_average(&x, 100.0, 1.0, &TsaOptions::default()),
        Err(IndicatorError::NonFinite { index: 3, .. })
    ));
}

#[test]
fn shaft_frequency_and_sample_rate_out_of_range() {
    let x = sine(1000, 100.0, 3.0);
    for fr in [0.0, -1.0, f64::NAN, f64::INFINITY, 50.0, 80.0] {
        assert!(
            matches!(
                time_synchronous_average(&x, 100.0, fr, &TsaOptions::default()),
                Err(IndicatorError::ShaftFrequencyOutOfRange { max_hz, .. }) if max_hz == 50.0
            ),
            "{fr}"
        );
    }
    for fs in [0.0, -5.0, f64::NAN] {
        assert!(matches!(
            time_synchronous_average(&x, fs, 1.0, &TsaOptions::default()),
            Err(IndicatorError::InvalidSampleRate { .. })
        ));
    }
}

#[test]
fn samples_per_revolution_must_not_alias_and_be_even() {
    let x = sine(1000, 100.0, 3.0);
    for (m, reason_part) in [(64, "alias"), (101, "even"), (1 << 25, "limit")] {
        let opts = TsaOptions {
            samples_per_revolution: Some(m),
            ..TsaOptions::default()
        };
        match time_synchronous_average(&x, 100.0, 1.0, &opts) {
            Err(IndicatorError::InvalidSamplesPerRevolution {
                requested,
                minimum,
                reason,
            }) => {
                assert_eq!(requested, m);
                assert_eq!(minimum, 100);
                assert!(reason.contains(reason_part), "{reason}");
            }
            other => panic!("{m}: {other:?}"),
        }
    }
    let ok = TsaOptions {
        samples_per_revolution: Some(100),
        ..TsaOptions::default()
    };
    assert_eq!(
        time_synchronous_average(&x, 100.0, 1.0, &ok)
            .unwrap()
            .info
            .samples_per_revolution,
        100
    );
}

#[test]
fn mesh_orders_must_be_below_the_records_nyquist_order() {
    // fs/fr = 100: Nyquist order 50
    let x = sine(1000, 100.0, 3.0);
    let tsa = time_synchronous_average(&x, 100.0, 1.0, &TsaOptions::default()).unwrap();
    let mut engine = IndicatorEngine::new();
    match engine.decompose(&tsa, &MeshOrders::new(50)) {
        Err(IndicatorError::MeshOrderAboveNyquist {
            mesh_order: 50,
            harmonic: 1,
            order: 50,
            nyquist_order,
        }) => assert_eq!(nyquist_order, 50.0),
        other => panic!("{other:?}"),
    }
    let mut mesh = MeshOrders::new(20);
    mesh.mesh_harmonics = Some(3);
    assert!(matches!(
        engine.decompose(&tsa, &mesh),
        Err(IndicatorError::MeshOrderAboveNyquist {
            harmonic: 3,
            order: 60,
            ..
        })
    ));
    assert!(matches!(
        engine.decompose(&tsa, &MeshOrders::new(0)),
        Err(IndicatorError::InvalidGearTeeth { teeth: 0 })
    ));
    let mut other_bad = MeshOrders::new(20);
    other_bad.other_gear_teeth = vec![70];
    assert!(matches!(
        engine.decompose(&tsa, &other_bad),
        Err(IndicatorError::MeshOrderAboveNyquist { mesh_order: 70, .. })
    ));
}

#[test]
fn zero_variance_signals() {
    let opts = TsaOptions::default();
    let constant = vec![2.0; 1000];
    assert!(matches!(
        condition_indicators(&constant, 100.0, 1.0, &opts, &MeshOrders::new(10)),
        Err(IndicatorError::ZeroVariance {
            signal: "time-synchronous average"
        })
    ));
    // A pure mesh tone on a grid of one point per sample (no
    // interpolation error): nothing left in the difference signal.
    let tone = sine(1000, 100.0, 10.0);
    let on_grid = TsaOptions {
        samples_per_revolution: Some(100),
        ..TsaOptions::default()
    };
    assert!(matches!(
        condition_indicators(&tone, 100.0, 1.0, &on_grid, &MeshOrders::new(10)),
        Err(IndicatorError::ZeroVariance {
            signal: "difference"
        })
    ));
    // No energy at the mesh orders: FM0 is undefined.
    let off_mesh = sine(1000, 100.0, 7.0);
    assert!(matches!(
        condition_indicators(&off_mesh, 100.0, 1.0, &on_grid, &MeshOrders::new(10)),
        Err(IndicatorError::ZeroVariance {
            signal: "mesh-harmonic"
        })
    ));
}

#[test]
fn speed_profile_errors() {
    let x = sine(1000, 100.0, 3.0);
    assert!(matches!(
        time_synchronous_average_profile(&x, 100.0, &[1.0; 999], &TsaOptions::default()),
        Err(IndicatorError::SpeedProfileLength {
            expected: 1000,
            found: 999
        })
    ));
    let mut profile = vec![1.0; 1000];
    profile[500] = 0.0;
    assert!(matches!(
        time_synchronous_average_profile(&x, 100.0, &profile, &TsaOptions::default()),
        Err(IndicatorError::ShaftFrequencyOutOfRange { .. })
    ));
}

#[test]
fn errors_convert_into_the_crate_error() {
    let e: gearfault::Error = IndicatorError::ZeroVariance {
        signal: "difference",
    }
    .into();
    assert_eq!(e.exit_status(), gearfault::ExitStatus::Error);
    assert!(e.to_string().contains("difference"));
}
