//! The Dormand-Prince integrator against closed forms, a fixed-step RK4
//! oracle, discontinuity landing and failure handling.

use gearfault::gearbox::Gearbox;
use gearfault::model::integrator::{
    Dopri5, IntegratorError, OdeSystem, StepperOptions, StopReason, Tolerances,
};
use gearfault::model::{GearModel, ModelParams, Speed, ToothFault};

/// x'' + 2 zeta w x' + w^2 x = 0.
struct Oscillator {
    omega_rad_per_s: f64,
    zeta: f64,
}

impl OdeSystem<2> for Oscillator {
    fn rhs(&self, _t: f64, y: &[f64; 2], dy: &mut [f64; 2]) {
        let w = self.omega_rad_per_s;
        dy[0] = y[1];
        dy[1] = -2.0 * self.zeta * w * y[1] - w * w * y[0];
    }
}

impl Oscillator {
    /// Closed form from x(0) = 1, x'(0) = 0 (underdamped).
    fn exact(&self, t: f64) -> [f64; 2] {
        let (w, z) = (self.omega_rad_per_s, self.zeta);
        let wd = w * (1.0 - z * z).sqrt();
        let e = (-z * w * t).exp();
        let (s, c) = (wd * t).sin_cos();
        let x = e * (c + z * w / wd * s);
        let v = -e * w * w / wd * s;
        [x, v]
    }
}

#[test]
fn damped_oscillator_matches_closed_form() {
    let osc = Oscillator {
        omega_rad_per_s: 2.0 * std::f64::consts::PI * 3.0,
        zeta: 0.05,
    };
    let opts = StepperOptions::new(Tolerances::uniform(1e-10, 1e-12));
    let mut s = Dopri5::new(&osc, 0.0, [1.0, 0.0], opts).unwrap();
    // Dense output on a fine grid: order-4 interpolant, same tolerance scale.
    let n = 1000;
    let t_end = 2.0;
    let mut worst = [0.0f64; 2];
    s.advance_sampled(
        t_end,
        (0..=n).map(|i| t_end * i as f64 / n as f64),
        |t, y| {
            let e = osc.exact(t);
            worst[0] = worst[0].max((y[0] - e[0]).abs());
            worst[1] = worst[1].max((y[1] - e[1]).abs() / osc.omega_rad_per_s);
        },
    )
    .unwrap();
    // Tolerance: 1e-10 relative over ~6 oscillations; global error grows
    // roughly linearly with the number of steps.
    const TOL: f64 = 1e-8;
    assert!(worst[0] < TOL && worst[1] < TOL, "{worst:?}");
    let e = osc.exact(t_end);
    assert!((s.state()[0] - e[0]).abs() < TOL);
    assert_eq!(s.t(), t_end);
}

#[test]
fn global_error_falls_with_tolerance() {
    let osc = Oscillator {
        omega_rad_per_s: 10.0,
        zeta: 0.1,
    };
    let err = |tol: f64| {
        let opts = StepperOptions::new(Tolerances::uniform(tol, tol));
        let mut s = Dopri5::new(&osc, 0.0, [1.0, 0.0], opts).unwrap();
        s.advance_to(3.0).unwrap();
        (s.state()[0] - osc.exact(3.0)[0]).abs()
    };
    let (coarse, fine) = (err(1e-5), err(1e-8));
    assert!(fine < coarse / 10.0 && fine < 1e-7, "{coarse} {fine}");
}

/// y' = 1 while a pulse is on, 0 otherwise: y(t) is the time spent on.
struct PulseCounter {
    period: f64,
    width: f64,
}

impl OdeSystem<1> for PulseCounter {
    fn rhs(&self, t: f64, _y: &[f64; 1], dy: &mut [f64; 1]) {
        let n = (t / self.period).floor();
        dy[0] = if t - n * self.period < self.width {
            1.0
        } else {
            0.0
        };
    }
    fn next_discontinuity(&self, t: f64) -> Option<f64> {
        let n = (t / self.period).floor();
        let fall = n * self.period + self.width;
        Some(if fall > t {
            fall
        } else {
            (n + 1.0) * self.period
        })
    }
}

