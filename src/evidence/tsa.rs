//! TSA difference-signal evidence per shaft, with a null from averages at
//! incommensurate periods of the same recording; and the shaft order
//! spectra that this kind and [`super::demod`] share.
//!
//! # Order spectra and their surrogates
//! For shaft `s` (rate `f_s`, `S = fs / f_s` samples per revolution) the
//! first `R = floor((N - 4) / S)` complete revolutions of every axis are
//! resampled onto `M` points per revolution (the smallest 5-smooth even
//! number `>= S`, so nothing is decimated) by six-point Lagrange
//! interpolation on a band-limited finer grid (below). The
//! regular part of the time-synchronous average (the mean, shaft orders
//! `1..=3`, the mesh harmonics of the gears on the shaft and their
//! first-order sidebands, and every other known line at a whole order) is
//! subtracted from every revolution; the result is tapered (Tukey,
//! [`TUKEY_FRACTION`]) and transformed (length `R M`). Bin `k R + j` is the
//! shaft order `k + j / R`:
//! - `j = 0`: the bins of the time-synchronous average (McFadden 1987: the
//!   average is the comb of the whole-order bins), which hold the
//!   synchronous fault;
//! - `j = 1..R-1`: the same orders of the average of the record
//!   demodulated by `j / R` orders, i.e. synchronous averages at periods
//!   incommensurate with the shaft's. They hold the same noise and the same
//!   non-synchronous events (a knock in revolution `r` adds the same
//!   magnitude, rotated by `e^{-2 pi i j r / R}`, to every offset) but no
//!   synchronous component, which sums to zero over the revolutions.
//!
//! So the `R` offsets give one observed and `R - 1` surrogate spectra.
//!
//! # Resampling
//! The resampling must not itself make synchronous content. Cubic
//! convolution read at positions `1 + i S / M` of the record is a
//! periodically time-varying filter: its error on a line of order `c`
//! (Keys' kernel response at the image frequency) repeats with the
//! fractional part of the position, i.e. it is a line at order
//! `c + m (M - S)`, `m = +-1, +-2, ...`. When `S` is within about `1 / R`
//! of a whole number, these images sit at whole orders: every revolution
//! is sampled at the same fractional positions, the interpolation error is
//! periodic with the shaft, and it is averaged into the synchronous
//! bins (`j = 0`) and absent from the surrogates. Read on the record's own
//! grid, a mesh harmonic at 200 Hz (0.4 cycles per sample) has its image
//! at -8 dB: on healthy recordings of the independent generator this gave
//! the demodulation's p = 1.6e-7 with pink noise (orders `hZ + 2` of the
//! input shaft, `S` = 836.999, `M - S` = 27.001; pink noise lowers the
//! floor at 150-250 Hz, where the images are strongest) and p down to 1e-14
//! with mains (the mains lines' images). So every channel is first
//! interpolated band-limited onto a grid [`UPSAMPLE_FACTOR`] times finer
//! (FFT zero-padding, exact for the record's periodic extension; its end
//! points joined by removing a line), where the six-point Lagrange
//! kernel's images are at most -76.5 dB ([`UPSAMPLE_FACTOR`]).
//! Orders near strong lines that are not synchronous with the shaft (other
//! shafts' sidebands, mains, discounted tones) are left out of every offset
//! alike ([`OrderSpectra::free`]; every mains harmonic present is, even
//! at a whole order, where the discounting leaves it), as are the second
//! orders of the shaft's own mesh harmonics
//! ([`ECCENTRICITY_SIDEBAND_ORDERS`]), orders below
//! [`DEFAULT_SHAFT_HARMONICS`]` + 1` times the fastest shaft rate (unbalance
//! and misalignment of every shaft live there) and near the record's
//! Nyquist order.
//!
//! # The TSA statistic and its null
//! Of FM4, NA4 and M6A only FM4 enters, as the kurtosis of the *analytic*
//! difference signal `z_j(theta) = sum_{k free} X[kR + j] e^{2 pi i k theta}`
//! (one per offset), with the axes combined as
//! `P(theta) = sum_a |z_a|^2 / mean |z_a|^2` and
//! `kappa = mean P^2 / (mean P)^2` (2 for one axis of Gaussian noise).
//! Why only FM4: NA4 of one record is the kurtosis of the residual, which
//! keeps the first-order sidebands (eccentricity, not a fault); M6A and M8A
//! are the higher moments of the same difference signal, strongly
//! dependent on FM4 and more variable under knocks; one item per shaft
//! keeps the combiner's Bonferroni factor small. Why analytic: a surrogate
//! offset rotates a knock's phase, which changes the real waveform's
//! kurtosis but not its envelope's, so on the envelope the observed and the
//! surrogate averages are exchangeable under the null.
//!
//! The null is fitted to the surrogates: `ln kappa_j`, `j = 1..R-1`, mean
//! `m` and standard deviation `s`; under the null and normal `ln kappa`,
//! `t = (ln kappa_0 - m) / (s sqrt(1 + 1/n))` is Student-t with `n - 1`
//! degrees of freedom (the prediction interval of one more draw), which is
//! honest with the few surrogates a 12-revolution recording gives (a normal
//! tail would be 50 times too small at 1e-4 with 8 draws). The p-value is
//! stored as the statistic `-ln p` with the exact null `Exp(1)`
//! ([`Null::Gamma`] of shape 1): [`Null`] has no Student-t yet; the FM4 value and
//! the fit are in the backing.

