//! The recording path's shortcut (issue 13): the steady state stored as
//! the healthy orbit plus one window per fault pulse (`model::tiled`) and
//! the forces streamed into the synthesis (`Synthesiser::run_streaming`),
//! against full integrations at a tight tolerance.

use gearfault::gearbox::Gearbox;
use gearfault::model::recording::{BenchRecordingOptions, RecordingPlan};
use gearfault::model::simulate::{observe_on_grid, UniformGrid};
use gearfault::model::synthesis::{NoiseSpec, SynthesisOptions};
use gearfault::model::tiled::TiledOrbit;
use gearfault::model::{GearModel, ModelParams, Speed, ToothFault, SYNTHESIS_RTOL};

fn bench_model(speed: Speed, degree: f64) -> GearModel {
    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let fault = (degree > 0.0).then(|| ToothFault::new(3, degree));
    GearModel::new(p, speed, fault).unwrap()
}

fn max_abs_diff(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(p, q)| [(p[0] - q[0]).abs(), (p[1] - q[1]).abs()])
        .fold(0.0, f64::max)
}

/// At the bench point, 12 s at 4096 Hz (three faulty forcing periods):
/// the forces on the tiled steady state agree with a full rtol-1e-10 run
/// within 5e-3 N, as the full run at the synthesis tolerance does
/// (~2.4e-3 N), with one window per faulty period, for a fraction of the
/// steps.
#[test]
fn tiled_forces_equal_a_tight_full_simulation() {
    let grid = UniformGrid {
        start_s: 0.0,
        step_s: 1.0 / 4096.0,
        len: 12 * 4096,
    };
    for degree in [0.0, 0.4] {
        let m = bench_model(Speed::InputRpm(35.0), degree);
        let mut reference = vec![[0.0; 2]; grid.len];
        observe_on_grid(
            &m,
            &grid,
            m.tolerances(1e-10, 1e-10),
            u64::MAX,
            |i, t, y| reference[i] = m.mesh_forces_n(t, y),
        )
        .unwrap();
        let tol = m.tolerances(SYNTHESIS_RTOL, SYNTHESIS_RTOL);
        let orbit = TiledOrbit::build(&m, tol, grid.end_s())
            .unwrap()
            .expect("periodic at the bench point");
        let mut walker = orbit.walker();
        let mut y = [0.0; 4];
        let tiled: Vec<[f64; 2]> = (0..grid.len)
            .map(|i| {
                let t = grid.time_s(i);
                walker.state_at(t, &mut y);
                m.mesh_forces_n(t, &y)
            })
            .collect();
        let err = max_abs_diff(&tiled, &reference);
        let mut full = vec![[0.0; 2]; grid.len];
        let full_stats = observe_on_grid(&m, &grid, tol, u64::MAX, |i, t, y| {
            full[i] = m.mesh_forces_n(t, y)
        })
        .unwrap();
        let err_full = max_abs_diff(&full, &reference);
        eprintln!(
            "degree {degree}: tiled max error {err:.2e} N ({} steps, integrated to {:.3} s, {} windows of at most {:.3} s); full {err_full:.2e} N ({} steps)",
            orbit.stats.accepted_steps,
            orbit.prefix_end_s(),
            orbit.window_count(),
            orbit.longest_window_s(),
            full_stats.accepted_steps
        );
        assert!(err < 5e-3, "degree {degree}: {err} N");
        assert_eq!(orbit.window_count(), usize::from(degree > 0.0));
        assert!(orbit.stats.accepted_steps * 5 < full_stats.accepted_steps);
    }
}

/// A chaotic response (Omega1 = 0.64) has no tiled steady state.
#[test]
fn chaotic_response_is_not_tiled() {
    let m = bench_model(Speed::Omega1(0.64), 0.0);
    let end = 400.0 * m.mesh_period_s(0);
    let orbit = TiledOrbit::build(&m, m.tolerances(1e-6, 1e-6), end).unwrap();
    assert!(orbit.is_none());
}

fn recording_options(shortcut: bool, rtol: f64, seconds: f64) -> BenchRecordingOptions {
    BenchRecordingOptions {
        duration_s: seconds,
        rtol,
        periodic_shortcut: shortcut,
        synthesis: SynthesisOptions {
            noise: NoiseSpec::Off,
            ..SynthesisOptions::default()
        },
        ..BenchRecordingOptions::default()
    }
}

/// The default recording (tiled, streamed) against the full integration
/// at rtol 1e-10, noise off, 12 s of the bench point: within 5e-5 m/s^2
/// (measured ~2e-5, as the full run at the synthesis tolerance; the bench
/// file's sensor noise is 5e-3), and the same bits on a second run.
#[test]
fn default_recording_is_within_the_full_runs_error() {
    let sensor = Gearbox::seed_bench().sensor.unwrap();
    for degree in [0.0, 0.4] {
        let m = bench_model(Speed::InputRpm(35.0), degree);
        let run = |shortcut, rtol| {
            RecordingPlan::new(&sensor, &recording_options(shortcut, rtol, 12.0))
                .unwrap()
                .run(&m, "test")
                .unwrap()
        };
        let reference = run(false, 1e-10);
        let full = run(false, SYNTHESIS_RTOL);
        let fast = run(true, SYNTHESIS_RTOL);
        let again = run(true, SYNTHESIS_RTOL);
        assert_eq!(fast.recording, again.recording);
        let diff = |a: &gearfault::recording::Recording| {
            a.channels
                .iter()
                .zip(&reference.recording.channels)
                .flat_map(|(p, q)| p.samples.iter().zip(&q.samples).map(|(u, v)| (u - v).abs()))
                .fold(0.0, f64::max)
        };
        let (e_fast, e_full) = (diff(&fast.recording), diff(&full.recording));
        eprintln!(
            "degree {degree}: default {e_fast:.2e} m/s^2 ({} steps), full {e_full:.2e} m/s^2 ({} steps) against rtol 1e-10",
            fast.stats.accepted_steps, full.stats.accepted_steps
        );
        assert_eq!(
            fast.recording.channels[0].samples.len(),
            full.recording.channels[0].samples.len()
        );
        assert!(e_fast < 5e-5, "degree {degree}: {e_fast}");
        assert!(fast.stats.accepted_steps * 5 < full.stats.accepted_steps);
    }
}
