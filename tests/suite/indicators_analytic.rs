//! Averaging and indicators against analytic results: moments of a sine
//! and of Gaussian noise, the comb response of the average, noise
//! reduction by the number of revolutions, exact order decompositions,
//! and FM4 of healthy and impulsive gears.

use gearfault::indicators::{
    crest_factor, kurtosis, rms, standardized_moment, time_synchronous_average,
    time_synchronous_average_profile, IndicatorEngine, IndicatorError, MeshOrders, TsaOptions,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::{PI, SQRT_2};

/// Round-off tolerance for sums of a few thousand terms of order one.
const ROUND_OFF: f64 = 1e-12;
/// Width in standard deviations of statistical acceptance intervals: a
/// correct implementation fails a 5-sigma check with probability ~6e-7.
const SIGMAS: f64 = 5.0;
/// Asymptotic variances (times N) of the sample standardised moments of a
/// Gaussian, by the delta method on (m_k, m_2): k = 4: 96 + 2*36 - 2*6*12 =
/// 24; k = 6: 10170 + 2*45^2 - 2*45*90 = 6120; k = 8: 2016000 + 2*420^2 -
/// 2*420*840 = 1663200 (moments of N(0,1): E x^{2j} = (2j-1)!!).
const GAUSS_KURTOSIS_VAR_N: f64 = 24.0;
const GAUSS_M6_VAR_N: f64 = 6120.0;
const GAUSS_M8_VAR_N: f64 = 1_663_200.0;
/// The cubic spline interpolation bound of Hall and Meyer (1976):
/// |f - s| <= 5/384 h^4 |f''''| (h = 1 sample).
const SPLINE_BOUND_COEFF: f64 = 5.0 / 384.0;
/// Zero-slope boundary error of the spline: at most ~0.15 |f'| h in the end
/// interval (the Hermite cubic with one unit end slope peaks at 4/27 =
/// 0.148), decaying by 2 - sqrt 3 per sample; summed over the decay:
/// 0.148 / (1 - 0.268).
const BOUNDARY_COEFF: f64 = 0.148 / (1.0 - 0.268);

fn gaussian(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| StandardNormal.sample(&mut rng)).collect()
}

/// A sum of shaft-order sines `(order, amplitude, phase)` at shaft angle `th`.
fn orders(th: f64, comps: &[(f64, f64, f64)]) -> f64 {
    comps.iter().map(|(k, a, p)| a * (k * th + p).sin()).sum()
}

/// Interior plus boundary spline error bound for a sum of sines sampled at
/// `fs` with frequencies `order * fr`, averaged over `revolutions`.
fn spline_error_bound(comps: &[(f64, f64, f64)], fs: f64, fr: f64, revolutions: usize) -> f64 {
    let w = |k: f64| 2.0 * PI * k * fr / fs;
    let interior: f64 = comps
        .iter()
        .map(|(k, a, _)| SPLINE_BOUND_COEFF * a * w(*k).powi(4))
        .sum();
    let slope: f64 = comps.iter().map(|(k, a, _)| a * w(*k)).sum();
    interior + 2.0 * BOUNDARY_COEFF * slope / revolutions as f64
}

#[test]
fn sine_moments_rms_and_crest_factor() {
    let amplitude = 2.5;
    let n = 4096; // 64 samples per period: samples hit the peaks
    let x: Vec<f64> = (0..n)
        .map(|k| amplitude * (2.0 * PI * k as f64 / 64.0).sin())
        .collect();
    assert!((rms(&x) - amplitude / SQRT_2).abs() < ROUND_OFF);
    assert!((crest_factor(&x, "sine").unwrap() - SQRT_2).abs() < ROUND_OFF);
    assert!((kurtosis(&x, "sine").unwrap() - 1.5).abs() < ROUND_OFF);
    // m6/m2^3 of a sine: (5/16) / (1/8) = 2.5
    assert!((standardized_moment(&x, 6, "sine").unwrap() - 2.5).abs() < ROUND_OFF);
}

