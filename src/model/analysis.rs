//! Nonlinear-dynamics analysis on data: period detection from Poincare
//! points, the 0-1 test for chaos, spectra on the paper's dimensionless
//! frequency axis, and the Benettin accumulator for the largest Lyapunov
//! exponent. Inputs are plain data; the integrator lives elsewhere.
//!
//! ## The paper's dimensionless frequency axis
//! The paper's Figures 9/10 call 0.035 (0.0354) "the dimensionless meshing
//! frequency" at Omega1 = 0.31, Omega2 = 0.233, with its double at 0.0723.
//! The forcing in dimensionless time is `sin(Omega2 tau)`, so in cycles per
//! unit of `tau` the stage-2 mesh line sits at `Omega2 / (2 pi)` = 0.0371
//! (its double at 0.0742); the paper's values lie 2-5 % below, within a few
//! FFT bins of a short record, while the other readings (Omega2 itself,
//! 0.233; Omega1 / (2 pi), 0.0493) are far off. The axis is therefore
//! **cycles per unit dimensionless time**, `f = Omega / (2 pi)`;
//! [`omega_to_dimensionless_freq`] converts.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use realfft::RealFftPlanner;
use rustfft::{num_complex::Complex, FftPlanner};
use std::f64::consts::PI;

/// Default longest period searched, in Poincare points (MODEL.md section 7:
/// "no repeat within 400").
pub const DEFAULT_MAX_PERIOD: usize = 400;
/// Default number of random `c` values in the 0-1 test (Gottwald & Melbourne 2009, section 3).
pub const DEFAULT_ZERO_ONE_C_COUNT: usize = 100;
/// Lower end of the `c` range, rad (Gottwald & Melbourne 2009: (pi/5, 4 pi/5)
/// avoids the resonances at c = 0 and pi).
pub const ZERO_ONE_C_MIN_RAD: f64 = PI / 5.0;
/// Upper end of the `c` range, rad.
pub const ZERO_ONE_C_MAX_RAD: f64 = 4.0 * PI / 5.0;
/// `n_cut` as a fraction of the series length (Gottwald & Melbourne 2009: N/10).
pub const ZERO_ONE_NCUT_FRACTION: f64 = 0.1;
/// Shortest series the 0-1 test accepts: `n_cut` of at least 10 lags.
pub const ZERO_ONE_MIN_SAMPLES: usize = 100;
/// Default seed of the random `c` values (any fixed value; results are then reproducible).
pub const DEFAULT_ZERO_ONE_SEED: u64 = 0x01_7E57;
/// Default K threshold between quasi-periodic and chaotic: the midpoint of
/// the test's two limits 0 and 1 (the same rule as DynamicalSystems.jl's
/// `testchaos01`); finite records give K near but not at the limits.
pub const DEFAULT_CHAOS_THRESHOLD_K: f64 = 0.5;

/// Errors of the analysis: empty, too short or non-finite data, bad options.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AnalysisError {
    #[error("analysis: {what}: {found} samples, at least {needed} needed")]
    TooShort {
        what: &'static str,
        needed: usize,
        found: usize,
    },
    #[error("analysis: {what}: value at index {index} is not finite")]
    NonFinite { what: &'static str, index: usize },
    #[error("analysis: Poincare point {index} has {found} coordinates, point 0 has {expected}")]
    DimensionMismatch {
        index: usize,
        expected: usize,
        found: usize,
    },
    #[error("analysis: {name} = {value} is invalid: expected {expected}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
}

fn invalid(name: &'static str, value: f64, expected: &'static str) -> AnalysisError {
    AnalysisError::InvalidParameter {
        name,
        value,
        expected,
    }
}

fn check_finite(what: &'static str, x: &[f64]) -> Result<(), AnalysisError> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(AnalysisError::NonFinite { what, index }),
        None => Ok(()),
    }
}

/// The motion's regime as seen on a Poincare section.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Regime {
    /// The section repeats after `period` points.
    Periodic { period: usize },
    /// No repeat, 0-1 test K below the threshold (regular, not periodic).
    QuasiPeriodic,
    /// No repeat, 0-1 test K at or above the threshold.
    Chaotic,
}

