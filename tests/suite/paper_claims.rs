//! The paper's claims as MODEL.md section 7 lists them, checked on the
//! model with its defaults at reduced lengths so the file stays fast:
//! periodic orbits converge well within the shortened transients (largest
//! Lyapunov exponent about -64 1/s: 600 T1 at Omega1 = 0.31 are 2.5 s, a
//! contraction of e^-160), and their rms does not depend on the record
//! length once it spans whole forcing periods. Chaotic statistics (rms,
//! Lyapunov exponent) fluctuate with the record length; their tolerances
//! say so.
//!
//! Full-length values (transient 3000 T1 healthy / 6000 T1 faulty, record
//! 6000 T1) are printed by the ignored test `full_length_table`.

use gearfault::gearbox::Gearbox;
use gearfault::model::analysis::{dimensionless_spectrum, omega_to_dimensionless_freq};
use gearfault::model::orbit::{analyse_orbit, OrbitAnalysis, OrbitClass, OrbitOptions};
use gearfault::model::{GearModel, ModelParams, Span, Speed, ToothFault, DEFAULT_FAULT_DEGREE};
use std::sync::OnceLock;

/// MODEL.md prints rms values to three decimals: two units of the last digit.
const PRINTED_RMS: f64 = 0.002;
/// Chaotic rms over 2400 T1 vs MODEL.md's 6000 T1: measured spread between
/// record lengths 600-6000 T1 is up to 0.04 (faulty x1: 1.013-1.053).
const CHAOTIC_RMS: f64 = 0.06;
/// "About -64 1/s" / "about +59 1/s": MODEL.md gives two digits; finite-time
/// estimates of a chaotic exponent over 2400 T1 scatter by ~10 %.
const LYAPUNOV_RELATIVE: f64 = 0.15;
/// "0-1 K near 1": the test's chaotic limit is 1, finite records give less.
const CHAOTIC_K_MIN: f64 = 0.8;

fn model(omega1: f64, faulty: bool) -> GearModel {
    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let fault = faulty.then(|| ToothFault::new(3, DEFAULT_FAULT_DEGREE));
    GearModel::new(p, Speed::Omega1(omega1), fault).unwrap()
}

fn run(omega1: f64, faulty: bool, transient_t1: f64, record_t1: f64) -> OrbitAnalysis {
    let options = OrbitOptions {
        transient: Some(Span::MeshPeriods(transient_t1)),
        record: Span::MeshPeriods(record_t1),
        keep_series: true,
        ..OrbitOptions::default()
    };
    let a = analyse_orbit(&model(omega1, faulty), &options).unwrap();
    eprintln!(
        "Omega1 {omega1} faulty {faulty}: {} ({} points), lambda {:?} 1/s, K {:.3?}, rms {:.4} {:.4}, pp {:.3} {:.3}, {} steps",
        a.class.label(),
        a.distinct_points,
        a.lyapunov_per_s,
        a.zero_one_k,
        a.rms_x1_over_b1,
        a.rms_x2_over_b2,
        a.peak_to_peak_x1_over_b1,
        a.peak_to_peak_x2_over_b2,
        a.stats.accepted_steps
    );
    a
}

fn healthy_031() -> &'static OrbitAnalysis {
    static A: OnceLock<OrbitAnalysis> = OnceLock::new();
    A.get_or_init(|| run(0.31, false, 600.0, 600.0))
}

fn faulty_031() -> &'static OrbitAnalysis {
    static A: OnceLock<OrbitAnalysis> = OnceLock::new();
    // 1200 T1 transient: the fault's 60 T1 forcing settles more slowly.
    A.get_or_init(|| run(0.31, true, 1200.0, 600.0))
}

#[test]
fn omega1_031_healthy_is_period_3_at_t2_with_negative_lyapunov() {
    let a = healthy_031();
    assert_eq!(a.class, OrbitClass::Periodic { period: 3 });
    assert_eq!(a.distinct_points, 3);
    let lambda = a.lyapunov_per_s.unwrap();
    assert!(lambda < 0.0);
    assert!(
        ((lambda - -64.0) / 64.0).abs() < LYAPUNOV_RELATIVE,
        "{lambda}"
    );
    assert!(
        (a.rms_x1_over_b1 - 0.731).abs() < PRINTED_RMS,
        "{}",
        a.rms_x1_over_b1
    );
    assert!(
        (a.rms_x2_over_b2 - 0.601).abs() < PRINTED_RMS,
        "{}",
        a.rms_x2_over_b2
    );
}