#[test]
fn lands_exactly_on_discontinuities() {
    // Binary fractions: the edges are exact in floating point.
    let sys = PulseCounter {
        period: 0.25,
        width: 0.0625,
    };
    let opts = StepperOptions::new(Tolerances::uniform(1e-6, 1e-9));
    let mut s = Dopri5::new(&sys, 0.0, [0.0], opts).unwrap();
    let mut landings = 0;
    while s.t() < 10.0 {
        if s.step(10.0).unwrap() == StopReason::Discontinuity {
            landings += 1;
            let t = s.t();
            assert!((t / 0.0625).fract() == 0.0, "landed at {t}");
        }
    }
    // Edges in (0, 10]: 40 falls (0.0625 + 0.25 k) and 40 rises (0.25 k,
    // k >= 1; the one at t = 10 is also the stop time).
    assert_eq!(landings, 80);
    assert_eq!(s.stats().discontinuities, 80);
    // Exact: 40 pulses of 0.0625. A solver that stepped across the edges
    // would be off by a fraction of a step.
    assert!((s.state()[0] - 2.5).abs() < 1e-13, "{}", s.state()[0]);
}

/// y' = y^2 blows up at t = 1 from y(0) = 1.
struct BlowUp;
impl OdeSystem<1> for BlowUp {
    fn rhs(&self, _t: f64, y: &[f64; 1], dy: &mut [f64; 1]) {
        dy[0] = y[0] * y[0];
    }
}

#[test]
fn blow_up_ends_with_an_error_saying_when() {
    let opts = StepperOptions::new(Tolerances::uniform(1e-8, 1e-8));
    let mut s = Dopri5::new(BlowUp, 0.0, [1.0], opts).unwrap();
    let err = s.advance_to(2.0).unwrap_err();
    let t = match &err {
        IntegratorError::StepTooSmall { t, .. } | IntegratorError::NonFinite { t, .. } => *t,
        other => panic!("unexpected {other:?}"),
    };
    assert!((t - 1.0).abs() < 1e-3, "{err}");
    assert!(err.to_string().contains("t = "), "{err}");
}

struct NanAfter;
impl OdeSystem<1> for NanAfter {
    fn rhs(&self, t: f64, _y: &[f64; 1], dy: &mut [f64; 1]) {
        dy[0] = if t > 0.5 { f64::NAN } else { 1.0 };
    }
}

#[test]
fn nan_right_hand_side_is_reported_not_looped() {
    let opts = StepperOptions::new(Tolerances::uniform(1e-8, 1e-8));
    let mut s = Dopri5::new(NanAfter, 0.0, [0.0], opts).unwrap();
    match s.advance_to(1.0).unwrap_err() {
        IntegratorError::NonFinite { t, state } => {
            assert!(t <= 0.5 && t > 0.49, "{t}");
            assert!((state[0] - t).abs() < 1e-9);
        }
        other => panic!("unexpected {other:?}"),
    }
}

#[test]
fn max_steps_guard_and_bad_times() {
    let osc = Oscillator {
        omega_rad_per_s: 100.0,
        zeta: 0.0,
    };
    let mut opts = StepperOptions::new(Tolerances::uniform(1e-10, 1e-10));
    opts.max_steps = 50;
    let mut s = Dopri5::new(&osc, 0.0, [1.0, 0.0], opts).unwrap();
    assert!(matches!(
        s.advance_to(100.0),
        Err(IntegratorError::MaxSteps { max_steps: 50, .. })
    ));
    let t = s.t();
    assert!(matches!(
        s.advance_to(t - 1.0),
        Err(IntegratorError::BadStopTime { .. })
    ));
    // Sample times out of order.
    let r = s.advance_sampled(t + 0.01, [t + 0.005, t + 0.001], |_, _| {});
    assert!(matches!(r, Err(IntegratorError::BadSampleTime { .. })));
    let bad = StepperOptions::new(Tolerances::uniform(-1.0, 1e-10));
    assert!(matches!(
        Dopri5::new(&osc, 0.0, [1.0, 0.0], bad),
        Err(IntegratorError::BadOption { name: "rtol", .. })
    ));
}