/// Options of [`classify_poincare`], with documented defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct PoincareOptions {
    /// Two points are equal when their Euclidean distance is at most this,
    /// in the points' units. Default 1e-6 (for coordinates of order 1, e.g.
    /// displacements over the backlash).
    pub tolerance: f64,
    /// Longest period searched, points. Default [`DEFAULT_MAX_PERIOD`].
    pub max_period: usize,
    /// K at or above which a non-periodic section is chaotic.
    /// Default [`DEFAULT_CHAOS_THRESHOLD_K`].
    pub chaos_threshold_k: f64,
    /// The 0-1 test's options.
    pub zero_one: ZeroOneOptions,
}

impl Default for PoincareOptions {
    fn default() -> Self {
        Self {
            tolerance: 1e-6,
            max_period: DEFAULT_MAX_PERIOD,
            chaos_threshold_k: DEFAULT_CHAOS_THRESHOLD_K,
            zero_one: ZeroOneOptions::default(),
        }
    }
}

/// Result of [`classify_poincare`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PoincareClassification {
    /// The regime.
    pub regime: Regime,
    /// The 0-1 test's K on the first coordinate (dimensionless), when the
    /// section did not repeat (the test is not run on periodic sections).
    pub zero_one_k: Option<f64>,
}

fn validate_points<P: AsRef<[f64]>>(points: &[P]) -> Result<usize, AnalysisError> {
    let dim = points.first().map_or(0, |p| p.as_ref().len());
    for (index, p) in points.iter().enumerate() {
        let p = p.as_ref();
        if p.len() != dim {
            return Err(AnalysisError::DimensionMismatch {
                index,
                expected: dim,
                found: p.len(),
            });
        }
        if p.iter().any(|v| !v.is_finite()) {
            return Err(AnalysisError::NonFinite {
                what: "Poincare points",
                index,
            });
        }
    }
    Ok(dim)
}

fn distance_sq(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// The smallest period `p` in `1..=max_period` such that every recorded
/// point equals the point `p` later within `tolerance` (Euclidean distance),
/// or `None`. A period is only accepted when every one of its points recurs
/// at least once, i.e. for `p <= len / 2`.
///
/// ```
/// use gearfault::model::analysis::find_period;
/// let section: Vec<[f64; 2]> = (0..30).map(|i| [(i % 3) as f64, 0.5]).collect();
/// assert_eq!(find_period(&section, 1e-9, 400).unwrap(), Some(3));
/// ```
///
/// # Errors
/// [`AnalysisError`] for fewer than 2 points, points of unequal dimension,
/// non-finite coordinates, or a negative tolerance.
pub fn find_period<P: AsRef<[f64]>>(
    points: &[P],
    tolerance: f64,
    max_period: usize,
) -> Result<Option<usize>, AnalysisError> {
    if points.len() < 2 {
        return Err(AnalysisError::TooShort {
            what: "Poincare points",
            needed: 2,
            found: points.len(),
        });
    }
    if !(tolerance >= 0.0 && tolerance.is_finite()) {
        return Err(invalid("tolerance", tolerance, "finite and non-negative"));
    }
    validate_points(points)?;
    let tol_sq = tolerance * tolerance;
    let longest = max_period.min(points.len() / 2);
    Ok((1..=longest).find(|&p| {
        (0..points.len() - p)
            .all(|i| distance_sq(points[i].as_ref(), points[i + p].as_ref()) <= tol_sq)
    }))
}

/// Classifies a Poincare section: periodic when [`find_period`] finds a
/// period; otherwise the 0-1 test on the first coordinate decides
/// quasi-periodic (K below `chaos_threshold_k`) or chaotic.
///
/// # Errors
/// As [`find_period`]; and, for a non-periodic section, as
/// [`zero_one_test`] (at least [`ZERO_ONE_MIN_SAMPLES`] points).
pub fn classify_poincare<P: AsRef<[f64]>>(
    points: &[P],
    options: &PoincareOptions,
) -> Result<PoincareClassification, AnalysisError> {
    classify_poincare_with(points, options, Trig::Std)
}

/// Which arithmetic the 0-1 test uses: `sin_cos` of the translation
/// variables and the FFT autocorrelation's lengths.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Trig {
    /// The standard library's (glibc's) `sin_cos` and a complex transform
    /// pair of length `2 N` padded to a power of two: `orbit`'s and the
    /// public API's bits.
    Std,
    /// The lockstep ensemble's vectorised polynomial (~1 ulp, not glibc's
    /// bits; `super::ensemble::PolyMath`), eight angles at a time, and the
    /// shorter transforms of `zero_one_test_sweep`: for sweeps, whose
    /// arithmetic is their own already. glibc's `sincos` was ~7 % of a
    /// one-core sweep's profile, the transforms ~10 %.
    Poly,
}

