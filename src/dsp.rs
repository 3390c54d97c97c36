//! Shared filters: Kaiser-window FIR design, zero-delay multistage
//! decimation, and second-order sections by the bilinear transform.
//!
//! Written by hand because no well-kept crate offers a Kaiser-designed
//! polyphase decimator that computes only the kept outputs *and* centres the
//! filter (zero group delay); the pieces are short and tested against
//! analytic responses (`tests/suite/synthesis_filters.rs`).

use std::f64::consts::PI;

/// Kaiser's empirical length formula constant, dB: `N - 1 = (A - 7.95) / (2.285 dw)`
/// (Kaiser 1974; Oppenheim & Schafer, *Discrete-Time Signal Processing*, 3rd ed., eq. 7.76).
const KAISER_LENGTH_OFFSET_DB: f64 = 7.95;
/// Kaiser's empirical length formula slope, 1/(dB rad) (same source).
const KAISER_LENGTH_SLOPE: f64 = 2.285;

/// Kaiser window shape parameter beta for a stopband attenuation in dB
/// (Oppenheim & Schafer eq. 7.75).
pub fn kaiser_beta(attenuation_db: f64) -> f64 {
    if attenuation_db > 50.0 {
        0.1102 * (attenuation_db - 8.7)
    } else if attenuation_db >= 21.0 {
        0.5842 * (attenuation_db - 21.0).powf(0.4) + 0.07886 * (attenuation_db - 21.0)
    } else {
        0.0
    }
}

/// Modified Bessel function of the first kind, order 0, by its power series
/// `sum ((x/2)^k / k!)^2` (converges for all x; terms summed until below 1e-17
/// of the total).
pub fn bessel_i0(x: f64) -> f64 {
    let half = x / 2.0;
    let mut term = 1.0;
    let mut sum = 1.0;
    let mut k = 1.0;
    loop {
        term *= (half / k) * (half / k);
        sum += term;
        if term < 1e-17 * sum {
            return sum;
        }
        k += 1.0;
    }
}

/// Linear-phase low-pass FIR by the Kaiser window method.
///
/// `passband_hz` and `stopband_hz` are the band edges at `sample_rate_hz`;
/// the ideal cut-off sits midway. The length is odd (integer group delay)
/// and the taps are normalised to unit DC gain.
pub fn kaiser_lowpass(
    sample_rate_hz: f64,
    passband_hz: f64,
    stopband_hz: f64,
    attenuation_db: f64,
) -> Vec<f64> {
    let transition_rad = 2.0 * PI * (stopband_hz - passband_hz) / sample_rate_hz;
    let order = ((attenuation_db - KAISER_LENGTH_OFFSET_DB)
        / (KAISER_LENGTH_SLOPE * transition_rad))
        .ceil()
        .max(2.0) as usize;
    let order = order + order % 2; // even order: odd length, integer delay
    let len = order + 1;
    let centre = order as f64 / 2.0;
    let cutoff = (passband_hz + stopband_hz) / 2.0 / sample_rate_hz; // cycles/sample
    let beta = kaiser_beta(attenuation_db);
    let i0_beta = bessel_i0(beta);
    let mut taps: Vec<f64> = (0..len)
        .map(|n| {
            let t = n as f64 - centre;
            let sinc = if t == 0.0 {
                2.0 * cutoff
            } else {
                (2.0 * PI * cutoff * t).sin() / (PI * t)
            };
            let r = t / centre;
            sinc * bessel_i0(beta * (1.0 - r * r).max(0.0).sqrt()) / i0_beta
        })
        .collect();
    let dc: f64 = taps.iter().sum();
    taps.iter_mut().for_each(|h| *h /= dc);
    taps
}

/// One decimating FIR stage: keeps every `factor`-th sample of the
/// filtered input and computes only those.
#[derive(Debug, Clone)]
pub struct FirDecimator {
    taps: Vec<f64>,
    factor: usize,
}

