//! The denoise module against PyWavelets: reference vectors made by
//! `fixtures/pywt/gen_vectors.py` (library versions recorded in each file).

use gearfault::denoise::{
    band_thresholds, denoise, Coefficients, DenoiseConfig, DenoiseError, Denoiser, Dwt, Extension,
    NoiseEstimate, ThresholdRule, ThresholdScratch, Thresholding, Wavelet,
};
use serde::Deserialize;
use std::collections::BTreeMap;

/// The exactness requirement: relative to the largest magnitude of the reference.
const EXACT_REL_TOL: f64 = 1e-10;

fn fixture(name: &str) -> String {
    let path = format!("{}/fixtures/pywt/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// max |got - want| <= tol * max |want|, with lengths equal.
fn assert_close(got: &[f64], want: &[f64], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let scale = want
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    let err = got
        .iter()
        .zip(want)
        .fold(0.0f64, |m, (g, w)| m.max((g - w).abs()));
    assert!(
        err <= tol * scale,
        "{what}: max error {err:e} > {tol:e} * {scale:e}"
    );
}

fn mode(name: &str) -> Extension {
    name.parse().unwrap()
}

#[derive(Deserialize)]
struct FilterFile {
    wavelets: BTreeMap<String, BTreeMap<String, Vec<String>>>,
}

#[test]
fn filters_are_bit_identical_to_pywt() {
    let file: FilterFile = serde_json::from_str(&fixture("filters.json")).unwrap();
    assert_eq!(file.wavelets.len(), Wavelet::names().len());
    for (name, filters) in &file.wavelets {
        let w = Wavelet::new(name).unwrap();
        for (kind, ours) in [
            ("dec_lo", w.dec_lo()),
            ("dec_hi", w.dec_hi()),
            ("rec_lo", w.rec_lo()),
            ("rec_hi", w.rec_hi()),
        ] {
            // repr strings parse exactly with Rust's correctly rounded parser.
            let want: Vec<f64> = filters[kind].iter().map(|s| s.parse().unwrap()).collect();
            assert_eq!(ours.len(), want.len(), "{name} {kind}");
            for (i, (a, b)) in ours.iter().zip(&want).enumerate() {
                assert_eq!(a.to_bits(), b.to_bits(), "{name} {kind}[{i}]: {a} vs {b}");
            }
        }
    }
}

#[derive(Deserialize)]
struct DwtFile {
    signals: BTreeMap<String, Vec<f64>>,
    cases: Vec<DwtCase>,
}

#[derive(Deserialize)]
struct DwtCase {
    wavelet: String,
    mode: String,
    n: usize,
    level: usize,
    max_level: usize,
    coeffs: Option<Vec<Vec<f64>>>,
    lambda: Option<f64>,
    denoised: Vec<f64>,
}

fn dwt_file() -> DwtFile {
    serde_json::from_str(&fixture("dwt_vectors.json")).unwrap()
}

#[test]
fn vectors_cover_every_wavelet_mode_and_length() {
    let file = dwt_file();
    for name in Wavelet::names() {
        for m in ["symmetric", "periodization", "zero"] {
            for n in [7, 64] {
                assert!(
                    file.cases
                        .iter()
                        .any(|c| c.wavelet == name && c.mode == m && c.n == n),
                    "{name} {m} {n}"
                );
            }
        }
        assert!(file
            .cases
            .iter()
            .any(|c| c.wavelet == name && c.n == 1001 && c.level == c.max_level));
    }
}

#[test]
fn wavedec_matches_pywt() {
    let file = dwt_file();
    let mut checked = 0;
    for c in &file.cases {
        let Some(want) = &c.coeffs else { continue };
        let x = &file.signals[&c.n.to_string()];
        let mut dwt = Dwt::new(Wavelet::new(&c.wavelet).unwrap(), mode(&c.mode));
        assert_eq!(dwt.max_level(c.n), c.max_level, "{} n={}", c.wavelet, c.n);
        let got = dwt.wavedec(x, Some(c.level)).unwrap().to_bands();
        let what = format!("{} {} n={} level={}", c.wavelet, c.mode, c.n, c.level);
        assert_eq!(got.len(), want.len(), "{what}: band count");
        let flat_want: Vec<f64> = want.concat();
        for (g, w) in got.iter().zip(want) {
            assert_eq!(g.len(), w.len(), "{what}: band lengths");
        }
        assert_close(&got.concat(), &flat_want, EXACT_REL_TOL, &what);
        checked += 1;
    }
    assert!(checked > 300, "only {checked} cases");
}

#[test]
fn waverec_of_pywt_thresholded_coefficients_matches_pywt() {
    // Isolates the inverse: pywt's own coefficients, thresholded with pywt's
    // lambda, through our waverec; pywt's output includes the extra sample of
    // odd lengths.
    let file = dwt_file();
    for c in &file.cases {
        let (Some(want), Some(lambda)) = (&c.coeffs, c.lambda) else {
            continue;
        };
        let mut bands = want.clone();
        for d in bands.iter_mut().skip(1) {
            gearfault::denoise::apply_threshold(d, lambda, Thresholding::Soft);
        }
        let mut dwt = Dwt::new(Wavelet::new(&c.wavelet).unwrap(), mode(&c.mode));
        let got = dwt.waverec(&Coefficients::from_bands(&bands)).unwrap();
        let what = format!("{} {} n={} level={}", c.wavelet, c.mode, c.n, c.level);
        assert_close(&got, &c.denoised, EXACT_REL_TOL, &what);
    }
}

#[test]
fn universal_denoise_equals_pywt_for_every_case() {
    let file = dwt_file();
    for c in &file.cases {
        let x = &file.signals[&c.n.to_string()];
        let config = DenoiseConfig {
            wavelet: c.wavelet.clone(),
            level: Some(c.level),
            mode: mode(&c.mode),
            threshold: ThresholdRule::Universal,
            thresholding: Thresholding::Soft,
            noise: NoiseEstimate::LevelIndependent,
        };
        let mut plan = Denoiser::new(&config).unwrap();
        let got = plan.denoise(x).unwrap();
        let what = format!("{} {} n={} level={}", c.wavelet, c.mode, c.n, c.level);
        assert_close(&got, &c.denoised[..c.n], EXACT_REL_TOL, &what);
        if let Some(lambda) = c.lambda {
            assert_eq!(plan.thresholds().len(), c.level, "{what}");
            for t in plan.thresholds() {
                assert!(
                    (t - lambda).abs() <= EXACT_REL_TOL * lambda,
                    "{what}: {t} vs {lambda}"
                );
            }
        }
        // One level deeper than pywt's maximum is an error naming the maximum.
        let too_deep = DenoiseConfig {
            level: Some(c.max_level + 1),
            ..config
        };
        match denoise(x, &too_deep) {
            Err(DenoiseError::LevelTooHigh { max_level, .. }) => assert_eq!(max_level, c.max_level),
            other => panic!("{what}: expected LevelTooHigh, got {other:?}"),
        }
    }
}

#[derive(Deserialize)]
struct ThresholdFile {
    signals: BTreeMap<String, Vec<f64>>,
    cases: Vec<ThresholdCase>,
}

#[derive(Deserialize)]
struct ThresholdCase {
    wavelet: String,
    mode: String,
    n: usize,
    level: usize,
    signal: String,
    rule: String,
    noise: String,
    thresholding: String,
    thresholds: Vec<Option<f64>>,
    denoised: Vec<f64>,
}

#[test]
fn thresholds_match_numpy_textbook_reference() {
    let file: ThresholdFile = serde_json::from_str(&fixture("threshold_vectors.json")).unwrap();
    let mut rules_seen = std::collections::BTreeSet::new();
    let mut compared = 0;
    for c in &file.cases {
        let x = &file.signals[&c.signal];
        assert_eq!(x.len(), c.n);
        let config = DenoiseConfig {
            wavelet: c.wavelet.clone(),
            level: Some(c.level),
            mode: mode(&c.mode),
            threshold: match c.rule.as_str() {
                "universal" => ThresholdRule::Universal,
                "sure" => ThresholdRule::Sure,
                "heursure" => ThresholdRule::HeuristicSure,
                "minimax" => ThresholdRule::Minimax,
                "bayes" => ThresholdRule::Bayes,
                r => panic!("rule {r}"),
            },
            thresholding: match c.thresholding.as_str() {
                "soft" => Thresholding::Soft,
                _ => Thresholding::Hard,
            },
            noise: match c.noise.as_str() {
                "level-independent" => NoiseEstimate::LevelIndependent,
                _ => NoiseEstimate::LevelDependent,
            },
        };
        rules_seen.insert(c.rule.clone());
        let what = format!(
            "{} {} {} {} {}",
            c.wavelet, c.rule, c.noise, c.thresholding, c.mode
        );
        // Thresholds computed from our own decomposition.
        let mut dwt = Dwt::new(Wavelet::new(&c.wavelet).unwrap(), config.mode);
        let coeffs = dwt.wavedec(x, Some(c.level)).unwrap();
        let (mut got, mut scratch) = (Vec::new(), ThresholdScratch::default());
        band_thresholds(
            &coeffs,
            c.n,
            config.threshold,
            config.noise,
            &mut got,
            &mut scratch,
        );
        assert_eq!(got.len(), c.thresholds.len(), "{what}");
        for (g, w) in got.iter().zip(&c.thresholds) {
            match w {
                None => assert!(g.is_infinite(), "{what}: {g} vs inf"),
                Some(w) => assert!(
                    (g - w).abs() <= EXACT_REL_TOL * w.abs().max(1e-300),
                    "{what}: {g} vs {w}"
                ),
            }
        }
        // Hard thresholding is discontinuous at |d| = t, and the SURE threshold
        // is by construction the magnitude of one coefficient: whether that
        // coefficient survives is decided by rounding (in pywt as here), so
        // such cases compare the thresholds only.
        const BOUNDARY_REL: f64 = 1e-9;
        let on_boundary = (1..=c.level).any(|band| {
            let t = got[band - 1];
            t.is_finite()
                && coeffs
                    .band(band)
                    .iter()
                    .any(|d| (d.abs() - t).abs() <= BOUNDARY_REL * t)
        });
        if config.thresholding == Thresholding::Hard && on_boundary {
            continue;
        }
        compared += 1;
        let den = denoise(x, &config).unwrap();
        assert_close(&den, &c.denoised[..c.n], EXACT_REL_TOL, &what);
    }
    assert_eq!(rules_seen.len(), 5);
    // All soft cases and the hard ones away from the boundary (universal, minimax, Bayes).
    assert!(compared >= 30 + 18, "only {compared} outputs compared");
}