/// [`classify_poincare`] with a choice of `sin_cos` in the 0-1 test.
pub(crate) fn classify_poincare_with<P: AsRef<[f64]>>(
    points: &[P],
    options: &PoincareOptions,
    trig: Trig,
) -> Result<PoincareClassification, AnalysisError> {
    if let Some(period) = find_period(points, options.tolerance, options.max_period)? {
        return Ok(PoincareClassification {
            regime: Regime::Periodic { period },
            zero_one_k: None,
        });
    }
    let first: Vec<f64> = points
        .iter()
        .map(|p| p.as_ref().first().copied().unwrap_or(0.0))
        .collect();
    let k = zero_one_test_with(&first, &options.zero_one, trig)?.k;
    Ok(PoincareClassification {
        regime: if k >= options.chaos_threshold_k {
            Regime::Chaotic
        } else {
            Regime::QuasiPeriodic
        },
        zero_one_k: Some(k),
    })
}

/// Options of the 0-1 test, with documented defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct ZeroOneOptions {
    /// Number of random `c` values. Default [`DEFAULT_ZERO_ONE_C_COUNT`].
    pub c_count: usize,
    /// Seed of the `c` values. Default [`DEFAULT_ZERO_ONE_SEED`].
    pub seed: u64,
}

impl Default for ZeroOneOptions {
    fn default() -> Self {
        Self {
            c_count: DEFAULT_ZERO_ONE_C_COUNT,
            seed: DEFAULT_ZERO_ONE_SEED,
        }
    }
}

/// Result of the 0-1 test.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ZeroOneResult {
    /// Median of `K_c` over the `c` values (dimensionless): near 0 regular,
    /// near 1 chaotic.
    pub k: f64,
    /// `(c, K_c)` for every `c`, in draw order (for diagnostic plots).
    pub k_per_c: Vec<(f64, f64)>,
}

/// The 0-1 test for chaos, correlation method (Gottwald & Melbourne,
/// "On the implementation of the 0-1 test for chaos", SIAM J. Appl. Dyn.
/// Syst. 8 (2009) 129-145).
///
/// For each `c` drawn uniformly in `(pi/5, 4 pi/5)` from `ChaCha8Rng`:
/// translation variables `p(n) = sum_{j<=n} phi_j cos(j c)`, `q` with sin;
/// mean-square displacement `M(n) = mean_j |z(j+n) - z(j)|^2` over the
/// `N - n` available `j`, for `n = 1..n_cut`, `n_cut = N/10`; the modified
/// displacement `D(n) = M(n) - (E phi)^2 (1 - cos nc) / (1 - cos c)`, which
/// removes the bounded oscillation the mean of `phi` causes (their
/// regularising term: `D` grows like `M` but converges faster);
/// `K_c = corr(n, D(n))`, taken as 0 when `D` is constant. `K` is the median.
/// `M` comes from one FFT autocorrelation of `z = p + i q` per `c`
/// (O(N log N) instead of O(N n_cut)); a naive oracle checks it in tests.
///
/// Sample a flow near its forcing period (e.g. a Poincare section):
/// oversampled data drive K towards 0 (Gottwald & Melbourne 2009, section 4).
///
/// # Errors
/// [`AnalysisError`] for fewer than [`ZERO_ONE_MIN_SAMPLES`] samples,
/// non-finite samples, or `c_count` of 0.
pub fn zero_one_test(
    phi: &[f64],
    options: &ZeroOneOptions,
) -> Result<ZeroOneResult, AnalysisError> {
    zero_one_test_with(phi, options, Trig::Std)
}

