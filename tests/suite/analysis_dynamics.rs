//! Data-level nonlinear-dynamics analysis against known cases: periods of
//! constructed sections, the 0-1 test on the logistic map, a quasi-periodic
//! signal and the Lorenz flow, the FFT mean-square displacement against the
//! naive sum, the dimensionless spectrum against a naive DFT and a tone,
//! and the Benettin accumulator on linear flows with known exponents.

use gearfault::model::analysis::{
    classify_poincare, dimensionless_spectrum, find_period, omega_to_dimensionless_freq,
    zero_one_msd_naive, zero_one_test, AnalysisError, BenettinAccumulator, PoincareOptions, Regime,
    ZeroOneOptions,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// K for clearly chaotic data: Gottwald & Melbourne (2009) report K within
/// a few hundredths of 1 for the logistic map at r = 3.97 with N of a few
/// thousand; 0.9 leaves room for the finite record.
const K_CHAOTIC_MIN: f64 = 0.9;
/// |K| for regular data (same source: within about 0.1 of 0 at this N).
const K_REGULAR_MAX: f64 = 0.1;

fn logistic(r: f64, n: usize) -> Vec<f64> {
    let mut x = 0.3;
    for _ in 0..1000 {
        x = r * x * (1.0 - x);
    }
    (0..n)
        .map(|_| {
            x = r * x * (1.0 - x);
            x
        })
        .collect()
}

#[test]
fn zero_one_test_logistic_map_chaotic_and_periodic() {
    let opts = ZeroOneOptions::default();
    let chaotic = zero_one_test(&logistic(3.97, 5000), &opts).unwrap();
    assert!(chaotic.k > K_CHAOTIC_MIN, "r = 3.97: K = {}", chaotic.k);
    let periodic = zero_one_test(&logistic(3.55, 5000), &opts).unwrap();
    assert!(
        periodic.k.abs() < K_REGULAR_MAX,
        "r = 3.55: K = {}",
        periodic.k
    );
    assert_eq!(chaotic.k_per_c.len(), 100);
    for (c, _) in &chaotic.k_per_c {
        assert!((PI / 5.0..4.0 * PI / 5.0).contains(c));
    }
}

#[test]
fn zero_one_test_quasi_periodic_is_regular() {
    // Two incommensurate frequencies (golden mean and sqrt 2 ratios), sampled once per unit time.
    let w1 = 1.0;
    let w2 = (1.0 + 5f64.sqrt()) / 2.0 * w1 * 0.7;
    let x: Vec<f64> = (0..5000)
        .map(|j| (w1 * j as f64).sin() + 0.7 * (w2 * j as f64 + 0.4).sin())
        .collect();
    let k = zero_one_test(&x, &ZeroOneOptions::default()).unwrap().k;
    assert!(k.abs() < K_REGULAR_MAX, "quasi-periodic: K = {k}");
}

#[test]
fn zero_one_test_lorenz_is_chaotic() {
    // Lorenz (sigma 10, rho 28, beta 8/3) by fixed-step RK4, dt = 0.01,
    // x sampled every 0.1 time units (coarse enough not to oversample,
    // Gottwald & Melbourne 2009 section 4).
    let f = |s: [f64; 3]| {
        [
            10.0 * (s[1] - s[0]),
            s[0] * (28.0 - s[2]) - s[1],
            s[0] * s[1] - 8.0 / 3.0 * s[2],
        ]
    };
    let add =
        |a: [f64; 3], b: [f64; 3], h: f64| [a[0] + h * b[0], a[1] + h * b[1], a[2] + h * b[2]];
    let mut s = [1.0, 1.0, 20.0];
    let h = 0.01;
    let mut samples = Vec::new();
    for step in 0..(3000 * 10 + 1000) {
        let k1 = f(s);
        let k2 = f(add(s, k1, h / 2.0));
        let k3 = f(add(s, k2, h / 2.0));
        let k4 = f(add(s, k3, h));
        for i in 0..3 {
            s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        if step >= 1000 && step % 10 == 0 {
            samples.push(s[0]);
        }
    }
    let k = zero_one_test(&samples, &ZeroOneOptions::default())
        .unwrap()
        .k;
    assert!(k > K_CHAOTIC_MIN, "Lorenz: K = {k}");
}

#[test]
fn fft_msd_matches_naive_sum() {
    // The FFT path's D(n) + V_osc is M(n): recover M from a constant-mean-free
    // series (V_osc = 0 when the mean is 0) and compare with the naive sum.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut x: Vec<f64> = (0..600).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    x.iter_mut().for_each(|v| *v -= mean);
    // K_c from the naive M must equal the FFT path's K_c for the same c.
    let result = zero_one_test(
        &x,
        &ZeroOneOptions {
            c_count: 5,
            seed: 9,
        },
    )
    .unwrap();
    for &(c, k_fft) in &result.k_per_c {
        let m = zero_one_msd_naive(&x, c, 60);
        let n = m.len() as f64;
        let xm = (n + 1.0) / 2.0;
        let ym = m.iter().sum::<f64>() / n;
        let sxy: f64 = m
            .iter()
            .enumerate()
            .map(|(i, y)| ((i + 1) as f64 - xm) * (y - ym))
            .sum();
        let sxx: f64 = (1..=m.len()).map(|i| (i as f64 - xm).powi(2)).sum();
        let syy: f64 = m.iter().map(|y| (y - ym).powi(2)).sum();
        let k_naive = sxy / (sxx * syy).sqrt();
        assert!(
            (k_fft - k_naive).abs() < 1e-9,
            "c = {c}: {k_fft} vs {k_naive}"
        );
    }
}

#[test]
fn zero_one_constant_series_is_regular_and_short_series_rejected() {
    let k = zero_one_test(&vec![0.7; 500], &ZeroOneOptions::default())
        .unwrap()
        .k;
    assert_eq!(k, 0.0);
    assert!(matches!(
        zero_one_test(&[1.0; 50], &ZeroOneOptions::default()),
        Err(AnalysisError::TooShort {
            needed: 100,
            found: 50,
            ..
        })
    ));
    let mut x = logistic(3.97, 200);
    x[17] = f64::NAN;
    assert!(matches!(
        zero_one_test(&x, &ZeroOneOptions::default()),
        Err(AnalysisError::NonFinite { index: 17, .. })
    ));
}

/// Points of a period-`p` cycle in the plane, repeated `reps` times, each
/// perturbed by at most `jitter`.
fn cycle(p: usize, reps: usize, jitter: f64) -> Vec<[f64; 2]> {
    let mut rng = ChaCha8Rng::seed_from_u64(p as u64);
    let base: Vec<[f64; 2]> = (0..p)
        .map(|i| [(i as f64 * 1.3).sin(), (i as f64 * 0.7).cos() * 2.0])
        .collect();
    (0..p * reps)
        .map(|i| {
            let b = base[i % p];
            [
                b[0] + rng.gen_range(-jitter..=jitter),
                b[1] + rng.gen_range(-jitter..=jitter),
            ]
        })
        .collect()
}

#[test]
fn find_period_recovers_constructed_periods() {
    for p in [1, 3, 45, 90] {
        // Jitter of 1e-8 per coordinate: at most 2e-8 sqrt 2 apart, within 1e-6.
        let pts = cycle(p, 10, 1e-8);
        assert_eq!(find_period(&pts, 1e-6, 400).unwrap(), Some(p), "period {p}");
    }
    // The minimal period, not a multiple: a period-3 cycle also repeats after 6.
    assert_eq!(
        find_period(&cycle(3, 20, 0.0), 1e-12, 400).unwrap(),
        Some(3)
    );
    // Too few repeats to confirm: 45 points of a period-45 cycle.
    assert_eq!(find_period(&cycle(45, 1, 0.0), 1e-12, 400).unwrap(), None);
    // Beyond max_period.
    assert_eq!(find_period(&cycle(45, 4, 0.0), 1e-12, 40).unwrap(), None);
}

#[test]
fn classify_poincare_regimes() {
    let opts = PoincareOptions::default();
    let periodic = classify_poincare(&cycle(3, 100, 1e-9), &opts).unwrap();
    assert_eq!(periodic.regime, Regime::Periodic { period: 3 });
    assert_eq!(periodic.zero_one_k, None);
    // Chaotic: the logistic map's delay embedding (x_n, x_{n+1}).
    let x = logistic(3.97, 3001);
    let pts: Vec<[f64; 2]> = x.windows(2).map(|w| [w[0], w[1]]).collect();
    let chaotic = classify_poincare(&pts, &opts).unwrap();
    assert_eq!(chaotic.regime, Regime::Chaotic);
    // Quasi-periodic: a torus section, points on a circle rotated by an irrational angle.
    let rho = 2.0 * PI * (5f64.sqrt() - 1.0) / 2.0;
    let torus: Vec<Vec<f64>> = (0..3000)
        .map(|n| vec![(rho * n as f64).cos(), (rho * n as f64).sin()])
        .collect();
    let qp = classify_poincare(&torus, &opts).unwrap();
    assert_eq!(qp.regime, Regime::QuasiPeriodic, "K = {:?}", qp.zero_one_k);
}

#[test]
fn poincare_input_errors_are_typed() {
    let pts = vec![vec![0.0, 1.0], vec![0.0], vec![0.0, 1.0]];
    assert_eq!(
        find_period(&pts, 1e-6, 400).unwrap_err(),
        AnalysisError::DimensionMismatch {
            index: 1,
            expected: 2,
            found: 1
        }
    );
    let pts = vec![[0.0, 1.0], [f64::INFINITY, 1.0]];
    assert!(matches!(
        find_period(&pts, 1e-6, 400),
        Err(AnalysisError::NonFinite { index: 1, .. })
    ));
    assert!(matches!(
        find_period(&[[0.0; 2]], 1e-6, 400),
        Err(AnalysisError::TooShort { .. })
    ));
}

#[test]
fn dimensionless_spectrum_matches_naive_dft() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for n in [64, 65, 100] {
        let x: Vec<f64> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let dtau = 0.37;
        let s = dimensionless_spectrum(&x, dtau).unwrap();
        let mean = x.iter().sum::<f64>() / n as f64;
        let w: Vec<f64> = (0..n)
            .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / n as f64).cos())
            .collect();
        let wsum: f64 = w.iter().sum();
        assert_eq!(s.freq.len(), n / 2 + 1);
        for k in 0..=n / 2 {
            let (re, im) = (0..n).fold((0.0, 0.0), |(re, im), j| {
                let a = -2.0 * PI * (k * j) as f64 / n as f64;
                let v = (x[j] - mean) * w[j];
                (re + v * a.cos(), im + v * a.sin())
            });
            let one_sided = if k == 0 || (n % 2 == 0 && k == n / 2) {
                1.0
            } else {
                2.0
            };
            let want = one_sided * re.hypot(im) / wsum;
            assert!((s.amplitude[k] - want).abs() < 1e-12, "n {n} bin {k}");
            assert!((s.freq[k] - k as f64 / (n as f64 * dtau)).abs() < 1e-15);
        }
    }
}