#[test]
fn gaussian_moments_within_sampling_error() {
    let n = 1 << 20;
    let x = gaussian(n, 7);
    let nf = n as f64;
    let k4 = kurtosis(&x, "noise").unwrap();
    let m6 = standardized_moment(&x, 6, "noise").unwrap();
    let m8 = standardized_moment(&x, 8, "noise").unwrap();
    assert!(
        (k4 - 3.0).abs() < SIGMAS * (GAUSS_KURTOSIS_VAR_N / nf).sqrt(),
        "kurtosis {k4}"
    );
    assert!(
        (m6 - 15.0).abs() < SIGMAS * (GAUSS_M6_VAR_N / nf).sqrt(),
        "M6 {m6}"
    );
    assert!(
        (m8 - 105.0).abs() < SIGMAS * (GAUSS_M8_VAR_N / nf).sqrt(),
        "M8 {m8}"
    );
}

#[test]
fn constant_signal_has_zero_variance_error() {
    let x = vec![1.0; 100];
    assert!(matches!(
        kurtosis(&x, "x"),
        Err(IndicatorError::ZeroVariance { signal: "x" })
    ));
    assert!(matches!(
        crest_factor(&[0.0; 4], "x"),
        Err(IndicatorError::ZeroVariance { .. })
    ));
}

#[test]
fn tsa_recovers_waveform_and_averages_noise_down_by_sqrt_revolutions() {
    // fs/fr = 4096 exactly: every angle slot is a sample, so the average is
    // exact and the noise left in it has variance sigma^2 / R.
    let fs = 4096.0;
    let fr = 1.0;
    let revolutions = 64;
    let m = 4096;
    let sigma = 0.7;
    let comps = [
        (1.0, 0.5, 0.2),
        (20.0, 1.0, 1.0),
        (40.0, 0.3, -0.4),
        (57.0, 0.1, 0.0),
    ];
    let noise = gaussian(revolutions * m, 3);
    let x: Vec<f64> = (0..revolutions * m)
        .map(|n| orders(2.0 * PI * fr * n as f64 / fs, &comps) + sigma * noise[n])
        .collect();
    let tsa = time_synchronous_average(&x, fs, fr, &TsaOptions::default()).unwrap();
    assert_eq!(tsa.info.revolutions, revolutions);
    assert_eq!(tsa.info.samples_per_revolution, m);
    let err: Vec<f64> = tsa
        .waveform
        .iter()
        .enumerate()
        .map(|(j, v)| v - orders(2.0 * PI * j as f64 / m as f64, &comps))
        .collect();
    let expected_rms = sigma / (revolutions as f64).sqrt();
    // The rms of M independent N(0, s^2) values has relative sd 1/sqrt(2M).
    let rel_sd = 1.0 / (2.0 * m as f64).sqrt();
    let ratio = rms(&err) / expected_rms;
    assert!(
        (ratio - 1.0).abs() < SIGMAS * rel_sd,
        "noise rms ratio {ratio}"
    );
}

#[test]
fn tsa_at_bench_speed_matches_the_waveform_within_the_spline_bound() {
    // The bench input shaft: 35 r/min, 25 teeth, 512 Hz, 50 s:
    // 877.7 samples per revolution (not an integer), M = 1024.
    let fs = 512.0;
    let fr = 35.0 / 60.0;
    let comps = [
        (1.0, 0.4, 0.3),
        (25.0, 1.0, 0.0),
        (50.0, 0.5, 1.2),
        (75.0, 0.2, 2.0),
    ];
    let x: Vec<f64> = (0..(50.0 * fs) as usize)
        .map(|n| orders(2.0 * PI * fr * n as f64 / fs, &comps))
        .collect();
    let tsa = time_synchronous_average(&x, fs, fr, &TsaOptions::default()).unwrap();
    assert_eq!(tsa.info.samples_per_revolution, 1024);
    assert_eq!(tsa.info.revolutions, 29); // 50 s * 0.5833 Hz = 29.17
    let bound = spline_error_bound(&comps, fs, fr, 29);
    let m = 1024.0;
    for (j, v) in tsa.waveform.iter().enumerate() {
        let want = orders(2.0 * PI * j as f64 / m, &comps);
        assert!(
            (v - want).abs() <= bound,
            "slot {j}: {v} vs {want}, bound {bound:e}"
        );
    }
}

