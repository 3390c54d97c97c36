//! The denoise module against naive oracles and invariants: direct
//! convolution for one level, perfect reconstruction, noise reduction on a
//! noisy sine, the AVX2 and portable kernels against each other, and errors.

use gearfault::denoise::{
    denoise, denoise_recording, dwt_coeff_len, Coefficients, DenoiseConfig, DenoiseError, Denoiser,
    Dwt, Extension, NoiseEstimate, ThresholdRule, Thresholding, Wavelet,
};
use gearfault::recording::{Channel, Recording};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const MODES: [Extension; 3] = [Extension::Symmetric, Extension::Periodization, Zero];
use Extension::Zero;

/// One level against direct convolution: rounding only (a few ulps of the
/// largest magnitude times the filter length).
const ORACLE_REL_TOL: f64 = 1e-13;
/// Perfect reconstruction with db and coif filters (exact to rounding in pywt's tables).
const PR_REL_TOL: f64 = 1e-12;
/// Perfect reconstruction with symlets: pywt's symlet tables hold ~11
/// significant digits (orthonormality defect up to 1.4e-11 for sym20),
/// accumulated over up to ~10 levels.
const PR_REL_TOL_SYM: f64 = 1e-9;

fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

fn max_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}

fn random_signal(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = Normal::new(0.0, 1.0).unwrap();
    (0..n).map(|_| normal.sample(&mut rng)).collect()
}

/// Extension by the textbook definitions, written independently of the crate:
/// explicit mirror/period construction of a long buffer.
fn naive_extended(x: &[f64], mode: Extension, n: i64) -> f64 {
    let len = x.len() as i64;
    match mode {
        Zero => {
            if (0..len).contains(&n) {
                x[n as usize]
            } else {
                0.0
            }
        }
        Extension::Symmetric => {
            // Period 2N: x followed by x reversed.
            let period: Vec<f64> = x.iter().chain(x.iter().rev()).copied().collect();
            period[n.rem_euclid(2 * len) as usize]
        }
        Extension::Periodization => {
            let mut padded = x.to_vec();
            if padded.len() % 2 == 1 {
                padded.push(*x.last().unwrap());
            }
            padded[n.rem_euclid(padded.len() as i64) as usize]
        }
    }
}

/// pywt.dwt by direct convolution of the extended signal, then downsampling.
fn naive_dwt(x: &[f64], filter: &[f64], mode: Extension) -> Vec<f64> {
    let f = filter.len() as i64;
    let m = dwt_coeff_len(x.len(), filter.len(), mode) as i64;
    // Full convolution y[i] = sum_j f[j] ext(i - j), kept at i = 2o + 1
    // (symmetric, zero) or i = F/2 + 2o (periodization).
    let first = if mode == Extension::Periodization {
        f / 2
    } else {
        1
    };
    (0..m)
        .map(|o| {
            let i = first + 2 * o;
            (0..f)
                .map(|j| filter[j as usize] * naive_extended(x, mode, i - j))
                .sum()
        })
        .collect()
}

/// pywt.idwt by upsampling and full convolution (valid part), or for
/// periodization as the transpose of the periodized analysis matrix.
fn naive_idwt(a: &[f64], d: &[f64], w: &Wavelet, mode: Extension) -> Vec<f64> {
    let f = w.filter_len();
    let n = a.len();
    if mode == Extension::Periodization {
        let np = 2 * n;
        let mut out = vec![0.0; np];
        for o in 0..n {
            for j in 0..f {
                let k = ((f / 2 + 2 * o) as i64 - j as i64).rem_euclid(np as i64) as usize;
                out[k] += w.dec_lo()[j] * a[o] + w.dec_hi()[j] * d[o];
            }
        }
        return out;
    }
    let mut up_a = vec![0.0; 2 * n];
    let mut up_d = vec![0.0; 2 * n];
    for k in 0..n {
        up_a[2 * k] = a[k];
        up_d[2 * k] = d[k];
    }
    let full_len = 2 * n + f - 1;
    let full: Vec<f64> = (0..full_len)
        .map(|i| {
            (0..f)
                .filter(|&j| i >= j && i - j < 2 * n)
                .map(|j| w.rec_lo()[j] * up_a[i - j] + w.rec_hi()[j] * up_d[i - j])
                .sum()
        })
        .collect();
    full[f - 2..f - 2 + 2 * n + 2 - f].to_vec()
}