/// [`zero_one_test`] with a choice of `sin_cos` for the translation variables.
pub(crate) fn zero_one_test_with(
    phi: &[f64],
    options: &ZeroOneOptions,
    trig: Trig,
) -> Result<ZeroOneResult, AnalysisError> {
    let n = phi.len();
    if n < ZERO_ONE_MIN_SAMPLES {
        return Err(AnalysisError::TooShort {
            what: "0-1 test series",
            needed: ZERO_ONE_MIN_SAMPLES,
            found: n,
        });
    }
    check_finite("0-1 test series", phi)?;
    if options.c_count == 0 {
        return Err(invalid("c_count", 0.0, "at least 1"));
    }
    let n_cut = ((n as f64 * ZERO_ONE_NCUT_FRACTION).round() as usize).max(1);
    let mean = phi.iter().sum::<f64>() / n as f64;
    if trig == Trig::Poly {
        return Ok(zero_one_test_sweep(phi, options, n_cut, mean));
    }
    let fft_len = (2 * n).next_power_of_two();
    let mut planner = FftPlanner::<f64>::new();
    let forward = planner.plan_fft_forward(fft_len);
    let inverse = planner.plan_fft_inverse(fft_len);
    let mut scratch = vec![
        Complex::new(0.0, 0.0);
        forward
            .get_inplace_scratch_len()
            .max(inverse.get_inplace_scratch_len())
    ];
    let mut z = vec![Complex::new(0.0, 0.0); n];
    let mut buf = vec![Complex::new(0.0, 0.0); fft_len];
    let mut energy_prefix = vec![0.0; n + 1];
    let mut d = vec![0.0; n_cut];
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut k_per_c = Vec::with_capacity(options.c_count);
    for _ in 0..options.c_count {
        let c: f64 = rng.gen_range(ZERO_ONE_C_MIN_RAD..ZERO_ONE_C_MAX_RAD);
        translation_variables(phi, c, &mut z);
        for (j, zj) in z.iter().enumerate() {
            energy_prefix[j + 1] = energy_prefix[j] + zj.norm_sqr();
        }
        buf[..n].copy_from_slice(&z);
        buf[n..]
            .iter_mut()
            .for_each(|b| *b = Complex::new(0.0, 0.0));
        forward.process_with_scratch(&mut buf, &mut scratch);
        buf.iter_mut()
            .for_each(|b| *b = Complex::new(b.norm_sqr(), 0.0));
        inverse.process_with_scratch(&mut buf, &mut scratch);
        // buf[lag] / fft_len = sum_j z(j + lag) conj(z(j)).
        let mut msd_scale = 0.0f64;
        for lag in 1..=n_cut {
            let terms = n - lag;
            let late = energy_prefix[n] - energy_prefix[lag];
            let early = energy_prefix[terms];
            let cross = buf[lag].re / fft_len as f64;
            let m = (late + early - 2.0 * cross) / terms as f64;
            let v_osc = mean * mean * (1.0 - (lag as f64 * c).cos()) / (1.0 - c.cos());
            d[lag - 1] = m - v_osc;
            msd_scale = msd_scale.max(m.abs());
        }
        k_per_c.push((c, correlation_with_index(&d, msd_scale)));
    }
    Ok(ZeroOneResult {
        k: median_k(&k_per_c),
        k_per_c,
    })
}

/// The median of the `K_c` of `(c, K_c)` pairs (at least one).
fn median_k(k_per_c: &[(f64, f64)]) -> f64 {
    let mut ks: Vec<f64> = k_per_c.iter().map(|&(_, k)| k).collect();
    ks.sort_by(f64::total_cmp);
    let mid = ks.len() / 2;
    if ks.len() % 2 == 1 {
        ks[mid]
    } else {
        (ks[mid - 1] + ks[mid]) / 2.0
    }
}