#[test]
fn non_synchronous_tone_follows_the_comb_response() {
    // A tone at 12.37 shaft orders averaged over R revolutions keeps the
    // geometric-series gain (1/R) sum_r exp(i 2 pi f r / fr) (McFadden 1987).
    let fs = 512.0;
    let fr = 2.3;
    let order = 12.37;
    let amplitude = 1.0;
    let phase = 0.4;
    let x: Vec<f64> = (0..4096)
        .map(|n| amplitude * (2.0 * PI * order * fr * n as f64 / fs + phase).sin())
        .collect();
    let tsa = time_synchronous_average(&x, fs, fr, &TsaOptions::default()).unwrap();
    let r = tsa.info.revolutions;
    let m = tsa.info.samples_per_revolution as f64;
    // gain = (1/R) sum_r e^{i 2 pi order r}
    let (mut re, mut im) = (0.0, 0.0);
    for k in 0..r {
        let a = 2.0 * PI * order * k as f64;
        re += a.cos();
        im += a.sin();
    }
    re /= r as f64;
    im /= r as f64;
    let gain = (re * re + im * im).sqrt();
    let dirichlet = ((PI * r as f64 * order).sin() / (r as f64 * (PI * order).sin())).abs();
    assert!((gain - dirichlet).abs() < ROUND_OFF);
    assert!(gain < 0.1, "the tone is attenuated: gain {gain}");
    let bound = spline_error_bound(&[(order, amplitude, phase)], fs, fr, r);
    for (j, v) in tsa.waveform.iter().enumerate() {
        let th = 2.0 * PI * order * j as f64 / m + phase;
        // Im{ e^{i th} (re + i im) }
        let want = amplitude * (th.sin() * re + th.cos() * im);
        assert!((v - want).abs() <= bound, "slot {j}: {v} vs {want}");
    }
}

/// A TSA built directly on an integer grid (fs/fr = m): exact averaging.
fn exact_tsa(
    comps: &[(f64, f64, f64)],
    m: usize,
    revolutions: usize,
) -> gearfault::indicators::Tsa {
    let x: Vec<f64> = (0..m * revolutions)
        .map(|n| orders(2.0 * PI * n as f64 / m as f64, comps))
        .collect();
    time_synchronous_average(&x, m as f64, 1.0, &TsaOptions::default()).unwrap()
}

#[test]
fn decomposition_separates_orders_exactly() {
    let z = 20.0;
    let shaft = [(1.0, 0.6, 0.1), (2.0, 0.3, 0.5)];
    let mesh = [(z, 1.0, 0.3), (2.0 * z, 0.4, 1.0)];
    let sidebands = [
        (z - 1.0, 0.1, 0.0),
        (z + 1.0, 0.12, 0.7),
        (2.0 * z + 1.0, 0.05, 0.2),
    ];
    let other = [(7.0, 0.08, 0.0), (z + 2.0, 0.06, 1.5), (33.0, 0.04, 0.9)];
    let all: Vec<_> = shaft
        .iter()
        .chain(&mesh)
        .chain(&sidebands)
        .chain(&other)
        .copied()
        .collect();
    let m = 128; // Nyquist order 64: mesh harmonics 20, 40, 60
    let tsa = exact_tsa(&all, m, 4);
    let mut orders_cfg = MeshOrders::new(20);
    orders_cfg.shaft_harmonics = 2;
    let parts = IndicatorEngine::new().decompose(&tsa, &orders_cfg).unwrap();
    let regular: Vec<_> = shaft
        .iter()
        .chain(&mesh)
        .chain(&sidebands)
        .copied()
        .collect();
    let residual: Vec<_> = sidebands.iter().chain(&other).copied().collect();
    for j in 0..m {
        let th = 2.0 * PI * j as f64 / m as f64;
        assert!(
            (parts.regular[j] - orders(th, &regular)).abs() < ROUND_OFF,
            "regular {j}"
        );
        assert!(
            (parts.residual[j] - orders(th, &residual)).abs() < ROUND_OFF,
            "residual {j}"
        );
        assert!(
            (parts.difference[j] - orders(th, &other)).abs() < ROUND_OFF,
            "difference {j}"
        );
    }
    // mesh harmonics 20, 40, 60 (absent): amplitudes 1.0, 0.4, 0.0
    assert_eq!(parts.mesh_amplitudes.len(), 3);
    for (got, want) in parts.mesh_amplitudes.iter().zip([1.0, 0.4, 0.0]) {
        assert!((got - want).abs() < ROUND_OFF);
    }
}