#[test]
fn one_level_equals_direct_convolution() {
    for name in Wavelet::names() {
        let w = Wavelet::new(name).unwrap();
        for mode in MODES {
            let mut dwt = Dwt::new(w.clone(), mode);
            for (k, n) in [1usize, 2, 3, 5, 16, 33, 100].into_iter().enumerate() {
                let x = random_signal(n, 17 + k as u64);
                let (ca, cd) = dwt.dwt(&x).unwrap();
                let (wa, wd) = (
                    naive_dwt(&x, w.dec_lo(), mode),
                    naive_dwt(&x, w.dec_hi(), mode),
                );
                let scale = max_abs(&wa).max(max_abs(&wd));
                assert!(
                    max_err(&ca, &wa) <= ORACLE_REL_TOL * scale,
                    "{name} {mode:?} n={n} cA"
                );
                assert!(
                    max_err(&cd, &wd) <= ORACLE_REL_TOL * scale,
                    "{name} {mode:?} n={n} cD"
                );
                let rec = dwt.idwt(&ca, &cd).unwrap();
                let want = naive_idwt(&ca, &cd, &w, mode);
                assert!(
                    max_err(&rec, &want) <= ORACLE_REL_TOL * max_abs(&want),
                    "{name} {mode:?} n={n} idwt"
                );
            }
        }
    }
}

