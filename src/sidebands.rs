//! Mesh lines, sideband families and their statistics.
//!
//! # Statistics of a line
//! For Gaussian noise every bin `X_k` of a windowed DFT is complex Gaussian,
//! so the bin power `|X_k|^2` (and the squared amplitude `A_k^2`) is
//! exponentially distributed (chi-square with 2 degrees of freedom) and the
//! amplitude Rayleigh. The local mean noise power `E_k` is estimated robustly
//! as `median(A^2) / ln 2` (the median of an exponential variable is
//! `ln 2` times its mean) over a window of bins around `k` that excludes
//! every known line (mesh harmonics and all sideband positions, +-
//! [`SidebandOptions::exclusion_bins`]). A bin's normalised power
//! `z_k = A_k^2 / E_k` is then `Exp(1)` under noise only.
//!
//! # Combining axes
//! The axes of a triaxial recording are combined incoherently: noise-normalised
//! powers add, `z = sum_i A_i^2 / E_i`, which under noise only (independent
//! sensor noise on each axis) is `Gamma(n_axes, 1)`: the p-value of a bin is
//! `Q(n_axes, z) = exp(-z) sum_{j < n_axes} z^j / j!`, widened for the
//! uncertainty of the estimated floor ([`compound_upper_tail`]). This is the energy
//! detector for a line of unknown direction; it needs no phase alignment
//! between axes and gains from every axis that sees the line. Amplitudes
//! reported for the combination are root-sum-squares over axes,
//! `sqrt(sum_i A_i^2)`, in the recording's units.
//!
//! A line is looked for in `2 s + 1` bins around its expected position
//! (`s` = [`SidebandOptions::search_bins`]); the largest `z` is kept and its
//! p-value Sidak-corrected, `1 - (1 - Q)^(2 s + 1)`, which is conservative
//! because neighbouring Hann bins are positively correlated.

use crate::spectrum::{interpolate_peak, SpectrumKind, Window};
use serde::Serialize;
use std::f64::consts::{LN_2, PI};

/// Options for line and sideband detection; the defaults are documented per field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SidebandOptions {
    /// Highest sideband order K looked for on each side (default 6, the
    /// six pairs of the sideband energy ratio); fewer when a neighbouring
    /// mesh line is closer than K spacings.
    pub max_order: usize,
    /// Bins searched on each side of an expected sideband position (default
    /// 1: covers the half-bin grid offset and the interpolation error of the
    /// mesh line the position is referred to).
    pub search_bins: usize,
    /// Half-width in bins around a known line that the noise floor skips
    /// and within which two lines count as shared (default 2: the Hann
    /// main lobe half-width).
    pub exclusion_bins: usize,
    /// Half-width in bins of the noise-floor median window (default 256).
    pub floor_half_window_bins: usize,
    /// Per-line significance level (default 1e-3).
    pub line_alpha: f64,
    /// Relative tolerance when looking for a mesh line around its expected
    /// frequency (default 0.03: induction-motor slip and the paper's own
    /// 2.5 % gap between computed and measured mesh frequency, 14.58 vs 14.95 Hz).
    pub mesh_search_rel: f64,
    /// Cap on mesh harmonics analysed per stage (default 32); all harmonics
    /// below the Nyquist frequency up to this cap are analysed.
    pub max_harmonics: usize,
    /// Shaft-rate harmonics looked for in the envelope spectrum (default 6).
    pub envelope_harmonics: usize,
}

impl Default for SidebandOptions {
    fn default() -> Self {
        Self {
            max_order: 6,
            search_bins: 1,
            exclusion_bins: 2,
            floor_half_window_bins: 256,
            line_alpha: 1e-3,
            mesh_search_rel: 0.03,
            max_harmonics: 32,
            envelope_harmonics: 6,
        }
    }
}

/// Bins per block of the noise floor: the median of every block's
/// unexcluded bins is taken once, and the floor of a block is the median of
/// the block medians within the floor window (median of medians: robust,
/// and cheap enough for the few-millisecond budget of a diagnosis).
const FLOOR_BLOCK_BINS: usize = 32;
/// Fewest unexcluded bins for a block median to count.
const MIN_BLOCK_BINS: usize = 8;
/// Smallest noise power accepted, to keep `z` finite on noise-free input
/// (relative to the largest floor of the spectrum; round-off level of f64).
const FLOOR_RELATIVE_MIN: f64 = 1e-30;
/// Bins per equivalent degree of freedom of the floor estimate
/// (dimensionless): the sample median of exponential powers has variance
/// `1/(m (ln 2)^2) = 2.08/m` relative to its value, against `1/m` for the
/// mean; adjacent Hann bins are correlated (power correlation 4/9 at one
/// bin, 1/36 at two: variance factor 1 + 2 (4/9 + 1/36) = 1.94); the median
/// of block medians costs another pi/2. 2.08 x 1.94 x 1.57 = 6.3.
pub const FLOOR_BINS_PER_DOF: f64 = 6.3;