#[test]
fn omega1_031_faulty_is_periodic_with_a_multiple_of_45_points() {
    let a = faulty_031();
    match a.class {
        OrbitClass::Periodic { period } => assert_eq!(period % 45, 0, "{period}"),
        other => panic!("not periodic: {other:?}"),
    }
    assert!(a.lyapunov_per_s.unwrap() < 0.0);
    assert!(
        (a.rms_x1_over_b1 - 0.739).abs() < PRINTED_RMS,
        "{}",
        a.rms_x1_over_b1
    );
    assert!(
        (a.rms_x2_over_b2 - 0.799).abs() < PRINTED_RMS,
        "{}",
        a.rms_x2_over_b2
    );
}

#[test]
fn peak_to_peak_of_x2_grows_several_fold_with_the_fault() {
    let (h, f) = (healthy_031(), faulty_031());
    // "Several-fold": at least three times.
    assert!(
        f.peak_to_peak_x2_over_b2 > 3.0 * h.peak_to_peak_x2_over_b2,
        "{} vs {}",
        f.peak_to_peak_x2_over_b2,
        h.peak_to_peak_x2_over_b2
    );
}

/// x2 bursts once per intermediate-shaft turn: the largest |x2 - mean| of
/// each T2 window, folded over the 45-window turn, peaks at the same window
/// in every turn, right at the pulse (windows 0-1 after [0, T2) mod 45 T2),
/// and stands well above the typical window.
#[test]
fn fault_pulses_burst_once_per_intermediate_shaft_turn() {
    let a = faulty_031();
    let s = a.series.as_ref().unwrap();
    let m = model(0.31, true);
    let t2 = m.mesh_period_s(1);
    let b2 = m.params().stages[1].half_backlash_m;
    let mean = s.states.iter().map(|y| y[2]).sum::<f64>() / s.states.len() as f64;
    let first = (s.time_s[0] / t2).round() as i64;
    let turns = (s.time_s.len() as f64 * (s.time_s[1] - s.time_s[0]) / (45.0 * t2)) as usize;
    assert!(turns >= 5, "{turns} turns");
    let mut window_peak = vec![0.0f64; 45 * turns];
    for (t, y) in s.time_s.iter().zip(&s.states) {
        let w = (t / t2).floor() as i64 - first;
        if (0..window_peak.len() as i64).contains(&w) {
            let v = ((y[2] - mean) / b2).abs();
            let slot = &mut window_peak[w as usize];
            *slot = slot.max(v);
        }
    }
    let mut sorted = window_peak.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    for turn in window_peak.chunks(45) {
        let (argmax, peak) = turn
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap();
        // Absolute window index modulo 45 (the pulse is in window 0 mod 45).
        let phase = (argmax as i64 + first).rem_euclid(45);
        assert!(phase <= 1, "burst in window {phase} of the turn");
        assert!(*peak > 2.0 * median, "peak {peak} vs median {median}");
    }
}

/// The x2 spectrum at 0.31 faulty has lines at f_m2 +- j f_s2 (f_s2 =
/// f_m2 / 45, the intermediate shaft) that the healthy spectrum lacks: the
/// healthy response has period 3 T2, so only multiples of f_m2 / 3.
#[test]
fn faulty_x2_spectrum_has_intermediate_shaft_sidebands_absent_from_healthy() {
    let m = model(0.31, false);
    let wh = m.time_scale_rad_per_s();
    let f_m2 = omega_to_dimensionless_freq(m.mesh_rad_per_s(1) / wh);
    let f_s2 = f_m2 / 45.0;
    let spectrum = |a: &OrbitAnalysis| {
        let s = a.series.as_ref().unwrap();
        // Whole turns only, so every line sits on a bin.
        let dt = s.time_s[1] - s.time_s[0];
        let per_turn = (45.0 * m.mesh_period_s(1) / dt).round() as usize;
        let n = s.states.len() / per_turn * per_turn;
        let x2: Vec<f64> = s.states[..n].iter().map(|y| y[2]).collect();
        dimensionless_spectrum(&x2, dt * wh).unwrap()
    };
    let (h, f) = (spectrum(healthy_031()), spectrum(faulty_031()));
    let amp = |s: &gearfault::model::analysis::DimensionlessSpectrum, freq: f64| {
        let df = s.freq[1];
        let k = (freq / df).round() as usize;
        s.amplitude[k - 1..=k + 1]
            .iter()
            .cloned()
            .fold(0.0, f64::max)
    };
    let mesh_h = amp(&h, f_m2);
    for j in 1..=3 {
        for sign in [-1.0, 1.0] {
            let freq = f_m2 + sign * j as f64 * f_s2;
            let (ah, af) = (amp(&h, freq), amp(&f, freq));
            eprintln!("f_m2 {sign:+} {j} f_s2 = {freq:.5}: healthy {ah:.3e}, faulty {af:.3e} (mesh {mesh_h:.3e})");
            // Present: above 1 % of the healthy mesh line; absent: 100x lower.
            assert!(af > 0.01 * mesh_h, "sideband {j} {sign}: {af:e}");
            assert!(
                ah < 0.01 * af,
                "healthy sideband {j} {sign}: {ah:e} vs {af:e}"
            );
        }
    }
}