impl FirDecimator {
    /// A stage from symmetric (linear-phase) taps of odd length.
    pub fn new(taps: Vec<f64>, factor: usize) -> Self {
        debug_assert!(taps.len() % 2 == 1 && factor >= 1);
        Self { taps, factor }
    }

    /// Decimation factor.
    pub fn factor(&self) -> usize {
        self.factor
    }

    /// The taps.
    pub fn taps(&self) -> &[f64] {
        &self.taps
    }

    /// Group delay in input samples, `(len - 1) / 2`.
    pub fn half_len(&self) -> usize {
        (self.taps.len() - 1) / 2
    }

    /// Number of outputs for `n_in` inputs.
    pub fn output_len(&self, n_in: usize) -> usize {
        if n_in < self.taps.len() {
            0
        } else {
            (n_in - self.taps.len()) / self.factor + 1
        }
    }

    /// Centred filtering: `out[k] = sum_m h[m] x[k factor + m]`, the filtered
    /// value at input index `k factor + half_len` (zero group delay; only
    /// outputs whose whole support lies inside `input` are produced).
    /// `out` is cleared and refilled (no allocation once it has the capacity).
    pub fn process(&self, input: &[f64], out: &mut Vec<f64>) {
        out.clear();
        let n_out = self.output_len(input.len());
        out.extend((0..n_out).map(|k| {
            let start = k * self.factor;
            dot(&input[start..start + self.taps.len()], &self.taps)
        }));
    }
}

/// Dot product with eight independent accumulators: a plain `sum()` is one
/// serial dependency chain (floating-point addition is not reassociated by
/// the compiler); eight lanes let it vectorise and pipeline.
fn dot(x: &[f64], h: &[f64]) -> f64 {
    const LANES: usize = 8;
    let mut acc = [0.0; LANES];
    let xc = x.chunks_exact(LANES);
    let hc = h.chunks_exact(LANES);
    let tail: f64 = xc
        .remainder()
        .iter()
        .zip(hc.remainder())
        .map(|(a, b)| a * b)
        .sum();
    for (xs, hs) in xc.zip(hc) {
        for i in 0..LANES {
            acc[i] += xs[i] * hs[i];
        }
    }
    acc.iter().sum::<f64>() + tail
}

/// Sum of `f(x)` over `x` with eight independent accumulators (as [`dot`]):
/// it vectorises, where a plain `sum()` is one serial chain of additions
/// (a 25,600-sample mean took 34 us that way). The partial sums are added
/// pairwise, so the rounding error is no worse than the serial sum's.
#[inline]
pub fn sum_lanes(x: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    const LANES: usize = 8;
    let mut acc = [0.0; LANES];
    let chunks = x.chunks_exact(LANES);
    let tail: f64 = chunks.remainder().iter().map(|v| f(*v)).sum();
    for c in chunks {
        for i in 0..LANES {
            acc[i] += f(c[i]);
        }
    }
    acc.iter().sum::<f64>() + tail
}

/// Index of the first non-finite value of `x`, if any; the common all-finite
/// The upper median of `values` (element `n / 2` in sorted order; the
/// slice is reordered in place), 0 for an empty slice.
pub fn upper_median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mid = values.len() / 2;
    *values.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// case is one vectorised pass (`0 v` is 0 for a finite `v`, NaN otherwise).
pub fn first_non_finite(x: &[f64]) -> Option<usize> {
    if sum_lanes(x, |v| 0.0 * v) == 0.0 {
        None
    } else {
        x.iter().position(|v| !v.is_finite())
    }
}

/// Anti-alias decimation from a fine rate to an acquisition rate in one or
/// two Kaiser FIR stages, with zero group delay.
///
/// Stage design (the classical multistage rule, Crochiere & Rabiner,
/// *Multirate Digital Signal Processing*, 1983, ch. 5): every stage passes
/// `[0, passband_hz]` flat and attenuates by `attenuation_db` everything that
/// would alias into `[0, output Nyquist]` at the final rate, i.e. its stopband
/// starts at `stage output rate - final Nyquist`; the last stage's stopband
/// starts at the final Nyquist. A total factor `R` even and at least 4 is
/// split as `R/2` then `2` (the sharp transition runs at the low rate, where
/// it is cheap); otherwise one stage.
#[derive(Debug, Clone)]
pub struct Decimator {
    stages: Vec<FirDecimator>,
}