/// A noise floor: local mean noise power per bin and the equivalent number
/// of exponential samples it rests on.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseFloor {
    /// Local mean noise power per bin, (signal units)^2.
    pub power: Vec<f64>,
    /// Equivalent degrees of freedom of each bin's estimate (dimensionless).
    pub dof: Vec<f64>,
}

/// Local mean noise power per bin, from medians of `A^2` (about `median/ln 2`) over
/// `+- half_window` bins skipping `exclude`d bins (module docs).
pub fn noise_floor_power(
    amplitude: &[f64],
    exclude: Option<&[bool]>,
    half_window: usize,
) -> NoiseFloor {
    let n = amplitude.len();
    let blocks = n.div_ceil(FLOOR_BLOCK_BINS);
    // Powers are finite and non-negative, whose IEEE bit patterns order as
    // the numbers do: selecting on the u64 bits picks the same element as
    // `total_cmp`, with integer comparisons (this is the diagnosis's hot loop).
    let bits = |v: f64| v.to_bits();
    // Order statistic k = mid + 1 of m exponentials has mean
    // sum_{i = m-k+1}^{m} 1/i times the mean (-> ln 2 for large m);
    // dividing by it makes each block an unbiased estimate of the mean.
    let mut median_over_mean = [0.0; FLOOR_BLOCK_BINS + 1];
    for (m, c) in median_over_mean.iter_mut().enumerate().skip(1) {
        *c = (m - m / 2..=m).map(|i| 1.0 / i as f64).sum();
    }
    let mut buf = [0u64; FLOOR_BLOCK_BINS];
    // (median of A^2, bins used) per block; NaN when too few bins.
    let mut medians: Vec<(f64, usize)> = Vec::with_capacity(blocks);
    for b in 0..blocks {
        let (lo, hi) = (b * FLOOR_BLOCK_BINS, ((b + 1) * FLOOR_BLOCK_BINS).min(n));
        let block = &amplitude[lo..hi];
        // Branch-free compaction of the unexcluded bins.
        let mut nb = 0;
        match exclude {
            None => {
                for (slot, a) in buf.iter_mut().zip(block) {
                    *slot = bits(a * a);
                }
                nb = block.len();
            }
            Some(e) => {
                for (a, skip) in block.iter().zip(&e[lo..hi]) {
                    buf[nb] = bits(a * a);
                    nb += usize::from(!*skip);
                }
            }
        }
        if nb < MIN_BLOCK_BINS {
            medians.push((f64::NAN, 0));
            continue;
        }
        let mid = nb / 2;
        let m = f64::from_bits(*buf[..nb].select_nth_unstable(mid).1);
        medians.push((m / median_over_mean[nb], nb));
    }
    let reach = (half_window / FLOOR_BLOCK_BINS).max(1);
    let mut power = vec![0.0; n];
    let mut dof = vec![1.0; n];
    let mut window: Vec<u64> = Vec::with_capacity(2 * reach + 1);
    for b in 0..blocks {
        let (lo_b, hi_b) = (b.saturating_sub(reach), (b + reach + 1).min(blocks));
        window.clear();
        let mut used = 0;
        for &(m, c) in &medians[lo_b..hi_b] {
            if c > 0 {
                window.push(bits(m));
                used += c;
            }
        }
        let fallback = window.is_empty();
        if fallback {
            // Everything excluded: fall back to all bins (biased up: conservative).
            window.extend(
                (lo_b * FLOOR_BLOCK_BINS..(hi_b * FLOOR_BLOCK_BINS).min(n))
                    .map(|k| bits(amplitude[k] * amplitude[k])),
            );
            used = window.len();
        }
        let mid = window.len() / 2;
        let m = f64::from_bits(*window.select_nth_unstable(mid).1);
        let e = if fallback { m / LN_2 } else { m };
        let (lo, hi) = (b * FLOOR_BLOCK_BINS, ((b + 1) * FLOOR_BLOCK_BINS).min(n));
        power[lo..hi].iter_mut().for_each(|f| *f = e);
        dof[lo..hi]
            .iter_mut()
            .for_each(|d| *d = (used as f64 / FLOOR_BINS_PER_DOF).max(1.0));
    }
    let max = power.iter().cloned().fold(0.0, f64::max);
    let min_allowed = (max * FLOOR_RELATIVE_MIN).max(f64::MIN_POSITIVE);
    power.iter_mut().for_each(|f| *f = f.max(min_allowed));
    NoiseFloor { power, dof }
}

/// Length of the spectrum prefix that decides [`noise_floor_power`] at
/// bins `0..=last_bin`: their floor blocks and the `half_window` reach of
/// the block medians around them, in whole blocks. A spectrum cut there has
/// the same floor at those bins as the whole one (the clamp at
/// `FLOOR_RELATIVE_MIN` of the maximum aside, which never binds on a
/// physical spectrum).
pub fn floor_support_bins(last_bin: usize, half_window: usize) -> usize {
    let reach = (half_window / FLOOR_BLOCK_BINS).max(1);
    (last_bin / FLOOR_BLOCK_BINS + reach + 1) * FLOOR_BLOCK_BINS
}

