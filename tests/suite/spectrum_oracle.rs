//! Spectra against independent references: a naive DFT, analytic tones and
//! AM tones, Parseval, and SciPy vectors (fixtures/scipy_welch).

use gearfault::spectrum::{AmplitudeOptions, SpectrumPlanner, WelchOptions, Window};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// Relative tolerance for FFT vs naive DFT, scaled by the spectrum's peak
/// (round-off of an O(N^2) sum of N ~ 1000 terms in f64).
const DFT_REL_TOL: f64 = 1e-10;
/// Tolerance for amplitudes that are exact in exact arithmetic.
const EXACT_AMPLITUDE_TOL: f64 = 1e-9;
/// Flat-top amplitude error at any tone offset: measured with SciPy's
/// window, 0.112 % worst at half a bin.
const FLATTOP_AMPLITUDE_REL_TOL: f64 = 1.2e-3;
/// Hann worst-case scalloping at half a bin: 8/(3 pi) = 0.8488 of the
/// amplitude for the on-grid kernel (Harris 1978, Table 1: 1.42 dB).
const HANN_SCALLOP_MIN: f64 = 0.848;

fn naive_dft_amplitude(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    (0..=n / 2)
        .map(|k| {
            let (mut re, mut im) = (0.0, 0.0);
            for (j, v) in x.iter().enumerate() {
                let ph = -2.0 * PI * (k * j % n) as f64 / n as f64;
                re += v * ph.cos();
                im += v * ph.sin();
            }
            let a = 2.0 * (re * re + im * im).sqrt() / n as f64;
            if k == 0 || (n.is_multiple_of(2) && k == n / 2) {
                a / 2.0
            } else {
                a
            }
        })
        .collect()
}

fn sine(n: usize, fs: f64, f: f64, a: f64, phase: f64) -> Vec<f64> {
    (0..n)
        .map(|j| a * (2.0 * PI * f * j as f64 / fs + phase).sin())
        .collect()
}

#[test]
fn fft_path_matches_naive_dft_over_many_lengths() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut planner = SpectrumPlanner::new();
    let rect = AmplitudeOptions {
        window: Window::Rectangular,
        fft_len: None,
        remove_mean: false,
    };
    let mut out = Vec::new();
    // Lengths: primes, powers of two, odd and even composites, 1 and 2.
    for n in [
        1usize, 2, 3, 5, 8, 17, 31, 64, 97, 100, 127, 128, 255, 360, 1000, 1024,
    ] {
        let x: Vec<f64> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
        planner.amplitude_into(&x, 1.0, &rect, &mut out).unwrap();
        let want = naive_dft_amplitude(&x);
        assert_eq!(out.len(), want.len(), "n = {n}");
        let scale = want.iter().cloned().fold(1e-300, f64::max);
        for (k, (g, w)) in out.iter().zip(&want).enumerate() {
            assert!(
                (g - w).abs() <= DFT_REL_TOL * scale,
                "n={n} k={k}: {g} vs {w}"
            );
        }
    }
}

#[test]
fn zero_padding_matches_naive_dft_of_padded_signal() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut planner = SpectrumPlanner::new();
    let x: Vec<f64> = (0..50).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let opts = AmplitudeOptions {
        window: Window::Rectangular,
        fft_len: Some(128),
        remove_mean: false,
    };
    let s = planner.amplitude_spectrum(&x, 10.0, &opts).unwrap();
    let mut padded = x.clone();
    padded.resize(128, 0.0);
    // Padding adds zeros, the normalisation stays sum(w) = 50.
    let want: Vec<f64> = naive_dft_amplitude(&padded)
        .iter()
        .map(|a| a * 128.0 / 50.0)
        .collect();
    assert_eq!(s.len(), 65);
    assert!((s.freq_step_hz - 10.0 / 128.0).abs() < 1e-15);
    for (g, w) in s.values.iter().zip(&want) {
        assert!((g - w).abs() < DFT_REL_TOL * 10.0);
    }
}

#[test]
fn on_bin_sine_reads_its_amplitude_with_every_window() {
    let mut planner = SpectrumPlanner::new();
    let (n, fs, a) = (4096, 1024.0, 2.5);
    let x = sine(n, fs, 100.0, a, 0.3); // bin 400
    for window in [Window::Hann, Window::FlatTop, Window::Rectangular] {
        for fft_len in [None, Some(2 * n)] {
            let opts = AmplitudeOptions {
                window,
                fft_len,
                ..Default::default()
            };
            let s = planner.amplitude_spectrum(&x, fs, &opts).unwrap();
            let bin = (100.0 / s.freq_step_hz).round() as usize;
            assert!(
                (s.values[bin] - a).abs() < EXACT_AMPLITUDE_TOL,
                "{window:?} {fft_len:?}: {}",
                s.values[bin]
            );
        }
    }
}

