//! Gear-model benchmarks: our Dopri5 against `ode_solvers`' Dopri5 on the
//! same dimensionless right-hand side and tolerance (400 T1 at Omega1 =
//! 0.31, healthy and faulty, error against the SciPy DOP853 reference in
//! fixtures/scipy_model), and the bench-point mesh-force fast path (50 s at
//! 35 r/min). Work counts and errors are printed once before timing.
//!
//! cargo bench --features bench --bench model -- --warm-up-time 1 --measurement-time 3

use criterion::{criterion_group, criterion_main, Criterion};
use gearfault::gearbox::Gearbox;
use gearfault::model::integrator::{Dopri5, OdeSystem, StepperOptions, Tolerances};
use gearfault::model::simulate::UniformGrid;
use gearfault::model::{
    mesh_forces_on_grid, DimensionlessGearModel, GearModel, ModelParams, Speed, ToothFault,
    SYNTHESIS_RTOL,
};
use ode_solvers::{dop_shared::OutputType, dopri5::Dopri5 as OdeDopri5, System, Vector4};
use std::hint::black_box;

/// Tolerance of the comparison (rtol = atol on the dimensionless states).
const TOL: f64 = 1e-8;

struct Wrapped<'a>(&'a DimensionlessGearModel);

impl System<f64, Vector4<f64>> for Wrapped<'_> {
    fn system(&self, t: f64, y: &Vector4<f64>, dy: &mut Vector4<f64>) {
        let mut d = [0.0; 4];
        self.0.rhs(t, &[y[0], y[1], y[2], y[3]], &mut d);
        dy.copy_from_slice(&d);
    }
}

fn model(omega1: f64, fault: bool, rpm: Option<f64>) -> GearModel {
    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let speed = rpm.map_or(Speed::Omega1(omega1), Speed::InputRpm);
    GearModel::new(p, speed, fault.then(|| ToothFault::new(3, 0.4))).unwrap()
}

fn ours(d: &DimensionlessGearModel, q0: [f64; 4], tau_end: f64) -> ([f64; 4], (u64, u64, u64)) {
    let opts = StepperOptions::new(Tolerances::uniform(TOL, TOL));
    let mut s = Dopri5::new(d, 0.0, q0, opts).unwrap();
    s.advance_to(tau_end).unwrap();
    let st = s.stats();
    (
        *s.state(),
        (st.accepted_steps, st.rejected_steps, st.rhs_evaluations),
    )
}

/// ode_solvers from `a` to `b`; `piecewise` restarts at every pulse edge.
fn theirs(
    d: &DimensionlessGearModel,
    q0: [f64; 4],
    tau_end: f64,
    piecewise: bool,
) -> ([f64; 4], (u64, u64, u64)) {
    let mut edges = vec![0.0];
    if piecewise {
        let mut t = 0.0;
        while let Some(e) = d.next_discontinuity(t) {
            if e >= tau_end {
                break;
            }
            edges.push(e);
            t = e;
        }
    }
    edges.push(tau_end);
    let mut y = Vector4::new(q0[0], q0[1], q0[2], q0[3]);
    let mut work = (0, 0, 0);
    for w in edges.windows(2) {
        let span = w[1] - w[0];
        let mut s = OdeDopri5::from_param(
            Wrapped(d),
            w[0],
            w[1],
            span,
            y,
            TOL,
            TOL,
            0.9,
            0.04,
            0.2,
            10.0,
            span,
            0.0,
            u32::MAX,
            1000,
            OutputType::Dense,
        );
        let st = s.integrate().unwrap();
        y = *s.y_out().last().unwrap();
        work.0 += st.accepted_steps as u64;
        work.1 += st.rejected_steps as u64;
        work.2 += st.num_eval as u64;
    }
    ([y[0], y[1], y[2], y[3]], work)
}

/// Final state of the SciPy reference (SI) for the healthy/faulty case.
fn reference_final(fault: bool) -> [f64; 4] {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/scipy_model/reference.json"
    ))
    .unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let last = v["cases"][usize::from(fault)]["samples"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()
        .clone();
    std::array::from_fn(|i| last[i + 1].as_f64().unwrap())
}

fn max_err(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    (0..4).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max)
}

fn bench_comparison(c: &mut Criterion) {
    for fault in [false, true] {
        let m = model(0.31, fault, None);
        let d = m.dimensionless();
        let q0 = d.scale_state(&m, &m.static_equilibrium());
        let tau_end = 400.0 * m.mesh_period_s(0) * m.time_scale_rad_per_s();
        let reference = d.scale_state(&m, &reference_final(fault));
        let (a, wa) = ours(&d, q0, tau_end);
        let (b, wb) = theirs(&d, q0, tau_end, false);
        eprintln!(
            "400 T1, Omega1 0.31, fault {fault}, tol {TOL:e}: ours steps {} rejected {} rhs {} err {:.2e} b1; ode_solvers steps {} rejected {} rhs {} err {:.2e} b1",
            wa.0, wa.1, wa.2, max_err(&a, &reference), wb.0, wb.1, wb.2, max_err(&b, &reference)
        );
        let name = if fault { "faulty" } else { "healthy" };
        c.bench_function(&format!("400T1_{name}_ours"), |bch| {
            bch.iter(|| ours(black_box(&d), q0, tau_end))
        });
        c.bench_function(&format!("400T1_{name}_ode_solvers"), |bch| {
            bch.iter(|| theirs(black_box(&d), q0, tau_end, false))
        });
        if fault {
            let (p, wp) = theirs(&d, q0, tau_end, true);
            eprintln!(
                "  ode_solvers restarted at every pulse edge: steps {} rejected {} rhs {} err {:.2e} b1",
                wp.0, wp.1, wp.2, max_err(&p, &reference)
            );
            c.bench_function("400T1_faulty_ode_solvers_piecewise", |bch| {
                bch.iter(|| theirs(black_box(&d), q0, tau_end, true))
            });
        }
    }
}