/// Upper tail of `Gamma(n, 1)` at `z`: `exp(-z) sum_{j<n} z^j / j!`
/// (the p-value of `n` summed `Exp(1)` powers with a known floor).
pub fn gamma_upper_tail(n: usize, z: f64) -> f64 {
    if z <= 0.0 {
        return 1.0;
    }
    if !z.is_finite() {
        return 0.0;
    }
    let mut term = 1.0;
    let mut sum = 1.0;
    for j in 1..n {
        term *= z / j as f64;
        sum += term;
    }
    (-z + sum.ln()).exp().min(1.0)
}

/// p-value of a normalised power `z` (sum of `n` axes) when the floor itself
/// is estimated from `m` equivalent exponential samples: `X ~ Gamma(n)`
/// compared with `z Y / m`, `Y ~ Gamma(m)` independent (one common floor
/// error for all axes, which is conservative). Integrating the Gamma tail
/// over `Y` gives the closed form
/// `sum_{j<n} [Gamma(m+j) / (Gamma(m) j!)] (z/m)^j (1 + z/m)^-(m+j)`,
/// which tends to [`gamma_upper_tail`] as `m -> infinity`. For `n = 1` it is
/// `(1 + z/m)^-m`, the F-distribution tail with (2, 2m) degrees of freedom.
pub fn compound_upper_tail(n: usize, z: f64, m: f64) -> f64 {
    if z <= 0.0 {
        return 1.0;
    }
    if !z.is_finite() {
        return 0.0;
    }
    let r = z / m;
    let ln1r = r.ln_1p();
    let mut ln_coef = 0.0; // ln[Gamma(m+j) / (Gamma(m) j!)]
    let mut sum = 0.0;
    for j in 0..n {
        if j > 0 {
            ln_coef += ((m + (j - 1) as f64) / j as f64).ln();
        }
        sum += (ln_coef + j as f64 * r.ln() - (m + j as f64) * ln1r).exp();
    }
    sum.min(1.0)
}

/// Sidak correction of a p-value for the largest of `m` looks: `1 - (1 - p)^m`.
pub fn sidak(p: f64, m: usize) -> f64 {
    -(m as f64 * (-p).ln_1p()).exp_m1()
}

/// Upper tail of `Binomial(n, p)` at `k`: `P(X >= k)`.
pub fn binomial_upper_tail(n: usize, p: f64, k: usize) -> f64 {
    if k == 0 {
        return 1.0;
    }
    if k > n {
        return 0.0;
    }
    let ln_choose =
        |n: usize, i: usize| -> f64 { (1..=i).map(|j| ((n - i + j) as f64 / j as f64).ln()).sum() };
    (k..=n)
        .map(|i| (ln_choose(n, i) + i as f64 * p.ln() + (n - i) as f64 * (-p).ln_1p()).exp())
        .sum::<f64>()
        .min(1.0)
}

/// Several axes' amplitude spectra combined bin by bin (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct CombinedSpectrum {
    /// Bin spacing, Hz.
    pub freq_step_hz: f64,
    /// Number of axes combined.
    pub n_axes: usize,
    /// Window of the axis spectra.
    pub window: Window,
    /// Root-sum-square amplitude over axes, signal units.
    pub amplitude: Vec<f64>,
    /// Sum over axes of the local mean noise power, (signal units)^2.
    pub noise_power: Vec<f64>,
    /// Noise-normalised power `sum_i A_i^2 / E_i` (dimensionless, `Gamma(n_axes, 1)` under noise).
    pub z: Vec<f64>,
    /// Equivalent degrees of freedom of the floor (smallest over axes).
    pub floor_dof: Vec<f64>,
}

/// A line tested against the noise floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LineTest {
    /// Bin with the largest normalised power in the search range.
    pub bin: usize,
    /// Frequency of that bin, Hz.
    pub freq_hz: f64,
    /// Combined (root-sum-square) amplitude at that bin, signal units.
    pub amplitude: f64,
    /// Combined power over the expected noise power, dB.
    pub snr_db: f64,
    /// Probability of a value this large from noise alone (Sidak-corrected).
    pub p_value: f64,
}

/// Safety factor on the predicted window leakage of strong lines added to
/// the noise floor (dimensionless, 6 dB): covers the finite-record and
/// neighbouring-line deviations from the long-record Hann response.
pub const LEAKAGE_MARGIN: f64 = 4.0;

/// Upper envelope of the Hann response `nu` bins from a line,
/// `1 / (pi |nu| |nu^2 - 1|)` (the bound of `sinc(nu)/(1 - nu^2)` with
/// `|sin| <= 1`), used beyond the main lobe.
fn hann_leakage_bound(nu: f64) -> f64 {
    let a = nu.abs();
    if a < 2.0 {
        1.0
    } else {
        1.0 / (PI * a * (a * a - 1.0))
    }
}