impl Decimator {
    /// Designs the cascade for an integer `factor` (`input_rate_hz / factor`
    /// is the output rate). `passband_hz` must lie below the output Nyquist.
    pub fn design(
        input_rate_hz: f64,
        factor: usize,
        passband_hz: f64,
        attenuation_db: f64,
    ) -> Self {
        let output_rate_hz = input_rate_hz / factor as f64;
        let nyquist_out_hz = output_rate_hz / 2.0;
        let factors: Vec<usize> = match factor {
            1 => vec![],
            r if r % 2 == 0 && r >= 4 => vec![r / 2, 2],
            r => vec![r],
        };
        let mut rate_hz = input_rate_hz;
        let last = factors.len().saturating_sub(1);
        let stages = factors
            .iter()
            .enumerate()
            .map(|(i, &r)| {
                let stage_out_hz = rate_hz / r as f64;
                let stopband_hz = if i == last {
                    nyquist_out_hz
                } else {
                    stage_out_hz - nyquist_out_hz
                };
                let taps = kaiser_lowpass(rate_hz, passband_hz, stopband_hz, attenuation_db);
                rate_hz = stage_out_hz;
                FirDecimator::new(taps, r)
            })
            .collect();
        Self { stages }
    }

    /// The stages, first (highest rate) first.
    pub fn stages(&self) -> &[FirDecimator] {
        &self.stages
    }

    /// Total decimation factor.
    pub fn factor(&self) -> usize {
        self.stages.iter().map(|s| s.factor()).product()
    }

    /// Input samples consumed before the first output (and after the last):
    /// output `k` is the filtered value at input index `margin + k factor`.
    pub fn margin_input_samples(&self) -> usize {
        let mut rate_ratio = 1;
        let mut margin = 0;
        for s in &self.stages {
            margin += s.half_len() * rate_ratio;
            rate_ratio *= s.factor();
        }
        margin
    }

    /// Number of outputs for `n_in` inputs.
    pub fn output_len(&self, n_in: usize) -> usize {
        self.stages.iter().fold(n_in, |n, s| s.output_len(n))
    }

    /// Filters and decimates `input` into `out`; `scratch` holds the
    /// intermediate stage (both reused across calls without reallocation).
    pub fn process(&self, input: &[f64], scratch: &mut Vec<f64>, out: &mut Vec<f64>) {
        match self.stages.as_slice() {
            [] => {
                out.clear();
                out.extend_from_slice(input);
            }
            [only] => only.process(input, out),
            [first, rest @ ..] => {
                first.process(input, out);
                for stage in rest {
                    std::mem::swap(scratch, out);
                    stage.process(scratch, out);
                }
            }
        }
    }
}

/// A second-order section `y = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2) x`
/// in transposed direct form II.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    /// Numerator, `[b0, b1, b2]`.
    pub b: [f64; 3],
    /// Denominator without the leading 1, `[a1, a2]`.
    pub a: [f64; 2],
}

impl Biquad {
    /// Bilinear transform of the analog section
    /// `H(s) = (n2 s^2 + n1 s + n0) / (d2 s^2 + d1 s + d0)` at `sample_rate_hz`,
    /// prewarped so that the digital response equals the analog one exactly
    /// at `prewarp_rad_per_s`: `s = K (1 - z^-1) / (1 + z^-1)`,
    /// `K = w0 / tan(w0 T / 2)`. In general `H_d(e^{jwT}) = H(j K tan(wT/2))`.
    pub fn bilinear(
        numerator: [f64; 3],
        denominator: [f64; 3],
        sample_rate_hz: f64,
        prewarp_rad_per_s: f64,
    ) -> Self {
        let k = prewarp_rad_per_s / (prewarp_rad_per_s / (2.0 * sample_rate_hz)).tan();
        let k2 = k * k;
        let [n2, n1, n0] = numerator;
        let [d2, d1, d0] = denominator;
        let a0 = d2 * k2 + d1 * k + d0;
        Self {
            b: [
                (n2 * k2 + n1 * k + n0) / a0,
                2.0 * (n0 - n2 * k2) / a0,
                (n2 * k2 - n1 * k + n0) / a0,
            ],
            a: [2.0 * (d0 - d2 * k2) / a0, (d2 * k2 - d1 * k + d0) / a0],
        }
    }

