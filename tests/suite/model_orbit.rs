//! Orbit analysis against independent references: the Lyapunov exponent of
//! linear damped oscillators (closed form -zeta wn), the variational
//! estimate against a two-trajectory Benettin estimate on the gear model in
//! chaos, and strobe counts that follow from the forcing periods.

use gearfault::gearbox::Gearbox;
use gearfault::model::integrator::{OdeSystem, Tolerances};
use gearfault::model::orbit::{
    analyse_orbit, distinct_points, lyapunov_two_trajectory, lyapunov_variational, Linearised,
    OrbitClass, OrbitError, OrbitOptions, Strobe,
};
use gearfault::model::{GearModel, ModelParams, Span, Speed, ToothFault};

/// Two uncoupled damped oscillators x'' + 2 zeta wn x' + wn^2 x = 0; the
/// largest Lyapunov exponent is -min(zeta_i wn_i) (both exponents of an
/// underdamped oscillator are -zeta wn).
struct TwoOscillators {
    zeta: [f64; 2],
    wn_rad_per_s: [f64; 2],
}

impl OdeSystem<4> for TwoOscillators {
    fn rhs(&self, _t: f64, y: &[f64; 4], d: &mut [f64; 4]) {
        for i in 0..2 {
            let (z, w) = (self.zeta[i], self.wn_rad_per_s[i]);
            d[2 * i] = y[2 * i + 1];
            d[2 * i + 1] = -2.0 * z * w * y[2 * i + 1] - w * w * y[2 * i];
        }
    }
}

impl Linearised for TwoOscillators {
    fn jacobian(&self, _t: f64, _y: &[f64; 4]) -> [[f64; 4]; 4] {
        let mut j = [[0.0; 4]; 4];
        for i in 0..2 {
            let (z, w) = (self.zeta[i], self.wn_rad_per_s[i]);
            j[2 * i][2 * i + 1] = 1.0;
            j[2 * i + 1][2 * i] = -w * w;
            j[2 * i + 1][2 * i + 1] = -2.0 * z * w;
        }
        j
    }
}

#[test]
fn lyapunov_of_damped_oscillators_is_minus_zeta_wn() {
    let sys = TwoOscillators {
        zeta: [0.05, 0.2],
        wn_rad_per_s: [30.0, 50.0],
    };
    let expected = -(0.05f64 * 30.0).min(0.2 * 50.0); // -1.5 1/s
                                                      // Velocities scaled by 1/wn so the norm is the oscillator's energy norm
                                                      // up to the damping: its oscillation within a period is then small.
    let scale = [1.0, 1.0 / 30.0, 1.0, 1.0 / 50.0];
    let period = 2.0 * std::f64::consts::PI / 30.0;
    let intervals = 2000; // ~420 s, e^-630 of decay: renormalisation keeps it finite
    let (lambda, _) = lyapunov_variational(
        &sys,
        0.0,
        [0.0; 4],
        scale,
        period,
        intervals,
        Tolerances::uniform(1e-10, 1e-12),
    )
    .unwrap();
    eprintln!("lambda {lambda} expected {expected}");
    // Bounded bias of a finite-time estimate: ln(norm ratio) of order 1
    // over intervals * period; here well below 1 %.
    let bias = 1.0 / (intervals as f64 * period);
    assert!(
        (lambda - expected).abs() < bias.max(1e-3 * expected.abs()),
        "{lambda} vs {expected}"
    );
}

#[test]
fn variational_and_two_trajectory_lyapunov_agree_in_chaos() {
    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let m = GearModel::new(p, Speed::Omega1(0.64), None).unwrap();
    let tol = m.tolerances(1e-9, 1e-9);
    // Start on the attractor.
    let mut s = gearfault::model::integrator::Dopri5::new(
        &m,
        0.0,
        m.static_equilibrium(),
        gearfault::model::integrator::StepperOptions::new(tol),
    )
    .unwrap();
    let t0 = 600.0 * m.mesh_period_s(0);
    s.advance_to(t0).unwrap();
    let y0 = *s.state();
    let scale = gearfault::model::orbit::dimensionless_scale(&m);
    let interval = m.mesh_period_s(1);
    let intervals = 3000; // 4000 T1, ~8 s
    let (variational, _) =
        lyapunov_variational(&m, t0, y0, scale, interval, intervals, tol).unwrap();
    // d0 = 1e-6 b1: far above the integration error (~1e-9 b1 at rtol 1e-9)
    // and far below the attractor (a few b1), so the pair stays linear
    // within one T2 (growth e^(60 * 2.7e-3) ~ 1.2).
    let two = lyapunov_two_trajectory(&m, t0, y0, 1e-6, interval, intervals, tol).unwrap();
    eprintln!("variational {variational} 1/s, two-trajectory {two} 1/s");
    assert!(variational > 0.0 && two > 0.0);
    // Both are finite-time averages over the same attractor; measured
    // scatter between record lengths is ~10 %.
    assert!(
        ((variational - two) / two).abs() < 0.15,
        "{variational} vs {two}"
    );
}

