//! Model-validated diagnosis on recordings synthesised by the model through
//! an independent path (a full simulation with `mesh_forces_on_grid`, the
//! synthesiser's own noise, a different fault phase than the populations).

use gearfault::diagnose::regime::{steady_forces, RegimeKind};
use gearfault::diagnose::validate::{
    validate, ModelCache, ValidationOptions, SAME_SHAFT_DECISIVE_NATS,
};
use gearfault::diagnose::{diagnose, DiagnoseOptions, Verdict};
use gearfault::gearbox::Gearbox;
use gearfault::model::synthesis::NoiseSpec;
use gearfault::model::{
    mesh_forces_on_grid, GearModel, ModelParams, Speed, ToothFault, UniformGrid,
};
use gearfault::recording::Recording;

use crate::common;
use common::{model_recording, Spec, DURATION_S, FORCE_RATE_HZ, FS_HZ, SPEED_RPM};

/// A recording at the test operating point with the sensor's default noise.
fn bench_spec(fault: Option<ToothFault>, seed: u64) -> Spec {
    Spec {
        fault,
        speed: Speed::InputRpm(SPEED_RPM),
        fs_hz: FS_HZ,
        duration_s: DURATION_S,
        noise: NoiseSpec::SensorDefault,
        seed,
    }
}

fn fault3(degree: f64) -> Option<ToothFault> {
    Some(ToothFault {
        gear: 3,
        degree,
        // A different pulse phase from the populations' (which start at 0).
        start_mesh_periods: 17.0,
    })
}

fn run(
    gb: &Gearbox,
    rec: &Recording,
    speed: Option<f64>,
    opts: &ValidationOptions,
    cache: &ModelCache,
) -> gearfault::diagnose::validate::ModelValidation {
    let d = diagnose(
        rec,
        gb,
        &DiagnoseOptions {
            input_speed_rpm: speed,
            ..Default::default()
        },
    )
    .unwrap();
    validate(rec, gb, &d, cache, opts).unwrap()
}

