//! Model parameters and derived quantities against MODEL.md's numbers, and
//! the simulate API's outputs against the model's own definitions.

use gearfault::gearbox::Gearbox;
use gearfault::model::{
    mesh_forces_on_grid, simulate, ContactState, GearModel, ModelError, ModelParams, Preset,
    SimulationOptions, Span, Speed, ToothFault, UniformGrid,
};

fn bench() -> ModelParams {
    ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap()
}

#[test]
fn derived_quantities_match_model_md() {
    let p = bench();
    let [me1, me2, me3] = p.equivalent_masses_kg();
    // MODEL.md prints six decimals: tolerance half a unit in the last place.
    const PRINTED_KG: f64 = 5e-7;
    assert!((me1 - 0.120390).abs() < PRINTED_KG, "{me1}");
    assert!((me2 - 1.509111).abs() < PRINTED_KG, "{me2}");
    assert!((me3 - 0.605580).abs() < PRINTED_KG, "{me3}");
    assert!((p.time_scale_rad_per_s() - 4822.62).abs() < 0.005);
    assert_eq!(p.pitch_radius_m, [0.025, 0.060, 0.045, 0.060]);
    assert!((p.output_torque_n_m() - 5.44).abs() < 1e-12);
    // Table 2 damping at zeta = 0.05 (halved paper values).
    assert_eq!(p.stages[0].damping_n_s_per_m, 25.525);
    assert_eq!(p.stages[1].damping_n_s_per_m, 79.635);
}

#[test]
fn damping_defaults_follow_the_papers_formula_at_half_zeta() {
    // c = 2 zeta sqrt(k Jp Jg / (Jp rp^2 + Jg rg^2)), zeta = 0.05, as
    // MODEL.md section 1 states (the paper's, not the physical, denominator).
    let p = bench();
    let c = |jp: f64, jg: f64, rp: f64, rg: f64, k: f64| {
        2.0 * 0.05 * (k * jp * jg / (jp * rp * rp + jg * rg * rg)).sqrt()
    };
    let [j1, j2, j3, j4] = p.inertia_kg_m2;
    let [r1, r2, r3, r4] = p.pitch_radius_m;
    let k = 2.8e6;
    // The formula gives 51.062 and 159.266 at zeta = 0.1; Table 2 prints
    // 51.05 and 159.27 (rounded/truncated), and the defaults are exactly half
    // the printed values.
    const TABLE2_ROUNDING: f64 = 0.02;
    assert!((c(j1, j2, r1, r2, k) / 0.05 * 0.1 - 51.05).abs() < TABLE2_ROUNDING);
    assert!((c(j3, j4, r3, r4, k) / 0.05 * 0.1 - 159.27).abs() < TABLE2_ROUNDING);
    assert_eq!(p.stages[0].damping_n_s_per_m, 51.05 / 2.0);
    assert_eq!(p.stages[1].damping_n_s_per_m, 159.27 / 2.0);
}

#[test]
fn linear_natural_frequencies_match_model_md() {
    // Linearised in contact, mean stiffness: x'' = -K x with
    // K = [[k12/me1, -k34/me2], [-k12/me2, k34/me3]]; eigenvalues w^2.
    let p = bench();
    let [me1, me2, me3] = p.equivalent_masses_kg();
    let k = 2.8e6;
    let (a, b, c, d) = (k / me1, -k / me2, -k / me2, k / me3);
    let tr = a + d;
    let det = a * d - b * c;
    let disc = (tr * tr / 4.0 - det).sqrt();
    let wh = p.time_scale_rad_per_s();
    let low = (tr / 2.0 - disc).sqrt() / wh;
    let high = (tr / 2.0 + disc).sqrt() / wh;
    assert!((low - 0.437).abs() < 5e-4, "{low}");
    assert!((high - 1.004).abs() < 5e-4, "{high}");
}

#[test]
fn speeds_and_omega1_match_model_md() {
    let p = bench();
    assert!((p.input_speed_rpm_for_omega1(0.31) - 571.0).abs() < 0.5);
    assert!((p.input_speed_rpm_for_omega1(0.64) - 1179.0).abs() < 0.5);
    assert!((p.omega1_for_input_speed_rpm(35.0) - 0.0190).abs() < 5e-5);
    let m = GearModel::new(p, Speed::InputRpm(35.0), None).unwrap();
    // Mesh frequencies at the bench point: 14.58 Hz and 10.94 Hz.
    assert!((1.0 / m.mesh_period_s(0) - 14.583).abs() < 1e-3);
    assert!((1.0 / m.mesh_period_s(1) - 10.9375).abs() < 1e-4);
}

