//! Bifurcation sweep benchmark (issues 3 and 13): 500 values of Omega1 in
//! 0.1-1.5, each 1200 T1 of transient and 400 T1 recorded, healthy and
//! faulty, on rayon's global pool (all cores), with the periodic shortcut
//! and without (the default); every point's period / class / 0-1 verdict is
//! compared between the two. Then issue 13's one-core case (100 points x
//! healthy + faulty x 1600 T1, one thread; compare benches/peers.py's numba
//! RK4), and single orbit analyses at MODEL.md's full lengths. One timed
//! run each (seconds, too long for criterion's sampling):
//! `cargo bench --bench bifurcation`. `BIFURCATION_ULP=1` adds the default
//! sweep with the input torque one ulp up, to count the points a last-bit
//! perturbation reclassifies.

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
        "{label}: {} x (healthy + faulty), {:?} + {:?}, rtol {:e}, shortcut {}, {} threads: {:.2} s wall, {cpu:.2} s CPU, {steps} accepted steps, {} rejected, {} rhs, {failed} failed",
        options.points,
        options.transient,
        options.record,
        options.rtol,
        options.periodic_shortcut,
        rayon::current_num_threads(),
        elapsed.as_secs_f64(),
        points.iter().map(|p| p.rejected_steps).sum::<u64>(),
        points.iter().map(|p| p.rhs_evaluations).sum::<u64>(),
    );
    points
}

/// Per-point comparison of two sweeps: the class (period or regime), the
/// distinct point count and which side of the chaos threshold K falls.
fn compare(a: &[BifurcationPoint], b: &[BifurcationPoint]) {
    let mut differ = 0;
    for (p, q) in a.iter().zip(b) {
        let same = p.class == q.class && p.distinct_points == q.distinct_points;
        if !same {
            differ += 1;
            println!(
                "  differs: Omega1 {:.4} faulty {}: {:?} ({} pts, K {:?}) vs {:?} ({} pts, K {:?})",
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
    }
    let periodic = a
        .iter()
        .filter(|p| {
            matches!(
                p.class,
                Some(gearfault::model::orbit::OrbitClass::Periodic { .. })
            )
        })
        .count();
    println!(
        "  {} of {} points classified the same ({periodic} periodic)",
        a.len() - differ,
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
    let fast = sweep(
        &params,
        &BifurcationOptions {
            periodic_shortcut: true,
            ..options.clone()
        },
        "bifurcation",
    );
    let full = sweep(&params, &options, "bifurcation");
    compare(&full, &fast);
    if std::env::var_os("BIFURCATION_ULP").is_some() {
        // How many points a last-bit change moves, for comparison with the
        // shortcut's: the input torque one ulp up (load and equilibrium
        // change by ~1e-16 relative), as any reordering of the right-hand
        // side's arithmetic would perturb the trajectories.
        let mut nudged = params.clone();
        nudged.input_torque_n_m = nudged.input_torque_n_m.next_up();
        let perturbed = sweep(&nudged, &options, "bifurcation, input torque + 1 ulp");
        compare(&full, &perturbed);
    }
    let one_core = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    for shortcut in [true, false] {
        let o = BifurcationOptions {
            points: ONE_CORE_POINTS,
            periodic_shortcut: shortcut,
            ..options.clone()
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