use super::discount::{MAINS_HZ, MAINS_TOLERANCE_REL};
use super::{Backing, Evidence, EvidenceInput, EvidenceKind, Null};
use crate::indicators::DEFAULT_SHAFT_HARMONICS;
use rustfft::num_complex::Complex;
use statrs::distribution::{ContinuousCDF, Normal, StudentsT};

/// Fewest complete revolutions for which a shaft gets evidence: the
/// surrogate offsets are `R - 1`, and the demodulation's Hotelling statistic
/// over three axes needs at least three of them.
pub const MIN_REVOLUTIONS: usize = 4;

/// Factor by which every channel is first interpolated band-limited (FFT
/// zero-padding) before the six-point Lagrange interpolation that resamples
/// it to each shaft's angle (module docs, "Resampling"). An interpolation
/// kernel reading a line at `nu` cycles per sample of its grid images it to
/// `m -+ nu` (`m = 1, 2, ...`) with relative amplitude `|H(m -+ nu) / H(nu)|`.
/// Keys' cubic kernel read on the record's own grid gives -8 dB at
/// `nu = 0.4` (200 Hz at 512 Hz); at the anti-alias edge 0.45 of the record's
/// Nyquist, the worst image is -67 dB for Keys' kernel on an 8x grid, -47 dB
/// for it on a 4x grid and -76.5 dB for the six-point Lagrange kernel on a
/// 4x grid (`scripts/interpolation_images.py`). When the shaft's period is
/// within a bin of a whole number of grid points, the image is synchronous
/// and lands in the average, not in the surrogates: at -76 dB it stays under
/// the noise of any line less than 76 dB over the per-bin noise. The 4x grid
/// with six taps costs one inverse FFT of `4 N` points per axis (shared by
/// every shaft), half the 8x grid's, and rejects images 9 dB better.
pub const UPSAMPLE_FACTOR: usize = 4;

/// Fraction of the resampled record tapered (half at each end) by the Tukey
/// window before the order transform. The taper makes the leakage of a
/// strong line that is not synchronous with the shaft fall as `1/d^3`
/// beyond about `2 / TUKEY_FRACTION` = 10 bins (a rectangular window's
/// falls as `1/d`, so a mesh line of another shaft 50 dB over the noise
/// would light hundreds of bins); the price is that a synchronous bin leaks
/// about `(TUKEY_FRACTION / 2) / (1 - TUKEY_FRACTION / 2)` = 0.11 (-19 dB) of
/// its amplitude into the neighbouring offsets, which only widens the null.
pub const TUKEY_FRACTION: f64 = 0.2;

/// Half-width, in shaft orders, of the orders left out around a strong line
/// that is not synchronous with the shaft: with the taper its leakage two
/// orders (`2 R` >= 18 bins) away is below -50 dB.
pub const LINE_GUARD_ORDERS: f64 = 2.0;

/// A line is taken to be present (and its orders left out) when its bin's
/// power is this many times the local mean noise power on some axis: an
/// exponential noise bin exceeds it with probability `e^-20 = 2e-9`.
pub const LINE_PRESENT_FACTOR: f64 = 20.0;

/// Tolerance, in bins of the order transform, within which a known line
/// counts as at a whole shaft order (synchronous with the shaft).
pub const WHOLE_ORDER_TOLERANCE_BINS: f64 = 0.05;

/// Orders left out below the record's Nyquist order (the resampling's
/// interpolation images and the anti-alias roll-off live there).
pub const NYQUIST_GUARD_ORDERS: f64 = 2.0;