    /// Digital frequency response at `freq_hz` for `sample_rate_hz`, as (re, im).
    pub fn response(&self, freq_hz: f64, sample_rate_hz: f64) -> (f64, f64) {
        let w = 2.0 * PI * freq_hz / sample_rate_hz;
        let (s1, c1) = (-w).sin_cos();
        let (s2, c2) = (-2.0 * w).sin_cos();
        let num = (
            self.b[0] + self.b[1] * c1 + self.b[2] * c2,
            self.b[1] * s1 + self.b[2] * s2,
        );
        let den = (
            1.0 + self.a[0] * c1 + self.a[1] * c2,
            self.a[0] * s1 + self.a[1] * s2,
        );
        let d = den.0 * den.0 + den.1 * den.1;
        (
            (num.0 * den.0 + num.1 * den.1) / d,
            (num.1 * den.0 - num.0 * den.1) / d,
        )
    }

    /// DC gain `(b0 + b1 + b2) / (1 + a1 + a2)`.
    pub fn dc_gain(&self) -> f64 {
        self.b.iter().sum::<f64>() / (1.0 + self.a[0] + self.a[1])
    }

    /// Filters `x` in place. The state starts at the DC steady state for
    /// `x[0]` (as if `x[0]` had been applied forever), so a signal that
    /// starts away from zero does not ring from an artificial step.
    pub fn filter_in_place(&self, x: &mut [f64]) {
        let Some(&x0) = x.first() else { return };
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        // Transposed DF-II steady state for constant input x0 and output g x0.
        let y0 = self.dc_gain() * x0;
        let mut s2 = b2 * x0 - a2 * y0;
        let mut s1 = b1 * x0 - a1 * y0 + s2;
        for v in x.iter_mut() {
            let xn = *v;
            let yn = b0 * xn + s1;
            s1 = b1 * xn - a1 * yn + s2;
            s2 = b2 * xn - a2 * yn;
            *v = yn;
        }
    }
}

/// Band-limited interpolation onto a grid `factor` times finer, for records
/// of `n` samples: point `factor * i + p` of [`Self::upsample`]'s result is
/// the record's band-limited interpolant at position `i + p / factor`. The
/// line through the first and last samples is removed first (so that the
/// periodic extension the FFT assumes has no step at the wrap, whose
/// ringing would spread over the band) and added back after (exact on any
/// grid).
///
/// Polyphase: phase `p` is the inverse transform of the spectrum delayed by
/// `-p / factor` samples (bin `k` times `e^{2 pi i k p / (factor n)}`; the
/// Nyquist bin, the cosine at fs/2, becomes `X_N cos(pi p / factor)`),
/// which equals zero-padding the spectrum to `factor n` points and
/// inverting that, but reuses the record's own `n`-point plans (a fresh
/// process would otherwise compute the twiddles of a `factor n`-point plan,
/// 2-3 ms at 102,400 points) and needs no `factor n`-point complex buffer.
/// The phase rotations are computed once here and shared by every channel.
pub struct BandLimitedUpsampler {
    n: usize,
    factor: usize,
    fwd: std::sync::Arc<dyn realfft::RealToComplex<f64>>,
    inv: std::sync::Arc<dyn realfft::ComplexToReal<f64>>,
    /// Per phase `p >= 1`, the rotation of every bin (`n / 2 + 1` each).
    rotations: Vec<Vec<rustfft::num_complex::Complex<f64>>>,
}