fn healthy_031(strobe: Strobe) -> gearfault::model::orbit::OrbitAnalysis {
    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let m = GearModel::new(p, Speed::Omega1(0.31), None).unwrap();
    let options = OrbitOptions {
        transient: Some(Span::MeshPeriods(600.0)),
        record: Span::MeshPeriods(if strobe == Strobe::SixtyT1 {
            12000.0
        } else {
            600.0
        }),
        strobe,
        lyapunov: false,
        ..OrbitOptions::default()
    };
    analyse_orbit(&m, &options).unwrap()
}

/// A healthy orbit of period 4 T1 (3 points at T2) must show 4 points at
/// T1 and 1 point at 4 T1: the counts follow from the period alone.
#[test]
fn strobe_counts_follow_from_the_orbit_period() {
    assert_eq!(
        healthy_031(Strobe::T2).class,
        OrbitClass::Periodic { period: 3 }
    );
    assert_eq!(
        healthy_031(Strobe::T1).class,
        OrbitClass::Periodic { period: 4 }
    );
    let a = healthy_031(Strobe::FourT1);
    assert_eq!(a.distinct_points, 1, "{:?}", a.class);
}

/// A faulty orbit of period 60 T1 (45 points at T2) is one point at 60 T1.
#[test]
fn faulty_orbit_is_one_point_at_sixty_t1() {
    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let m = GearModel::new(p, Speed::Omega1(0.31), Some(ToothFault::new(3, 0.4))).unwrap();
    let options = OrbitOptions {
        transient: Some(Span::MeshPeriods(1200.0)),
        record: Span::MeshPeriods(60.0 * 110.0),
        strobe: Strobe::SixtyT1,
        lyapunov: false,
        ..OrbitOptions::default()
    };
    let a = analyse_orbit(&m, &options).unwrap();
    assert_eq!(a.distinct_points, 1);
    // Per forcing period: 60 T1 for the faulty model.
    assert!((m.forcing_period_s() - 60.0 * m.mesh_period_s(0)).abs() < 1e-15);
}

#[test]
fn strobe_phase_moves_the_section_but_not_the_period() {
    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let m = GearModel::new(p, Speed::Omega1(0.31), None).unwrap();
    let run = |phase| {
        analyse_orbit(
            &m,
            &OrbitOptions {
                transient: Some(Span::MeshPeriods(600.0)),
                record: Span::MeshPeriods(300.0),
                strobe_phase: phase,
                lyapunov: false,
                ..OrbitOptions::default()
            },
        )
        .unwrap()
    };
    let (a, b) = (run(0.0), run(0.5));
    assert_eq!(a.class, b.class);
    assert!((a.poincare[0][0] - b.poincare[0][0]).abs() > 1e-3);
}

#[test]
fn distinct_points_clusters_within_tolerance() {
    let pts: Vec<[f64; 4]> = (0..30)
        .map(|i| [(i % 3) as f64 + 1e-6 * i as f64, 0.0, 0.0, 0.0])
        .collect();
    assert_eq!(distinct_points(&pts, 1e-3, 100), 3);
    assert_eq!(distinct_points(&pts, 1e-9, 100), 30);
    assert_eq!(distinct_points(&pts, 1e-9, 5), 5);
}

#[test]
fn bad_options_are_errors_not_panics() {
    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let m = GearModel::new(p, Speed::Omega1(0.31), None).unwrap();
    for options in [
        OrbitOptions {
            strobe_phase: 1.0,
            ..OrbitOptions::default()
        },
        OrbitOptions {
            record: Span::MeshPeriods(0.0),
            ..OrbitOptions::default()
        },
        OrbitOptions {
            transient: Some(Span::MeshPeriods(-1.0)),
            ..OrbitOptions::default()
        },
        OrbitOptions {
            samples_per_t1: 0,
            ..OrbitOptions::default()
        },
    ] {
        assert!(matches!(
            analyse_orbit(&m, &options),
            Err(OrbitError::Option { .. })
        ));
    }
    // Too short for the 0-1 test.
    let short = OrbitOptions {
        transient: Some(Span::MeshPeriods(10.0)),
        record: Span::MeshPeriods(20.0),
        lyapunov: false,
        ..OrbitOptions::default()
    };
    assert!(matches!(
        analyse_orbit(&m, &short),
        Err(OrbitError::Option { .. })
    ));
    assert_eq!(Strobe::from_name("60T1"), Some(Strobe::SixtyT1));
    assert_eq!(Strobe::from_name("t3"), None);
}