/// [`zero_one_test_with`] in the sweeps' arithmetic ([`Trig::Poly`]): the
/// same statistic, the same `c` values, sums in the same order, with three
/// changes that move `K` by round-off only (unit tests: `M(n)` against
/// [`zero_one_msd_naive`], `K` against [`zero_one_test`]):
///
/// - the padded length is the power of two at least `N + n_cut`, not
///   `2 N`: a circular correlation of a zero-padded series of length `L`
///   equals the linear one at every lag `n` with `L >= N + n`, and only
///   `n <= n_cut` is used (512 instead of 1024 points for the sweeps'
///   400 strobes);
/// - the second transform is a real-input one: only the real part of the
///   autocorrelation, `sum_k |Z_k|^2 cos(2 pi k n / L)`, enters `M(n)`, and
///   that is the real part of the forward transform of the real `|Z_k|^2`
///   (half a complex transform);
/// - the translation variables' angles by angle addition from the
///   ensemble's polynomial `sin_cos` ([`translation_variables_poly`]), the
///   oscillatory term's `cos(n c)` by the polynomial, eight at a time.
///
/// The two FFTs per `c` were ~10 % of a one-core sweep's profile, the
/// glibc `cos` of the oscillatory term ~1 % (docs/model.md "Speed").
fn zero_one_test_sweep(
    phi: &[f64],
    options: &ZeroOneOptions,
    n_cut: usize,
    mean: f64,
) -> ZeroOneResult {
    use super::ensemble::{LaneMath, PolyMath};
    const CHUNK: usize = 8;
    let n = phi.len();
    let fft_len = (n + n_cut).next_power_of_two();
    let forward = FftPlanner::<f64>::new().plan_fft_forward(fft_len);
    let cosine = RealFftPlanner::<f64>::new().plan_fft_forward(fft_len);
    let zero = Complex::new(0.0, 0.0);
    let mut scratch = vec![zero; forward.get_inplace_scratch_len()];
    let mut real_scratch = cosine.make_scratch_vec();
    let mut power = cosine.make_input_vec();
    let mut spectrum = cosine.make_output_vec();
    let mut z = vec![zero; n];
    let mut buf = vec![zero; fft_len];
    let mut energy_prefix = vec![0.0; n + 1];
    let mut d = vec![0.0; n_cut];
    // 1 - cos(n c) for n = 1..=n_cut, padded to whole chunks.
    let mut one_minus_cos = vec![0.0; n_cut.div_ceil(CHUNK) * CHUNK];
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut k_per_c = Vec::with_capacity(options.c_count);
    for _ in 0..options.c_count {
        let c: f64 = rng.gen_range(ZERO_ONE_C_MIN_RAD..ZERO_ONE_C_MAX_RAD);
        translation_variables_poly(phi, c, &mut z);
        for (j, zj) in z.iter().enumerate() {
            energy_prefix[j + 1] = energy_prefix[j] + zj.norm_sqr();
        }
        buf[..n].copy_from_slice(&z);
        buf[n..].iter_mut().for_each(|b| *b = zero);
        forward.process_with_scratch(&mut buf, &mut scratch);
        for (p, b) in power.iter_mut().zip(&buf) {
            *p = b.norm_sqr();
        }
        cosine
            .process_with_scratch(&mut power, &mut spectrum, &mut real_scratch)
            .expect("buffers sized by the plan");
        for (chunk, out) in one_minus_cos.chunks_exact_mut(CHUNK).enumerate() {
            let angles: [f64; CHUNK] = std::array::from_fn(|i| (chunk * CHUNK + i + 1) as f64 * c);
            let (_, cos) = PolyMath::sin_cos(&angles);
            for (o, cs) in out.iter_mut().zip(cos) {
                *o = 1.0 - cs;
            }
        }
        // spectrum[lag].re / fft_len = Re sum_j z(j + lag) conj(z(j)).
        let mut msd_scale = 0.0f64;
        let per_osc = mean * mean / one_minus_cos[0];
        for lag in 1..=n_cut {
            let terms = n - lag;
            let late = energy_prefix[n] - energy_prefix[lag];
            let early = energy_prefix[terms];
            let cross = spectrum[lag].re / fft_len as f64;
            let m = (late + early - 2.0 * cross) / terms as f64;
            d[lag - 1] = m - per_osc * one_minus_cos[lag - 1];
            msd_scale = msd_scale.max(m.abs());
        }
        k_per_c.push((c, correlation_with_index(&d, msd_scale)));
    }
    ZeroOneResult {
        k: median_k(&k_per_c),
        k_per_c,
    }
}

/// `z(j) = sum_{i=1}^{j} phi_i e^{i i c}` for j = 1..N (stored at j - 1).
fn translation_variables(phi: &[f64], c: f64, z: &mut [Complex<f64>]) {
    let mut acc = Complex::new(0.0, 0.0);
    for (j, (&x, zj)) in phi.iter().zip(z.iter_mut()).enumerate() {
        let (s, co) = ((j + 1) as f64 * c).sin_cos();
        acc += Complex::new(x * co, x * s);
        *zj = acc;
    }
}