impl BandLimitedUpsampler {
    /// Plans for records of `n >= 2` samples and a grid `factor >= 1` times finer.
    pub fn new(n: usize, factor: usize) -> Self {
        use rustfft::num_complex::Complex;
        let mut planner = plans::RealPlans;
        let fwd = planner.plan_fft_forward(n);
        let inv = planner.plan_fft_inverse(n);
        let bins = n / 2 + 1;
        // Phase p's rotation of bin k is w_k^p with w_k = e^{2 pi i k / (factor n)}:
        // one sin_cos per bin, the higher phases by multiplication (each
        // product within a few ulps of the direct value).
        let step_rad = std::f64::consts::TAU / (factor * n) as f64;
        let first: Vec<Complex<f64>> = (0..bins)
            .map(|k| {
                let (s, c) = (step_rad * k as f64).sin_cos();
                Complex::new(c, s)
            })
            .collect();
        let mut rotations: Vec<Vec<Complex<f64>>> = Vec::with_capacity(factor.saturating_sub(1));
        for p in 1..factor {
            let next = match rotations.last() {
                None => first.clone(),
                Some(prev) => prev.iter().zip(&first).map(|(a, b)| a * b).collect(),
            };
            debug_assert_eq!(next.len(), bins, "phase {p}");
            rotations.push(next);
        }
        Self {
            n,
            factor,
            fwd,
            inv,
            rotations,
        }
    }

    /// `x` (of the planned length) on the finer grid, `factor * n` points.
    ///
    /// # Panics
    /// When `x.len()` is not the planned length (a programming error).
    pub fn upsample(&self, x: &[f64]) -> Vec<f64> {
        use rustfft::num_complex::Complex;
        let (n, k) = (self.n, self.factor);
        assert_eq!(x.len(), n, "record length differs from the plan's");
        let (a, b) = (x[0], x[n - 1]);
        let slope = (b - a) / (n - 1) as f64;
        let mut d: Vec<f64> = x
            .iter()
            .enumerate()
            .map(|(i, v)| v - a - slope * i as f64)
            .collect();
        let mut spec = self.fwd.make_output_vec();
        self.fwd
            .process(&mut d, &mut spec)
            .expect("buffer lengths come from the plan");
        let scale = 1.0 / n as f64;
        spec.iter_mut().for_each(|c| *c *= scale);
        spec[0].im = 0.0;
        let nyquist = n.is_multiple_of(2).then(|| spec[n / 2].re);
        let mut y = vec![0.0; k * n];
        let mut phase_spec = self.inv.make_input_vec();
        let mut phase_out = self.inv.make_output_vec();
        for p in 1..k {
            for ((q, c), r) in phase_spec.iter_mut().zip(&spec).zip(&self.rotations[p - 1]) {
                *q = c * r;
            }
            phase_spec[0].im = 0.0;
            if let Some(x_n) = nyquist {
                phase_spec[n / 2] = Complex::new(
                    x_n * (std::f64::consts::PI * p as f64 / k as f64).cos(),
                    0.0,
                );
            }
            self.inv
                .process(&mut phase_spec, &mut phase_out)
                .expect("buffer lengths come from the plan");
            for (i, v) in phase_out.iter().enumerate() {
                y[k * i + p] = *v;
            }
        }
        let step = slope / k as f64;
        for (i, v) in y.iter_mut().enumerate() {
            *v += a + step * i as f64;
        }
        // Phase 0 is the record itself (the interpolant passes through
        // every sample): no transform, and exact.
        for (i, v) in x.iter().enumerate() {
            y[k * i] = *v;
        }
        y
    }
}

/// FFT plans cached for the process. rustfft's planners keep the plans (and
/// their twiddle tables, one `sin_cos` per point) they made, but only for
/// as long as the planner lives: the evidence kinds and the tracker each
/// made a planner per call, so every diagnosis recomputed the twiddles of
/// every size (11 % of the spectrum path's time in `sincos`). These
/// handles plan through one planner per process instead (behind a mutex
/// held only while planning: the threads of a parallel stage share the
/// tables rather than each computing its own); a plan depends on its size
/// only, so results are unchanged bit for bit. The cache grows with the
/// distinct sizes the process meets (a batch of recordings of one length
/// reuses them).
pub mod plans {
    use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
    use rustfft::{Fft, FftPlanner};
    use std::sync::{Arc, LazyLock, Mutex, PoisonError};