#[test]
fn fm0_and_energy_ratio_of_a_known_signal() {
    let (a, b, z) = (2.0, 0.25, 16.0);
    let comps = [(z, a, 0.0), (7.0, b, 0.3)];
    let m = 256;
    let tsa = exact_tsa(&comps, m, 3);
    let ci = IndicatorEngine::new()
        .indicators(&tsa, &MeshOrders::new(16))
        .unwrap();
    let ptp = {
        let v: Vec<f64> = (0..m)
            .map(|j| orders(2.0 * PI * j as f64 / m as f64, &comps))
            .collect();
        v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - v.iter().cloned().fold(f64::INFINITY, f64::min)
    };
    assert!((ci.fm0 - ptp / a).abs() < ROUND_OFF, "FM0 {}", ci.fm0);
    assert!(
        (ci.energy_ratio - b / a).abs() < ROUND_OFF,
        "ER {}",
        ci.energy_ratio
    );
    // difference is one sine: FM4 1.5, M6A 2.5, M8A 35/128 / (1/16) = 4.375
    assert!((ci.fm4 - 1.5).abs() < ROUND_OFF);
    assert!((ci.m6a - 2.5).abs() < ROUND_OFF);
    assert!((ci.m8a - 4.375).abs() < ROUND_OFF);
    assert!((ci.rms - (a * a + b * b).sqrt() / SQRT_2).abs() < ROUND_OFF);
}

/// A gear record on an exact grid: mesh harmonics, shaft orders, Gaussian
/// noise, and optionally a once-per-revolution spike of `spike` units.
fn gear_record(m: usize, revolutions: usize, sigma: f64, spike: f64, seed: u64) -> Vec<f64> {
    let comps = [
        (1.0, 0.5, 0.0),
        (24.0, 1.0, 0.2),
        (48.0, 0.5, 0.9),
        (72.0, 0.2, 0.1),
    ];
    let noise = gaussian(m * revolutions, seed);
    (0..m * revolutions)
        .map(|n| {
            let pulse = if n % m == m / 3 { spike } else { 0.0 };
            orders(2.0 * PI * n as f64 / m as f64, &comps) + sigma * noise[n] + pulse
        })
        .collect()
}

#[test]
fn fm4_is_gaussian_for_a_healthy_gear_and_large_for_a_tooth_impulse() {
    let m = 4096;
    let revolutions = 16;
    let mesh = MeshOrders::new(24);
    let mut engine = IndicatorEngine::new();
    let healthy = gear_record(m, revolutions, 0.5, 0.0, 21);
    let tsa = time_synchronous_average(&healthy, m as f64, 1.0, &TsaOptions::default()).unwrap();
    let ci = engine.indicators(&tsa, &mesh).unwrap();
    let sd4 = (GAUSS_KURTOSIS_VAR_N / m as f64).sqrt();
    let sd6 = (GAUSS_M6_VAR_N / m as f64).sqrt();
    assert!(
        (ci.fm4 - 3.0).abs() < SIGMAS * sd4,
        "healthy FM4 {}",
        ci.fm4
    );
    assert!(
        (ci.na4 - 3.0).abs() < SIGMAS * sd4,
        "healthy NA4 {}",
        ci.na4
    );
    assert!(
        (ci.m6a - 15.0).abs() < SIGMAS * sd6,
        "healthy M6A {}",
        ci.m6a
    );

    // A spike whose energy per revolution is 10 % of the averaged noise's:
    // kurtosis ~ (0.01 M + 3) / 1.1^2 = 36 for M = 4096.
    let noise_var_avg = 0.25 / revolutions as f64;
    let spike = (0.1 * m as f64 * noise_var_avg).sqrt();
    let faulty = gear_record(m, revolutions, 0.5, spike, 21);
    let tsa = time_synchronous_average(&faulty, m as f64, 1.0, &TsaOptions::default()).unwrap();
    let cf = engine.indicators(&tsa, &mesh).unwrap();
    let healthy_limit = 3.0 + 10.0 * SIGMAS * sd4;
    assert!(cf.fm4 > healthy_limit, "faulty FM4 {}", cf.fm4);
    assert!(cf.na4 > healthy_limit, "faulty NA4 {}", cf.na4);
    assert!(cf.m6a > 15.0 + 10.0 * SIGMAS * sd6, "faulty M6A {}", cf.m6a);
    assert!(cf.m8a > 10.0 * 105.0, "faulty M8A {}", cf.m8a);
    assert!(cf.energy_ratio > ci.energy_ratio);
}

