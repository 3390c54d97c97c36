//! The gear model against an independent SciPy implementation
//! (fixtures/scipy_model/make_reference.py, DOP853 at rtol 1e-12), plus
//! snapshots of the integrator's work counts on the same cases.

use gearfault::gearbox::Gearbox;
use gearfault::model::integrator::{Dopri5, IntegratorStats, StepperOptions};
use gearfault::model::{GearModel, ModelParams, Speed, ToothFault};
use serde::Deserialize;

#[derive(Deserialize)]
struct Reference {
    rtol: f64,
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    omega1: f64,
    fault_gear: Option<u32>,
    fault_degree: f64,
    periods_t1: f64,
    t1_s: f64,
    samples: Vec<[f64; 5]>,
}

fn reference() -> Reference {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/scipy_model/reference.json"
    ))
    .unwrap();
    serde_json::from_str(&text).unwrap()
}

fn model_of(case: &Case) -> GearModel {
    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let fault = case
        .fault_gear
        .map(|g| ToothFault::new(g, case.fault_degree));
    GearModel::new(p, Speed::Omega1(case.omega1), fault).unwrap()
}

/// Largest deviation from the reference over all samples, in units of b1
/// (displacements) and b1 w_h (velocities), and the work counts.
fn run(case: &Case, rtol: f64, atol_b1: f64) -> (f64, IntegratorStats) {
    let m = model_of(case);
    let b1 = m.params().half_backlash_scale_m();
    let v = b1 * m.time_scale_rad_per_s();
    let scale = [b1, v, b1, v];
    let opts = StepperOptions::new(m.tolerances(rtol, atol_b1));
    let mut s = Dopri5::new(&m, 0.0, m.static_equilibrium(), opts).unwrap();
    let t_end = case.samples.last().unwrap()[0];
    let mut k = 0;
    let mut worst = 0.0f64;
    s.advance_sampled(t_end, case.samples.iter().map(|r| r[0]), |_, y| {
        let r = &case.samples[k];
        for i in 0..4 {
            worst = worst.max((y[i] - r[i + 1]).abs() / scale[i]);
        }
        k += 1;
    })
    .unwrap();
    assert_eq!(k, case.samples.len());
    (worst, s.stats())
}

#[test]
fn reference_describes_the_expected_cases() {
    let r = reference();
    assert_eq!(r.rtol, 1e-12);
    assert_eq!(r.cases.len(), 2);
    for c in &r.cases {
        let m = model_of(c);
        assert!((m.mesh_period_s(0) - c.t1_s).abs() < 1e-15);
        assert!((c.samples.last().unwrap()[0] - c.periods_t1 * c.t1_s).abs() < 1e-12);
        // The reference starts from the same static equilibrium.
        let y0 = m.static_equilibrium();
        for (r, y) in c.samples[0][1..].iter().zip(y0) {
            assert!((r - y).abs() <= 1e-15 * y.abs().max(1e-12));
        }
    }
}

#[test]
fn tight_tolerance_matches_scipy_dop853() {
    for case in &reference().cases {
        let (worst, _) = run(case, 1e-11, 1e-12);
        // Two independent codes at 1e-11..1e-12 over 400 T1 (200 samples):
        // agreement to 1e-7 b1 (SciPy's own error is ~1e-9 b1).
        const TOL_B1: f64 = 1e-7;
        assert!(worst < TOL_B1, "fault {:?}: {worst:e} b1", case.fault_gear);
    }
}

#[test]
fn default_tolerance_error_is_as_documented() {
    for case in &reference().cases {
        let (worst, _) = run(
            case,
            gearfault::model::simulate::DEFAULT_RTOL,
            gearfault::model::simulate::DEFAULT_ATOL_B1,
        );
        // DEFAULT_RTOL documents ~1e-5 b1 over 400 T1 (measured 8.3e-6
        // healthy, 7.9e-6 faulty); allow 3e-5 b1.
        const TOL_B1: f64 = 3e-5;
        assert!(worst < TOL_B1, "fault {:?}: {worst:e} b1", case.fault_gear);
        eprintln!(
            "default tolerance, fault {:?}: {worst:e} b1",
            case.fault_gear
        );
    }
}

/// Work counts at the default tolerance, snapshotted so that a change in
/// the stepper or the model cannot drift silently. Regenerate with
/// `cargo test --test suite model_scipy::print_error_table -- --ignored --nocapture`
/// only after a deliberate change, and say why in the commit.
#[test]
fn work_counts_snapshot() {
    let r = reference();
    let rtol = gearfault::model::simulate::DEFAULT_RTOL;
    let atol = gearfault::model::simulate::DEFAULT_ATOL_B1;
    let (_, healthy) = run(&r.cases[0], rtol, atol);
    let (_, faulty) = run(&r.cases[1], rtol, atol);
    assert_eq!(
        healthy,
        IntegratorStats {
            accepted_steps: 62192,
            rejected_steps: 1121,
            rhs_evaluations: 379880,
            discontinuities: 0
        }
    );
    // 400 T1 = 300 T2: pulses start at 0, 45, ..., 270 T2; 7 falls and 6
    // rises after t = 0.
    assert_eq!(faulty.discontinuities, 13);
    assert_eq!(
        faulty,
        IntegratorStats {
            accepted_steps: 62508,
            rejected_steps: 1486,
            rhs_evaluations: 383979,
            discontinuities: 13
        }
    );
}

/// Error and work against tolerance (a table for the notes, not a check).
#[test]
#[ignore]
fn print_error_table() {
    for case in &reference().cases {
        for tol in [1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11] {
            let (w, s) = run(case, tol, tol);
            eprintln!("fault {:?} tol {tol:e}: {w:e} b1 {s:?}", case.fault_gear);
        }
    }
}