impl CombinedSpectrum {
    /// Combines per-axis amplitude spectra (all of one length) with their
    /// noise floors estimated with `exclude` (bins to skip) and `half_window`.
    ///
    /// `strong_lines_hz`: where strong lines (mesh harmonics) are expected.
    /// Each is located in every axis (largest bin within +-2 bins,
    /// interpolated) and, with a Hann window, its predicted leakage
    /// `LEAKAGE_MARGIN * A^2 * hann_leakage_bound(nu)^2` is added to that
    /// axis's floor within `+- half_window` bins, so that a line's skirt is
    /// not mistaken for sidebands at high SNR.
    pub fn from_axes(
        axes: &[Vec<f64>],
        freq_step_hz: f64,
        window: Window,
        exclude: Option<&[bool]>,
        half_window: usize,
        strong_lines_hz: &[f64],
    ) -> Self {
        let n = axes.first().map_or(0, Vec::len);
        let mut amplitude = vec![0.0; n];
        let mut noise_power = vec![0.0; n];
        let mut z = vec![0.0; n];
        let mut floor_dof = vec![f64::INFINITY; n];
        // Each axis' floor on its own thread (the running medians are most
        // of the work), then the sums in axis order, as serially.
        use rayon::prelude::*;
        let floors: Vec<NoiseFloor> = axes
            .par_iter()
            .map(|axis| noise_floor_power(axis, exclude, half_window))
            .collect();
        for (axis, floor) in axes.iter().zip(floors) {
            let NoiseFloor {
                power: mut floor,
                dof,
            } = floor;
            for (d, a) in floor_dof.iter_mut().zip(&dof) {
                *d = d.min(*a);
            }
            if window == Window::Hann && n > 4 {
                for f in strong_lines_hz {
                    let c = (f / freq_step_hz).round() as usize;
                    if c + 2 >= n {
                        continue;
                    }
                    let lo = c.saturating_sub(2).max(1);
                    let Some(bin) = (lo..=c + 2).max_by(|&a, &b| axis[a].total_cmp(&axis[b]))
                    else {
                        continue;
                    };
                    let p = interpolate_peak(axis, bin, 1.0, window, SpectrumKind::Amplitude);
                    let (centre, a2) = (p.freq_hz, p.amplitude * p.amplitude);
                    let k_lo = (centre as usize).saturating_sub(half_window);
                    let k_hi = (centre as usize + half_window + 1).min(n);
                    for (k, fl) in floor.iter_mut().enumerate().take(k_hi).skip(k_lo) {
                        let b = hann_leakage_bound(k as f64 - centre);
                        if b < 1.0 {
                            *fl += LEAKAGE_MARGIN * a2 * b * b;
                        }
                    }
                }
            }
            for k in 0..n {
                let p = axis[k] * axis[k];
                amplitude[k] += p;
                noise_power[k] += floor[k];
                z[k] += p / floor[k];
            }
        }
        amplitude.iter_mut().for_each(|a| *a = a.sqrt());
        Self {
            freq_step_hz,
            n_axes: axes.len(),
            window,
            amplitude,
            noise_power,
            z,
            floor_dof,
        }
    }

    /// Number of bins.
    pub fn len(&self) -> usize {
        self.z.len()
    }

    /// True when there are no bins.
    pub fn is_empty(&self) -> bool {
        self.z.is_empty()
    }

    /// Tests the bins `lo..=hi` (clipped to the spectrum) as one line.
    pub fn test_range(&self, lo: usize, hi: usize) -> Option<LineTest> {
        let hi = hi.min(self.len().checked_sub(1)?);
        if lo > hi {
            return None;
        }
        let bin = (lo..=hi).max_by(|&a, &b| self.z[a].total_cmp(&self.z[b]))?;
        let q = compound_upper_tail(self.n_axes, self.z[bin], self.floor_dof[bin]);
        let snr = self.amplitude[bin].powi(2) / self.noise_power[bin];
        Some(LineTest {
            bin,
            freq_hz: bin as f64 * self.freq_step_hz,
            amplitude: self.amplitude[bin],
            snr_db: 10.0 * snr.max(f64::MIN_POSITIVE).log10(),
            p_value: sidak(q, hi - lo + 1),
        })
    }

    /// Tests a line expected at `freq_hz`, searching `+- search_bins`.
    pub fn test_line(&self, freq_hz: f64, search_bins: usize) -> Option<LineTest> {
        let centre = (freq_hz / self.freq_step_hz).round();
        if centre < 0.0 {
            return None;
        }
        let c = centre as usize;
        self.test_range(c.saturating_sub(search_bins), c + search_bins)
    }

    /// Interpolated frequency (Hz) and amplitude of the local maximum of the
    /// combined amplitude at `bin` (Grandke with Hann; exact on a
    /// root-sum-square of one tone's axis spectra, which share the kernel).
    pub fn interpolate(&self, bin: usize) -> (f64, f64) {
        let p = interpolate_peak(
            &self.amplitude,
            bin,
            self.freq_step_hz,
            self.window,
            SpectrumKind::Amplitude,
        );
        (p.freq_hz, p.amplitude)
    }
}