#[test]
fn faulty_gear3_named_with_degree_and_healthy_passes() {
    let gb = Gearbox::seed_bench();
    let cache = ModelCache::new();
    let opts = ValidationOptions::default();
    let truth = 0.3;
    let rec_f = model_recording(&gb, &bench_spec(fault3(truth), 101));
    let v = run(&gb, &rec_f, Some(SPEED_RPM), &opts, &cache);
    eprintln!("{:#?}", v.verdict);
    let sig = v.signature.as_ref().unwrap();
    eprintln!(
        "closest {} llr {} thr {} ranking {:?}",
        sig.closest, sig.log_likelihood_ratio, sig.threshold, sig.gear_ranking
    );
    assert_eq!(v.verdict.verdict, Verdict::Fault);
    // Gears 2 and 3 turn together on the intermediate shaft; over 20 s at
    // 60 r/min their simulated signatures can overlap, depending on where
    // the pulses fall in the record (docs/validation.md). The shaft is what
    // the model must get right. When it cannot decide between the two, the
    // report must say so; when it can, the gear must be the broken one.
    let top: Vec<(u32, f64)> = sig.gear_ranking.iter().take(2).copied().collect();
    assert!(
        top.iter().any(|g| g.0 == 3) && top.iter().any(|g| g.0 == 2),
        "ranking {:?}",
        sig.gear_ranking
    );
    let says_inspect_both = v
        .verdict
        .reasons
        .iter()
        .any(|r| r.contains("turn together on the intermediate shaft"));
    if top[0].1 - top[1].1 < SAME_SHAFT_DECISIVE_NATS {
        assert!(says_inspect_both, "{:?}", v.verdict.reasons);
        assert!(matches!(v.verdict.suspected_gears.first(), Some(2 | 3)));
    } else {
        assert!(!says_inspect_both, "{:?}", v.verdict.reasons);
        assert_eq!(v.verdict.suspected_gears.first(), Some(&3), "{top:?}");
    }
    let deg = v.verdict.severity.unwrap();
    // The truth lies between the simulated 0.2 and 0.4; the path
    // interpolation can only promise an estimate within that bracket.
    assert!((0.2..=0.4).contains(&deg), "degree {deg} vs {truth}");
    let regime = v.regime.as_ref().unwrap();
    assert_eq!(regime.regime, RegimeKind::Periodic);
    assert!(regime.healthy_periodic);
    assert!(!v.frequencies.as_ref().unwrap().speed_mismatch);

    // The HTML sections: figures inline, numbers in the text.
    let d = diagnose(
        &rec_f,
        &gb,
        &DiagnoseOptions {
            input_speed_rpm: Some(SPEED_RPM),
            ..Default::default()
        },
    )
    .unwrap();
    let sections = gearfault::report::validation_html::validation_sections(&v, &rec_f, &d);
    let titles: Vec<&str> = sections.iter().map(|s| s.title.as_str()).collect();
    assert_eq!(
        titles,
        ["Model comparison", "Time series", "Regime", "Detectability"]
    );
    assert_eq!(sections[0].figures.len(), 2);
    assert_eq!(sections[1].figures.len(), 2);
    assert!(sections
        .iter()
        .flat_map(|s| &s.findings)
        .all(|f| f.label != "Figure"));
    let html = gearfault::report::html::render_html(&gearfault::report::html::HtmlReport {
        title: "validation test".into(),
        source: rec_f.source.clone(),
        generated_by: "validate_model test".into(),
        verdict: gearfault::report::html::Verdict {
            outcome: gearfault::report::html::Outcome::Fault,
            suspected_gears: vec!["3".into()],
            severity: v.verdict.severity.map(|d| format!("{d:.2}")),
            confidence: v.verdict.confidence,
            low_confidence: v.verdict.low_confidence,
            reasons: v.verdict.reasons.join(" "),
        },
        sections,
    });
    assert!(html.contains("<svg") && html.contains("gear 3, alpha"));
    assert!(!html.contains("http://") && !html.contains("https://"));
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("validate_report.html");
    std::fs::write(&out, &html).unwrap();
    eprintln!("report: {}", out.display());

    let sims_after_first = cache.simulations();
    let h = run(
        &gb,
        &model_recording(&gb, &bench_spec(None, 202)),
        Some(SPEED_RPM),
        &opts,
        &cache,
    );
    eprintln!("{:#?}", h.verdict);
    assert_eq!(h.verdict.verdict, Verdict::Pass);
    assert!(h.verdict.suspected_gears.is_empty());
    // The second recording reused every simulation: healthy plus, per gear
    // and degree, one per seed (each its own pulse start).
    assert_eq!(
        sims_after_first,
        1 + 4 * opts.seeds * opts.fault_degrees.len()
    );
    assert_eq!(cache.simulations(), sims_after_first);
}

#[test]
fn wrong_speed_by_ten_percent_is_flagged() {
    let gb = Gearbox::seed_bench();
    let cache = ModelCache::new();
    let opts = ValidationOptions {
        candidate_gears: Some(vec![3]),
        seeds: 3,
        ..Default::default()
    };
    let rec = model_recording(&gb, &bench_spec(fault3(0.4), 7));
    let v = run(&gb, &rec, Some(SPEED_RPM * 1.1), &opts, &cache);
    let f = v.frequencies.as_ref().unwrap();
    eprintln!("{f:#?}");
    assert!(f.speed_mismatch);
    let dev = f.given_deviation_rel.unwrap();
    // Estimated 60 where 66 was given: -9.1 %.
    assert!((dev - (1.0 / 1.1 - 1.0)).abs() < 0.005, "{dev}");
    assert!(v.verdict.reasons.iter().any(|r| r.contains("speed")));
}