/// [`translation_variables`] in the sweeps' arithmetic: the angles
/// `(base + k) c` by angle addition from the vectorised polynomial
/// `sin_cos` of the chunk bases `base = 0, 8, 16, ...` (eight at a time)
/// and of `k c`, `k = 1..=8` (once per `c`), one complex product per term
/// instead of a polynomial per angle (the polynomial `sin_cos` per angle
/// was ~5 % of a one-core sweep's instructions); ~2 ulp per term, no
/// accumulation along the series. The sums stay sequential, in the same
/// order.
fn translation_variables_poly(phi: &[f64], c: f64, z: &mut [Complex<f64>]) {
    use super::ensemble::{LaneMath, PolyMath};
    const CHUNK: usize = 8;
    let step: [f64; CHUNK] = std::array::from_fn(|k| (k + 1) as f64 * c);
    let (s_step, c_step) = PolyMath::sin_cos(&step);
    let chunks = phi.len().div_ceil(CHUNK);
    let mut acc = Complex::new(0.0, 0.0);
    let mut chunk = 0;
    while chunk < chunks {
        let group = (chunks - chunk).min(CHUNK);
        let bases: [f64; CHUNK] = std::array::from_fn(|g| ((chunk + g) * CHUNK) as f64 * c);
        let (s_base, c_base) = PolyMath::sin_cos(&bases);
        for g in 0..group {
            let start = (chunk + g) * CHUNK;
            let end = (start + CHUNK).min(phi.len());
            let (sb, cb) = (s_base[g], c_base[g]);
            for (k, (&x, zj)) in phi[start..end].iter().zip(&mut z[start..end]).enumerate() {
                let sn = sb * c_step[k] + cb * s_step[k];
                let cs = cb * c_step[k] - sb * s_step[k];
                acc += Complex::new(x * cs, x * sn);
                *zj = acc;
            }
        }
        chunk += group;
    }
}

/// Relative size below which `D(n)` counts as constant: rounding level of
/// the FFT autocorrelation (about 1e-16 log2 N relative), with margin.
const CONSTANT_MSD_RELATIVE: f64 = 1e-10;

/// Pearson correlation of `d` with its index `1..=len`; 0 when `d` is
/// constant to within `CONSTANT_MSD_RELATIVE * scale` (e.g. a constant series,
/// whose `M` the oscillatory term cancels exactly).
fn correlation_with_index(d: &[f64], scale: f64) -> f64 {
    let len = d.len() as f64;
    let xm = (len + 1.0) / 2.0;
    let ym = d.iter().sum::<f64>() / len;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (i, &y) in d.iter().enumerate() {
        let dx = (i + 1) as f64 - xm;
        let dy = y - ym;
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    let spread = (syy / len).sqrt();
    if spread <= CONSTANT_MSD_RELATIVE * scale || syy == 0.0 {
        0.0
    } else {
        sxy / (sxx * syy).sqrt()
    }
}

/// Naive O(N n_cut) mean-square displacement of the 0-1 test for one `c`,
/// `M(n)` for `n = 1..=n_cut`: the oracle the FFT path is tested against.
pub fn zero_one_msd_naive(phi: &[f64], c: f64, n_cut: usize) -> Vec<f64> {
    let mut z = vec![Complex::new(0.0, 0.0); phi.len()];
    translation_variables(phi, c, &mut z);
    (1..=n_cut)
        .map(|lag| {
            let terms = phi.len() - lag;
            (0..terms)
                .map(|j| (z[j + lag] - z[j]).norm_sqr())
                .sum::<f64>()
                / terms as f64
        })
        .collect()
}

/// Angular frequency in units of `w_h` (the paper's Omega) to frequency in
/// cycles per unit dimensionless time, the paper's spectrum axis: `Omega / (2 pi)`.
///
/// ```
/// use gearfault::model::analysis::omega_to_dimensionless_freq;
/// // The paper's stage-2 mesh line at Omega1 = 0.31 (Omega2 = 0.2325).
/// let f = omega_to_dimensionless_freq(0.75 * 0.31);
/// assert!((f - 0.0370).abs() < 1e-4);
/// ```
pub fn omega_to_dimensionless_freq(omega: f64) -> f64 {
    omega / (2.0 * PI)
}

/// Amplitude spectrum on the paper's dimensionless frequency axis.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DimensionlessSpectrum {
    /// Bin frequencies, cycles per unit dimensionless time (dimensionless).
    pub freq: Vec<f64>,
    /// Amplitude of a sinusoid at each bin, in the units of `x`.
    pub amplitude: Vec<f64>,
}