/// A mesh harmonic found (or not) in the spectrum.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeshLine {
    /// Stage index (0-based, gearbox file order).
    pub stage_index: usize,
    /// Harmonic number of the mesh frequency (1 = fundamental).
    pub harmonic: usize,
    /// Expected frequency from the speed used, Hz.
    pub expected_hz: f64,
    /// Interpolated measured frequency of the strongest line in the search range, Hz.
    pub measured_hz: f64,
    /// Interpolated combined amplitude, signal units.
    pub amplitude: f64,
    /// Power over the local noise floor, dB.
    pub snr_db: f64,
    /// p-value (Sidak-corrected over the search range).
    pub p_value: f64,
    /// `p_value < line_alpha`.
    pub detected: bool,
    /// Another stage's harmonic lies within the exclusion width: sidebands
    /// here cannot be attributed to one stage and do not enter the verdict.
    pub coincident: bool,
}

/// One sideband line of a family.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SidebandLine {
    /// Signed order j: the line at `mesh + j * spacing`.
    pub order: i32,
    /// Expected frequency, Hz.
    pub expected_hz: f64,
    /// The line test.
    #[serde(flatten)]
    pub test: LineTest,
    /// `p_value < line_alpha` (and not shared).
    pub significant: bool,
    /// Within the exclusion width of another shaft's sideband or another
    /// mesh line: reported, not counted.
    pub shared: bool,
}

/// Metrics of one sideband family. Amplitudes are combined (root-sum-square
/// over axes) bin amplitudes in signal units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FamilyMetrics {
    /// Unshared sidebands tested.
    pub tested: usize,
    /// Unshared sidebands with `p < line_alpha`.
    pub significant: usize,
    /// `P(Binomial(tested, line_alpha) >= significant)`: probability of at
    /// least this many significant sidebands from noise alone.
    pub family_p_value: f64,
    /// Sideband energy ratio (dimensionless): sum of the amplitudes of
    /// sideband orders +-1..+-K divided by the mesh-line amplitude. After
    /// Hochmann and Sadok, "Theory of synchronous averaging", IEEE Aerospace
    /// Conference 2004, in the form of Hanna et al., "Detection of wind
    /// turbine gear tooth defects using sideband energy ratio", 2011 (K = 6).
    pub sideband_energy_ratio: f64,
    /// Sideband index, signal units: mean of the first-order sideband
    /// amplitudes, `(A_-1 + A_+1) / 2` (J. J. Zakrajsek, D. P. Townsend and
    /// H. J. Decker, NASA TM-105950, 1993; as reviewed by M. Lebold et al.,
    /// "Review of vibration analysis methods for gearbox diagnostics and
    /// prognostics", Proc. 54th MFPT, 2000).
    pub sideband_index: f64,
    /// Sideband level factor (dimensionless): sum of the first-order sideband
    /// amplitudes over the signal's rms, `(A_-1 + A_+1) / rms` (Lebold et
    /// al. 2000, who divide by the standard deviation of the time-synchronous
    /// average; here the rms of the mean-removed raw signal, root-sum-square
    /// over axes).
    pub sideband_level_factor: f64,
}

/// A sideband family: lines at `mesh + j * spacing` around one mesh harmonic,
/// spaced at the rate of one shaft that meshes there.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SidebandFamily {
    /// Stage index.
    pub stage_index: usize,
    /// Mesh harmonic.
    pub harmonic: usize,
    /// Shaft whose rotation frequency spaces the family.
    pub shaft: String,
    /// Gear of this stage on that shaft.
    pub gear: u32,
    /// Spacing, Hz (the shaft's rotation frequency).
    pub spacing_hz: f64,
    /// Centre frequency the orders are counted from, Hz (measured mesh line
    /// when detected, else expected).
    pub centre_hz: f64,
    /// Highest order looked for (K limited by neighbouring mesh lines).
    pub max_order: usize,
    /// The mesh line is coincident with another stage's line: excluded from the verdict.
    pub coincident: bool,
    /// Lines, orders -K..-1 then 1..K.
    pub lines: Vec<SidebandLine>,
    /// Family metrics.
    pub metrics: FamilyMetrics,
}

/// A shaft-rate harmonic in the envelope spectrum.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnvelopeLine {
    /// Harmonic of the shaft rate.
    pub harmonic: usize,
    /// Expected frequency, Hz.
    pub expected_hz: f64,
    /// The line test.
    #[serde(flatten)]
    pub test: LineTest,
    /// `p_value < line_alpha`.
    pub significant: bool,
}

/// Envelope-spectrum lines at one shaft's rate and harmonics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnvelopeFamily {
    /// Shaft name.
    pub shaft: String,
    /// Shaft rotation frequency, Hz.
    pub freq_hz: f64,
    /// Lines at harmonics 1..H below Nyquist.
    pub lines: Vec<EnvelopeLine>,
    /// Number of significant lines.
    pub significant: usize,
}

/// Expected line position relation: is `f` within `bins` of any of `others`?
fn near_any(f: f64, others: &[f64], tol_hz: f64) -> bool {
    others.iter().any(|o| (o - f).abs() <= tol_hz)
}