#[test]
fn speed_profile_average_recovers_the_waveform_of_a_run_up() {
    // Shaft frequency ramps linearly from 2.0 to 2.4 Hz over 20 s; the
    // angle is the exact integral (quadratic), the trapezoidal rule is
    // exact for it, and linear inversion between samples misplaces a slot by
    // at most |f'| / (8 f fs^2) s.
    let fs = 512.0;
    let duration_s = 20.0;
    let (f0, f1) = (2.0, 2.4);
    let slope = (f1 - f0) / duration_s;
    let n = (duration_s * fs) as usize;
    let comps = [(1.0, 0.3, 0.5), (15.0, 1.0, 0.0), (30.0, 0.4, 1.0)];
    let t = |k: usize| k as f64 / fs;
    let freq: Vec<f64> = (0..n).map(|k| f0 + slope * t(k)).collect();
    let x: Vec<f64> = (0..n)
        .map(|k| {
            let th = 2.0 * PI * (f0 * t(k) + 0.5 * slope * t(k) * t(k));
            orders(th, &comps)
        })
        .collect();
    let tsa = time_synchronous_average_profile(&x, fs, &freq, &TsaOptions::default()).unwrap();
    let revolutions = tsa.info.revolutions;
    let m = tsa.info.samples_per_revolution as f64;
    let last_angle_rev = f0 * t(n - 1) + 0.5 * slope * t(n - 1) * t(n - 1);
    assert_eq!(revolutions, (last_angle_rev + 1.0 / m).floor() as usize);
    let timing_s = slope / (8.0 * f0 * fs * fs);
    let timing_bound: f64 = comps
        .iter()
        .map(|(k, a, _)| a * 2.0 * PI * k * f1 * timing_s)
        .sum();
    let bound = spline_error_bound(&comps, fs, f1, revolutions) + timing_bound;
    for (j, v) in tsa.waveform.iter().enumerate() {
        let want = orders(2.0 * PI * j as f64 / m, &comps);
        assert!(
            (v - want).abs() <= bound,
            "slot {j}: {v} vs {want}, bound {bound:e}"
        );
    }
}

#[test]
fn constant_profile_agrees_with_constant_speed_average() {
    let fs = 512.0;
    let fr = 35.0 / 60.0;
    let x = gaussian(25_600, 5);
    let a = time_synchronous_average(&x, fs, fr, &TsaOptions::default()).unwrap();
    let b = time_synchronous_average_profile(&x, fs, &vec![fr; x.len()], &TsaOptions::default())
        .unwrap();
    assert_eq!(a.info.revolutions, b.info.revolutions);
    assert_eq!(a.info.samples_per_revolution, b.info.samples_per_revolution);
    // Positions differ only by the round-off of the accumulated angle: a
    // few ulps of 29 revolutions, 1e-14 rev = 1e-11 samples; the spline of
    // unit-variance white noise has slopes below 10 per sample.
    let scale = 1e-10;
    for (p, q) in a.waveform.iter().zip(&b.waveform) {
        assert!((p - q).abs() < scale, "{p} vs {q}");
    }
}

#[test]
fn indicators_serialise_with_their_names() {
    let m = 256;
    let x = gear_record(m, 4, 0.3, 0.0, 1);
    let tsa = time_synchronous_average(&x, m as f64, 1.0, &TsaOptions::default()).unwrap();
    let ci = IndicatorEngine::new()
        .indicators(&tsa, &MeshOrders::new(24))
        .unwrap();
    let json = serde_json::to_value(&ci).unwrap();
    for key in [
        "rms",
        "crest_factor",
        "kurtosis",
        "fm0",
        "fm4",
        "na4",
        "m6a",
        "m8a",
        "energy_ratio",
    ] {
        assert!(json[key].is_f64(), "{key}");
    }
    assert_eq!(json["tsa"]["revolutions"], 4);
    assert_eq!(json["tsa"]["samples_per_revolution"], 256);
}