#[test]
fn off_bin_sine_flattop_exact_hann_within_scalloping() {
    let mut planner = SpectrumPlanner::new();
    let (n, fs, a) = (4096, 4096.0, 1.7);
    for offset in [0.1, 0.25, 0.37, 0.5] {
        let x = sine(n, fs, 300.0 + offset, a, 1.0);
        let ft = planner
            .amplitude_spectrum(
                &x,
                fs,
                &AmplitudeOptions {
                    window: Window::FlatTop,
                    ..Default::default()
                },
            )
            .unwrap();
        let max_ft = ft.values[290..310].iter().cloned().fold(0.0, f64::max);
        assert!(
            (max_ft / a - 1.0).abs() < FLATTOP_AMPLITUDE_REL_TOL,
            "flattop {offset}: {max_ft}"
        );
        let hann = planner
            .amplitude_spectrum(&x, fs, &AmplitudeOptions::default())
            .unwrap();
        let max_h = hann.values[290..310].iter().cloned().fold(0.0, f64::max);
        assert!(
            max_h <= a * (1.0 + 1e-6) && max_h >= HANN_SCALLOP_MIN * a,
            "hann {offset}: {max_h}"
        );
        // Grandke interpolation recovers frequency and amplitude.
        let p = hann.find_peak(290.0, 310.0).unwrap();
        assert!(
            (p.freq_hz - (300.0 + offset)).abs() < 1e-3,
            "{offset}: {p:?}"
        );
        assert!((p.amplitude / a - 1.0).abs() < 1e-3, "{offset}: {p:?}");
        // Kernel-ratio interpolation with the flat-top and rectangular windows.
        let q = ft.find_peak(290.0, 310.0).unwrap();
        assert!(
            (q.freq_hz - (300.0 + offset)).abs() < 1e-3,
            "flattop {offset}: {q:?}"
        );
        assert!(
            (q.amplitude / a - 1.0).abs() < 1e-3,
            "flattop {offset}: {q:?}"
        );
        let rect = planner
            .amplitude_spectrum(
                &x,
                fs,
                &AmplitudeOptions {
                    window: Window::Rectangular,
                    ..Default::default()
                },
            )
            .unwrap();
        let q = rect.find_peak(290.0, 310.0).unwrap();
        assert!(
            (q.freq_hz - (300.0 + offset)).abs() < 1e-2,
            "rect {offset}: {q:?}"
        );
        assert!((q.amplitude / a - 1.0).abs() < 1e-2, "rect {offset}: {q:?}");
    }
}

#[test]
fn parseval_holds_for_the_rectangular_spectrum() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut planner = SpectrumPlanner::new();
    for n in [255usize, 256, 1001] {
        let x: Vec<f64> = (0..n).map(|_| rng.gen_range(-2.0..2.0)).collect();
        let s = planner
            .amplitude_spectrum(
                &x,
                1.0,
                &AmplitudeOptions {
                    window: Window::Rectangular,
                    fft_len: None,
                    remove_mean: false,
                },
            )
            .unwrap();
        // Mean square = DC^2 + sum over interior bins of A^2/2 + Nyquist^2.
        let last = s.len() - 1;
        let spec: f64 = s
            .values
            .iter()
            .enumerate()
            .map(|(k, a)| {
                if k == 0 || (n.is_multiple_of(2) && k == last) {
                    a * a
                } else {
                    a * a / 2.0
                }
            })
            .sum();
        let time = x.iter().map(|v| v * v).sum::<f64>() / n as f64;
        assert!((spec / time - 1.0).abs() < 1e-12, "n={n}");
    }
}

#[test]
fn am_tone_has_sidebands_at_half_depth_and_envelope_at_depth() {
    let mut planner = SpectrumPlanner::new();
    // Carrier and modulation on bins so the amplitudes are exact.
    let (n, fs, a, fc, fm, m) = (8192, 512.0, 2.0, 100.0, 2.5, 0.4);
    let x: Vec<f64> = (0..n)
        .map(|j| {
            let t = j as f64 / fs;
            a * (1.0 + m * (2.0 * PI * fm * t).cos()) * (2.0 * PI * fc * t).cos()
        })
        .collect();
    for window in [Window::Hann, Window::FlatTop, Window::Rectangular] {
        let s = planner
            .amplitude_spectrum(
                &x,
                fs,
                &AmplitudeOptions {
                    window,
                    ..Default::default()
                },
            )
            .unwrap();
        let at = |f: f64| s.values[(f / s.freq_step_hz).round() as usize];
        assert!((at(fc) - a).abs() < EXACT_AMPLITUDE_TOL, "{window:?}");
        assert!(
            (at(fc - fm) - m * a / 2.0).abs() < EXACT_AMPLITUDE_TOL,
            "{window:?}"
        );
        assert!(
            (at(fc + fm) - m * a / 2.0).abs() < EXACT_AMPLITUDE_TOL,
            "{window:?}"
        );
    }
    let e = planner
        .envelope_spectrum(&x, fs, &AmplitudeOptions::default())
        .unwrap();
    let at = |f: f64| e.values[(f / e.freq_step_hz).round() as usize];
    // Envelope A (1 + m cos): the line at fm reads m A; DC removed.
    assert!((at(fm) - m * a).abs() < 1e-6, "{}", at(fm));
    assert!(e.values[0].abs() < 1e-9);
}