/// One-sided amplitude spectrum of `x` sampled every `dtau` units of
/// dimensionless time, on the axis `f = k / (N dtau)` (cycles per unit tau).
///
/// The mean is removed first (the static deflection would otherwise fill the
/// first bins), then a Hann window; amplitudes are scaled by the window's
/// coherent gain so a sinusoid of amplitude A at a bin centre reads A
/// (`2 |X_k| / sum w`, DC and Nyquist bins `|X_k| / sum w`). realfft plans once per call.
///
/// # Errors
/// [`AnalysisError`] for fewer than 2 samples, non-finite samples, or a
/// non-positive `dtau`.
pub fn dimensionless_spectrum(
    x: &[f64],
    dtau: f64,
) -> Result<DimensionlessSpectrum, AnalysisError> {
    let n = x.len();
    if n < 2 {
        return Err(AnalysisError::TooShort {
            what: "spectrum series",
            needed: 2,
            found: n,
        });
    }
    check_finite("spectrum series", x)?;
    if !(dtau > 0.0 && dtau.is_finite()) {
        return Err(invalid("dtau", dtau, "finite and positive"));
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let window: Vec<f64> = (0..n)
        .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / n as f64).cos())
        .collect();
    let window_sum: f64 = window.iter().sum();
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(n);
    let mut input: Vec<f64> = x.iter().zip(&window).map(|(v, w)| (v - mean) * w).collect();
    let mut spectrum = fft.make_output_vec();
    fft.process(&mut input, &mut spectrum)
        .expect("buffers sized by the plan");
    let last = spectrum.len() - 1;
    let amplitude = spectrum
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let one_sided = if k == 0 || (n.is_multiple_of(2) && k == last) {
                1.0
            } else {
                2.0
            };
            one_sided * c.norm() / window_sum
        })
        .collect();
    let freq = (0..spectrum.len())
        .map(|k| k as f64 / (n as f64 * dtau))
        .collect();
    Ok(DimensionlessSpectrum { freq, amplitude })
}

/// Running largest Lyapunov exponent by Benettin's renormalisation
/// (Benettin et al., Meccanica 15 (1980) 9-20): a perturbation of norm `d0`
/// is evolved with the flow for `dt`, its norm `d1` measured, `ln(d1/d0)`
/// accumulated, and the perturbation rescaled back to `d0`. The exponent is
/// `sum ln(d1/d0) / sum dt`, in 1/(time unit of `dt`): 1/s for seconds, per
/// unit tau for dimensionless time.
#[derive(Debug, Clone, PartialEq)]
pub struct BenettinAccumulator {
    reference_separation: f64,
    log_growth_sum: f64,
    elapsed_time: f64,
    intervals: usize,
}

impl BenettinAccumulator {
    /// An accumulator renormalising to `reference_separation` (the norm used by
    /// [`Self::renormalise`]; [`Self::record`] takes both norms explicitly).
    ///
    /// # Errors
    /// [`AnalysisError::InvalidParameter`] unless it is finite and positive.
    pub fn new(reference_separation: f64) -> Result<Self, AnalysisError> {
        if !(reference_separation > 0.0 && reference_separation.is_finite()) {
            return Err(invalid(
                "reference_separation",
                reference_separation,
                "finite and positive",
            ));
        }
        Ok(Self {
            reference_separation,
            log_growth_sum: 0.0,
            elapsed_time: 0.0,
            intervals: 0,
        })
    }