/// Sideband orders around the shaft's own mesh harmonics that are never
/// read (the first is subtracted with the regular part, the others left
/// out): eccentricity of index `beta` (rad of the mesh fundamental) phase
/// modulates harmonic `h` by `h beta`, whose second-order sidebands are
/// `(h beta)^2 / 8` of the carrier, -30 dB at the tenth harmonic for
/// 0.05 rad; healthy, synchronous and read as a modulation otherwise (on
/// the independent generator's healthy recordings with every confounder,
/// demodulation p = 1.2e-4 from orders `c - 2` of strong carriers). The
/// comb starts at order 3 for the same reason (docs/decision-rule.md).
pub const ECCENTRICITY_SIDEBAND_ORDERS: usize = 2;

/// Largest `-ln p` stored (p = 1e-304, above the smallest normal f64).
pub(crate) const MAX_NEG_LN_P: f64 = 700.0;

/// Options of [`tsa_evidence`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TsaEvidenceOptions {
    /// Order-spectrum options shared with the demodulation.
    pub orders: OrderOptions,
}

/// Options of the shaft order spectra.
#[derive(Debug, Clone, PartialEq)]
pub struct OrderOptions {
    /// See [`TUKEY_FRACTION`] (default).
    pub tukey_fraction: f64,
    /// See [`LINE_GUARD_ORDERS`] (default).
    pub line_guard_orders: f64,
    /// See [`LINE_PRESENT_FACTOR`] (default).
    pub line_present_factor: f64,
}

impl Default for OrderOptions {
    fn default() -> Self {
        Self {
            tukey_fraction: TUKEY_FRACTION,
            line_guard_orders: LINE_GUARD_ORDERS,
            line_present_factor: LINE_PRESENT_FACTOR,
        }
    }
}

/// One shaft's order spectra on every axis (module docs).
#[derive(Debug, Clone)]
pub struct OrderSpectra {
    /// Shaft name.
    pub shaft: String,
    /// Shaft rate, Hz.
    pub shaft_freq_hz: f64,
    /// Complete revolutions resampled (`R`).
    pub revolutions: usize,
    /// Points per revolution (`M`).
    pub points_per_revolution: usize,
    /// The record's Nyquist order `fs / (2 f_s)`.
    pub nyquist_order: f64,
    /// Per whole order `k = 0..M/2`: true when order `k` (all its offsets)
    /// is free of known lines and may be read.
    pub free: Vec<bool>,
    /// Per whole order: true when it is a regular order (subtracted).
    pub regular: Vec<bool>,
    /// Per axis, the `R M / 2 + 1` bins of the tapered order transform.
    pub bins: Vec<Vec<Complex<f64>>>,
    /// Per axis, the time-synchronous average's Fourier coefficient at each
    /// whole order `0..=M/2` before the regular part was removed (units of
    /// the record, zero-to-peak amplitude is `2 |c|`).
    pub tsa_coefficients: Vec<Vec<Complex<f64>>>,
}

impl OrderSpectra {
    /// Bin of order `k` at offset `j` on axis `a`.
    #[inline]
    pub fn bin(&self, axis: usize, order: usize, offset: usize) -> Complex<f64> {
        self.bins[axis][order * self.revolutions + offset]
    }

    /// Highest whole order with all its offsets in the transform.
    pub fn max_order(&self) -> usize {
        self.points_per_revolution / 2 - 1
    }
}

/// Smallest even 5-smooth number `>= n` (FFT-friendly length).
fn smooth_at_least(n: usize) -> usize {
    let mut m = n.max(4);
    loop {
        if m.is_multiple_of(2) {
            let mut r = m;
            for p in [2, 3, 5] {
                while r.is_multiple_of(p) {
                    r /= p;
                }
            }
            if r == 1 {
                return m;
            }
        }
        m += 1;
    }
}

