//! Bifurcation sweep benchmark (issues 3 and 13): 500 values of Omega1 in
//! 0.1-1.5, each 1200 T1 of transient and 400 T1 recorded, healthy and
//! faulty, on rayon's global pool (all cores), by the defaults (lockstep
//! ensembles with the periodic shortcut) and by the reference (one point
//! at a time, the model's own right-hand side, full integration: the
//! default before issue 13's second session); every point's period /
//! class / 0-1 verdict is compared between the two. Then issue 13's
//! one-core case (100 points x healthy + faulty x 1600 T1, one thread;
//! compare benches/peers.py's numba RK4), and single orbit analyses at
//! MODEL.md's full lengths. One timed run each (seconds, too long for
//! criterion's sampling): `cargo bench --features bench --bench bifurcation`.
//! `BIFURCATION_WAYS=1` adds the two ways alone (lockstep without the
//! shortcut, the shortcut without lockstep); `BIFURCATION_ULP=1` adds the
//! reference with the input torque one ulp up, to count the points a
//! last-bit perturbation reclassifies.

use gearfault::gearbox::Gearbox;
use gearfault::model::bifurcation::{bifurcation_sweep, BifurcationOptions, BifurcationPoint};
use gearfault::model::orbit::{analyse_orbit, OrbitOptions};
use gearfault::model::{GearModel, ModelParams, Speed, ToothFault, DEFAULT_FAULT_DEGREE};
use std::time::Instant;

/// Number of Omega1 values (issue 3).
const POINTS: usize = 500;
/// Points of the one-core comparison (issue 13).
const ONE_CORE_POINTS: usize = 100;

/// CPU time of the process (all threads, user + system), s, from
/// /proc/self/stat (Linux; clock ticks of 1/100 s): on the shared machine
/// wall time mostly measures the other load.
fn cpu_time_s() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the parenthesised command name; utime and stime are
    // fields 14 and 15 of the whole line.
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<f64> = rest
        .split_whitespace()
        .map(|x| x.parse().unwrap_or(0.0))
        .collect();
    f.get(11)
        .zip(f.get(12))
        .map_or(f64::NAN, |(u, s)| (u + s) / 100.0)
}

fn sweep(params: &ModelParams, options: &BifurcationOptions, label: &str) -> Vec<BifurcationPoint> {
    let start = Instant::now();
    let cpu = cpu_time_s();
    let points = bifurcation_sweep(params, options, || {}).expect("sweep");
    let elapsed = start.elapsed();
    let cpu = cpu_time_s() - cpu;
    let steps: u64 = points.iter().map(|p| p.steps).sum();
    let failed = points.iter().filter(|p| p.error.is_some()).count();
    println!(
        "{label}: {} x (healthy + faulty), {:?} + {:?}, rtol {:e}, shortcut {}, lockstep {}, {} threads: {:.2} s wall, {cpu:.2} s CPU, {steps} accepted steps, {} rejected, {} rhs, {failed} failed",
        options.points,
        options.transient,
        options.record,
        options.rtol,
        options.periodic_shortcut,
        options.lockstep,
        rayon::current_num_threads(),
        elapsed.as_secs_f64(),
        points.iter().map(|p| p.rejected_steps).sum::<u64>(),
        points.iter().map(|p| p.rhs_evaluations).sum::<u64>(),
    );
    points
}