/// Marks `+- exclusion` bins around each frequency in `freqs_hz`.
pub fn exclusion_mask(
    len: usize,
    freq_step_hz: f64,
    freqs_hz: &[f64],
    exclusion: usize,
) -> Vec<bool> {
    let mut mask = vec![false; len];
    for f in freqs_hz {
        let c = (f / freq_step_hz).round();
        if c < 0.0 || c as usize >= len + exclusion {
            continue;
        }
        let c = c as usize;
        for m in mask
            .iter_mut()
            .take((c + exclusion + 1).min(len))
            .skip(c.saturating_sub(exclusion))
        {
            *m = true;
        }
    }
    mask
}

/// Description of a mesh line to analyse: where, and which shafts mesh there.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshSpec {
    /// Stage index.
    pub stage_index: usize,
    /// Mesh harmonic.
    pub harmonic: usize,
    /// Expected frequency, Hz.
    pub expected_hz: f64,
    /// (shaft name, gear number of this stage on it, shaft rate Hz).
    pub shafts: Vec<(String, u32, f64)>,
}

/// All mesh harmonics of all stages below `max_hz`, with the shafts meshing at each.
pub fn mesh_specs(
    kin: &crate::gearbox::Kinematics,
    max_hz: f64,
    max_harmonics: usize,
) -> Vec<MeshSpec> {
    let mut specs = Vec::new();
    for m in &kin.meshes {
        let shafts: Vec<(String, u32, f64)> = [
            (&m.driving_shaft, m.driving_gear),
            (&m.driven_shaft, m.driven_gear),
        ]
        .iter()
        .filter_map(|(s, g)| kin.shaft_freq_hz(s).map(|f| ((*s).clone(), *g, f)))
        .collect();
        for h in 1..=max_harmonics {
            let f = m.freq_hz * h as f64;
            if f >= max_hz {
                break;
            }
            specs.push(MeshSpec {
                stage_index: m.stage_index,
                harmonic: h,
                expected_hz: f,
                shafts: shafts.clone(),
            });
        }
    }
    specs
}

/// Every frequency where a gear line is expected: mesh harmonics and all
/// sideband orders +-1..+-K of every shaft meshing there.
pub fn known_lines(specs: &[MeshSpec], max_order: usize) -> Vec<f64> {
    let mut lines = Vec::new();
    for s in specs {
        lines.push(s.expected_hz);
        for (_, _, fr) in &s.shafts {
            for j in 1..=max_order {
                lines.push(s.expected_hz + j as f64 * fr);
                lines.push(s.expected_hz - j as f64 * fr);
            }
        }
    }
    lines
}

/// Measures each mesh line of `specs` in `spec` (search `+- search_rel`
/// relative, at least `search_bins + 1` bins) and marks coincident ones.
pub fn measure_mesh_lines(
    spec: &CombinedSpectrum,
    specs: &[MeshSpec],
    opts: &SidebandOptions,
    search_rel: f64,
) -> Vec<MeshLine> {
    let df = spec.freq_step_hz;
    let tol_hz = opts.exclusion_bins as f64 * df;
    specs
        .iter()
        .map(|s| {
            // Search +- mesh_search_rel, but never beyond a quarter of the way
            // to the nearest non-coincident mesh line of any stage (so a
            // neighbouring stage's harmonic cannot be taken for this one).
            let gap_hz = specs
                .iter()
                .map(|o| (o.expected_hz - s.expected_hz).abs())
                .filter(|d| *d > tol_hz)
                .fold(f64::INFINITY, f64::min);
            let half = ((search_rel * s.expected_hz / df).ceil())
                .min((0.25 * gap_hz / df).floor())
                .max((opts.search_bins + 1) as f64) as usize;
            let c = (s.expected_hz / df).round() as usize;
            let coincident = specs.iter().any(|o| {
                o.stage_index != s.stage_index && (o.expected_hz - s.expected_hz).abs() <= tol_hz
            });
            match spec.test_range(c.saturating_sub(half), c + half) {
                Some(t) => {
                    let (f, a) = spec.interpolate(t.bin);
                    MeshLine {
                        stage_index: s.stage_index,
                        harmonic: s.harmonic,
                        expected_hz: s.expected_hz,
                        measured_hz: f,
                        amplitude: a,
                        snr_db: t.snr_db,
                        p_value: t.p_value,
                        detected: t.p_value < opts.line_alpha,
                        coincident,
                    }
                }
                None => MeshLine {
                    stage_index: s.stage_index,
                    harmonic: s.harmonic,
                    expected_hz: s.expected_hz,
                    measured_hz: f64::NAN,
                    amplitude: 0.0,
                    snr_db: f64::NEG_INFINITY,
                    p_value: 1.0,
                    detected: false,
                    coincident,
                },
            }
        })
        .collect()
}

