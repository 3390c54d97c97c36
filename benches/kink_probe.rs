//! Issue 13, sixth session: what bounds the sweep's step? A probe, not a
//! production path. At sweep points (Omega1 0.3-1.3, healthy and faulty)
//! the dimensionless model is integrated over the sweep's record length by
//!
//! - `plain`: Dormand-Prince on the model as it is (the dead-zone kinks
//!   |x| = b inside steps, handled by the step-size controller: what the
//!   sweeps do), and
//! - `landed`: Dormand-Prince on the model with each mesh's contact branch
//!   frozen over a step (the right-hand side smooth within the step); a
//!   step whose end state is on another branch is cut at the crossing,
//!   located on the step's dense output, and the integration restarts
//!   there on the new branch with the step size it had (one extra
//!   right-hand side per contact change, no shrinking cascade).
//!
//! For each it prints accepted and rejected steps, right-hand sides per
//! T1, the mean w_h h, the contact changes, and the strobes' largest
//! error (b1) over the first 20 T1 against plain at rtol 1e-11. A
//! tolerance scan of `landed` (rtol 1e-2 ... 1e-6) shows whether the
//! smooth pieces' step follows the tolerance (accuracy-limited: a
//! fifth-order step grows 10^(1/5) = 1.58x per decade) or saturates
//! (stability-limited: where a Rosenbrock / stabilised method would win).
//! `cargo bench --features bench --bench kink_probe` (about a minute);
//! `KINK_PROBE_GROUPS=1` prints the linear part's stiffness and damping
//! groups instead (for its modes: docs/model.md "Speed", sixth session).

use gearfault::gearbox::Gearbox;
use gearfault::model::dynamics::DimensionlessGearModel;
use gearfault::model::integrator::dopri5::Dopri5;
use gearfault::model::integrator::{IntegratorStats, OdeSystem, StepperOptions, Tolerances};
use gearfault::model::{GearModel, ModelParams, Speed, ToothFault, DEFAULT_FAULT_DEGREE};
use std::f64::consts::PI;

const ATOL: f64 = 1e-8;

/// Contact branch of x against the half clearance b: 1 drive flank, 0
/// apart, -1 back flank (`ContactState::of`).
fn branch(x: f64, b: f64) -> i8 {
    if x > b {
        1
    } else if x < -b {
        -1
    } else {
        0
    }
}

/// The dimensionless right-hand side with the dead zone's branch fixed.
struct Frozen<'a> {
    m: &'a DimensionlessGearModel,
    branch: [i8; 2],
}

impl OdeSystem<4> for Frozen<'_> {
    fn rhs(&self, tau: f64, q: &[f64; 4], dq: &mut [f64; 4]) {
        let m = self.m;
        let mut rel_k = [0, 1].map(|s| 1.0 + m.eps[s] * (m.omega[s] * tau + m.phase_k[s]).sin());
        if let Some((stage, alpha, pulse)) = &m.fault {
            if pulse.is_on(tau) {
                rel_k[*stage] -= alpha;
            }
        }
        let f = |x: f64, b: f64, br: i8| match br {
            1 => x - b,
            -1 => x + b,
            _ => 0.0,
        };
        let g1 = rel_k[0] * f(q[0], m.beta[0], self.branch[0]);
        let g2 = rel_k[1] * f(q[2], m.beta[1], self.branch[1]);
        let e = [0, 1]
            .map(|s| -m.error[s] * m.omega[s].powi(2) * (m.omega[s] * tau + m.phase_e[s]).sin());
        let (k, c) = (&m.kappa, &m.gamma);
        dq[0] = q[1];
        dq[1] = m.load[0] - k[0][0] * g1 - c[0][0] * q[1] + k[0][1] * g2 + c[0][1] * q[3] - e[0];
        dq[2] = q[3];
        dq[3] = m.load[1] + k[1][0] * g1 + c[1][0] * q[1] - k[1][1] * g2 - c[1][1] * q[3] - e[1];
    }

    fn next_discontinuity(&self, tau: f64) -> Option<f64> {
        self.m.fault.map(|(_, _, p)| p.next_edge(tau))
    }
}

#[derive(Default, Clone, Copy)]
struct Work {
    stats: IntegratorStats,
    kinks: u64,
}

impl Work {
    fn add(&mut self, s: IntegratorStats) {
        self.stats.accepted_steps += s.accepted_steps;
        self.stats.rejected_steps += s.rejected_steps;
        self.stats.rhs_evaluations += s.rhs_evaluations;
    }
}

fn options(rtol: f64, h0: Option<f64>) -> StepperOptions<4> {
    let mut o = StepperOptions::new(Tolerances::uniform(rtol, ATOL));
    o.initial_step = h0;
    o
}

/// Plain Dormand-Prince: strobes at k T, k = 1..=n.
fn plain(
    m: &DimensionlessGearModel,
    y0: [f64; 4],
    period: f64,
    n: usize,
    rtol: f64,
) -> (Vec<[f64; 4]>, Work) {
    let mut st = Dopri5::new(m, 0.0, y0, options(rtol, None)).expect("stepper");
    let mut out = Vec::with_capacity(n);
    let end = n as f64 * period;
    let mut k = 1;
    while k <= n {
        st.step(end).expect("step");
        while k <= n && k as f64 * period <= st.t() {
            let mut y = [0.0; 4];
            if !st.dense_into(k as f64 * period, &mut y) {
                y = *st.state();
            }
            out.push(y);
            k += 1;
        }
    }
    let mut w = Work::default();
    w.add(st.stats());
    (out, w)
}