#[test]
fn bench_intermediate_shaft_fm4_healthy_and_broken_tooth() {
    // The seed bench at 35 r/min, 512 Hz, 50 s: gear 3 (45 teeth) on the
    // intermediate shaft (0.243 Hz, 2107 samples per revolution, M = 4096,
    // 12 revolutions), with the stage-1 wheel (60 teeth) on the same shaft.
    let fs = 512.0;
    let fr = 35.0 / 60.0 * 25.0 / 60.0;
    let n = (50.0 * fs) as usize;
    let gearbox = gearfault::gearbox::Gearbox::seed_bench();
    let mesh = MeshOrders::for_gear(&gearbox, 3).unwrap();
    let comps = [
        (1.0, 0.2, 0.0),
        (45.0, 1.0, 0.3),
        (60.0, 0.8, 1.1),
        (90.0, 0.3, 0.5),
    ];
    let sigma = 0.5;
    let noise = gaussian(n, 99);
    let healthy: Vec<f64> = (0..n)
        .map(|k| orders(2.0 * PI * fr * k as f64 / fs, &comps) + sigma * noise[k])
        .collect();
    let mut engine = IndicatorEngine::new();
    let tsa = time_synchronous_average(&healthy, fs, fr, &TsaOptions::default()).unwrap();
    assert_eq!(tsa.info.revolutions, 12);
    assert_eq!(tsa.info.samples_per_revolution, 4096);
    let ci = engine.indicators(&tsa, &mesh).unwrap();
    // The difference signal is band-limited to the record's Nyquist order
    // fs / (2 fr): 2 fs / (2 fr) = fs / fr independent values per revolution.
    let independent = fs / fr;
    let sd4 = (GAUSS_KURTOSIS_VAR_N / independent).sqrt();
    assert!(
        (ci.fm4 - 3.0).abs() < SIGMAS * sd4,
        "healthy FM4 {}",
        ci.fm4
    );

    // Broken tooth: a 2-sample-wide pulse once per intermediate-shaft turn,
    // its energy per turn 20 % of the averaged noise energy per turn:
    // kurtosis ~ (0.2^2 * 2107 / 2 + 3) / 1.2^2 = 31 (two-sample pulse).
    let per_rev = fs / fr;
    let pulse_energy = 0.2 * per_rev * sigma * sigma / 12.0;
    let pulse = (pulse_energy / 2.0).sqrt();
    let faulty: Vec<f64> = healthy
        .iter()
        .enumerate()
        .map(|(k, v)| {
            let phase = (k as f64 / per_rev).fract() * per_rev;
            v + if (700.0..702.0).contains(&phase) {
                pulse
            } else {
                0.0
            }
        })
        .collect();
    let tsa = time_synchronous_average(&faulty, fs, fr, &TsaOptions::default()).unwrap();
    let cf = engine.indicators(&tsa, &mesh).unwrap();
    assert!(
        cf.fm4 > 3.0 + 10.0 * SIGMAS * sd4,
        "faulty FM4 {} healthy {}",
        cf.fm4,
        ci.fm4
    );
    assert!(cf.na4 > 3.0 + 10.0 * SIGMAS * sd4, "faulty NA4 {}", cf.na4);
}

#[test]
fn prepared_record_gives_the_same_averages_and_profile_mean_speed() {
    let fs = 512.0;
    let fr = 35.0 / 60.0;
    let x = gaussian(25_600, 8);
    let prepared = gearfault::indicators::PreparedRecord::new(&x, fs).unwrap();
    let opts = TsaOptions::default();
    for shaft_hz in [fr, fr * 25.0 / 60.0] {
        let a = time_synchronous_average(&x, fs, shaft_hz, &opts).unwrap();
        let b = prepared.tsa(shaft_hz, &opts).unwrap();
        assert_eq!(a, b);
    }
    // A constant profile's reported mean speed is the constant.
    let b = prepared.tsa_profile(&vec![fr; x.len()], &opts).unwrap();
    assert!(
        (b.info.shaft_freq_hz - fr).abs() < ROUND_OFF * fr,
        "{}",
        b.info.shaft_freq_hz
    );
    assert!((b.info.averaged_duration_s - 29.0 / fr).abs() < ROUND_OFF * 100.0);
}