/// Value at fractional position `t` (`2 <= t <= n - 4`) by six-point
/// Lagrange interpolation (the degree-5 polynomial through samples
/// `floor(t) - 2 ..= floor(t) + 3`: exact for quintics). Hand-written: six
/// taps with constant denominators, no crate does this on a slice. Read on
/// the grid [`UPSAMPLE_FACTOR`] times finer than the record's: the nulls
/// *do* depend on its accuracy (module docs, "Resampling").
#[inline(always)]
fn lagrange6_at(x: &[f64], t: f64) -> f64 {
    let i = t as usize;
    let u = t - i as f64;
    // d[k] = u - node, nodes -2..=3; w_m = prod_{k != m} d_k / prod_{k != m} (m - k).
    let d = [u + 2.0, u + 1.0, u, u - 1.0, u - 2.0, u - 3.0];
    let mut left = [1.0; 6];
    for k in 1..6 {
        left[k] = left[k - 1] * d[k - 1];
    }
    let mut right = [1.0; 6];
    for k in (0..5).rev() {
        right[k] = right[k + 1] * d[k + 1];
    }
    const INV_DENOM: [f64; 6] = [
        -1.0 / 120.0,
        1.0 / 24.0,
        -1.0 / 12.0,
        1.0 / 12.0,
        -1.0 / 24.0,
        1.0 / 120.0,
    ];
    let taps = &x[i - 2..i + 4];
    let mut v = 0.0;
    for m in 0..6 {
        v += left[m] * right[m] * INV_DENOM[m] * taps[m];
    }
    v
}

/// Known lines in Hz for the evidence of every shaft: shaft harmonics
/// `1..=3`, mesh harmonics below Nyquist with their first-order sidebands
/// at both shafts of the stage, and the discounted lines.
pub(crate) fn known_lines_hz(input: &EvidenceInput) -> Vec<f64> {
    let nyq = 0.5 * input.sample_rate_hz;
    let k = input.kinematics;
    let mut out = Vec::new();
    for s in &k.shafts {
        for h in 1..=DEFAULT_SHAFT_HARMONICS {
            out.push(h as f64 * s.freq_hz);
        }
    }
    for m in &k.meshes {
        let fa = k.shaft_freq_hz(&m.driving_shaft).unwrap_or(0.0);
        let fb = k.shaft_freq_hz(&m.driven_shaft).unwrap_or(0.0);
        let mut h = 1.0;
        while h * m.freq_hz < nyq {
            let c = h * m.freq_hz;
            out.extend_from_slice(&[c, c - fa, c + fa, c - fb, c + fb]);
            h += 1.0;
        }
    }
    out.extend(input.discounted_hz.iter().copied());
    // A smeared band, as lines one bin apart.
    let df = input.spectrum.freq_step_hz;
    if df > 0.0 {
        for &(lo, hi) in input.discounted_bands_hz {
            let mut f = lo;
            while f <= hi {
                out.push(f);
                f += df;
            }
        }
    }
    out.retain(|f| f.is_finite() && *f > 0.0 && *f < nyq);
    out
}

/// Order spectra of `shaft` (module docs); `None` when the shaft is
/// unknown, the record holds fewer than [`MIN_REVOLUTIONS`], or a channel
/// is not finite.
pub fn order_spectra(
    input: &EvidenceInput,
    shaft: &str,
    opts: &OrderOptions,
) -> Option<OrderSpectra> {
    order_spectra_from(input, &Upsampled::new(input)?, shaft, opts)
}

/// The recording's channels interpolated band-limited onto a grid
/// [`UPSAMPLE_FACTOR`] times finer (shared by every shaft's order spectra;
/// module docs, "Resampling").
#[derive(Debug, Clone)]
pub struct Upsampled {
    /// Samples of the original record used (the shortest channel's).
    pub samples: usize,
    /// Per axis, `UPSAMPLE_FACTOR * samples` points: point `i` is the
    /// band-limited value at original position `i / UPSAMPLE_FACTOR`.
    pub channels: Vec<Vec<f64>>,
}

impl Upsampled {
    /// Upsamples every channel of `input`; `None` when a channel is not
    /// finite or the record is shorter than 8 samples.
    pub fn new(input: &EvidenceInput) -> Option<Self> {
        let n = input.channels.iter().map(|c| c.len()).min()?;
        if n < 8
            || input
                .channels
                .iter()
                .any(|c| c.iter().any(|v| !v.is_finite()))
        {
            return None;
        }
        use rayon::prelude::*;
        let upsampler = crate::dsp::BandLimitedUpsampler::new(n, UPSAMPLE_FACTOR);
        let channels = input
            .channels
            .par_iter()
            .map(|c| upsampler.upsample(&c[..n]))
            .collect();
        Some(Self {
            samples: n,
            channels,
        })
    }
}