/// Sideband families around every mesh line: one per shaft meshing there.
/// `signal_rms` is the combined rms used by the sideband level factor.
pub fn sideband_families(
    spec: &CombinedSpectrum,
    specs: &[MeshSpec],
    lines: &[MeshLine],
    signal_rms: f64,
    opts: &SidebandOptions,
) -> Vec<SidebandFamily> {
    let df = spec.freq_step_hz;
    let nyquist_hz = (spec.len().saturating_sub(1)) as f64 * df;
    let tol_hz = opts.exclusion_bins as f64 * df;
    let mesh_freqs: Vec<f64> = specs.iter().map(|s| s.expected_hz).collect();
    let mut families = Vec::new();
    for (s, line) in specs.iter().zip(lines) {
        let centre = if line.detected {
            line.measured_hz
        } else {
            s.expected_hz
        };
        // Nearest other mesh line that is not coincident with this one.
        let gap_hz = mesh_freqs
            .iter()
            .map(|f| (f - s.expected_hz).abs())
            .filter(|d| *d > tol_hz)
            .fold(f64::INFINITY, f64::min);
        for (shaft, gear, fr) in &s.shafts {
            let k_limit = ((0.5 * gap_hz - tol_hz) / fr).floor().max(0.0) as usize;
            let k_max = opts.max_order.min(k_limit);
            // Other shafts' sideband positions at this mesh line.
            let others: Vec<f64> = s
                .shafts
                .iter()
                .filter(|(o, _, _)| o != shaft)
                .flat_map(|(_, _, fo)| {
                    (1..=opts.max_order)
                        .flat_map(move |j| [centre + j as f64 * fo, centre - j as f64 * fo])
                })
                .collect();
            let mut sb = Vec::with_capacity(2 * k_max);
            let resolvable = *fr > (2 * opts.exclusion_bins) as f64 * df;
            for order in (-(k_max as i32)..=k_max as i32).filter(|j| *j != 0) {
                let f = centre + order as f64 * fr;
                if f <= tol_hz || f >= nyquist_hz - tol_hz || !resolvable {
                    continue;
                }
                let Some(test) = spec.test_line(f, opts.search_bins) else {
                    continue;
                };
                let shared = near_any(f, &others, tol_hz + df)
                    || mesh_freqs.iter().any(|m| {
                        (m - f).abs() <= tol_hz + df && (m - s.expected_hz).abs() > tol_hz
                    });
                sb.push(SidebandLine {
                    order,
                    expected_hz: f,
                    significant: !shared && test.p_value < opts.line_alpha,
                    test,
                    shared,
                });
            }
            let tested = sb.iter().filter(|l| !l.shared).count();
            let significant = sb.iter().filter(|l| l.significant).count();
            let amp = |j: i32| {
                sb.iter()
                    .find(|l| l.order == j)
                    .map_or(0.0, |l| l.test.amplitude)
            };
            let first = amp(-1) + amp(1);
            let sum_all: f64 = sb.iter().map(|l| l.test.amplitude).sum();
            let mesh_amp = line.amplitude.max(f64::MIN_POSITIVE);
            families.push(SidebandFamily {
                stage_index: s.stage_index,
                harmonic: s.harmonic,
                shaft: shaft.clone(),
                gear: *gear,
                spacing_hz: *fr,
                centre_hz: centre,
                max_order: k_max,
                coincident: line.coincident,
                metrics: FamilyMetrics {
                    tested,
                    significant,
                    family_p_value: binomial_upper_tail(tested, opts.line_alpha, significant),
                    sideband_energy_ratio: sum_all / mesh_amp,
                    sideband_index: first / 2.0,
                    sideband_level_factor: if signal_rms > 0.0 {
                        first / signal_rms
                    } else {
                        0.0
                    },
                },
                lines: sb,
            });
        }
    }
    families
}

/// Bins of an envelope spectrum of `bins` bins that [`envelope_families`]
/// reads: up to the highest shaft harmonic it tests, with the search and
/// the floor's support ([`floor_support_bins`]). The envelope's shaft lines
/// lie in its lowest few Hz; the floor of the other bins is not needed,
/// and skipping it saves a third of a diagnosis's floor work.
pub fn envelope_band_bins(
    kin: &crate::gearbox::Kinematics,
    opts: &SidebandOptions,
    freq_step_hz: f64,
    bins: usize,
) -> usize {
    let nyquist_hz = bins.saturating_sub(1) as f64 * freq_step_hz;
    let top_hz = kin
        .shafts
        .iter()
        .flat_map(|s| (1..=opts.envelope_harmonics).map(move |h| s.freq_hz * h as f64))
        .filter(|f| *f < nyquist_hz)
        .fold(0.0, f64::max);
    // test_line reads the search range; its end stays below the last bin.
    let last_bin = (top_hz / freq_step_hz).round() as usize + opts.search_bins + 2;
    floor_support_bins(last_bin, opts.floor_half_window_bins).min(bins)
}