#[test]
fn simd_and_portable_kernels_agree_bit_for_bit() {
    let x = random_signal(3001, 5);
    for name in Wavelet::names() {
        for mode in MODES {
            let w = Wavelet::new(name).unwrap();
            let mut fast = Dwt::new(w.clone(), mode);
            let mut portable = Dwt::new(w, mode).with_portable_kernels();
            let (cf, cp) = (
                fast.wavedec(&x, None).unwrap(),
                portable.wavedec(&x, None).unwrap(),
            );
            assert_eq!(cf, cp, "{name} {mode:?} wavedec");
            let (rf, rp) = (fast.waverec(&cf).unwrap(), portable.waverec(&cp).unwrap());
            assert!(
                rf.iter().zip(&rp).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{name} {mode:?} waverec"
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]
    #[test]
    fn perfect_reconstruction(
        wavelet_index in 0usize..44,
        mode_index in 0usize..3,
        n in 1usize..700,
        level_frac in 0.0f64..=1.0,
        seed in any::<u64>(),
        amplitude in 1e-3f64..1e3,
    ) {
        let name = Wavelet::names()[wavelet_index];
        let mode = MODES[mode_index];
        let mut dwt = Dwt::new(Wavelet::new(name).unwrap(), mode);
        let level = (level_frac * dwt.max_level(n) as f64).round() as usize;
        let x: Vec<f64> = random_signal(n, seed).iter().map(|v| v * amplitude).collect();
        let coeffs = dwt.wavedec(&x, Some(level)).unwrap();
        prop_assert_eq!(coeffs.level(), level);
        let rec = dwt.waverec(&coeffs).unwrap();
        // pywt returns one extra sample for odd lengths.
        prop_assert!(rec.len() == n || rec.len() == n + 1);
        let tol = if name.starts_with("sym") { PR_REL_TOL_SYM } else { PR_REL_TOL };
        let err = max_err(&rec[..n], &x);
        prop_assert!(err <= tol * max_abs(&x), "{} {:?} n={} level={}: {:e}", name, mode, n, level, err);
    }
}

#[test]
fn denoising_a_noisy_sine_reduces_the_error() {
    // 4096 samples of a unit sine (period 256 samples) in Gaussian noise of
    // sigma 0.5 (SNR 3 dB). Wavelet shrinkage with any rule must bring the
    // rms error well below the noise; the universal rule at least 3x
    // (VisuShrink's near-minimax risk for smooth signals, Donoho & Johnstone 1994).
    let n = 4096;
    let clean: Vec<f64> = (0..n)
        .map(|i| (2.0 * std::f64::consts::PI * i as f64 / 256.0).sin())
        .collect();
    let noise = random_signal(n, 42);
    let noisy: Vec<f64> = clean.iter().zip(&noise).map(|(c, e)| c + 0.5 * e).collect();
    let rms = |a: &[f64]| {
        (a.iter()
            .zip(&clean)
            .map(|(x, c)| (x - c).powi(2))
            .sum::<f64>()
            / n as f64)
            .sqrt()
    };
    let before = rms(&noisy);
    for rule in [
        ThresholdRule::Universal,
        ThresholdRule::Sure,
        ThresholdRule::HeuristicSure,
        ThresholdRule::Minimax,
        ThresholdRule::Bayes,
    ] {
        for noise in [
            NoiseEstimate::LevelIndependent,
            NoiseEstimate::LevelDependent,
        ] {
            let config = DenoiseConfig {
                threshold: rule,
                noise,
                ..DenoiseConfig::default()
            };
            let after = rms(&denoise(&noisy, &config).unwrap());
            let needed = if rule == ThresholdRule::Universal {
                3.0
            } else {
                1.5
            };
            assert!(
                after * needed < before,
                "{rule:?} {noise:?}: rms {before} -> {after}"
            );
        }
    }
}

#[test]
fn noise_estimate_recovers_known_sigma() {
    // Pure white noise of sigma 2: median(|cD_1|)/0.6745 estimates 2 (the
    // relative standard error of the MAD for 8k samples is about 1.7 %).
    let x: Vec<f64> = random_signal(16384, 9).iter().map(|v| 2.0 * v).collect();
    let mut dwt = Dwt::new(Wavelet::new("db8").unwrap(), Extension::Symmetric);
    let c = dwt.wavedec(&x, Some(1)).unwrap();
    let sigma = gearfault::denoise::mad_sigma(c.detail(1), &mut Vec::new());
    assert!((sigma - 2.0).abs() < 0.1, "{sigma}");
}

#[test]
fn hard_thresholding_keeps_large_coefficients_exactly() {
    // A single large spike over small noise: hard thresholding keeps the
    // coefficients that carry it unchanged, so the spike survives nearly whole.
    let mut x: Vec<f64> = random_signal(1024, 3).iter().map(|v| 0.01 * v).collect();
    x[500] += 10.0;
    let config = DenoiseConfig {
        thresholding: Thresholding::Hard,
        ..DenoiseConfig::default()
    };
    let y = denoise(&x, &config).unwrap();
    assert!((y[500] - x[500]).abs() < 0.05, "{} vs {}", y[500], x[500]);
}

#[test]
fn output_is_deterministic_and_plans_are_reusable() {
    let x = random_signal(5000, 8);
    let config = DenoiseConfig::default();
    let mut plan = Denoiser::new(&config).unwrap();
    let first = plan.denoise(&x).unwrap();
    let _ = plan.denoise(&random_signal(777, 1)).unwrap();
    let again = plan.denoise(&x).unwrap();
    assert!(first
        .iter()
        .zip(&again)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    let fresh = denoise(&x, &config).unwrap();
    assert!(first
        .iter()
        .zip(&fresh)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
}

#[test]
fn errors_are_typed_and_name_what_is_wrong() {
    let config = DenoiseConfig::default();
    assert_eq!(denoise(&[], &config), Err(DenoiseError::EmptySignal));
    let mut x = random_signal(1000, 1);
    x[123] = f64::NAN;
    assert!(matches!(
        denoise(&x, &config),
        Err(DenoiseError::NonFinite { index: 123, .. })
    ));

    let bad = DenoiseConfig {
        wavelet: "db42".into(),
        ..DenoiseConfig::default()
    };
    let msg = denoise(&[1.0; 100], &bad).unwrap_err().to_string();
    assert!(
        msg.contains("db42")
            && msg.contains("db20")
            && msg.contains("sym2")
            && msg.contains("coif5"),
        "{msg}"
    );

    // db8 on 100 samples: max level floor(log2(100/15)) = 2.
    let err = denoise(&[1.0; 100], &config).unwrap_err();
    assert_eq!(
        err,
        DenoiseError::LevelTooHigh {
            level: 5,
            max_level: 2,
            len: 100,
            wavelet: "db8"
        }
    );
    assert!(err.to_string().contains("maximum is 2"), "{err}");

    let mut dwt = Dwt::new(Wavelet::new("db2").unwrap(), Extension::Symmetric);
    let mismatched = Coefficients::from_bands(&[vec![1.0; 5], vec![1.0; 3]]);
    assert!(matches!(
        dwt.waverec(&mismatched),
        Err(DenoiseError::CoefficientMismatch { .. })
    ));
    assert!(matches!(
        "wrap".parse::<Extension>(),
        Err(DenoiseError::UnknownName { .. })
    ));
}

fn recording(channels: &[(&str, Vec<f64>)]) -> Recording {
    Recording {
        sample_rate_hz: 512.0,
        channels: channels
            .iter()
            .map(|(name, samples)| Channel {
                name: name.to_string(),
                unit: Some("m/s^2".into()),
                samples: samples.clone(),
            })
            .collect(),
        source: "test".into(),
        metadata: Vec::new(),
    }
}

#[test]
fn recordings_are_denoised_per_channel() {
    let (x, y) = (random_signal(2000, 1), random_signal(2000, 2));
    let rec = recording(&[("x", x.clone()), ("y", y.clone())]);
    let config = DenoiseConfig::default();
    let out = denoise_recording(&rec, &config).unwrap();
    assert_eq!(out.sample_rate_hz, 512.0);
    assert_eq!(out.channels.len(), 2);
    assert_eq!(out.channels[1].name, "y");
    assert_eq!(out.channels[1].unit.as_deref(), Some("m/s^2"));
    assert_eq!(out.channels[0].samples, denoise(&x, &config).unwrap());
    assert_eq!(out.channels[1].samples, denoise(&y, &config).unwrap());

    let mut bad = random_signal(2000, 3);
    bad[7] = f64::INFINITY;
    let err = denoise_recording(&recording(&[("x", x), ("z", bad)]), &config).unwrap_err();
    assert!(
        err.to_string().contains("channel 'z'") && err.to_string().contains("sample 7"),
        "{err}"
    );
}