/// Classic fixed-step RK4: the obviously correct oracle.
fn rk4<S: OdeSystem<4>>(sys: &S, y0: [f64; 4], t_end: f64, steps: usize) -> [f64; 4] {
    let h = t_end / steps as f64;
    let mut y = y0;
    let (mut k1, mut k2, mut k3, mut k4) = ([0.0; 4], [0.0; 4], [0.0; 4], [0.0; 4]);
    for n in 0..steps {
        let t = n as f64 * h;
        // Last stage just inside [t, t + h) so a pulse edge on a step
        // boundary is seen from the correct side.
        let t_last = (t + h).next_down();
        sys.rhs(t, &y, &mut k1);
        let y2: [f64; 4] = std::array::from_fn(|i| y[i] + 0.5 * h * k1[i]);
        sys.rhs(t + 0.5 * h, &y2, &mut k2);
        let y3: [f64; 4] = std::array::from_fn(|i| y[i] + 0.5 * h * k2[i]);
        sys.rhs(t + 0.5 * h, &y3, &mut k3);
        let y4: [f64; 4] = std::array::from_fn(|i| y[i] + h * k3[i]);
        sys.rhs(t_last, &y4, &mut k4);
        for i in 0..4 {
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    y
}

fn bench_model(fault: Option<ToothFault>) -> GearModel {
    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    GearModel::new(p, Speed::Omega1(0.31), fault).unwrap()
}

#[test]
fn gear_model_agrees_with_fixed_step_rk4() {
    for fault in [None, Some(ToothFault::new(3, 0.4))] {
        let m = bench_model(fault);
        let t2 = m.mesh_period_s(1);
        // 15 T2 = 20 T1, covering the first fault pulse and the transient
        // from equilibrium; RK4 steps of T2 / 2000 put every pulse edge on
        // a step boundary.
        let t_end = 15.0 * t2;
        let y0 = m.static_equilibrium();
        let oracle = rk4(&m, y0, t_end, 30_000);
        let opts = StepperOptions::new(m.tolerances(1e-11, 1e-11));
        let mut s = Dopri5::new(&m, 0.0, y0, opts).unwrap();
        s.advance_to(t_end).unwrap();
        let b1 = m.params().half_backlash_scale_m();
        let wh = m.time_scale_rad_per_s();
        let y = s.state();
        // RK4's error at the dead-zone kinks is O(h^2) per crossing; with
        // h = T2/2000 that is ~1e-7 b1 here. Allow 1e-6 b1.
        const TOL_B1: f64 = 1e-6;
        for i in 0..4 {
            let scale = if i % 2 == 0 { b1 } else { b1 * wh };
            let e = (y[i] - oracle[i]).abs() / scale;
            assert!(e < TOL_B1, "fault {fault:?} component {i}: {e:e} b1");
        }
        if fault.is_some() {
            // Edges at T2 (fall) and 45 T2 (next rise) > 15 T2: one landing.
            assert_eq!(s.stats().discontinuities, 1);
        }
    }
}

#[test]
fn dimensionless_form_gives_the_same_trajectory() {
    for fault in [
        None,
        Some(ToothFault::new(3, 0.4)),
        Some(ToothFault::new(1, 0.3)),
    ] {
        let m = bench_model(fault);
        let d = m.dimensionless();
        let wh = m.time_scale_rad_per_s();
        let t_end = 100.0 * m.mesh_period_s(0);
        let y0 = m.static_equilibrium();
        let mut si =
            Dopri5::new(&m, 0.0, y0, StepperOptions::new(m.tolerances(1e-11, 1e-12))).unwrap();
        let q0 = d.scale_state(&m, &y0);
        let mut dl = Dopri5::new(
            &d,
            0.0,
            q0,
            StepperOptions::new(Tolerances::uniform(1e-11, 1e-12)),
        )
        .unwrap();
        for k in 1..=10 {
            let t = t_end * k as f64 / 10.0;
            si.advance_to(t).unwrap();
            dl.advance_to(t * wh).unwrap();
            let a = d.scale_state(&m, si.state());
            let b = dl.state();
            for i in 0..4 {
                // Both integrate to 1e-11; the periodic regime does not
                // amplify differences. Agreement in units of b1.
                assert!(
                    (a[i] - b[i]).abs() < 1e-7,
                    "fault {fault:?} t {t} comp {i}: {} vs {}",
                    a[i],
                    b[i]
                );
            }
        }
    }
}