#[derive(serde::Deserialize)]
struct WelchCase {
    name: String,
    fs: f64,
    nperseg: Option<usize>,
    noverlap: Option<usize>,
    x: Vec<f64>,
    freq_hz: Vec<f64>,
    psd: Vec<f64>,
}

#[derive(serde::Deserialize)]
struct HilbertCase {
    x: Vec<f64>,
    envelope: Vec<f64>,
}

#[derive(serde::Deserialize)]
struct Vectors {
    scipy: String,
    welch: Vec<WelchCase>,
    hilbert: Vec<HilbertCase>,
}

fn vectors() -> Vectors {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/scipy_welch/vectors.json"
    ))
    .unwrap();
    serde_json::from_str(&text).unwrap()
}

/// SciPy vs us: same formula, different FFT and summation order.
const SCIPY_REL_TOL: f64 = 1e-10;

#[test]
fn welch_matches_scipy() {
    let v = vectors();
    assert!(!v.scipy.is_empty());
    let mut planner = SpectrumPlanner::new();
    for case in &v.welch {
        let mut opts = WelchOptions::default();
        if let Some(n) = case.nperseg {
            opts.nperseg = n;
        }
        opts.noverlap = case.noverlap;
        let s = planner.welch_psd(&case.x, case.fs, &opts).unwrap();
        assert_eq!(s.len(), case.psd.len(), "{}", case.name);
        let peak = case.psd.iter().cloned().fold(0.0, f64::max);
        for (k, (g, w)) in s.values.iter().zip(&case.psd).enumerate() {
            assert!(
                (g - w).abs() <= SCIPY_REL_TOL * peak,
                "{} bin {k}: {g} vs {w}",
                case.name
            );
            assert!((s.freq_hz(k) - case.freq_hz[k]).abs() < 1e-9 * case.fs);
        }
    }
}

#[test]
fn hilbert_envelope_matches_scipy() {
    let v = vectors();
    let mut planner = SpectrumPlanner::new();
    let mut env = Vec::new();
    for case in &v.hilbert {
        planner.envelope_into(&case.x, &mut env).unwrap();
        assert_eq!(env.len(), case.envelope.len());
        for (g, w) in env.iter().zip(&case.envelope) {
            assert!((g - w).abs() < SCIPY_REL_TOL * 10.0, "{g} vs {w}");
        }
    }
}

#[test]
fn welch_of_white_noise_integrates_to_its_variance() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let sigma = 0.7;
    let x: Vec<f64> = (0..200_000)
        .map(|_| {
            let z: f64 = rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut rng);
            sigma * z
        })
        .collect();
    let mut planner = SpectrumPlanner::new();
    let s = planner
        .welch_psd(&x, 1000.0, &WelchOptions::default())
        .unwrap();
    let total: f64 = s.values.iter().sum::<f64>() * s.freq_step_hz;
    // ~1500 averaged segments: relative standard error about 1 %; 5 sigma.
    assert!((total / (sigma * sigma) - 1.0).abs() < 0.05, "{total}");
}

/// The shared-FFT Hann amplitude and envelope spectra equal the separate
/// time-domain ones (window applied in time, Hilbert envelope), to
/// round-off, for even and odd lengths and a large DC offset (gravity on
/// an accelerometer axis), and the envelope carries an AM tone's depth.
#[test]
fn shared_fft_amplitude_and_envelope_match_the_separate_ones() {
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let mut planner = SpectrumPlanner::new();
    let opts = AmplitudeOptions::default();
    for n in [2usize, 3, 64, 1001, 4096] {
        let fs = 512.0;
        let x: Vec<f64> = (0..n)
            .map(|j| {
                let t = j as f64 / fs;
                9.81 + (1.0 + 0.3 * (2.0 * PI * 3.0 * t).cos()) * (2.0 * PI * 97.3 * t).cos()
                    + 0.1 * rng.gen_range(-1.0..1.0)
            })
            .collect();
        let (mut amp, mut env) = (Vec::new(), Vec::new());
        planner
            .hann_amplitude_and_envelope_into(&x, fs, &mut amp, &mut env)
            .unwrap();
        let mut amp_ref = Vec::new();
        planner.amplitude_into(&x, fs, &opts, &mut amp_ref).unwrap();
        let env_ref = planner.envelope_spectrum(&x, fs, &opts).unwrap().values;
        for (got, want) in [(&amp, &amp_ref), (&env, &env_ref)] {
            assert_eq!(got.len(), want.len(), "n {n}");
            let peak = want.iter().cloned().fold(0.0, f64::max);
            for (k, (g, w)) in got.iter().zip(want.iter()).enumerate() {
                assert!((g - w).abs() <= 1e-12 * peak, "n {n} bin {k}: {g} vs {w}");
            }
        }
        // The AM tone: the envelope's line at 3 Hz reads m A = 0.3 despite
        // the offset (the 4096-sample record holds whole cycles of 3 Hz).
        if n == 4096 {
            let bin = (3.0 * n as f64 / fs).round() as usize;
            assert!((env[bin] - 0.3).abs() < 0.01, "{}", env[bin]);
        }
    }
}