fn check_chaotic(a: &OrbitAnalysis, rms: [f64; 2]) {
    assert_eq!(a.class, OrbitClass::Chaotic);
    // No repeat within 400 strobes (the record holds 1800).
    assert!(a.strobe_points >= 800);
    assert!(a.lyapunov_per_s.unwrap() > 0.0);
    let k = a.zero_one_k.unwrap();
    assert!(k > CHAOTIC_K_MIN, "K {k}");
    assert!(
        (a.rms_x1_over_b1 - rms[0]).abs() < CHAOTIC_RMS,
        "{}",
        a.rms_x1_over_b1
    );
    assert!(
        (a.rms_x2_over_b2 - rms[1]).abs() < CHAOTIC_RMS,
        "{}",
        a.rms_x2_over_b2
    );
}

#[test]
fn omega1_064_healthy_is_chaotic() {
    let a = run(0.64, false, 600.0, 2400.0);
    check_chaotic(&a, [0.877, 0.951]);
    let lambda = a.lyapunov_per_s.unwrap();
    assert!(
        ((lambda - 59.0) / 59.0).abs() < LYAPUNOV_RELATIVE,
        "{lambda}"
    );
}

#[test]
fn omega1_064_faulty_is_chaotic() {
    check_chaotic(&run(0.64, true, 600.0, 2400.0), [0.995, 0.964]);
}

/// "The bifurcation diagram over 0.1-1.5 has periodic windows and chaotic
/// bands, more of them with the fault": a coarse sweep (36 values, 600 T1
/// transient, 200 T1 recorded) has both regimes in each state, and more
/// chaotic points with the fault.
#[test]
fn bifurcation_has_periodic_windows_and_more_chaos_with_the_fault() {
    use gearfault::model::bifurcation::{bifurcation_sweep, BifurcationOptions};
    let params = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let options = BifurcationOptions {
        from: 0.1,
        to: 1.5,
        points: 36,
        transient: Span::MeshPeriods(600.0),
        record: Span::MeshPeriods(200.0),
        fault: Some(ToothFault::new(3, DEFAULT_FAULT_DEGREE)),
        ..BifurcationOptions::default()
    };
    let points = bifurcation_sweep(&params, &options, || {}).unwrap();
    assert!(points.iter().all(|p| p.error.is_none()));
    let count = |faulty: bool, chaotic: bool| {
        points
            .iter()
            .filter(|p| p.faulty == faulty)
            .filter(|p| match p.class {
                Some(OrbitClass::Chaotic) => chaotic,
                Some(OrbitClass::Periodic { .. }) => !chaotic,
                _ => false,
            })
            .count()
    };
    let (hc, hp, fc, fp) = (
        count(false, true),
        count(false, false),
        count(true, true),
        count(true, false),
    );
    eprintln!("healthy: {hc} chaotic, {hp} periodic; faulty: {fc} chaotic, {fp} periodic");
    assert!(hc > 0 && hp > 0 && fc > 0 && fp > 0);
    assert!(fc > hc);
}

/// MODEL.md section 7 at full length (~8 s in a dev build): prints the table.
#[test]
#[ignore]
fn full_length_table() {
    for (w, f) in [(0.31, false), (0.31, true), (0.64, false), (0.64, true)] {
        let options = OrbitOptions::default();
        let m = model(w, f);
        let t0 = std::time::Instant::now();
        let a = analyse_orbit(&m, &options).unwrap();
        eprintln!(
            "| {w} | {} | {} ({} points) | {:.1} 1/s | K {:.3?} | {:.4} | {:.4} | {} steps, {:?}",
            if f { "faulty" } else { "healthy" },
            a.class.label(),
            a.distinct_points,
            a.lyapunov_per_s.unwrap(),
            a.zero_one_k,
            a.rms_x1_over_b1,
            a.rms_x2_over_b2,
            a.stats.accepted_steps,
            t0.elapsed()
        );
    }
}