/// Frozen-branch Dormand-Prince with restarts at contact changes.
fn landed(
    m: &DimensionlessGearModel,
    y0: [f64; 4],
    period: f64,
    n: usize,
    rtol: f64,
) -> (Vec<[f64; 4]>, Work) {
    let beta = m.beta;
    let br = |y: &[f64; 4]| [branch(y[0], beta[0]), branch(y[2], beta[1])];
    let mut st =
        Dopri5::new(Frozen { m, branch: br(&y0) }, 0.0, y0, options(rtol, None)).expect("stepper");
    let mut out = Vec::with_capacity(n);
    let end = n as f64 * period;
    let mut k = 1;
    let mut work = Work::default();
    let mut y = [0.0; 4];
    while k <= n {
        st.step(end).expect("step");
        let (t0, t1) = st.dense_interval();
        let frozen = st.system().branch;
        let now = br(st.state());
        // Earliest crossing among the meshes whose branch changed.
        let mut cut: Option<(f64, usize, i8)> = None;
        for s in 0..2 {
            if now[s] == frozen[s] || t1 <= t0 {
                continue;
            }
            let o = frozen[s];
            let side = if o == 0 { now[s] } else { o };
            let bound = f64::from(side) * beta[s];
            let g = |t: f64, y: &mut [f64; 4]| {
                st.dense_into(t, y);
                y[2 * s] - bound
            };
            let (mut a, mut b) = (t0, t1);
            let ga = g(a, &mut y);
            for _ in 0..60 {
                let mid = 0.5 * (a + b);
                if mid <= a || mid >= b {
                    break;
                }
                if (g(mid, &mut y) > 0.0) == (ga > 0.0) {
                    a = mid;
                } else {
                    b = mid;
                }
            }
            let new = if o == 0 { side } else { 0 };
            if cut.is_none_or(|(tc, _, _)| b < tc) {
                cut = Some((b, s, new));
            }
        }
        let t_valid = cut.map_or(t1, |(tc, _, _)| tc);
        while k <= n && k as f64 * period <= t_valid {
            if !st.dense_into(k as f64 * period, &mut y) {
                y = *st.state();
            }
            out.push(y);
            k += 1;
        }
        if let Some((tc, s, new)) = cut {
            work.kinks += 1;
            let mut yc = [0.0; 4];
            st.dense_into(tc, &mut yc);
            let mut b = frozen;
            b[s] = new;
            let other = 1 - s;
            b[other] = br(&yc)[other];
            let h = st.step_size();
            work.add(st.stats());
            st = Dopri5::new(Frozen { m, branch: b }, tc, yc, options(rtol, Some(h)))
                .expect("restart");
        }
    }
    work.add(st.stats());
    (out, work)
}

fn max_err(a: &[[f64; 4]], b: &[[f64; 4]], n: usize) -> f64 {
    a.iter()
        .zip(b)
        .take(n)
        .flat_map(|(p, q)| [(p[0] - q[0]).abs(), (p[2] - q[2]).abs()])
        .fold(0.0, f64::max)
}

fn main() {
    let params = ModelParams::from_gearbox(&Gearbox::seed_bench()).expect("seed bench");
    let t1_count = 400usize;
    let err_strobes = 20usize;
    if std::env::var_os("KINK_PROBE_GROUPS").is_some() {
        // The linear part's groups (both meshes in contact, mean
        // stiffness), for its eigenvalues (modes and damping ratios).
        let m = GearModel::new(params.clone(), Speed::Omega1(0.3), None).expect("model");
        let d = m.dimensionless();
        println!("kappa {:?} gamma {:?}", d.kappa, d.gamma);
        return;
    }
    println!(
        "point           way      rtol     acc      rej      rhs/T1  w_h h   kinks/T1  err20 (b1)"
    );
    for &omega in &[0.3, 0.5, 0.7, 0.9, 1.1, 1.3] {
        for faulty in [false, true] {
            let fault = faulty.then(|| ToothFault::new(3, DEFAULT_FAULT_DEGREE));
            let model = GearModel::new(params.clone(), Speed::Omega1(omega), fault).expect("model");
            let dm = model.dimensionless();
            let y0 = dm.scale_state(&model, &model.static_equilibrium());
            let period = 2.0 * PI / dm.omega[0];
            let (reference, _) = plain(&dm, y0, period, err_strobes, 1e-11);
            let label = format!("{omega:.1} {}", if faulty { "F" } else { "H" });
            let row = |way: &str, rtol: f64, s: &[[f64; 4]], w: Work| {
                let st = w.stats;
                let tau = t1_count as f64 * period;
                println!(
                    "{label:15} {way:8} {rtol:7.0e} {:8} {:8} {:7.1} {:7.3} {:8.2} {:10.2e}",
                    st.accepted_steps,
                    st.rejected_steps,
                    st.rhs_evaluations as f64 / t1_count as f64,
                    tau / (st.accepted_steps + st.rejected_steps) as f64,
                    w.kinks as f64 / t1_count as f64,
                    max_err(s, &reference, err_strobes),
                );
            };
            for rtol in [1e-3, 1e-4] {
                let (s, w) = plain(&dm, y0, period, t1_count, rtol);
                row("plain", rtol, &s, w);
            }
            for rtol in [1e-2, 1e-3, 1e-4, 1e-5, 1e-6] {
                let (s, w) = landed(&dm, y0, period, t1_count, rtol);
                row("landed", rtol, &s, w);
            }
        }
    }
}
