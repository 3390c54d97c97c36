//! The periodic shortcut of the model runs (`simulate::observe_on_grid_periodic`,
//! the bifurcation sweep's): against full integrations at a tight tolerance.

use gearfault::gearbox::Gearbox;
use gearfault::model::simulate::{
    observe_on_grid, observe_on_grid_periodic, UniformGrid, PERIODICITY_TOLERANCE,
};
use gearfault::model::{GearModel, ModelParams, Speed, ToothFault, SYNTHESIS_RTOL};

fn bench_model(speed: Speed, degree: f64) -> GearModel {
    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let fault = (degree > 0.0).then(|| ToothFault::new(3, degree));
    GearModel::new(p, speed, fault).unwrap()
}

/// Mesh forces on `grid`, full integration at `rtol`.
fn full_forces(m: &GearModel, grid: &UniformGrid, rtol: f64) -> Vec<[f64; 2]> {
    let mut f = vec![[0.0; 2]; grid.len];
    observe_on_grid(m, grid, m.tolerances(rtol, rtol), u64::MAX, |i, t, y| {
        f[i] = m.mesh_forces_n(t, y)
    })
    .unwrap();
    f
}

/// At the bench point (35 r/min), 12 s at 4096 Hz (three faulty forcing
/// periods of 4.1 s): the tiled forces agree with a full rtol-1e-10 run
/// within 5e-3 N (the full run at the synthesis tolerance is off by
/// ~2.4e-3 N, `SYNTHESIS_RTOL`'s note), every sample is observed once in
/// order, and the shortcut costs a fraction of the steps.
#[test]
fn tiled_forces_equal_a_tight_full_simulation() {
    let grid = UniformGrid {
        start_s: 0.0,
        step_s: 1.0 / 4096.0,
        len: 12 * 4096,
    };
    for degree in [0.0, 0.4] {
        let m = bench_model(Speed::InputRpm(35.0), degree);
        let reference = full_forces(&m, &grid, 1e-10);
        let mut f = vec![[f64::NAN; 2]; grid.len];
        let mut expected = 0;
        let tol = m.tolerances(SYNTHESIS_RTOL, SYNTHESIS_RTOL);
        let (stats, run) = observe_on_grid_periodic(&m, &grid, tol, u64::MAX, |i, t, y| {
            assert_eq!(i, expected);
            assert_eq!(t, grid.time_s(i));
            expected += 1;
            f[i] = m.mesh_forces_n(t, y);
        })
        .unwrap();
        assert_eq!(expected, grid.len);
        assert!(run.periodic, "degree {degree}: {run:?}");
        assert!(run.return_distance <= PERIODICITY_TOLERANCE);
        let err = f
            .iter()
            .zip(&reference)
            .flat_map(|(a, b)| [(a[0] - b[0]).abs(), (a[1] - b[1]).abs()])
            .fold(0.0, f64::max);
        let mut plain = vec![[0.0; 2]; grid.len];
        let full = observe_on_grid(&m, &grid, tol, u64::MAX, |i, t, y| {
            plain[i] = m.mesh_forces_n(t, y)
        })
        .unwrap();
        let err_full = plain
            .iter()
            .zip(&reference)
            .flat_map(|(a, b)| [(a[0] - b[0]).abs(), (a[1] - b[1]).abs()])
            .fold(0.0, f64::max);
        eprintln!(
            "degree {degree}: tiled max error {err:.2e} N ({} steps, tile at {:.3} s, return {:.1e}); full {err_full:.2e} N ({} steps)",
            stats.accepted_steps, run.tile_start_s, run.return_distance, full.accepted_steps
        );
        assert!(err < 5e-3, "degree {degree}: {err} N");
        assert!(stats.accepted_steps * 2 < full.accepted_steps);
    }
}

/// A chaotic response (Omega1 = 0.64, MODEL.md 7) never returns within the
/// tolerance: the shortcut integrates everything and says so.
#[test]
fn chaotic_response_is_integrated_in_full() {
    let m = bench_model(Speed::Omega1(0.64), 0.0);
    let t1 = m.mesh_period_s(0);
    let grid = UniformGrid {
        start_s: 0.0,
        step_s: t1 / 16.0,
        len: 16 * 400,
    };
    let mut count = 0;
    let (_, run) =
        observe_on_grid_periodic(&m, &grid, m.tolerances(1e-8, 1e-8), u64::MAX, |_, _, _| {
            count += 1
        })
        .unwrap();
    assert_eq!(count, grid.len);
    assert!(!run.periodic);
    assert!(run.return_distance > 1e3 * PERIODICITY_TOLERANCE, "{run:?}");
}

mod sweep {
    use gearfault::gearbox::Gearbox;
    use gearfault::model::bifurcation::{bifurcation_sweep, BifurcationOptions};
    use gearfault::model::orbit::OrbitClass;
    use gearfault::model::{ModelParams, ToothFault, DEFAULT_FAULT_DEGREE};

    /// At four speeds away from bifurcations (periodic low and high
    /// speeds, the chaotic band at 0.64) the sweep's shortcut leaves each
    /// point's classification as the full integration gives it, saves
    /// steps where the orbit is periodic, and changes nothing, bit for bit,
    /// where it is not. (Marginal points near bifurcations can change:
    /// docs/model.md, "Speed", lists the 17 of the 500-point sweep.)
    #[test]
    fn shortcut_keeps_every_class_and_skips_only_periodic_work() {
        let params = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
        let mut options = BifurcationOptions {
            from: 0.1,
            to: 1.5,
            points: 1,
            fault: Some(ToothFault::new(3, DEFAULT_FAULT_DEGREE)),
            ..BifurcationOptions::default()
        };
        assert!(options.periodic_shortcut, "on by default");
        let (mut periodic, mut chaotic, mut saved, mut total) = (0, 0, 0, 0);
        for omega1 in [0.1, 0.31, 0.64, 1.4] {
            options.from = omega1;
            options.periodic_shortcut = true;
            let fast = bifurcation_sweep(&params, &options, || {}).unwrap();
            options.periodic_shortcut = false;
            let full = bifurcation_sweep(&params, &options, || {}).unwrap();
            for (a, b) in fast.iter().zip(&full) {
                eprintln!(
                    "Omega1 {omega1} faulty {}: {:?} {} pts, {} vs {} steps",
                    a.faulty, a.class, a.distinct_points, a.steps, b.steps
                );
                assert!(a.error.is_none() && b.error.is_none());
                assert_eq!(a.class, b.class, "Omega1 {omega1} faulty {}", a.faulty);
                assert_eq!(a.distinct_points, b.distinct_points);
                match a.class {
                    Some(OrbitClass::Periodic { .. }) => {
                        periodic += 1;
                        assert!(a.steps <= b.steps);
                        saved += b.steps - a.steps;
                        total += b.steps;
                        // Strobes within the classification's floor tolerance.
                        let d = a
                            .x1_over_b1
                            .iter()
                            .zip(&b.x1_over_b1)
                            .map(|(p, q)| (p - q).abs())
                            .fold(0.0, f64::max);
                        assert!(d < 1e-3, "strobes moved by {d} b1");
                    }
                    _ => {
                        chaotic += 1;
                        assert_eq!(a, b, "a non-periodic point must be untouched");
                    }
                }
            }
        }
        assert!(
            periodic >= 4 && chaotic >= 2,
            "{periodic} periodic, {chaotic} not"
        );
        // Periodic points from equilibrium settle within a few hundred T1
        // of the 1600: the shortcut saves most of their steps.
        assert!(2 * saved > total, "saved {saved} of {total} steps");
    }
}