#[test]
fn static_deflection_is_097_b1() {
    let p = bench();
    let m = GearModel::new(p.clone(), Speed::Omega1(0.31), None).unwrap();
    let y = m.static_equilibrium();
    let b1 = p.stages[0].half_backlash_m;
    // MODEL.md section 5: F12 / k12 = 0.97 b1.
    assert!(((y[0] - b1) / b1 - 0.971).abs() < 1e-3);
    let f = m.mesh_forces_n(0.0, &y);
    // F34 = (r2 / r3) F12 at mean stiffness; at t = 0 k34 carries sin(phik2).
    let k34_0 = 2.8e6 * (1.0 + 0.37 * (2.6f64).sin());
    let f34 = (y[2] - p.stages[1].half_backlash_m) * k34_0;
    assert!((f[1] - f34).abs() < 1e-9 * f34);
}

#[test]
fn paper_damping_preset() {
    let mut p = bench();
    Preset::PaperDamping.apply(&mut p);
    assert_eq!(p.stages[0].damping_n_s_per_m, 51.05);
    assert_eq!(p.stages[1].damping_n_s_per_m, 159.27);
    assert_eq!(p.stages[1].half_backlash_m, 2.8e-6);
    assert_eq!(Preset::PaperDamping.fault_degree(), 0.3);
    // Static deflection 0.125 b1.
    let defl = p.input_torque_n_m / 0.025 / 2.8e6 / p.stages[0].half_backlash_m;
    assert!((defl - 0.125).abs() < 1e-12);
    assert_eq!(
        Preset::from_name("paper-damping"),
        Some(Preset::PaperDamping)
    );
    assert_eq!(Preset::from_name("nope"), None);
}

#[test]
fn gearbox_without_model_data_is_rejected_with_reason() {
    let mut g = Gearbox::seed_bench();
    g.gears[2].inertia_kg_m2 = None;
    let e = ModelParams::from_gearbox(&g).unwrap_err();
    assert!(e.to_string().contains("gear 3"), "{e}");
    let nrel = Gearbox::from_path(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/nrel-gfd-gearbox.json"
    )))
    .unwrap();
    assert!(matches!(
        ModelParams::from_gearbox(&nrel),
        Err(ModelError::Gearbox { .. })
    ));
    let p = bench();
    assert!(GearModel::new(p.clone(), Speed::InputRpm(-1.0), None).is_err());
    assert!(GearModel::new(p.clone(), Speed::Omega1(0.3), Some(ToothFault::new(7, 0.4))).is_err());
    assert!(GearModel::new(p, Speed::Omega1(0.3), Some(ToothFault::new(3, 1.0))).is_err());
}

#[test]
fn trajectory_columns_are_consistent_and_fast_path_agrees() {
    let p = bench();
    let m = GearModel::new(p, Speed::Omega1(0.31), Some(ToothFault::new(3, 0.4))).unwrap();
    let options = SimulationOptions {
        duration: Span::MeshPeriods(60.0),
        transient: Span::MeshPeriods(10.0),
        ..SimulationOptions::default()
    };
    let traj = simulate(&m, &options).unwrap();
    let t1 = m.mesh_period_s(0);
    assert_eq!(traj.time_s.len(), 60 * 64);
    assert!((traj.time_s[0] - 10.0 * t1).abs() < 1e-15);
    let mut seen = std::collections::HashSet::new();
    for k in 0..traj.time_s.len() {
        let f = m.mesh_forces_n(traj.time_s[k], &traj.states[k]);
        assert_eq!(f, traj.forces_n[k]);
        assert_eq!(m.contact_states(&traj.states[k]), traj.contact[k]);
        seen.insert(traj.contact[k][0]);
    }
    // At Omega1 = 0.31 stage 1 separates (rms x1 ~ 0.73 b1).
    assert!(seen.contains(&ContactState::Separated) && seen.contains(&ContactState::InContact));
    let grid = UniformGrid {
        start_s: traj.time_s[0],
        step_s: traj.time_s[1] - traj.time_s[0],
        len: traj.time_s.len(),
    };
    let (mut f12, mut f34) = (vec![0.0; grid.len], vec![0.0; grid.len]);
    let stats = mesh_forces_on_grid(
        &m,
        &grid,
        m.tolerances(options.rtol, options.atol_b1),
        &mut f12,
        &mut f34,
    )
    .unwrap();
    assert_eq!(stats, traj.stats);
    // The grid step rebuilt from the times differs from 1/rate by an ulp:
    // compare on the scale of the static force F34 = (r2/r3) Tin/r1.
    let scale_n = 0.060 / 0.045 * 1.70 / 0.025;
    for k in 0..grid.len {
        assert!((f12[k] - traj.forces_n[k][0]).abs() <= 1e-10 * scale_n);
        assert!((f34[k] - traj.forces_n[k][1]).abs() <= 1e-10 * scale_n);
    }
}