    /// Records one interval: separation `before` grew to `after` over `dt`.
    /// Returns the running exponent.
    ///
    /// # Errors
    /// [`AnalysisError::InvalidParameter`] unless both separations and `dt`
    /// are finite and positive.
    pub fn record(&mut self, before: f64, after: f64, dt: f64) -> Result<f64, AnalysisError> {
        for (name, v) in [
            ("separation before", before),
            ("separation after", after),
            ("dt", dt),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(invalid(name, v, "finite and positive"));
            }
        }
        self.log_growth_sum += (after / before).ln();
        self.elapsed_time += dt;
        self.intervals += 1;
        Ok(self.log_growth_sum / self.elapsed_time)
    }

    /// Measures the Euclidean norm of `perturbation` after an interval `dt`
    /// that started at the reference norm, records the growth, and rescales
    /// `perturbation` back to the reference norm. Returns the running exponent.
    ///
    /// # Errors
    /// As [`Self::record`] (a zero or non-finite perturbation, bad `dt`).
    pub fn renormalise(&mut self, perturbation: &mut [f64], dt: f64) -> Result<f64, AnalysisError> {
        let norm = perturbation.iter().map(|v| v * v).sum::<f64>().sqrt();
        let exponent = self.record(self.reference_separation, norm, dt)?;
        let scale = self.reference_separation / norm;
        perturbation.iter_mut().for_each(|v| *v *= scale);
        Ok(exponent)
    }

    /// The running exponent, or `None` before the first interval.
    pub fn exponent(&self) -> Option<f64> {
        (self.intervals > 0).then(|| self.log_growth_sum / self.elapsed_time)
    }

    /// Intervals recorded so far.
    pub fn intervals(&self) -> usize {
        self.intervals
    }

    /// Total time accumulated, in the unit of `dt`.
    pub fn elapsed_time(&self) -> f64 {
        self.elapsed_time
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn logistic(r: f64, n: usize) -> Vec<f64> {
        let mut x = 0.3;
        (0..n)
            .map(|_| {
                x = r * x * (1.0 - x);
                x
            })
            .collect()
    }

    /// A quasi-periodic series: two incommensurate frequencies.
    fn quasi(n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let t = i as f64;
                (t * 0.7).sin() + 0.5 * (t * 0.7 * 2f64.sqrt()).cos() + 0.1
            })
            .collect()
    }

    /// The sweeps' 0-1 test (shorter padded length, real-input second
    /// transform, polynomial `sin_cos`) against an independent reference:
    /// every `K_c` recomputed from the naive O(N n_cut) mean-square
    /// displacement, no FFT; and `K` against the reference arithmetic's.
    /// Lengths include the sweeps' 400 strobes (padded to 512 instead of
    /// 1024) and lengths either side of a power of two of `N + n_cut`.
    #[test]
    fn sweep_zero_one_test_matches_naive_msd_and_reference() {
        let options = ZeroOneOptions {
            c_count: 24,
            seed: DEFAULT_ZERO_ONE_SEED,
        };
        for n in [100, 400, 465, 466, 1000] {
            for (name, phi) in [
                ("chaotic", logistic(3.97, n)),
                ("periodic", logistic(3.5, n)),
                ("quasi-periodic", quasi(n)),
            ] {
                let fast = zero_one_test_with(&phi, &options, Trig::Poly).unwrap();
                let reference = zero_one_test(&phi, &options).unwrap();
                let n_cut = ((n as f64 * ZERO_ONE_NCUT_FRACTION).round() as usize).max(1);
                let mean = phi.iter().sum::<f64>() / n as f64;
                for (&(c, k_fast), &(c_ref, _)) in fast.k_per_c.iter().zip(&reference.k_per_c) {
                    assert_eq!(c, c_ref);
                    let m = zero_one_msd_naive(&phi, c, n_cut);
                    let scale = m.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                    let d: Vec<f64> = m
                        .iter()
                        .enumerate()
                        .map(|(i, v)| {
                            let lag = (i + 1) as f64;
                            v - mean * mean * (1.0 - (lag * c).cos()) / (1.0 - c.cos())
                        })
                        .collect();
                    let k_naive = correlation_with_index(&d, scale);
                    assert!(
                        (k_fast - k_naive).abs() < 1e-9,
                        "{name}, N = {n}, c = {c}: K_c {k_fast} vs naive {k_naive}"
                    );
                }
                assert!(
                    (fast.k - reference.k).abs() < 1e-9,
                    "{name}, N = {n}: K {} vs reference {}",
                    fast.k,
                    reference.k
                );
            }
        }
    }
}