    static REAL: LazyLock<Mutex<RealFftPlanner<f64>>> =
        LazyLock::new(|| Mutex::new(RealFftPlanner::new()));
    static COMPLEX: LazyLock<Mutex<FftPlanner<f64>>> =
        LazyLock::new(|| Mutex::new(FftPlanner::new()));

    /// The planner, also after a panic in another thread while it planned
    /// (the planner's caches are only ever added to, whole).
    fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
        m.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Real-to-complex and complex-to-real plans from the process's cache.
    #[derive(Debug, Default, Clone, Copy)]
    pub struct RealPlans;

    impl RealPlans {
        /// Forward real FFT of `len` points.
        pub fn plan_fft_forward(&mut self, len: usize) -> Arc<dyn RealToComplex<f64>> {
            lock(&REAL).plan_fft_forward(len)
        }
        /// Inverse real FFT of `len` points.
        pub fn plan_fft_inverse(&mut self, len: usize) -> Arc<dyn ComplexToReal<f64>> {
            lock(&REAL).plan_fft_inverse(len)
        }
    }

    /// Complex plans from the process's cache.
    #[derive(Debug, Default, Clone, Copy)]
    pub struct ComplexPlans;

    impl ComplexPlans {
        /// Forward complex FFT of `len` points.
        pub fn plan_fft_forward(&mut self, len: usize) -> Arc<dyn Fft<f64>> {
            lock(&COMPLEX).plan_fft_forward(len)
        }
        /// Inverse complex FFT of `len` points.
        pub fn plan_fft_inverse(&mut self, len: usize) -> Arc<dyn Fft<f64>> {
            lock(&COMPLEX).plan_fft_inverse(len)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The trigonometric interpolant of a detrended record, summed directly
    /// (the DFT by definition, Nyquist term as a cosine): the reference for
    /// [`BandLimitedUpsampler`]'s polyphase transforms.
    fn direct_interpolant(x: &[f64], t: f64) -> f64 {
        let n = x.len();
        let (a, b) = (x[0], x[n - 1]);
        let slope = (b - a) / (n - 1) as f64;
        let d: Vec<f64> = (0..n).map(|i| x[i] - a - slope * i as f64).collect();
        let tau = std::f64::consts::TAU;
        let mut v = 0.0;
        for k in 0..=n / 2 {
            let (mut re, mut im) = (0.0, 0.0);
            for (i, di) in d.iter().enumerate() {
                let ph = -tau * (k * i) as f64 / n as f64;
                re += di * ph.cos();
                im += di * ph.sin();
            }
            let ph = tau * k as f64 * t / n as f64;
            let term = re * ph.cos() - im * ph.sin();
            let weight = if k == 0 || (n.is_multiple_of(2) && k == n / 2) {
                1.0
            } else {
                2.0
            };
            v += weight * term / n as f64;
        }
        v + a + slope * t
    }

    #[test]
    fn polyphase_upsampling_equals_the_direct_interpolant() {
        for (n, factor) in [(24usize, 4usize), (25, 4), (16, 3), (30, 8)] {
            let x: Vec<f64> = (0..n)
                .map(|i| (0.7 * i as f64).sin() + 0.1 * (i * i % 7) as f64 + 0.05 * i as f64)
                .collect();
            let y = BandLimitedUpsampler::new(n, factor).upsample(&x);
            assert_eq!(y.len(), factor * n);
            for (j, v) in y.iter().enumerate() {
                let want = direct_interpolant(&x, j as f64 / factor as f64);
                assert!(
                    (v - want).abs() < 1e-10,
                    "n {n} factor {factor} point {j}: {v} vs {want}"
                );
            }
            // On the record's own points it returns the record.
            for (i, xi) in x.iter().enumerate() {
                assert!((y[factor * i] - xi).abs() < 1e-10);
            }
        }
    }
}