#[test]
fn nrel_gearbox_has_no_model() {
    let gb = Gearbox::from_path(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/nrel-gfd-gearbox.json"
    )))
    .unwrap();
    // Any recording the spectrum pipeline accepts: a synthetic one at the
    // gearbox's mesh lines.
    let rec = gearfault::diagnose::synthetic::synthetic_recording(
        &gb,
        &gearfault::diagnose::synthetic::SyntheticOptions {
            sample_rate_hz: 2048.0,
            duration_s: 4.0,
            input_speed_rpm: gb
                .operating_point
                .as_ref()
                .map_or(1800.0, |o| o.input_speed_rpm),
            ..Default::default()
        },
    )
    .unwrap();
    let d = diagnose(
        &rec,
        &gb,
        &DiagnoseOptions {
            input_speed_rpm: gb.operating_point.as_ref().map(|o| o.input_speed_rpm),
            ..Default::default()
        },
    )
    .unwrap();
    let v = validate(
        &rec,
        &gb,
        &d,
        &ModelCache::new(),
        &ValidationOptions::default(),
    )
    .unwrap();
    assert!(!v.model_available);
    assert!(v.unavailable_reason.is_some());
    assert_eq!(v.verdict.verdict, d.verdict);
    assert!(v.verdict.low_confidence);
    assert!(v.verdict.confidence < 0.6);
    assert!(v.verdict.reasons[0].contains("not possible"));
}