#[test]
fn dimensionless_spectrum_reads_the_paper_mesh_line() {
    // x2 forced at Omega2 = 0.233 in dimensionless time: the line must sit at
    // Omega2 / (2 pi) = 0.0371 cycles per unit tau (the paper's "0.035"),
    // with its amplitude. Choose the record so the line falls on a bin.
    let omega2 = 0.75 * 0.31;
    let f = omega_to_dimensionless_freq(omega2);
    let dtau = 2.0 * PI / omega2 / 64.0; // 64 samples per mesh period
    let n = 64 * 300;
    let x: Vec<f64> = (0..n)
        .map(|i| 1.0 + 0.42 * (omega2 * i as f64 * dtau + 0.3).sin())
        .collect();
    let s = dimensionless_spectrum(&x, dtau).unwrap();
    let (k, &amp) = s
        .amplitude
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .unwrap();
    assert!(
        (s.freq[k] - f).abs() < 1e-12,
        "peak at {} vs {f}",
        s.freq[k]
    );
    assert!((f - 0.0371).abs() < 1e-4);
    assert!((amp - 0.42).abs() < 1e-9, "amplitude {amp}");
}

#[test]
fn benettin_on_linear_flows_with_known_exponents() {
    // Rotation with growth, A = [[a, -w], [w, a]]: every vector grows by
    // exactly e^{a dt}, so the running exponent is a at every step.
    let (a, w, dt): (f64, f64, f64) = (-0.64, 3.0, 0.05);
    let mut acc = BenettinAccumulator::new(1e-8).unwrap();
    let mut d = vec![1e-8, 0.0];
    for _ in 0..200 {
        let (s, c) = (w * dt).sin_cos();
        let g = (a * dt).exp();
        d = vec![g * (c * d[0] - s * d[1]), g * (s * d[0] + c * d[1])];
        let lambda = acc.renormalise(&mut d, dt).unwrap();
        assert!((lambda - a).abs() < 1e-12);
        assert!((d[0].hypot(d[1]) - 1e-8).abs() < 1e-22);
    }
    // Diagonal flow diag(l1, l2): the exponent converges to l1; from a
    // start with equal components the excess after time T is at most
    // ln(|d0| / |d0 . e1|) / T = ln(sqrt 2) / T.
    let (l1, l2): (f64, f64) = (0.59, -2.0);
    let mut acc = BenettinAccumulator::new(1.0).unwrap();
    let mut d = vec![std::f64::consts::FRAC_1_SQRT_2; 2];
    let dt: f64 = 0.1;
    for _ in 0..2000 {
        d = vec![d[0] * (l1 * dt).exp(), d[1] * (l2 * dt).exp()];
        acc.renormalise(&mut d, dt).unwrap();
    }
    let t = acc.elapsed_time();
    let lambda = acc.exponent().unwrap();
    assert!(
        (lambda - l1).abs() <= 2f64.sqrt().ln() / t + 1e-12,
        "{lambda}"
    );
    assert_eq!(acc.intervals(), 2000);
    // record() directly: separations before/after.
    let mut acc = BenettinAccumulator::new(1.0).unwrap();
    assert_eq!(acc.exponent(), None);
    let l = acc.record(1e-9, 1e-9 * (3.0f64).exp(), 2.0).unwrap();
    assert!((l - 1.5).abs() < 1e-12);
    assert!(acc.record(0.0, 1.0, 1.0).is_err());
    assert!(BenettinAccumulator::new(-1.0).is_err());
}