/// Per-point comparison of two sweeps: which points change regime
/// (periodic / quasi-periodic / chaotic), which periodic ones change period
/// (both listed), and how many non-periodic ones only change their
/// distinct-point count (chaotic strobes move with any last-bit change).
fn compare(a: &[BifurcationPoint], b: &[BifurcationPoint]) {
    use gearfault::model::orbit::OrbitClass;
    let regime = |c: &Option<OrbitClass>| match c {
        Some(OrbitClass::Periodic { .. }) => 0,
        Some(OrbitClass::QuasiPeriodic) => 1,
        Some(OrbitClass::Chaotic) => 2,
        None => 3,
    };
    let (mut regimes, mut periods, mut counts, mut same) = (0, 0, 0, 0);
    for (p, q) in a.iter().zip(b) {
        let kind = if regime(&p.class) != regime(&q.class) {
            regimes += 1;
            "regime"
        } else if p.class != q.class {
            periods += 1;
            "period"
        } else if p.distinct_points != q.distinct_points {
            counts += 1;
            continue;
        } else {
            same += 1;
            continue;
        };
        println!(
            "  {kind} differs: Omega1 {:.4} faulty {}: {:?} ({} pts, K {:?}) vs {:?} ({} pts, K {:?})",
            p.omega1,
            p.faulty,
            p.class,
            p.distinct_points,
            p.zero_one_k,
            q.class,
            q.distinct_points,
            q.zero_one_k
        );
    }
    let periodic = a
        .iter()
        .filter(|p| matches!(p.class, Some(OrbitClass::Periodic { .. })))
        .count();
    println!(
        "  of {} points ({periodic} periodic in the first): {regimes} change regime, {periods} change period, {counts} non-periodic ones change only their distinct-point count, {same} identical in class and count",
        a.len()
    );
}

fn main() {
    // `cargo bench` passes `--bench`; ignore any other harness flags.
    let params = ModelParams::from_gearbox(&Gearbox::seed_bench()).expect("seed bench");
    let options = BifurcationOptions {
        from: 0.1,
        to: 1.5,
        points: POINTS,
        fault: Some(ToothFault::new(3, DEFAULT_FAULT_DEGREE)),
        ..BifurcationOptions::default()
    };
    let reference_options = BifurcationOptions {
        periodic_shortcut: false,
        lockstep: false,
        ..options.clone()
    };
    let fast = sweep(&params, &options, "bifurcation, defaults");
    let full = sweep(&params, &reference_options, "bifurcation, reference");
    compare(&full, &fast);
    if std::env::var_os("BIFURCATION_WAYS").is_some() {
        for (shortcut, lockstep) in [(false, true), (true, false)] {
            let o = BifurcationOptions {
                periodic_shortcut: shortcut,
                lockstep,
                ..options.clone()
            };
            compare(&full, &sweep(&params, &o, "bifurcation, one way"));
        }
    }
    if std::env::var_os("BIFURCATION_ULP").is_some() {
        // How many points a last-bit change moves, for comparison with the
        // defaults': the input torque one ulp up (load and equilibrium
        // change by ~1e-16 relative), as any reordering of the right-hand
        // side's arithmetic would perturb the trajectories.
        let mut nudged = params.clone();
        nudged.input_torque_n_m = nudged.input_torque_n_m.next_up();
        let perturbed = sweep(
            &nudged,
            &reference_options,
            "bifurcation, input torque + 1 ulp",
        );
        compare(&full, &perturbed);
    }
    let one_core = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    for o in [&options, &reference_options] {
        let o = BifurcationOptions {
            points: ONE_CORE_POINTS,
            ..o.clone()
        };
        one_core.install(|| sweep(&params, &o, "one core"));
    }
    if std::env::var_os("BIFURCATION_ORBITS").is_none() {
        println!("(set BIFURCATION_ORBITS=1 for the single orbit analyses)");
        return;
    }
    for (omega1, faulty) in [(0.31, false), (0.31, true), (0.64, false), (0.64, true)] {
        let fault = faulty.then(|| ToothFault::new(3, DEFAULT_FAULT_DEGREE));
        let model = GearModel::new(params.clone(), Speed::Omega1(omega1), fault).expect("model");
        for lyapunov in [false, true] {
            let start = Instant::now();
            let a = analyse_orbit(
                &model,
                &OrbitOptions {
                    lyapunov,
                    ..OrbitOptions::default()
                },
            )
            .expect("orbit");
            println!(
                "orbit Omega1 {omega1} {}: MODEL.md lengths, lyapunov {lyapunov}: {:.3} s, {} steps, {} -> {}",
                if faulty { "faulty" } else { "healthy" },
                start.elapsed().as_secs_f64(),
                a.stats.accepted_steps,
                a.class.label(),
                a.lyapunov_per_s.map_or("-".into(), |l| format!("{l:.1} 1/s"))
            );
        }
    }
}
