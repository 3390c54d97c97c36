//! The faulty steady state built on the healthy orbit (one integrated
//! window per pulse phase, [`gearfault::diagnose::windowed`]) against an
//! independent full simulation of the whole record from static
//! equilibrium, at the recording level (the synthesised 512 Hz x/y/z).

use gearfault::diagnose::population::{
    pulse_starts, simulate_clean, simulate_faulty_class_on, simulate_faulty_on, CleanSimulation,
    Hypothesis, OperatingPoint,
};
use gearfault::gearbox::Gearbox;
use gearfault::model::ModelParams;

/// Largest allowed difference, m/s^2: both runs carry the integrator's
/// error at SYNTHESIS_RTOL (2.4e-3 N on the forces, 0.2 (m/s^2)/N sensor
/// gain: ~5e-4 m/s^2) with different step sequences; 2e-3 m/s^2 is also
/// under half the bench noise rms (5e-3 m/s^2). The fault's own signature
/// is 0.06-1.5 m/s^2 (gear 2 at 0.2 the smallest), so a misplaced window or
/// edge fails this many times over.
const RECORDING_TOLERANCE_M_PER_S2: f64 = 2e-3;

fn operating_point(gb: &Gearbox) -> OperatingPoint {
    OperatingPoint {
        params: ModelParams::from_gearbox(gb).unwrap(),
        speed_rpm: 35.0,
        sample_rate_hz: 512.0,
        samples: 512 * 20,
        channels: vec!["x".into(), "y".into(), "z".into()],
        key: String::new(),
    }
}

/// The healthy run with the periodic shortcut: the orbit the windows sit on.
fn healthy_periodic(gb: &Gearbox, op: &OperatingPoint) -> CleanSimulation {
    let healthy = Hypothesis {
        gear: None,
        degree: 0.0,
    };
    simulate_clean(gb, op, healthy, 0, true).unwrap()
}

#[test]
fn windowed_fault_matches_full_simulation() {
    let gb = Gearbox::seed_bench();
    let op = operating_point(&gb);
    let healthy = healthy_periodic(&gb, &op);
    assert!(healthy.steady.periodic && healthy.healthy_base.is_some());
    // Gear 1: four pulse phases per record; gear 3 variant 0: a pulse edge
    // falls exactly on a force sample; gears 2 and 4 on other variants.
    for (gear, variant, degree) in [(1, 0, 0.4), (3, 0, 0.4), (2, 2, 0.2), (4, 1, 0.1)] {
        let hyp = Hypothesis {
            gear: Some(gear),
            degree,
        };
        let full = simulate_clean(&gb, &op, hyp, variant, false).unwrap();
        assert!(!full.steady.periodic, "the reference is a full simulation");
        let windowed = simulate_faulty_on(&healthy, &gb, &op, hyp, variant)
            .unwrap()
            .expect("the bench point's healthy orbit is attracting");
        assert!(windowed.steady.fault_window_s.is_some());
        assert_eq!(windowed.pulse_times_s, full.pulse_times_s);
        let mut largest = 0.0f64;
        let mut signature = 0.0f64;
        for c in 0..3 {
            let (w, f, h) = (
                &windowed.recording.channels[c].samples,
                &full.recording.channels[c].samples,
                &healthy.recording.channels[c].samples,
            );
            assert_eq!(w.len(), f.len());
            for k in 0..f.len() {
                largest = largest.max((w[k] - f[k]).abs());
                signature = signature.max((f[k] - h[k]).abs());
            }
        }
        assert!(
            signature > 10.0 * RECORDING_TOLERANCE_M_PER_S2,
            "gear {gear}: the fault must show ({signature})"
        );
        assert!(
            largest <= RECORDING_TOLERANCE_M_PER_S2,
            "gear {gear} variant {variant}: largest difference {largest:e} m/s^2"
        );
    }
}

/// The records of one fault made together (every distinct window
/// integrated once for all of them) equal the records made one by one,
/// to round-off: each record's pulses, edges and windows are its own.
#[test]
fn records_made_together_equal_records_made_alone() {
    let gb = Gearbox::seed_bench();
    let op = operating_point(&gb);
    let healthy = healthy_periodic(&gb, &op);
    for (gear, degree) in [(1, 0.4), (3, 0.2), (2, 0.3)] {
        let hyp = Hypothesis {
            gear: Some(gear),
            degree,
        };
        let variants = pulse_starts(&op.params, Some(gear), 6);
        assert!(variants.len() >= 3, "{variants:?}");
        let together = simulate_faulty_class_on(&healthy, &gb, &op, hyp, &variants)
            .unwrap()
            .unwrap();
        assert_eq!(together.len(), variants.len());
        for (sim, &v) in together.iter().zip(&variants) {
            let alone = simulate_faulty_on(&healthy, &gb, &op, hyp, v)
                .unwrap()
                .unwrap();
            assert_eq!(sim.pulse_times_s, alone.pulse_times_s);
            for c in 0..3 {
                let (a, b) = (
                    &sim.recording.channels[c].samples,
                    &alone.recording.channels[c].samples,
                );
                let worst = a
                    .iter()
                    .zip(b)
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0, f64::max);
                assert!(
                    worst <= 1e-9,
                    "gear {gear} variant {v} axis {c}: {worst:e} m/s^2"
                );
            }
        }
    }
}
