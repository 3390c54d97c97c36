//! MODEL.md section 7: rms of x1/b1 and x2/b2 at the paper's operating
//! points, with the defaults (transient 3000 T1 healthy, 6000 T1 faulty,
//! from static equilibrium; then 6000 T1 recorded).

use gearfault::gearbox::Gearbox;
use gearfault::model::{
    simulate, GearModel, ModelParams, SimulationOptions, Span, Speed, ToothFault,
};

/// rms of [x1/b1, x2/b2] (about zero and about the mean) and the
/// peak-to-peak of x2/b2.
fn rms(omega1: f64, fault: bool, recorded_t1: f64) -> ([f64; 2], [f64; 2], f64) {
    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let (b1, b2) = (p.stages[0].half_backlash_m, p.stages[1].half_backlash_m);
    let m = GearModel::new(
        p,
        Speed::Omega1(omega1),
        fault.then(|| ToothFault::new(3, 0.4)),
    )
    .unwrap();
    let options = SimulationOptions {
        duration: Span::MeshPeriods(recorded_t1),
        transient: Span::MeshPeriods(if fault { 6000.0 } else { 3000.0 }),
        // 16 samples per T1 (T1-strobe aliasing is irrelevant for an rms).
        output_rate_hz: Some(16.0 / m.mesh_period_s(0)),
        ..SimulationOptions::default()
    };
    let t = simulate(&m, &options).unwrap();
    let x2: Vec<f64> = t.states.iter().map(|y| y[2] / b2).collect();
    let pp =
        x2.iter().cloned().fold(f64::MIN, f64::max) - x2.iter().cloned().fold(f64::MAX, f64::min);
    (
        [t.rms(0) / b1, t.rms(2) / b2],
        [t.rms_about_mean(0) / b1, t.rms_about_mean(2) / b2],
        pp,
    )
}

#[test]
fn rms_at_omega1_031_matches_model_md() {
    // The orbits are periodic (4 T1 healthy, 60 T1 faulty): 240 T1 give
    // the same rms as MODEL.md's 6000 T1 (measured with 6000 T1: 0.7310,
    // 0.6014 healthy; 0.7390, 0.7995 faulty).
    let (h0, healthy, pp_h) = rms(0.31, false, 240.0);
    let (f0, faulty, pp_f) = rms(0.31, true, 240.0);
    eprintln!("0.31 healthy rms {h0:?} about mean {healthy:?} pp x2 {pp_h}");
    eprintln!("0.31 faulty rms {f0:?} about mean {faulty:?} pp x2 {pp_f}");
    // MODEL.md prints three decimals; allow two units of the last digit.
    const PRINTED: f64 = 0.002;
    assert!((healthy[0] - 0.731).abs() < PRINTED, "{healthy:?}");
    assert!((healthy[1] - 0.601).abs() < PRINTED, "{healthy:?}");
    assert!((faulty[0] - 0.739).abs() < PRINTED, "{faulty:?}");
    assert!((faulty[1] - 0.799).abs() < PRINTED, "{faulty:?}");
    // "The peak-to-peak of x2 grows several-fold with the fault."
    assert!(pp_f > 3.0 * pp_h, "{pp_h} {pp_f}");
}

/// Chaotic: the rms is a statistic of the attractor, needs the full 6000 T1
/// (~10 s in a dev build). Measured: healthy 0.878 / 0.951, faulty
/// 0.997 / 0.965 (MODEL.md: 0.877 / 0.951, 0.995 / 0.964).
#[test]
#[ignore]
fn rms_at_omega1_064_chaotic() {
    let (h0, healthy, pp_h) = rms(0.64, false, 6000.0);
    let (f0, faulty, pp_f) = rms(0.64, true, 6000.0);
    eprintln!("0.64 healthy rms {h0:?} about mean {healthy:?} pp x2 {pp_h}");
    eprintln!("0.64 faulty rms {f0:?} about mean {faulty:?} pp x2 {pp_f}");
    const STATISTICAL: f64 = 0.02;
    assert!((healthy[0] - 0.877).abs() < STATISTICAL && (healthy[1] - 0.951).abs() < STATISTICAL);
    assert!((faulty[0] - 0.995).abs() < STATISTICAL && (faulty[1] - 0.964).abs() < STATISTICAL);
}

/// Step profile at the bench point (a diagnostic for the notes).
#[test]
#[ignore]
fn bench_point_step_profile() {
    use gearfault::model::integrator::{Dopri5, StepperOptions};
    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let m = GearModel::new(p, Speed::InputRpm(35.0), None).unwrap();
    for (rtol, atol) in [(1e-8, 1e-8), (1e-6, 1e-6), (1e-8, 1e-6)] {
        let mut s = Dopri5::new(
            &m,
            0.0,
            m.static_equilibrium(),
            StepperOptions::new(m.tolerances(rtol, atol)),
        )
        .unwrap();
        let mut prev = 0;
        for sec in 1..=5 {
            s.advance_to(sec as f64).unwrap();
            let n = s.stats().accepted_steps;
            eprintln!(
                "rtol {rtol:e} atol {atol:e} second {sec}: {} steps, h {:e}, y {:?}",
                n - prev,
                s.step_size(),
                s.state()
            );
            prev = n;
        }
    }
}

/// Mesh-force accuracy against tolerance at the bench point, 50 s sampled
/// at 4096 Hz (a diagnostic for the synthesis tolerance).
#[test]
#[ignore]
fn bench_point_force_accuracy() {
    use gearfault::model::{mesh_forces_on_grid, UniformGrid};
    let grid = UniformGrid {
        start_s: 0.0,
        step_s: 1.0 / 4096.0,
        len: 50 * 4096,
    };
    for fault in [false, true] {
        let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
        let m = GearModel::new(
            p,
            Speed::InputRpm(35.0),
            fault.then(|| ToothFault::new(3, 0.4)),
        )
        .unwrap();
        let run = |tol: f64| {
            let (mut a, mut b) = (vec![0.0; grid.len], vec![0.0; grid.len]);
            let st =
                mesh_forces_on_grid(&m, &grid, m.tolerances(tol, tol), &mut a, &mut b).unwrap();
            (a, b, st)
        };
        let (ra, rb, _) = run(1e-11);
        // Scale: the rms of the dynamic force F34 - mean.
        let mean = rb.iter().sum::<f64>() / rb.len() as f64;
        let dyn_rms = (rb.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / rb.len() as f64).sqrt();
        for tol in [1e-4, 1e-5, 1e-6, 1e-7, 1e-8] {
            let (a, b, st) = run(tol);
            let err = a
                .iter()
                .zip(&ra)
                .chain(b.iter().zip(&rb))
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            eprintln!(
                "fault {fault} tol {tol:e}: max force error {err:.3e} N = {:.2e} of dynamic rms {dyn_rms:.3} N; {} steps {} rhs",
                err / dyn_rms, st.accepted_steps, st.rhs_evaluations
            );
        }
    }
}