/// [`order_spectra`] from channels already upsampled ([`Upsampled::new`]
/// of the same `input`).
pub fn order_spectra_from(
    input: &EvidenceInput,
    up: &Upsampled,
    shaft: &str,
    opts: &OrderOptions,
) -> Option<OrderSpectra> {
    let fs = input.sample_rate_hz;
    let fr = input.kinematics.shaft_freq_hz(shaft)?;
    if !(fs.is_finite() && fs > 0.0 && fr.is_finite() && fr > 0.0 && fr < 0.5 * fs) {
        return None;
    }
    let n = up.samples;
    if up.channels.is_empty() {
        return None;
    }
    let s = fs / fr;
    if n < 8 {
        return None;
    }
    let r = ((n - 4) as f64 / s).floor() as usize;
    if r < MIN_REVOLUTIONS {
        return None;
    }
    let m = smooth_at_least(s.ceil() as usize);
    let len = r * m;
    let step = s / m as f64;
    let nyquist_order = (0.5 * s).min(input.faithful_band_hz / fr);
    let max_order = m / 2;

    // Classify whole orders: regular (synchronous known lines, subtracted)
    // and free.
    let lines = known_lines_hz(input);
    let mut regular = vec![false; max_order + 1];
    regular[0] = true;
    let low = (DEFAULT_SHAFT_HARMONICS as usize).min(max_order);
    regular[1..=low].iter_mut().for_each(|r| *r = true);
    let gear_teeth: Vec<u32> = input
        .gearbox
        .gears
        .iter()
        .filter(|g| g.shaft == shaft)
        .map(|g| g.teeth)
        .collect();
    for &z in &gear_teeth {
        let z = z as usize;
        let mut c = z;
        while c < max_order && (c as f64) < nyquist_order {
            for k in [c - 1, c, c + 1] {
                regular[k] = true;
            }
            c += z;
        }
    }
    let mut off_bin = Vec::new();
    for &f in &lines {
        let x = f / fr;
        let nearest = x.round();
        if ((x - nearest) * r as f64).abs() <= WHOLE_ORDER_TOLERANCE_BINS {
            if (nearest as usize) <= max_order {
                regular[nearest as usize] = true;
            }
        } else {
            off_bin.push(x);
        }
    }
    let fastest_hz = input
        .kinematics
        .shafts
        .iter()
        .map(|s| s.freq_hz)
        .fold(0.0, f64::max);
    let low_order = ((DEFAULT_SHAFT_HARMONICS + 1) as f64 * fastest_hz / fr).ceil() as usize;
    let high_order = ((nyquist_order - NYQUIST_GUARD_ORDERS).floor().max(0.0) as usize)
        .min(max_order.saturating_sub(1));
    let mut free: Vec<bool> = (0..=max_order)
        .map(|k| k >= low_order && k <= high_order && !regular[k])
        .collect();
    // Second orders of the shaft's own mesh harmonics: eccentricity's.
    for &z in &gear_teeth {
        let z = z as usize;
        let mut c = z;
        while c + ECCENTRICITY_SIDEBAND_ORDERS <= max_order {
            for d in 2..=ECCENTRICITY_SIDEBAND_ORDERS {
                free[c - d] = false;
                free[c + d] = false;
            }
            c += z;
        }
    }

    // Resample, remove the regular part of the average, taper, transform.
    let mut real_planner = crate::dsp::plans::RealPlans;
    let fwd_m = real_planner.plan_fft_forward(m);
    let inv_m = real_planner.plan_fft_inverse(m);
    let fwd = real_planner.plan_fft_forward(len);
    let taper = tukey(len, opts.tukey_fraction);
    let mut bins = Vec::with_capacity(input.channels.len());
    let mut tsa_coefficients = Vec::with_capacity(input.channels.len());
    let mut resampled = vec![0.0; len];
    let mut avg = vec![0.0; m];
    let mut avg_spec = fwd_m.make_output_vec();
    let kf = UPSAMPLE_FACTOR as f64;
    for x in &up.channels {
        for (i, v) in resampled.iter_mut().enumerate() {
            *v = lagrange6_at(x, kf * (1.0 + i as f64 * step));
        }
        avg.iter_mut().for_each(|v| *v = 0.0);
        for rev in resampled.chunks_exact(m) {
            for (a, v) in avg.iter_mut().zip(rev) {
                *a += v;
            }
        }
        let inv_rm = 1.0 / (r * m) as f64;
        fwd_m
            .process(&mut avg, &mut avg_spec)
            .expect("buffer lengths come from the plan");
        tsa_coefficients.push(avg_spec.iter().map(|c| c * inv_rm).collect::<Vec<_>>());
        for (k, c) in avg_spec.iter_mut().enumerate() {
            if regular[k] {
                *c *= inv_rm;
            } else {
                *c = Complex::default();
            }
        }
        avg_spec[0].im = 0.0;
        avg_spec[max_order].im = 0.0;
        inv_m
            .process(&mut avg_spec, &mut avg)
            .expect("buffer lengths come from the plan");
        for (rev, w) in resampled.chunks_exact_mut(m).zip(taper.chunks_exact(m)) {
            for ((v, a), w) in rev.iter_mut().zip(&avg).zip(w) {
                *v = (*v - a) * w;
            }
        }
        let mut out = fwd.make_output_vec();
        fwd.process(&mut resampled, &mut out)
            .expect("buffer lengths come from the plan");
        bins.push(out);
    }

    // Mains harmonics wherever they are: the discounting leaves a mains
    // line within a few bins of a shaft harmonic to the evidence, and one
    // within a bin of a whole order of this shaft is synchronous for the
    // record (module docs). Each harmonic's peak within the grid's
    // tolerance joins the off-bin lines and is left out when present.
    let rf = r as f64;
    let nyquist_hz = 0.5 * fs;
    let bin_count = bins.first().map_or(0, Vec::len);
    for base in MAINS_HZ {
        let mut k = 1.0;
        while k * base * (1.0 - MAINS_TOLERANCE_REL) < nyquist_hz && bin_count > 0 {
            let bin_of = |f_hz: f64| f_hz / fr * rf;
            let lo = bin_of(k * base * (1.0 - MAINS_TOLERANCE_REL))
                .floor()
                .max(0.0) as usize;
            let hi =
                (bin_of(k * base * (1.0 + MAINS_TOLERANCE_REL)).ceil() as usize).min(bin_count - 1);
            let power = |b: usize| bins.iter().map(|axis| axis[b].norm_sqr()).sum::<f64>();
            if let Some(b) = (lo..=hi).max_by(|&a, &b| power(a).total_cmp(&power(b))) {
                off_bin.push(b as f64 / rf);
            }
            k += 1.0;
        }
    }

    // Leave out the orders near strong off-bin lines.
    for &x in &off_bin {
        let b = (x * rf).round() as isize;
        let present = bins.iter().any(|axis| {
            let floor = local_noise_power(axis, b, r);
            floor > 0.0
                && b >= 0
                && (b as usize) < axis.len()
                && axis[b as usize].norm_sqr() > opts.line_present_factor * floor
        });
        if present {
            let lo = (x - opts.line_guard_orders).floor().max(0.0) as usize;
            let hi = ((x + opts.line_guard_orders).floor() as usize).min(max_order);
            for f in &mut free[lo..=hi] {
                *f = false;
            }
        }
    }
    Some(OrderSpectra {
        shaft: shaft.to_string(),
        shaft_freq_hz: fr,
        revolutions: r,
        points_per_revolution: m,
        nyquist_order,
        free,
        regular,
        bins,
        tsa_coefficients,
    })
}

