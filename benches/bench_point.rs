//! Issues 3 and 13: 50 s of the bench point (35 r/min) simulated and
//! synthesised to a 512 Hz triaxial recording. Healthy and faulty (gear 3,
//! degree 0.4): the full integration (forces at 4096 Hz, rtol 1e-6: what
//! the committed fixtures are made with), the default plan, which adds the
//! periodic shortcut (`BenchRecordingOptions::periodic_shortcut`), the
//! simulation alone both ways, and the cheaper settings whose accuracy
//! `tests/suite/fixtures_recording.rs` measures. The plan (filters) is built
//! once, outside the timing, as a caller running many models would.
//!
//! Before timing, each way's work (accepted, rejected steps, RHS
//! evaluations) and its largest mesh-force error against a full run at
//! rtol 1e-10 are printed. Peers: benches/peers.py (numba RK4, SciPy
//! DOP853), benches/model.rs (ode_solvers' Dopri5).
//!
//! cargo bench --features bench --bench bench_point -- --warm-up-time 1 --measurement-time 3

use criterion::{criterion_group, criterion_main, Criterion};
use gearfault::gearbox::Gearbox;
use gearfault::model::recording::{BenchRecordingOptions, RecordingPlan};
use gearfault::model::simulate::{observe_on_grid, observe_on_grid_periodic, UniformGrid};
use gearfault::model::{GearModel, ModelParams, Speed, ToothFault};

fn model(degree: f64) -> GearModel {
    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).expect("bench parameters");
    GearModel::new(p, Speed::InputRpm(35.0), Some(ToothFault::new(3, degree))).expect("model")
}

/// Forces on `grid` (full or shortcut) and the work.
fn forces(
    m: &GearModel,
    grid: &UniformGrid,
    rtol: f64,
    periodic: bool,
    f: &mut [[f64; 2]],
) -> gearfault::model::integrator::IntegratorStats {
    let tol = m.tolerances(rtol, rtol);
    let obs = |i: usize, t: f64, y: &[f64; 4]| f[i] = m.mesh_forces_n(t, y);
    if periodic {
        observe_on_grid_periodic(m, grid, tol, u64::MAX, obs)
            .expect("run")
            .0
    } else {
        observe_on_grid(m, grid, tol, u64::MAX, obs).expect("run")
    }
}

fn bench(c: &mut Criterion) {
    let sensor = Gearbox::seed_bench().sensor.expect("bench sensor path");
    let mut group = c.benchmark_group("bench point 50 s");
    group.sample_size(10);
    for (label, degree) in [("healthy", 0.0), ("faulty 0.4", 0.4)] {
        let m = model(degree);
        let base = RecordingPlan::new(&sensor, &BenchRecordingOptions::default()).expect("plan");
        let grid = base.force_grid();
        let mut reference = vec![[0.0; 2]; grid.len];
        forces(&m, &grid, 1e-10, false, &mut reference);
        let mut f = vec![[0.0; 2]; grid.len];
        for periodic in [false, true] {
            let st = forces(&m, &grid, 1e-6, periodic, &mut f);
            let err = f
                .iter()
                .zip(&reference)
                .flat_map(|(a, b)| [(a[0] - b[0]).abs(), (a[1] - b[1]).abs()])
                .fold(0.0, f64::max);
            eprintln!(
                "{label}, forces 8x, rtol 1e-6, periodic shortcut {periodic}: {} accepted, {} rejected, {} rhs, max force error {err:.2e} N against rtol 1e-10",
                st.accepted_steps, st.rejected_steps, st.rhs_evaluations
            );
            group.bench_function(
                format!("{label}: simulate only, forces 8x, rtol 1e-6, shortcut {periodic}"),
                |b| b.iter(|| forces(&m, &grid, 1e-6, periodic, &mut f)),
            );
        }
        for (factor, rtol, periodic) in [
            (8, 1e-6, false),
            (8, 1e-6, true),
            (8, 1e-5, false),
            (16, 1e-6, false),
        ] {
            let options = BenchRecordingOptions {
                internal_rate_factor: factor,
                rtol,
                periodic_shortcut: periodic,
                ..BenchRecordingOptions::default()
            };
            let plan = RecordingPlan::new(&sensor, &options).expect("plan");
            group.bench_function(
                format!(
                    "{label}: simulate + synthesise, forces {factor}x, rtol {rtol:e}, shortcut {periodic}"
                ),
                |b| b.iter(|| plan.run(&m, "bench").expect("run")),
            );
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