/// The periodic shortcut against a full simulation at the bench point:
/// forces from one period evaluated at every sample's phase equal the full
/// run's to the integrator's accuracy.
#[test]
fn periodic_tiling_equals_full_simulation() {
    let gb = Gearbox::seed_bench();
    let params = ModelParams::from_gearbox(&gb).unwrap();
    // Healthy only: a faulty model takes the full run (the pulse edges
    // must not be tiled, see `steady_forces`); its steady state is built
    // on this orbit and checked in tests/suite/validate_windowed.rs.
    let faulty = GearModel::new(
        params.clone(),
        Speed::InputRpm(35.0),
        Some(ToothFault::new(3, 0.4)),
    )
    .unwrap();
    let n = 1024;
    let (mut f12, mut f34) = (vec![0.0; n], vec![0.0; n]);
    let s = steady_forces(&faulty, 1.0 / FORCE_RATE_HZ, n, &mut f12, &mut f34, true).unwrap();
    assert!(!s.periodic, "a faulty model is not tiled: {s:?}");
    {
        let model = GearModel::new(params.clone(), Speed::InputRpm(35.0), None).unwrap();
        let dt = 1.0 / FORCE_RATE_HZ;
        let n = (12.0 * FORCE_RATE_HZ) as usize;
        let (mut a12, mut a34) = (vec![0.0; n], vec![0.0; n]);
        let tiled = steady_forces(&model, dt, n, &mut a12, &mut a34, true).unwrap();
        assert!(tiled.periodic, "{tiled:?}");
        let (mut b12, mut b34) = (vec![0.0; n], vec![0.0; n]);
        let grid = UniformGrid {
            start_s: tiled.transient_s,
            step_s: dt,
            len: n,
        };
        mesh_forces_on_grid(
            &model,
            &grid,
            model.tolerances(1e-10, 1e-10),
            &mut b12,
            &mut b34,
        )
        .unwrap();
        let err = a12
            .iter()
            .zip(&b12)
            .chain(a34.iter().zip(&b34))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let rms = (b34.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
        // SYNTHESIS_RTOL's measured force error at the bench point: 2.8e-3 N.
        const FORCE_TOL_N: f64 = 5e-3;
        eprintln!(
            "healthy: max |tiled - full| = {err:.2e} N (F34 rms {rms:.1} N), points {:?}",
            tiled.strobe_points
        );
        assert!(err < FORCE_TOL_N, "{err}");
        assert_eq!(tiled.strobe_points, Some(3));
    }
}

/// Omega1 = 0.64 (1179 r/min) is chaotic with the defaults (MODEL.md
/// section 7: positive Lyapunov exponent, no repeat within 400 strobes).
#[test]
fn chaotic_operating_point_gets_low_confidence() {
    let gb = Gearbox::seed_bench();
    let params = ModelParams::from_gearbox(&gb).unwrap();
    let speed_rpm = params.input_speed_rpm_for_omega1(0.64);
    // 2048 Hz keeps the stage mesh fundamentals (491 and 368 Hz) in band.
    let spec = Spec {
        fault: None,
        speed: Speed::InputRpm(speed_rpm),
        fs_hz: 2048.0,
        duration_s: 2.0,
        noise: NoiseSpec::SensorDefault,
        seed: 5,
    };
    let rec = model_recording(&gb, &spec);
    let opts = ValidationOptions {
        candidate_gears: Some(vec![3]),
        fault_degrees: vec![0.4],
        seeds: 3,
        ..Default::default()
    };
    let v = run(&gb, &rec, Some(speed_rpm), &opts, &ModelCache::new());
    let r = v.regime.as_ref().unwrap();
    eprintln!("{r:#?}\n{:#?}", v.verdict);
    assert_eq!(r.regime, RegimeKind::Chaotic);
    assert!(!r.healthy_periodic);
    assert!(r.sidebands_may_be_masked);
    assert!(r.orbit.lyapunov_per_s.unwrap() > 0.0);
    assert!(r.orbit.zero_one_k.unwrap() > 0.5);
    assert!(v.verdict.low_confidence);
    assert!(v.verdict.confidence <= 0.5);
    assert!(v.verdict.reasons.iter().any(|s| s.contains("chaotic")));
}

/// `--denoise`: the recording is denoised before its diagnosis, so every
/// noisy simulation is too (the noise level taken from the raw recording).
/// Denoised sidebands stand higher above a lower floor: compared with
/// simulations that were not denoised, the recording is unlike all of them.
#[test]
fn denoised_recording_is_compared_with_denoised_simulations() {
    let gb = Gearbox::seed_bench();
    let raw = model_recording(&gb, &bench_spec(fault3(0.4), 303));
    let config = gearfault::denoise::DenoiseConfig::default();
    let denoised = gearfault::denoise::denoise_recording(&raw, &config).unwrap();
    let opts = DiagnoseOptions {
        input_speed_rpm: Some(SPEED_RPM),
        ..Default::default()
    };
    let d = diagnose(&denoised, &gb, &opts).unwrap();
    let with = |denoise: Option<gearfault::denoise::DenoiseConfig>| {
        let v = ValidationOptions {
            diagnose: opts.clone(),
            denoise,
            ..Default::default()
        };
        validate(&raw, &gb, &d, &ModelCache::new(), &v).unwrap()
    };
    let matched = with(Some(config.clone()));
    let sig = matched.signature.as_ref().unwrap();
    assert_eq!(matched.verdict.verdict, Verdict::Fault);
    assert!(sig.typical, "closest {}", sig.closest);
    assert!(matches!(
        matched.verdict.suspected_gears.first(),
        Some(2 | 3)
    ));
    let unmatched = with(None);
    let sig_u = unmatched.signature.as_ref().unwrap();
    let best = |s: &gearfault::diagnose::validate::SignatureComparison| {
        s.classes
            .iter()
            .map(|c| c.mahalanobis_sq)
            .fold(f64::INFINITY, f64::min)
    };
    eprintln!(
        "closest distance^2: denoised sims {} / raw sims {}",
        best(sig),
        best(sig_u)
    );
    assert!(best(sig) < best(sig_u));
    assert!(
        !sig_u.typical,
        "raw simulations should not fit a denoised recording"
    );
}

/// Mean of `10 log10 X` for `X ~ Gamma(k, 1) / k`, the combined noise-only
/// power over the summed floor of `k` axes at one bin:
/// `10 / ln 10 (psi(k) - ln k)`, with `psi(3) = 3/2 - gamma_Euler`.
fn noise_mean_db_one_bin_3_axes() -> f64 {
    const EULER_GAMMA: f64 = 0.577_215_664_901_532_9;
    10.0 / std::f64::consts::LN_10 * (1.5 - EULER_GAMMA - 3f64.ln())
}

/// Mean of `10 log10` of the largest of `bins` independent `Gamma(3, 1) / 3`
/// draws, by quadrature of `ln x` against the density `bins F^(bins-1) f`.
fn noise_mean_db_max_3_axes(bins: i32) -> f64 {
    let cdf = |x: f64| 1.0 - (-3.0 * x).exp() * (1.0 + 3.0 * x + 4.5 * x * x);
    let pdf = |x: f64| 13.5 * x * x * (-3.0 * x).exp();
    let (n, hi) = (200_000, 20.0);
    let h = hi / n as f64;
    let mut e = 0.0;
    for i in 0..n {
        let x = (i as f64 + 0.5) * h;
        e += x.ln() * bins as f64 * cdf(x).powi(bins - 1) * pdf(x) * h;
    }
    10.0 / std::f64::consts::LN_10 * e
}

/// The mean sideband SNR features against the noise-only statistics: a
/// healthy recording's sidebands are noise, so each group's mean SNR (dB)
/// lies between the mean of one bin's and of the largest of the searched
/// bins' (`search_bins = 1`: 3 bins, correlated by the Hann window, so
/// between independent and identical), within the sampling error of its
/// lines. A broken tooth on gear 3 raises the intermediate-shaft groups
/// above that; the stage contrast is the difference of the two groups.
#[test]
fn mean_sideband_snr_features_against_noise_statistics() {
    use gearfault::diagnose::population::features;
    /// Standard deviation of one noise line's SNR, dB (max of 3 bins,
    /// Monte Carlo of 2e5 draws: 1.68; rounded up).
    const LINE_SD_DB: f64 = 1.8;
    /// Sampling allowance on a mean over n lines, in standard errors.
    const Z_ALLOWANCE: f64 = 4.0;
    let gb = Gearbox::seed_bench();
    let opts = DiagnoseOptions {
        input_speed_rpm: Some(SPEED_RPM),
        ..Default::default()
    };
    let (lo, hi) = (noise_mean_db_one_bin_3_axes(), noise_mean_db_max_3_axes(3));
    assert!((lo + 0.7636).abs() < 1e-3, "{lo}");
    let healthy = model_recording(&gb, &bench_spec(None, 404));
    let d = diagnose(&healthy, &gb, &opts).unwrap();
    let f = features(&d);
    let value = |f: &[(String, f64)], name: &str| {
        f.iter()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("no feature {name}"))
            .1
    };
    for g in &d.decision.groups {
        let name = format!(
            "stage {} / {}: mean sideband SNR dB/10",
            g.stage_index + 1,
            g.shaft
        );
        let db = 10.0 * value(&f, &name);
        let se = LINE_SD_DB / (g.tested.max(1) as f64).sqrt();
        assert!(
            db > lo - Z_ALLOWANCE * se && db < hi + Z_ALLOWANCE * se,
            "{name}: {db:.2} dB outside [{lo:.2}, {hi:.2}] +- {:.2} ({} lines)",
            Z_ALLOWANCE * se,
            g.tested
        );
    }
    let faulty = model_recording(&gb, &bench_spec(fault3(0.4), 405));
    let f3 = features(&diagnose(&faulty, &gb, &opts).unwrap());
    let s1 = value(&f3, "stage 1 / intermediate: mean sideband SNR dB/10");
    let s2 = value(&f3, "stage 2 / intermediate: mean sideband SNR dB/10");
    assert!(10.0 * s1.min(s2) > hi + 3.0, "{s1} {s2}");
    let contrast = value(&f3, "intermediate: stage 2 - stage 1 sideband SNR dB/10");
    assert!((contrast - (s2 - s1)).abs() < 1e-12);
}