/// Mean noise power near bin `b`: the median power of the bins `2R..4R`
/// away on both sides over `ln 2` (the median of an exponential).
fn local_noise_power(axis: &[Complex<f64>], b: isize, r: usize) -> f64 {
    let r = r as isize;
    let mut p: Vec<f64> = (2 * r..=4 * r)
        .flat_map(|d| [b - d, b + d])
        .filter(|&i| i >= 0 && (i as usize) < axis.len())
        .map(|i| axis[i as usize].norm_sqr())
        .collect();
    if p.is_empty() {
        return 0.0;
    }
    let mid = p.len() / 2;
    let (_, med, _) = p.select_nth_unstable_by(mid, f64::total_cmp);
    *med / std::f64::consts::LN_2
}

/// Tukey window of `len` points tapering `fraction` of them (half at each end).
fn tukey(len: usize, fraction: f64) -> Vec<f64> {
    let taper = ((fraction.clamp(0.0, 1.0) * len as f64) / 2.0).floor() as usize;
    (0..len)
        .map(|i| {
            let d = i.min(len - 1 - i);
            if d < taper {
                0.5 * (1.0 - (std::f64::consts::PI * (d as f64 + 0.5) / taper as f64).cos())
            } else {
                1.0
            }
        })
        .collect()
}

/// `-ln p` clamped to `[0, MAX_NEG_LN_P]`.
pub(crate) fn neg_ln(p: f64) -> f64 {
    if p.is_nan() {
        return 0.0;
    }
    (-p.max(f64::MIN_POSITIVE).ln()).clamp(0.0, MAX_NEG_LN_P)
}