/// Envelope-spectrum lines at each shaft's rate and its harmonics.
pub fn envelope_families(
    spec: &CombinedSpectrum,
    kin: &crate::gearbox::Kinematics,
    opts: &SidebandOptions,
) -> Vec<EnvelopeFamily> {
    let nyquist_hz = (spec.len().saturating_sub(1)) as f64 * spec.freq_step_hz;
    kin.shafts
        .iter()
        .map(|s| {
            let lines: Vec<EnvelopeLine> = (1..=opts.envelope_harmonics)
                .filter_map(|h| {
                    let f = s.freq_hz * h as f64;
                    if f >= nyquist_hz || f < (opts.exclusion_bins + 1) as f64 * spec.freq_step_hz {
                        return None;
                    }
                    let test = spec.test_line(f, opts.search_bins)?;
                    Some(EnvelopeLine {
                        harmonic: h,
                        expected_hz: f,
                        significant: test.p_value < opts.line_alpha,
                        test,
                    })
                })
                .collect();
            EnvelopeFamily {
                shaft: s.shaft.clone(),
                freq_hz: s.freq_hz,
                significant: lines.iter().filter(|l| l.significant).count(),
                lines,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_tail_is_the_exponential_for_one_axis() {
        for z in [0.1, 1.0, 7.0] {
            assert!((gamma_upper_tail(1, z) - (-z).exp()).abs() < 1e-15);
        }
        // Gamma(3,1) tail at 2: e^-2 (1 + 2 + 2) = 0.676676...
        assert!((gamma_upper_tail(3, 2.0) - 5.0 * (-2.0f64).exp()).abs() < 1e-14);
    }

    #[test]
    fn compound_tail_tends_to_gamma_and_is_f_for_one_axis() {
        for (n, z) in [(1, 3.0), (3, 12.0), (4, 20.0)] {
            let g = gamma_upper_tail(n, z);
            assert!((compound_upper_tail(n, z, 1e9) / g - 1.0).abs() < 1e-6);
            assert!(compound_upper_tail(n, z, 50.0) > g);
        }
        // n = 1: F(2, 2m) tail (1 + z/m)^-m.
        assert!((compound_upper_tail(1, 5.0, 10.0) - 1.5f64.powi(-10)).abs() < 1e-15);
    }

    #[test]
    fn floor_of_a_cut_spectrum_matches_the_whole_one_over_its_support() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Exp1};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let n = 12_801;
        let amp: Vec<f64> = (0..n)
            .map(|k| {
                let p: f64 = Exp1.sample(&mut rng);
                (p * (1.0 + k as f64 / 500.0)).sqrt()
            })
            .collect();
        let exclude: Vec<bool> = (0..n).map(|k| k % 97 < 3).collect();
        for half_window in [16, 128, 300] {
            let whole = noise_floor_power(&amp, Some(&exclude), half_window);
            for last in [0, 40, 333, 2000] {
                let cut = floor_support_bins(last, half_window);
                let part = noise_floor_power(&amp[..cut], Some(&exclude[..cut]), half_window);
                assert_eq!(
                    &part.power[..=last],
                    &whole.power[..=last],
                    "{half_window} {last}"
                );
                assert_eq!(&part.dof[..=last], &whole.dof[..=last]);
            }
        }
    }

    #[test]
    fn floor_of_white_noise_gives_uniform_p_values() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut planner = crate::spectrum::SpectrumPlanner::new();
        let mut axes = Vec::new();
        for _ in 0..3 {
            let x: Vec<f64> = (0..65536)
                .map(|_| StandardNormal.sample(&mut rng))
                .collect();
            axes.push(
                planner
                    .amplitude_spectrum(&x, 1.0, &Default::default())
                    .unwrap()
                    .values,
            );
        }
        let spec = CombinedSpectrum::from_axes(&axes, 1.0 / 65536.0, Window::Hann, None, 256, &[]);
        // Mean of z per axis is 1 (the floor is the mean power).
        let mean_z =
            spec.z[10..spec.len() - 10].iter().sum::<f64>() / (spec.len() - 20) as f64 / 3.0;
        assert!((mean_z - 1.0).abs() < 0.05, "{mean_z}");
        // Rate of single-bin p < alpha must not exceed alpha (beyond 4 sigma of binomial noise).
        for alpha in [0.05, 0.01, 0.001] {
            let tests: Vec<f64> = (10..spec.len() - 10)
                .map(|k| spec.test_range(k, k).unwrap().p_value)
                .collect();
            let rate = tests.iter().filter(|p| **p < alpha).count() as f64 / tests.len() as f64;
            let sd = (alpha / tests.len() as f64).sqrt();
            assert!(rate < alpha + 4.0 * sd, "alpha {alpha}: rate {rate}");
            assert!(
                rate > 0.3 * alpha,
                "alpha {alpha}: rate {rate} (too conservative)"
            );
        }
    }

    #[test]
    fn binomial_tail_small_cases() {
        // n = 2, p = 0.5: P(X >= 1) = 0.75, P(X >= 2) = 0.25.
        assert!((binomial_upper_tail(2, 0.5, 1) - 0.75).abs() < 1e-14);
        assert!((binomial_upper_tail(2, 0.5, 2) - 0.25).abs() < 1e-14);
        assert_eq!(binomial_upper_tail(3, 0.1, 4), 0.0);
    }

    #[test]
    fn sidak_of_one_look_is_identity() {
        assert!((sidak(0.01, 1) - 0.01).abs() < 1e-16);
        assert!((sidak(0.01, 3) - (1.0 - 0.99f64.powi(3))).abs() < 1e-15);
    }
}