fn bench_point(c: &mut Criterion) {
    // 50 s at 35 r/min, mesh forces at 8 x 512 Hz for synthesis.
    let grid = UniformGrid {
        start_s: 0.0,
        step_s: 1.0 / 4096.0,
        len: 50 * 4096,
    };
    for (fault, rtol) in [
        (false, SYNTHESIS_RTOL),
        (true, SYNTHESIS_RTOL),
        (true, 1e-8),
    ] {
        let m = model(0.0, fault, Some(35.0));
        let tol = m.tolerances(rtol, rtol);
        let (mut f12, mut f34) = (vec![0.0; grid.len], vec![0.0; grid.len]);
        let st = mesh_forces_on_grid(&m, &grid, tol, &mut f12, &mut f34).unwrap();
        eprintln!("bench point 50 s, 35 r/min, fault {fault}, rtol {rtol:e}: {st:?}");
        let name = format!("bench_point_50s_fault_{fault}_rtol_{rtol:e}");
        c.bench_function(&name, |bch| {
            bch.iter(|| mesh_forces_on_grid(black_box(&m), &grid, tol, &mut f12, &mut f34).unwrap())
        });
    }
}

/// ode_solvers' Dopri5 on issue 13's bench case: 50 s at 35 r/min, the
/// dimensionless model at rtol = atol = [`SYNTHESIS_RTOL`] (ours: the same
/// in b1 units), dense output every 1/4096 s (the synthesis force grid),
/// restarted at every pulse edge when faulty (it cannot land on them
/// otherwise), stiffness detection off (the step sits on the stability
/// boundary, where its detector would stop the run). Integration alone,
/// against our whole `gearfault simulate -o` process (docs/model.md,
/// "Speed"). The error is the final state's against our rtol-1e-10 run.
fn bench_point_ode_solvers(c: &mut Criterion) {
    fn run(
        d: &DimensionlessGearModel,
        q0: [f64; 4],
        tau_end: f64,
        dtau: f64,
    ) -> ([f64; 4], (u64, u64, u64), usize) {
        let mut edges = vec![0.0];
        let mut t = 0.0;
        while let Some(e) = d.next_discontinuity(t) {
            if e >= tau_end {
                break;
            }
            edges.push(e);
            t = e;
        }
        edges.push(tau_end);
        let mut y = Vector4::new(q0[0], q0[1], q0[2], q0[3]);
        let (mut work, mut samples) = ((0, 0, 0), 0);
        for w in edges.windows(2) {
            let mut s = OdeDopri5::from_param(
                Wrapped(d),
                w[0],
                w[1],
                dtau,
                y,
                SYNTHESIS_RTOL,
                SYNTHESIS_RTOL,
                0.9,
                0.04,
                0.2,
                10.0,
                w[1] - w[0],
                0.0,
                u32::MAX,
                u32::MAX,
                OutputType::Dense,
            );
            let st = s.integrate().unwrap();
            y = *s.y_out().last().unwrap();
            samples += s.y_out().len();
            work.0 += st.accepted_steps as u64;
            work.1 += st.rejected_steps as u64;
            work.2 += st.num_eval as u64;
        }
        ([y[0], y[1], y[2], y[3]], work, samples)
    }
    for fault in [false, true] {
        let m = model(0.0, fault, Some(35.0));
        let d = m.dimensionless();
        let wh = m.time_scale_rad_per_s();
        let q0 = d.scale_state(&m, &m.static_equilibrium());
        let tau_end = 50.0 * wh;
        let dtau = wh / 4096.0;
        let mut r = Dopri5::new(
            &d,
            0.0,
            q0,
            StepperOptions::new(Tolerances::uniform(1e-10, 1e-10)),
        )
        .unwrap();
        r.advance_to(tau_end).unwrap();
        let (q, w, samples) = run(&d, q0, tau_end, dtau);
        eprintln!(
            "bench point 50 s, 35 r/min, fault {fault}, tol {SYNTHESIS_RTOL:e}: ode_solvers Dopri5 steps {} rejected {} rhs {} ({samples} dense samples) final-state err {:.2e} b1 against rtol 1e-10",
            w.0, w.1, w.2, max_err(&q, r.state())
        );
        c.bench_function(
            &format!("bench_point_50s_fault_{fault}_ode_solvers"),
            |bch| bch.iter(|| run(black_box(&d), q0, tau_end, dtau)),
        );
    }
}

criterion_group!(
    benches,
    bench_comparison,
    bench_point,
    bench_point_ode_solvers
);
criterion_main!(benches);