/// The normal-equivalent excess of a p-value, `Phi^-1(1 - p)` (0 for p >= 0.5).
pub(crate) fn z_of_p(p: f64) -> f64 {
    let n = Normal::new(0.0, 1.0).expect("unit normal");
    if p >= 0.5 {
        0.0
    } else {
        -n.inverse_cdf(p.max(1e-300))
    }
}

/// An item whose p-value is carried as `-ln p` against `Exp(1)`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn item_from_p(
    kind: EvidenceKind,
    shaft: &str,
    stage_index: Option<usize>,
    gear: Option<u32>,
    name: &str,
    p: f64,
    backing: Vec<Backing>,
) -> Evidence {
    Evidence::new(
        kind,
        shaft,
        stage_index,
        gear,
        name,
        neg_ln(p),
        Null::Gamma {
            shape: 1.0,
            scale: 1.0,
        },
        z_of_p(p),
        backing,
    )
}

/// The gear on `shaft` and its stage, when the shaft carries exactly one
/// gear (then every evidence of that shaft names it).
pub(crate) fn single_gear(input: &EvidenceInput, shaft: &str) -> (Option<usize>, Option<u32>) {
    let gears: Vec<u32> = input
        .gearbox
        .gears
        .iter()
        .filter(|g| g.shaft == shaft)
        .map(|g| g.number)
        .collect();
    if gears.len() != 1 {
        return (None, None);
    }
    let stage = input
        .kinematics
        .meshes
        .iter()
        .find(|m| m.driving_gear == gears[0] || m.driven_gear == gears[0])
        .map(|m| m.stage_index);
    (stage, Some(gears[0]))
}

/// TSA difference-signal evidence, one item per shaft with at least
/// [`MIN_REVOLUTIONS`] (module docs for the statistic and its null).
pub fn tsa_evidence(input: &EvidenceInput, opts: &TsaEvidenceOptions) -> Vec<Evidence> {
    let mut out = Vec::new();
    let mut planner = crate::dsp::plans::ComplexPlans;
    let Some(up) = Upsampled::new(input) else {
        return out;
    };
    for s in &input.kinematics.shafts {
        let Some(spec) = order_spectra_from(input, &up, &s.shaft, &opts.orders) else {
            continue;
        };
        if let Some(e) = tsa_item(input, &spec, &mut planner) {
            out.push(e);
        }
    }
    out
}

/// The TSA item of one shaft from its order spectra.
pub fn tsa_item(
    input: &EvidenceInput,
    spec: &OrderSpectra,
    planner: &mut crate::dsp::plans::ComplexPlans,
) -> Option<Evidence> {
    let m = spec.points_per_revolution;
    let r = spec.revolutions;
    let free: Vec<usize> = (1..=spec.max_order()).filter(|&k| spec.free[k]).collect();
    if free.len() < 8 {
        return None;
    }
    let ifft = planner.plan_fft_inverse(m);
    let mut scratch = vec![Complex::default(); ifft.get_inplace_scratch_len()];
    let mut buf = vec![Complex::default(); m];
    let mut power = vec![0.0; m];
    let mut kappa = Vec::with_capacity(r);
    for j in 0..r {
        power.iter_mut().for_each(|v| *v = 0.0);
        for a in 0..spec.bins.len() {
            buf.iter_mut().for_each(|v| *v = Complex::default());
            for &k in &free {
                buf[k] = spec.bin(a, k, j);
            }
            ifft.process_with_scratch(&mut buf, &mut scratch);
            let total: f64 = buf.iter().map(|c| c.norm_sqr()).sum();
            if total <= 0.0 {
                continue;
            }
            let inv = m as f64 / total;
            for (p, c) in power.iter_mut().zip(&buf) {
                *p += c.norm_sqr() * inv;
            }
        }
        let s1: f64 = power.iter().sum();
        let s2: f64 = power.iter().map(|p| p * p).sum();
        if s1 <= 0.0 {
            return None;
        }
        kappa.push(m as f64 * s2 / (s1 * s1));
    }
    let observed = kappa[0];
    let logs: Vec<f64> = kappa[1..].iter().map(|k| k.ln()).collect();
    let n = logs.len() as f64;
    let mean = logs.iter().sum::<f64>() / n;
    let sd = (logs.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let t = if sd > 0.0 {
        (observed.ln() - mean) / (sd * (1.0 + 1.0 / n).sqrt())
    } else {
        0.0
    };
    let dist = StudentsT::new(0.0, 1.0, n - 1.0).ok()?;
    let p = dist.sf(t).clamp(0.0, 1.0);
    let (stage, gear) = single_gear(input, &spec.shaft);
    let mut e = item_from_p(
        EvidenceKind::TsaDifference,
        &spec.shaft,
        stage,
        gear,
        "-ln p of FM4 (analytic difference signal) against incommensurate averages",
        p,
        vec![
            Backing::Value {
                name: "FM4 of the analytic difference signal (Gaussian: 2 per axis-combined power, dimensionless)".into(),
                value: observed,
            },
            Backing::Value {
                name: "surrogate mean of ln FM4".into(),
                value: mean,
            },
            Backing::Value {
                name: "surrogate sd of ln FM4".into(),
                value: sd,
            },
            Backing::Value {
                name: "surrogate averages (count)".into(),
                value: n,
            },
            Backing::Value {
                name: "revolutions averaged".into(),
                value: r as f64,
            },
            Backing::Value {
                name: "Student t".into(),
                value: t,
            },
        ],
    );
    e.excess_sd = if sd > 0.0 {
        (observed.ln() - mean) / sd
    } else {
        0.0
    };
    Some(e)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smooth_lengths() {
        assert_eq!(smooth_at_least(2106), 2160);
        assert_eq!(smooth_at_least(878), 900);
        assert_eq!(smooth_at_least(7), 8);
    }

    #[test]
    fn lagrange_interpolation_is_exact_for_quintics() {
        let p = |t: f64| t.powi(5) - 4.0 * t.powi(3) + 2.0 * t - 7.0;
        let x: Vec<f64> = (0..12).map(|i| p(i as f64)).collect();
        for t in [2.0, 2.25, 3.5, 6.9, 7.999] {
            let want = p(t);
            let got = lagrange6_at(&x, t);
            assert!(
                (got - want).abs() < 1e-9 * want.abs().max(1.0),
                "t {t}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn upsampled_tone_is_band_limited_and_its_lagrange_reading_has_no_image() {
        // A tone at 0.4 cycles per sample (200 Hz at 512 Hz), off the FFT
        // grid, on a drift: the fine grid matches it away from the ends,
        // and the six-point reading between fine points is within the
        // kernel's error there (-76.5 dB at 0.45 / 4, so 1.5e-4 of the
        // amplitude; the direct cubic reading's is -8 dB).
        let n = 4096;
        let f = 0.4 + 0.37 / n as f64;
        let truth = |t: f64| (std::f64::consts::TAU * f * t + 0.3).cos() + 1e-3 * t;
        let x: Vec<f64> = (0..n).map(|i| truth(i as f64)).collect();
        let y = crate::dsp::BandLimitedUpsampler::new(n, UPSAMPLE_FACTOR).upsample(&x);
        let k = UPSAMPLE_FACTOR as f64;
        let cubic_direct_at = |t: f64| {
            let i = t as usize;
            let u = t - i as f64;
            let (u2, u3) = (u * u, u * u * u);
            0.5 * (-u3 + 2.0 * u2 - u) * x[i - 1]
                + 0.5 * (3.0 * u3 - 5.0 * u2 + 2.0) * x[i]
                + 0.5 * (-3.0 * u3 + 4.0 * u2 + u) * x[i + 1]
                + 0.5 * (u3 - u2) * x[i + 2]
        };
        let (mut fine, mut lagrange_fine, mut cubic_direct) = (0.0f64, 0.0f64, 0.0f64);
        for i in n / 4..3 * n / 4 {
            for frac in [0.037, 0.37, 0.61, 0.93] {
                let t = i as f64 + frac;
                fine = fine.max((y[i * UPSAMPLE_FACTOR] - truth(i as f64)).abs());
                lagrange_fine = lagrange_fine.max((lagrange6_at(&y, k * t) - truth(t)).abs());
                cubic_direct = cubic_direct.max((cubic_direct_at(t) - truth(t)).abs());
            }
        }
        assert!(fine < 1e-3, "fine grid error {fine}");
        assert!(
            lagrange_fine < 1e-3,
            "Lagrange on the fine grid {lagrange_fine}"
        );
        assert!(cubic_direct > 0.1, "direct cubic error {cubic_direct}");
    }

    #[test]
    fn tukey_ends_and_middle() {
        let w = tukey(100, 0.2);
        assert!(w[0] < 0.05 && w[99] < 0.05);
        assert_eq!(w[50], 1.0);
        assert!((w[10] - 1.0).abs() < 1e-12);
    }
}
