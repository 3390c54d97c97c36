//! Sideband comb evidence: the summed normalised power of every harmonic of
//! a shaft's rate around the mesh harmonics that shaft takes part in.
//!
//! A localised tooth fault modulates its mesh once per turn of its shaft
//! with a short pulse, whose spectrum is a wide, flat comb: sidebands of
//! many orders around every mesh harmonic, each weak. Counting lines over a
//! per-line threshold loses such a fault (its energy is spread over
//! hundreds of lines, few of which cross the threshold alone); summing
//! their normalised power does not.
//!
//! # The statistic
//! For shaft `s` with a gear of `Z` teeth in stage `g`, the comb's lines
//! are the shaft harmonics `k f_s` within `|j| <= (Z - 1) / 2` orders of a
//! mesh harmonic `h Z f_s` of `g` (so each harmonic of `f_s` belongs to one
//! mesh harmonic), over every stage the shaft meshes in, each `k` once.
//! Left out:
//! - orders `|j| < 2`: a healthy gear's eccentricity or misalignment
//!   modulates its mesh sinusoidally at its shaft rate, which gives
//!   first-order sidebands only (R. B. Randall, *Vibration-based Condition
//!   Monitoring*, Wiley 2011, ch. 2); first-order positions of every shaft at
//!   every mesh harmonic are skipped;
//! - lines within [`CombOptions::mesh_exclusion_bins`] of any stage's mesh
//!   harmonic (their skirts are in the floor, but the line itself would be read);
//! - lines within [`CombOptions::shared_bins`] of another shaft's harmonic,
//!   whose fault would light them too (so the comb names its own shaft);
//! - lines near a discounted frequency (mains, non-synchronous tones) or
//!   in a discounted band (mains smeared by the angular resampling);
//! - when the recording was resampled to an estimated speed profile, lines
//!   within [`crate::evidence::EvidenceInput::tracking_error_band_hz`] of
//!   any mesh harmonic, where the estimate's error is phase modulation of
//!   every carrier (references there are skipped too): measured on 24
//!   healthy recordings with a 1 % wobble, the bins 0.1-1.1 input orders
//!   from the carriers held 10-35 % more power resampled to the estimate
//!   than to the true angle (30-80 % with eccentricity), and the output
//!   shaft's third order, 0.94 input orders out, was read as a fault.
//!
//! Each line is read at its nearest bin of the combined Hann spectrum
//! ([`crate::sidebands::CombinedSpectrum::z`]) and capped at the noise
//! level exceeded once in [`CombOptions::line_cap_tail`]: a few strong
//! lines that are not the fault's (a bearing or electrical tone within a
//! bin of a comb position by chance) can add at most a few units each,
//! while a fault spread over many lines loses almost nothing.
//! `T = sum_i min(z_i, c)`.
//!
//! # The null
//! Under noise, `z` of independent axes is `Gamma(n_axes, 1)`; noise that
//! every axis sees (knocks ringing the housing, any common source) makes
//! it heavier-tailed. Per segment of [`SEGMENT_BINS`] bins the null of `z`
//! is `Gamma(n_eff, n_axes / n_eff)`, `n_eff` the effective number of
//! independent axes from the axes' coherence over the nearby reference
//! bins (`effective_axes`; 3 for independent axes, 1 for one source seen
//! by all), and the cap is its `line_cap_tail` quantile. Measured on the
//! independent generator's knocks (shared by the axes): false alarms 2.0 %
//! with `Gamma(3, 1)`, 1.5 % with the coherence (N = 200).
//!
//! Lines at least three bins apart are independent under noise, so given
//! the floor `T` is a sum of `K` independent capped Gamma variables with
//! mean `K mu_c` and variance `K v_c`, where (with `Z ~ Gamma(n, 1)`, `G_n`
//! its CDF) `mu_c = n G_{n+1}(c) + c (1 - G_n(c))` and
//! `E min(Z, c)^2 = n (n + 1) G_{n+2}(c) + c^2 (1 - G_n(c))` (scaled for
//! the segment's shape). The floor's error is taken out by comparing each
//! segment's lines with its reference bins (noise-only bins: no shaft
//! harmonic near, nothing excluded), read and capped alike: the statistic
//! is the mean capped power of the lines less that of their segments'
//! references, its variance the lines' plus the references' mean's (Hann
//! neighbours correlated, [`HANN_POWER_CORRELATION_LAG1`]), scaled by the
//! references' level. The null is the Gamma matched to that mean (0),
//! variance and skewness ([`super::Null::ShiftedGamma`]): exact in the
//! noise-only limit of many lines.

//!
//! # Which mesh: the axes' direction
//! On a shaft with a gear in each of two stages, both gears' faults
//! modulate at the shaft's rate, and both stages' combs hold the same
//! shaft harmonics. What tells the meshes apart is the path: each mesh
//! reaches the triaxial sensor through its own transfer path, so its
//! carriers have their own ratio of power across the axes, and the
//! sidebands that modulating that mesh makes come through the same path
//! (near their carrier in frequency, the path's response is the carrier's).
//! Per stage `s` and mesh harmonic `h` the direction `d_{s,h}` is the
//! carrier's power over the floor per axis, summing to 1 (carriers at least
//! [`DIRECTION_MIN_CARRIER_SNR`] over the floor, not coincident with the
//! other stage's). Each comb line of the shaft whose nearest harmonic in
//! every stage is such a carrier gives its excess power per axis over the
//! segment's reference floor, `e_a = |X_a|^2 - f_a` (variance
//! `f_a^2 + 2 e_a f_a`, a line in Gaussian noise); grouped by their nearest
//! harmonic of stage `s`, the sums `E_{s,h}` are fitted by `lambda_h
//! d_{s,h}` (`lambda_h >= 0`, weighted least squares), and the residual
//! chi-square over the harmonics has `n_axes - 1` degrees of freedom per
//! harmonic under the hypothesis that stage `s` carries the sidebands. Both
//! stages fit the same lines; [`super::fuse`] names the gear whose fit is
//! decisively the better and itself within its null ([`DirectionFit`]). A
//! fault whose sidebands do not come through one mesh's path alone (impacts
//! ringing a housing resonance every axis sees; the torsional dynamics
//! carrying one mesh's modulation into the other, as the project's model
//! does) fits neither, and the naming falls back to the stage contrast
//! below.

use super::{Backing, Evidence, EvidenceInput, EvidenceKind, Null};
use crate::sidebands::MeshSpec;
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, Gamma};

/// Options of [`comb_evidence`], defaults documented per field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CombOptions {
    /// Smallest sideband order counted (default 3). First orders are what
    /// eccentricity gives by amplitude modulation; its phase modulation of
    /// index `beta` at the shaft rate moves mesh harmonic `h` by `h beta`,
    /// whose second-order sidebands have relative amplitude about
    /// `(h beta)^2 / 8`: -30 dB at the tenth harmonic for 0.05 rad, visible
    /// over a strong carrier, while the third order is 20 dB lower. Measured
    /// on the independent generator: order 2 counted gave 2 false alarms in
    /// 24 healthy recordings with eccentricity.
    pub min_order: usize,
    /// Upper-tail probability of one noise line at which a line's
    /// normalised power is capped (default 1e-3: about once per comb of a
    /// thousand lines, the comb's size at the bench point).
    pub line_cap_tail: f64,
    /// Half-width in bins around a mesh harmonic within which no comb
    /// line is read (default 2: the Hann main lobe).
    pub mesh_exclusion_bins: f64,
    /// A comb line within this many bins of another shaft's harmonic is
    /// shared and not counted (default 1.5: beyond it an on-bin Hann line
    /// leaks nothing into the bin read).
    pub shared_bins: f64,
    /// Half-width in bins around a first-order sideband of any shaft at any
    /// mesh harmonic within which no line is read (default 2).
    pub first_order_exclusion_bins: f64,
    /// A reference (noise-only) bin is farther than this from every harmonic
    /// of every shaft, in bins (default 2.5: the Hann main lobe plus the
    /// half-bin grid offset).
    pub reference_clearance_bins: f64,
    /// Highest order counted by the near-order statistic used to tell which
    /// mesh carries the fault (default 6, the sideband energy ratio's pairs).
    pub near_max_order: usize,
}

impl Default for CombOptions {
    fn default() -> Self {
        Self {
            min_order: 3,
            line_cap_tail: 1e-3,
            mesh_exclusion_bins: 2.0,
            shared_bins: 1.5,
            first_order_exclusion_bins: 2.0,
            reference_clearance_bins: 2.5,
            near_max_order: 6,
        }
    }
}

/// How strongly one stage's mesh carries a shaft's sidebands: the
/// near-order (`min_order..=near_max_order`) sideband power in excess of
/// the floor, over the power of the mesh harmonics it surrounds. For a
/// fault that modulates this stage's mesh it estimates the squared
/// modulation depth; for a fault on the shaft's other gear it is the
/// other mesh's sidebands that happen to fall here, relative to this
/// mesh's carriers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageModulation {
    /// Shaft.
    pub shaft: String,
    /// Stage index.
    pub stage_index: usize,
    /// Gear of the stage on the shaft.
    pub gear: u32,
    /// Near-order sideband lines read.
    pub lines: usize,
    /// Excess sideband power over the carriers' power (dimensionless).
    pub modulation_power_ratio: f64,
    /// Excess of the near-order capped comb over its null mean, in null sd.
    pub excess_sd: f64,
    /// On a shaft with gears in two stages: how far the shaft's sideband
    /// excess across the axes is from this stage's carriers' axis
    /// directions ([`DirectionFit`]); `None` for one axis, one stage, or
    /// no usable line.
    pub direction: Option<DirectionFit>,
}

/// The fit of a shaft's sideband excess across axes to one stage's carrier
/// directions (module docs, "Which mesh: the axes' direction"): the
/// residual chi-square of `E_h ~ lambda_h d_h` over that stage's mesh
/// harmonics `h` (one free scale `lambda_h >= 0` each), and its degrees of
/// freedom (`n_axes - 1` per harmonic).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DirectionFit {
    /// Residual chi-square (dimensionless).
    pub chi2: f64,
    /// Degrees of freedom of `chi2`.
    pub dof: usize,
    /// Sideband lines used (the same lines for both stages of the shaft).
    pub lines: usize,
}

/// One line of a comb: where it is read.
#[derive(Debug, Clone, Copy)]
struct CombLine {
    bin: usize,
    freq_hz: f64,
    order: i32,
    stage_index: usize,
    harmonic: usize,
}

/// Mean, variance and third central moment of `min(Z, c)`, `Z ~ Gamma(n, 1)`:
/// `E min(Z, c)^r = n (n+1) .. (n+r-1) G_{n+r}(c) + c^r (1 - G_n(c))`.
fn capped_gamma_moments3(n: f64, c: f64) -> (f64, f64, f64) {
    let g = |shape: f64| Gamma::new(shape, 1.0).map_or(1.0, |d| d.cdf(c));
    let tail = 1.0 - g(n);
    let e1 = n * g(n + 1.0) + c * tail;
    let e2 = n * (n + 1.0) * g(n + 2.0) + c * c * tail;
    let e3 = n * (n + 1.0) * (n + 2.0) * g(n + 3.0) + c * c * c * tail;
    let var = (e2 - e1 * e1).max(0.0);
    let k3 = e3 - 3.0 * e1 * e2 + 2.0 * e1 * e1 * e1;
    (e1, var, k3)
}

/// The cap `c`: the `Gamma(n, 1)` quantile exceeded with probability `tail`.
fn line_cap(n: f64, tail: f64) -> f64 {
    Gamma::new(n, 1.0).map_or(f64::INFINITY, |d| d.inverse_cdf(1.0 - tail))
}

/// Per segment of [`SEGMENT_BINS`] bins: the sum and count of the capped
/// normalised power of the reference bins (noise-only bins: no shaft
/// harmonic near, nothing excluded).
struct Reference {
    sum: Vec<f64>,
    count: Vec<usize>,
    /// Per segment, `count + 2 (rho_1 pairs_1 + rho_2 pairs_2)`: the
    /// variance of the segment's sum in units of one bin's, with the
    /// reference pairs one and two bins apart correlated as Hann bins are.
    sum_variance_units: Vec<f64>,
    /// Mean capped power of all reference bins over its null mean (the
    /// level that scales the capped variance, 1 for a perfect floor).
    level: f64,
    /// Per segment: the cap `c_s` and the variance and third central
    /// moment of `min(z, c_s)` under that segment's null shape
    /// ([`SegmentShape`]).
    shape: Vec<SegmentShape>,
}

/// The null distribution of the combined normalised power `z` in one
/// segment: `Gamma(n_eff, n_axes / n_eff)` (mean `n_axes`), with `n_eff`
/// the effective number of independent axes ([`effective_axes`]).
#[derive(Debug, Clone, Copy)]
struct SegmentShape {
    /// Cap of a line's `z`.
    cap: f64,
    /// Mean, variance and third central moment of `min(z, cap)`.
    moments: (f64, f64, f64),
}

impl SegmentShape {
    fn new(n_axes: f64, n_eff: f64, tail: f64) -> Self {
        let scale = n_axes / n_eff;
        let unit_cap = line_cap(n_eff, tail);
        let (e1, v, k3) = capped_gamma_moments3(n_eff, unit_cap);
        Self {
            cap: unit_cap * scale,
            moments: (e1 * scale, v * scale * scale, k3 * scale.powi(3)),
        }
    }
}

/// Bins per segment of the reference comparison: small enough that the
/// floor's error is nearly constant within one (it is a median over
/// +-256 bins), large enough to hold dozens of reference bins.
pub const SEGMENT_BINS: usize = 128;
/// Correlation of the noise powers of two Hann-windowed bins one apart
/// (dimensionless): the window's spectral kernel is (-1/4, 1/2, -1/4), so
/// adjacent complex bins correlate by (2 x 1/8) / (3/8) = 2/3, and their
/// powers (exponential) by its square, 4/9.
pub const HANN_POWER_CORRELATION_LAG1: f64 = 4.0 / 9.0;
/// The same two bins apart: complex correlation (1/16)/(3/8) = 1/6, power 1/36.
pub const HANN_POWER_CORRELATION_LAG2: f64 = 1.0 / 36.0;
/// Below this skewness the comb's null is the normal (a Gamma of shape
/// 4/skew^2 > 4e6 is normal to the precision of any p-value read).
const MIN_SKEWNESS: f64 = 1e-3;
/// Fewest reference bins for a segment's comb lines to be compared.
pub const MIN_SEGMENT_REFERENCE_BINS: usize = 8;

/// The comb statistic over `lines` against the reference bins: the mean
/// over lines of `min(z, c)` minus the mean of the reference bins of the
/// line's segment, with its normal null (module docs). Returns the
/// statistic, its null, its excess in null sd, and the lines used.
fn comb_vs_reference(
    spec: &crate::sidebands::CombinedSpectrum,
    lines: &[CombLine],
    weight: impl Fn(&CombLine) -> f64,
    reference: &Reference,
) -> Option<(f64, Null, f64, usize)> {
    let n_seg = reference.count.len();
    // Per segment: sum of w x, sum of w, sum of w^2, lines.
    let mut wx = vec![0.0; n_seg];
    let mut w1 = vec![0.0; n_seg];
    let mut w2 = vec![0.0; n_seg];
    let mut w3 = vec![0.0; n_seg];
    let mut count = vec![0usize; n_seg];
    for l in lines {
        let w = weight(l);
        if !w.is_finite() || w <= 0.0 {
            continue;
        }
        let s = l.bin / SEGMENT_BINS;
        wx[s] += w * spec.z[l.bin].min(reference.shape[s].cap);
        w1[s] += w;
        w2[s] += w * w;
        w3[s] += w * w * w;
        count[s] += 1;
    }
    let (mut diff, mut var, mut w_total, mut used) = (0.0, 0.0, 0.0, 0usize);
    let mut cube = 0.0;
    for s in 0..n_seg {
        let r = reference.count[s];
        if count[s] == 0 || r < MIN_SEGMENT_REFERENCE_BINS {
            continue;
        }
        let rf = r as f64;
        let (_, v_s, k3_s) = reference.shape[s].moments;
        diff += wx[s] - w1[s] * reference.sum[s] / rf;
        var += v_s * (w2[s] + w1[s] * w1[s] * reference.sum_variance_units[s] / (rf * rf));
        cube += k3_s * w3[s];
        w_total += w1[s];
        used += count[s];
    }
    if used == 0 || !w_total.is_finite() || w_total <= 0.0 {
        return None;
    }
    let statistic = diff / w_total;
    let level = reference.level;
    let sd = (level * level * var).sqrt() / w_total;
    if !sd.is_finite() || sd <= 0.0 {
        return None;
    }
    // The lines' weighted sum of capped Gamma powers is skewed to the right
    // (the references' mean is nearly normal and adds none): with few
    // effective lines (a carrier weighting concentrated on one harmonic) a
    // normal tail is too light, so the null is the Gamma matched to the
    // mean (0), variance and skewness.
    let third = level.powi(3) * cube / w_total.powi(3);
    let skew = third / sd.powi(3);
    let null = if skew > MIN_SKEWNESS {
        let shape = 4.0 / (skew * skew);
        let scale = sd * skew / 2.0;
        Null::ShiftedGamma {
            shape,
            scale,
            shift: -shape * scale,
        }
    } else {
        Null::Normal { mean: 0.0, sd }
    };
    Some((statistic, null, statistic / sd, used))
}

/// Sideband comb evidence of every shaft, plus the per-stage modulation
/// that tells which mesh carries a shaft's sidebands.
///
/// `specs`: the mesh harmonics below Nyquist ([`crate::sidebands::mesh_specs`]).
pub fn comb_evidence(
    input: &EvidenceInput,
    specs: &[MeshSpec],
    opts: &CombOptions,
) -> (Vec<Evidence>, Vec<StageModulation>) {
    let spec = input.spectrum;
    let df = spec.freq_step_hz;
    let n_bins = spec.len();
    if n_bins < 8 || df <= 0.0 {
        return (Vec::new(), Vec::new());
    }
    let nyquist_hz = ((n_bins - 1) as f64 * df).min(input.faithful_band_hz);
    let kin = input.kinematics;
    let mesh_hz: Vec<f64> = specs.iter().map(|s| s.expected_hz).collect();
    // First-order sideband positions of every shaft at every mesh harmonic.
    let first_order_hz: Vec<f64> = specs
        .iter()
        .flat_map(|s| {
            s.shafts
                .iter()
                .flat_map(move |(_, _, fr)| [s.expected_hz - fr, s.expected_hz + fr])
        })
        .collect();
    // Bins where no comb line is read, marked once (O(1) per line).
    let mark = |mask: &mut [bool], list: &mut dyn Iterator<Item = f64>, half_bins: f64| {
        for f in list {
            let lo = ((f / df) - half_bins).ceil().max(0.0) as usize;
            let hi = ((f / df) + half_bins).floor();
            if hi < 0.0 {
                continue;
            }
            for e in mask.iter_mut().take((hi as usize + 1).min(n_bins)).skip(lo) {
                *e = true;
            }
        }
    };
    let mut excluded = vec![false; n_bins];
    // Nothing above the faithful band is read, neither line nor reference.
    let faithful_bin = ((nyquist_hz / df).floor().max(0.0) as usize).min(n_bins);
    excluded[faithful_bin..].iter_mut().for_each(|e| *e = true);
    mark(
        &mut excluded,
        &mut mesh_hz.iter().copied(),
        opts.mesh_exclusion_bins,
    );
    // Around strong lines the floor holds their modelled window leakage
    // (sidebands::LEAKAGE_MARGIN times the Hann bound), which depresses z
    // there; such bins are neither comb lines nor references.
    for &f in mesh_hz.iter().chain(input.discounted_hz) {
        let clearance = leakage_clearance_bins(spec, f, n_axes_of(spec));
        mark(&mut excluded, &mut std::iter::once(f), clearance);
    }
    mark(
        &mut excluded,
        &mut first_order_hz.iter().copied(),
        opts.first_order_exclusion_bins,
    );
    mark(
        &mut excluded,
        &mut input.discounted_hz.iter().copied(),
        opts.mesh_exclusion_bins + 1.0,
    );
    // Where an estimated profile's error is (`tracking_error_band_hz`):
    // neither comb lines nor references.
    if input.tracking_error_band_hz > 0.0 {
        mark(
            &mut excluded,
            &mut mesh_hz.iter().copied(),
            input.tracking_error_band_hz / df,
        );
    }
    for &(lo, hi) in input.discounted_bands_hz {
        let half_bins = 0.5 * (hi - lo) / df;
        mark(
            &mut excluded,
            &mut std::iter::once(0.5 * (lo + hi)),
            half_bins,
        );
    }
    let n_axes = spec.n_axes.max(1) as f64;

    // Reference bins: nothing excluded and no harmonic of any shaft within
    // the synchronous tolerance, from the lowest comb line up.
    let mut synchronous = excluded.clone();
    for s in &kin.shafts {
        if s.freq_hz > 0.0 {
            let k_max = (nyquist_hz / s.freq_hz).floor() as usize;
            mark(
                &mut synchronous,
                &mut (1..=k_max).map(|k| k as f64 * s.freq_hz),
                opts.reference_clearance_bins,
            );
        }
    }
    let n_seg = n_bins.div_ceil(SEGMENT_BINS);
    let axis_spectra = AxisSpectra::new(input);
    let n_eff = effective_axes(input, axis_spectra.as_ref(), &synchronous, n_seg);
    let mut reference = Reference {
        sum: vec![0.0; n_seg],
        count: vec![0; n_seg],
        sum_variance_units: vec![0.0; n_seg],
        level: 1.0,
        shape: n_eff
            .iter()
            .map(|&e| SegmentShape::new(n_axes, e, opts.line_cap_tail))
            .collect(),
    };
    let (mut ref_total, mut ref_mean_total) = (0.0, 0.0);
    for (b, &sync) in synchronous.iter().enumerate().skip(1) {
        if !sync {
            let shape = &reference.shape[b / SEGMENT_BINS];
            let v = spec.z[b].min(shape.cap);
            reference.sum[b / SEGMENT_BINS] += v;
            reference.count[b / SEGMENT_BINS] += 1;
            ref_total += v;
            ref_mean_total += shape.moments.0;
        }
    }
    if ref_mean_total > 0.0 {
        reference.level = ref_total / ref_mean_total;
    }
    for (b, &sync) in synchronous.iter().enumerate().skip(1) {
        if sync {
            continue;
        }
        let seg = b / SEGMENT_BINS;
        let mut units = 1.0;
        for (lag, rho) in [
            (1, HANN_POWER_CORRELATION_LAG1),
            (2, HANN_POWER_CORRELATION_LAG2),
        ] {
            if b + lag < n_bins && !synchronous[b + lag] && (b + lag) / SEGMENT_BINS == seg {
                units += 2.0 * rho;
            }
        }
        reference.sum_variance_units[seg] += units;
    }

    // A mesh harmonic within the exclusion width of another stage's: its
    // sidebands cannot be attributed to one stage.
    let coincident = |stage: usize, h: usize| {
        specs
            .iter()
            .find(|s| s.stage_index == stage && s.harmonic == h)
            .is_some_and(|s| {
                specs.iter().any(|o| {
                    o.stage_index != stage
                        && (o.expected_hz - s.expected_hz).abs() <= opts.mesh_exclusion_bins * df
                })
            })
    };
    let mut evidence = Vec::new();
    let mut modulation = Vec::new();
    for shaft in &kin.shafts {
        let fs = shaft.freq_hz;
        // Shafts resolvable from their neighbours need their lines 3 bins apart.
        if fs.is_nan() || fs <= 3.0 * df {
            continue;
        }
        let others: Vec<f64> = kin
            .shafts
            .iter()
            .filter(|o| o.shaft != shaft.shaft)
            .map(|o| o.freq_hz)
            .collect();
        let shared = |f: f64| {
            others.iter().any(|fo| {
                let k = (f / fo).round();
                k >= 1.0 && (f - k * fo).abs() <= opts.shared_bins * df
            })
        };
        // The stages this shaft meshes in, with its gear's tooth count.
        let stages: Vec<(usize, i64)> = kin
            .meshes
            .iter()
            .filter_map(|m| {
                let gear = if m.driving_shaft == shaft.shaft {
                    m.driving_gear
                } else if m.driven_shaft == shaft.shaft {
                    m.driven_gear
                } else {
                    return None;
                };
                let teeth = input.gearbox.gear(gear).map_or(0, |g| g.teeth) as i64;
                (teeth > 2 * opts.min_order as i64).then_some((m.stage_index, teeth))
            })
            .collect();
        let has_harmonic = |stage: usize, h: i64| {
            specs
                .iter()
                .any(|s| s.stage_index == stage && s.harmonic as i64 == h)
        };
        // Every harmonic k of the shaft rate, assigned to the nearest mesh
        // harmonic (in shaft orders) of the stages the shaft meshes in.
        let k_max = ((nyquist_hz - opts.mesh_exclusion_bins * df) / fs).floor() as i64;
        let mut lines: Vec<CombLine> = Vec::new();
        for k in 1..=k_max {
            let nearest = stages
                .iter()
                .filter_map(|&(stage, teeth)| {
                    let h = (k as f64 / teeth as f64).round() as i64;
                    let j = k - h * teeth;
                    (h >= 1 && 2 * j.abs() < teeth && has_harmonic(stage, h)).then_some((
                        j.abs(),
                        j,
                        stage,
                        h,
                    ))
                })
                .min();
            let Some((abs_j, j, stage, h)) = nearest else {
                continue;
            };
            if abs_j < opts.min_order as i64 {
                continue;
            }
            let f = k as f64 * fs;
            let bin = (f / df).round() as usize;
            if f <= opts.mesh_exclusion_bins * df || bin >= n_bins || excluded[bin] || shared(f) {
                continue;
            }
            lines.push(CombLine {
                bin,
                freq_hz: f,
                order: j as i32,
                stage_index: stage,
                harmonic: h as usize,
            });
        }
        if lines.is_empty() {
            continue;
        }
        let Some((statistic, null, excess, used)) =
            comb_vs_reference(spec, &lines, |_| 1.0, &reference)
        else {
            continue;
        };
        // The strongest lines back the evidence in the report.
        let mut strongest: Vec<&CombLine> = lines.iter().collect();
        strongest.sort_by(|a, b| spec.z[b.bin].total_cmp(&spec.z[a.bin]));
        let backing = strongest
            .iter()
            .take(BACKING_LINES)
            .map(|l| Backing::Line {
                freq_hz: l.freq_hz,
                order: l.order,
                snr_db: 10.0 * (spec.z[l.bin] / n_axes).max(f64::MIN_POSITIVE).log10(),
            })
            .collect();
        evidence.push(Evidence::new(
            EvidenceKind::SidebandComb,
            shaft.shaft.clone(),
            None,
            None,
            format!("mean capped comb power over reference bins ({used} lines)"),
            statistic,
            null,
            excess,
            backing,
        ));

        // Which mesh carries it: near orders only, per stage.
        for m in kin
            .meshes
            .iter()
            .filter(|m| m.driving_shaft == shaft.shaft || m.driven_shaft == shaft.shaft)
        {
            let gear = if m.driving_shaft == shaft.shaft {
                m.driving_gear
            } else {
                m.driven_gear
            };
            let near_lines: Vec<CombLine> = lines
                .iter()
                .filter(|l| {
                    l.stage_index == m.stage_index
                        && l.order.unsigned_abs() as usize <= opts.near_max_order
                        && !coincident(l.stage_index, l.harmonic)
                })
                .copied()
                .collect();
            if near_lines.is_empty() {
                continue;
            }
            let near_excess =
                comb_vs_reference(spec, &near_lines, |_| 1.0, &reference).map_or(0.0, |r| r.2);
            // Carrier-weighted comb of this stage: each line weighted by
            // its mesh harmonic's power over the floor minus one, the
            // expected excess of an amplitude or phase modulation of this
            // mesh (its sidebands scale with their carrier).
            let staged: Vec<CombLine> = lines
                .iter()
                .filter(|l| {
                    l.stage_index == m.stage_index && !coincident(l.stage_index, l.harmonic)
                })
                .copied()
                .collect();
            let carrier_excess = |l: &CombLine| {
                specs
                    .iter()
                    .find(|s| s.stage_index == l.stage_index && s.harmonic == l.harmonic)
                    .map_or(0.0, |s| {
                        (carrier_z_at(spec, s.expected_hz) / n_axes - 1.0).max(0.0)
                    })
            };
            if let Some((statistic, null, excess, used)) =
                comb_vs_reference(spec, &staged, carrier_excess, &reference)
            {
                evidence.push(Evidence::new(
                    EvidenceKind::SidebandComb,
                    shaft.shaft.clone(),
                    Some(m.stage_index),
                    Some(gear),
                    format!(
                        "carrier-weighted comb power of stage {} over reference bins ({used} lines)",
                        m.stage_index + 1
                    ),
                    statistic,
                    null,
                    excess,
                    Vec::new(),
                ));
            }
            let excess_power: f64 = near_lines
                .iter()
                .map(|l| (spec.amplitude[l.bin].powi(2) - spec.noise_power[l.bin]).max(0.0))
                .sum();
            let mut harmonics: Vec<usize> = near_lines.iter().map(|l| l.harmonic).collect();
            harmonics.sort_unstable();
            harmonics.dedup();
            let carrier_power: f64 = specs
                .iter()
                .filter(|s| s.stage_index == m.stage_index && harmonics.contains(&s.harmonic))
                .map(|s| carrier_power_at(spec, s.expected_hz))
                .sum();
            modulation.push(StageModulation {
                shaft: shaft.shaft.clone(),
                stage_index: m.stage_index,
                gear,
                lines: near_lines.len(),
                modulation_power_ratio: if carrier_power > 0.0 {
                    excess_power / carrier_power
                } else {
                    0.0
                },
                excess_sd: near_excess,
                direction: None,
            });
        }
        // Which mesh carries it: the axes' direction.
        if let (Some(axes), [_, _, ..]) = (&axis_spectra, stages.as_slice()) {
            let stage_list: Vec<usize> = stages.iter().map(|s| s.0).collect();
            let fits = stage_directions(
                spec,
                axes,
                &synchronous,
                specs,
                &stage_list,
                &lines,
                &coincident,
            );
            for (stage, fit) in stage_list.iter().zip(fits) {
                if let Some(m) = modulation
                    .iter_mut()
                    .find(|m| m.shaft == shaft.shaft && m.stage_index == *stage)
                {
                    m.direction = fit;
                }
            }
        }
    }
    (evidence, modulation)
}

/// Smallest combined power of a mesh harmonic over the floor, per axis
/// (dimensionless, 20 dB), for its axis direction to be a reference: the
/// floor's share of each axis' carrier power is then about 1 %, and the
/// direction's error from the noise a few percent.
pub const DIRECTION_MIN_CARRIER_SNR: f64 = 100.0;

/// Per stage of `stages`, the fit of the sideband excess of `lines` across
/// axes to that stage's carriers' directions (module docs, "Which mesh:
/// the axes' direction"). Every stage uses the same lines: those whose
/// nearest harmonic in every stage is a usable carrier (not coincident with
/// another stage's, at least [`DIRECTION_MIN_CARRIER_SNR`] over the floor).
fn stage_directions(
    spec: &crate::sidebands::CombinedSpectrum,
    axes: &AxisSpectra,
    reference_mask: &[bool],
    specs: &[MeshSpec],
    stages: &[usize],
    lines: &[CombLine],
    coincident: &dyn Fn(usize, usize) -> bool,
) -> Vec<Option<DirectionFit>> {
    let n_axes = axes.bins.len();
    let n_bins = reference_mask.len();
    let n_seg = n_bins.div_ceil(SEGMENT_BINS);
    let none = vec![None; stages.len()];
    if n_axes < 2 {
        return none;
    }
    // Per segment and axis the mean power of the reference bins: the floor.
    let mut floor = vec![vec![0.0; n_axes]; n_seg];
    let mut count = vec![0usize; n_seg];
    for b in 1..n_bins {
        if reference_mask[b] {
            continue;
        }
        let s = b / SEGMENT_BINS;
        for (a, x) in axes.bins.iter().enumerate() {
            floor[s][a] += x[b].norm_sqr();
        }
        count[s] += 1;
    }
    for (f, &c) in floor.iter_mut().zip(&count) {
        if c >= MIN_SEGMENT_REFERENCE_BINS {
            f.iter_mut().for_each(|v| *v /= c as f64);
        } else {
            f.iter_mut().for_each(|v| *v = f64::NAN);
        }
    }
    let floor_at = |b: usize| floor.get(b / SEGMENT_BINS).filter(|f| f[0].is_finite());
    // A stage's usable carrier at harmonic h: its axis direction
    // (excess power per axis, summing to 1).
    let carrier_direction = |stage: usize, h: usize| -> Option<Vec<f64>> {
        let m = specs
            .iter()
            .find(|s| s.stage_index == stage && s.harmonic == h)?;
        if coincident(stage, h) {
            return None;
        }
        let c = (m.expected_hz / spec.freq_step_hz).round() as usize;
        let lo = c.saturating_sub(2);
        let hi = (c + 2).min(n_bins - 1);
        let peak = (lo..=hi).max_by(|&a, &b| spec.z[a].total_cmp(&spec.z[b]))?;
        if spec.z[peak] / (n_axes as f64) < DIRECTION_MIN_CARRIER_SNR {
            return None;
        }
        let f = floor_at(peak)?;
        let d: Vec<f64> = (0..n_axes)
            .map(|a| (axes.bins[a][peak].norm_sqr() - f[a]).max(0.0))
            .collect();
        let total: f64 = d.iter().sum();
        (total > 0.0).then(|| d.iter().map(|v| v / total).collect())
    };
    let fundamental_hz: Vec<Option<f64>> = stages
        .iter()
        .map(|&st| {
            specs
                .iter()
                .find(|s| s.stage_index == st && s.harmonic == 1)
                .map(|s| s.expected_hz)
        })
        .collect();
    // Per stage: harmonic -> (carrier direction, summed excess, variance).
    type Group = (Vec<f64>, Vec<f64>, Vec<f64>);
    let mut groups: Vec<std::collections::BTreeMap<usize, Group>> =
        vec![std::collections::BTreeMap::new(); stages.len()];
    let mut used = 0usize;
    'line: for l in lines {
        let Some(f) = floor_at(l.bin) else { continue };
        let mut nearest = Vec::with_capacity(stages.len());
        for (i, &st) in stages.iter().enumerate() {
            let Some(fm) = fundamental_hz[i] else {
                return none;
            };
            let h = (l.freq_hz / fm).round() as usize;
            if h == 0 {
                continue 'line;
            }
            if let std::collections::btree_map::Entry::Vacant(slot) = groups[i].entry(h) {
                let Some(d) = carrier_direction(st, h) else {
                    continue 'line;
                };
                slot.insert((d, vec![0.0; n_axes], vec![0.0; n_axes]));
            }
            nearest.push(h);
        }
        for (i, h) in nearest.into_iter().enumerate() {
            let g = groups[i].get_mut(&h).expect("inserted above");
            for (a, (axis, &fa)) in axes.bins.iter().zip(f).enumerate() {
                let e = axis[l.bin].norm_sqr() - fa;
                g.1[a] += e;
                // Power of a line plus Gaussian noise: variance f^2 + 2 s f.
                g.2[a] += fa * fa + 2.0 * e.max(0.0) * fa;
            }
        }
        used += 1;
    }
    if used == 0 {
        return none;
    }
    groups
        .iter()
        .map(|g| {
            let (mut chi2, mut dof) = (0.0, 0usize);
            for (d, e, v) in g.values() {
                if v.iter().any(|v| *v <= 0.0) {
                    continue;
                }
                let num: f64 = (0..n_axes).map(|a| e[a] * d[a] / v[a]).sum();
                let den: f64 = (0..n_axes).map(|a| d[a] * d[a] / v[a]).sum();
                let lambda = if den > 0.0 { (num / den).max(0.0) } else { 0.0 };
                chi2 += (0..n_axes)
                    .map(|a| (e[a] - lambda * d[a]).powi(2) / v[a])
                    .sum::<f64>();
                dof += n_axes - 1;
            }
            (dof > 0).then_some(DirectionFit {
                chi2,
                dof,
                lines: used,
            })
        })
        .collect()
}

/// The axes' complex Hann spectra (periodic Hann, mean removed, as the
/// combined spectrum's), computed once for the coherence
/// ([`effective_axes`]) and the sidebands' direction ([`stage_directions`]).
struct AxisSpectra {
    bins: Vec<Vec<rustfft::num_complex::Complex<f64>>>,
}

impl AxisSpectra {
    /// `None` for fewer than two axes, or channels that do not match the
    /// combined spectrum's length or axis count.
    fn new(input: &EvidenceInput) -> Option<Self> {
        use rayon::prelude::*;
        let n_axes = input.channels.len();
        if n_axes < 2 || n_axes != input.spectrum.n_axes {
            return None;
        }
        let n = input.channels.iter().map(|c| c.len()).min().unwrap_or(0);
        if n / 2 + 1 != input.spectrum.len() || n < 16 {
            return None;
        }
        let fwd = crate::dsp::plans::RealPlans.plan_fft_forward(n);
        let bins = input
            .channels
            .par_iter()
            .map(|ch| {
                let mean = ch[..n].iter().sum::<f64>() / n as f64;
                let mut buf: Vec<f64> = ch[..n]
                    .iter()
                    .enumerate()
                    .map(|(i, x)| {
                        let w =
                            0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos();
                        (x - mean) * w
                    })
                    .collect();
                let mut out = fwd.make_output_vec();
                fwd.process(&mut buf, &mut out)
                    .expect("buffer lengths come from the plan");
                out
            })
            .collect();
        Some(Self { bins })
    }
}

/// Segments on each side of a segment whose reference bins estimate its
/// cross-axis coherence: three segments (7.7 Hz at the bench's 0.02 Hz
/// bins) hold about a hundred reference bins, enough for the squared
/// coherence of independent axes to read about 0.01.
pub const COHERENCE_NEIGHBOUR_SEGMENTS: usize = 1;

/// Per segment, the effective number of independent axes of the combined
/// normalised power `z = sum_a |X_a|^2 / f_a` under the noise of the
/// reference bins near it.
///
/// `z` is Gamma(n_axes, 1) only when the axes' noise is independent. A
/// source seen by every axis (a knock rings the housing, and every axis
/// sees it; machine noise is mostly such sources) makes the normalised
/// axis spectra `y_a = X_a / sqrt(f_a)` coherent, with coherence matrix
/// `R`; `z = y^H y` is then a sum of exponentials weighted by the
/// eigenvalues of `R`, whose Satterthwaite match is
/// `Gamma(n_eff, n_axes / n_eff)`, `n_eff = (tr R)^2 / tr R^2
/// = n^2 / (n + sum_{a != b} |gamma_ab|^2)`: 3 for three independent axes,
/// 1 for one source seen by all, whose `z` is three times an exponential
/// and exceeds the independent axes' 1e-3 cap 24 times as often.
///
/// `|gamma_ab|^2` is estimated from the axes' Hann spectra over the
/// reference bins of the segment and its [`COHERENCE_NEIGHBOUR_SEGMENTS`]
/// neighbours, less its bias `1 / N` for `N` effectively independent bins
/// (adjacent Hann bins count as `1 + 2 (4/9)` together). One axis, or too
/// few reference bins, gives `n_axes`.
fn effective_axes(
    input: &EvidenceInput,
    spectra: Option<&AxisSpectra>,
    reference_mask: &[bool],
    n_seg: usize,
) -> Vec<f64> {
    let n_axes = input.channels.len();
    let full = vec![input.spectrum.n_axes.max(1) as f64; n_seg];
    let Some(AxisSpectra { bins: spectra }) = spectra else {
        return full;
    };
    if n_axes < 2 {
        return full;
    }
    let n_bins = reference_mask.len();
    // Per segment: sums of |X_a|^2 and X_a conj(X_b) over its reference
    // bins, and the bins' count and correlated-pair count.
    let pairs: Vec<(usize, usize)> = (0..n_axes)
        .flat_map(|a| (a + 1..n_axes).map(move |b| (a, b)))
        .collect();
    let mut power = vec![vec![0.0; n_axes]; n_seg];
    let mut cross = vec![vec![rustfft::num_complex::Complex::<f64>::default(); pairs.len()]; n_seg];
    let mut units = vec![0.0; n_seg];
    let mut count = vec![0usize; n_seg];
    for b in 1..n_bins {
        if reference_mask[b] {
            continue;
        }
        let s = b / SEGMENT_BINS;
        for a in 0..n_axes {
            power[s][a] += spectra[a][b].norm_sqr();
        }
        for (p, &(a, c)) in pairs.iter().enumerate() {
            cross[s][p] += spectra[a][b] * spectra[c][b].conj();
        }
        count[s] += 1;
        units[s] += 1.0;
        if b + 1 < n_bins && !reference_mask[b + 1] {
            units[s] += 2.0 * HANN_POWER_CORRELATION_LAG1;
        }
    }
    let na = n_axes as f64;
    (0..n_seg)
        .map(|s| {
            let lo = s.saturating_sub(COHERENCE_NEIGHBOUR_SEGMENTS);
            let hi = (s + COHERENCE_NEIGHBOUR_SEGMENTS).min(n_seg - 1);
            let bins: usize = count[lo..=hi].iter().sum();
            let u: f64 = units[lo..=hi].iter().sum();
            if bins < MIN_SEGMENT_REFERENCE_BINS || u <= 0.0 {
                return na;
            }
            // Effectively independent bins.
            let n_ind = (bins * bins) as f64 / u;
            let mut off = 0.0;
            for (p, &(a, c)) in pairs.iter().enumerate() {
                let pa: f64 = power[lo..=hi].iter().map(|v| v[a]).sum();
                let pc: f64 = power[lo..=hi].iter().map(|v| v[c]).sum();
                let x: rustfft::num_complex::Complex<f64> =
                    cross[lo..=hi].iter().map(|v| v[p]).sum();
                if pa > 0.0 && pc > 0.0 {
                    let g2 = x.norm_sqr() / (pa * pc);
                    off += 2.0 * ((g2 - 1.0 / n_ind) / (1.0 - 1.0 / n_ind)).max(0.0);
                }
            }
            (na * na / (na + off)).clamp(1.0, na)
        })
        .collect()
}

/// Largest modelled leakage, as a fraction of the noise floor, in a bin that
/// is read (dimensionless): 1 % moves the mean normalised power of a
/// reference bin by 1 %, a tenth of the comb's null sd at the bench point.
pub const LEAKAGE_FLOOR_FRACTION: f64 = 0.01;

fn n_axes_of(spec: &crate::sidebands::CombinedSpectrum) -> f64 {
    spec.n_axes.max(1) as f64
}

/// Bins from a strong line at `freq_hz` beyond which its modelled leakage
/// `LEAKAGE_MARGIN z_peak / n_axes * b(d)^2` is below
/// [`LEAKAGE_FLOOR_FRACTION`] of the floor, with the Hann bound
/// `b(d) <= 1 / (pi d (d^2 - 1))` <= `1 / (pi (d^3 - d))`; at least 2 (the main lobe).
fn leakage_clearance_bins(
    spec: &crate::sidebands::CombinedSpectrum,
    freq_hz: f64,
    n_axes: f64,
) -> f64 {
    let c = (freq_hz / spec.freq_step_hz).round() as usize;
    if c >= spec.len() {
        return 2.0;
    }
    let lo = c.saturating_sub(2);
    let hi = (c + 2).min(spec.len() - 1);
    let z_peak = spec.z[lo..=hi].iter().copied().fold(0.0, f64::max);
    let ratio = crate::sidebands::LEAKAGE_MARGIN * z_peak / n_axes / LEAKAGE_FLOOR_FRACTION;
    if ratio <= 1.0 {
        return 2.0;
    }
    // b(d)^2 ratio < 1  <=>  pi (d^3 - d) > sqrt(ratio); d^3 bounds it from above.
    let d = (ratio.sqrt() / std::f64::consts::PI).cbrt() + 1.0;
    d.max(2.0)
}

/// Lines listed as backing per comb in the report.
const BACKING_LINES: usize = 8;

/// Normalised power `z` of the mesh line expected at `freq_hz`: the
/// largest within the Hann main lobe (+-2 bins).
fn carrier_z_at(spec: &crate::sidebands::CombinedSpectrum, freq_hz: f64) -> f64 {
    let c = (freq_hz / spec.freq_step_hz).round() as usize;
    if c >= spec.len() {
        return 0.0;
    }
    let lo = c.saturating_sub(2);
    let hi = (c + 2).min(spec.len() - 1);
    spec.z[lo..=hi].iter().copied().fold(0.0, f64::max)
}

/// Power of the mesh line expected at `freq_hz`: the largest combined
/// power within the Hann main lobe (+-2 bins), above the floor.
fn carrier_power_at(spec: &crate::sidebands::CombinedSpectrum, freq_hz: f64) -> f64 {
    let c = (freq_hz / spec.freq_step_hz).round() as usize;
    let lo = c.saturating_sub(2);
    let hi = (c + 2).min(spec.len().saturating_sub(1));
    (lo..=hi)
        .map(|b| (spec.amplitude[b].powi(2) - spec.noise_power[b]).max(0.0))
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capped_moments_tend_to_the_gamma_moments_without_cap() {
        let (m, v, k3) = capped_gamma_moments3(3.0, 1e6);
        // Gamma(3, 1): third central moment 2 n = 6.
        assert!((k3 - 6.0).abs() < 1e-6);
        assert!((m - 3.0).abs() < 1e-9 && (v - 3.0).abs() < 1e-6);
    }

    /// Sample rate (Hz) and length (samples) of the tests' bench records.
    const TEST_FS_HZ: f64 = 512.0;
    const TEST_N: usize = 25_600;

    /// [`comb_evidence`] on `channels` (bench at `kin`'s speed, `TEST_FS_HZ`):
    /// their Hann amplitude spectra combined (floors over +-256 bins, with
    /// the leakage of `strong_lines_hz` in the floor), nothing discounted.
    fn comb_on_bench(
        channels: &[Vec<f64>],
        gearbox: &crate::gearbox::Gearbox,
        kin: &crate::gearbox::Kinematics,
        specs: &[MeshSpec],
        strong_lines_hz: &[f64],
    ) -> (Vec<Evidence>, Vec<StageModulation>) {
        use crate::sidebands::CombinedSpectrum;
        use crate::spectrum::{AmplitudeOptions, SpectrumPlanner, Window};
        let mut planner = SpectrumPlanner::new();
        let aopts = AmplitudeOptions {
            window: Window::Hann,
            fft_len: None,
            remove_mean: true,
        };
        let axes: Vec<Vec<f64>> = channels
            .iter()
            .map(|c| {
                let mut a = Vec::new();
                planner
                    .amplitude_into(c, TEST_FS_HZ, &aopts, &mut a)
                    .unwrap();
                a
            })
            .collect();
        let n = channels[0].len();
        let spec = CombinedSpectrum::from_axes(
            &axes,
            TEST_FS_HZ / n as f64,
            Window::Hann,
            None,
            256,
            strong_lines_hz,
        );
        let refs: Vec<&[f64]> = channels.iter().map(|c| c.as_slice()).collect();
        let input = EvidenceInput {
            channels: &refs,
            sample_rate_hz: TEST_FS_HZ,
            kinematics: kin,
            gearbox,
            spectrum: &spec,
            discounted_hz: &[],
            discounted_bands_hz: &[],
            tracking_error_band_hz: 0.0,
            faithful_band_hz: TEST_FS_HZ / 2.0,
        };
        comb_evidence(&input, specs, &CombOptions::default())
    }

    /// Comb p-values of the shaft items (stage `None`) on pure noise made
    /// of one source seen by every axis (weights 1, 0.7, 0.5) plus
    /// independent noise of `indep_sd`, 50 s at 512 Hz, bench at 35 r/min.
    fn comb_p_values_on_noise(seeds: std::ops::Range<u64>, indep_sd: f64) -> Vec<f64> {
        use crate::sidebands::mesh_specs;
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let gearbox = crate::gearbox::Gearbox::seed_bench();
        let kin = gearbox.kinematics(35.0).unwrap();
        let specs = mesh_specs(
            &kin,
            TEST_FS_HZ / 2.0,
            crate::sidebands::SidebandOptions::default().max_harmonics,
        );
        let mut out = Vec::new();
        for seed in seeds {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let common: Vec<f64> = (0..TEST_N)
                .map(|_| StandardNormal.sample(&mut rng))
                .collect();
            let channels: Vec<Vec<f64>> = [1.0, 0.7, 0.5]
                .iter()
                .map(|w| {
                    common
                        .iter()
                        .map(|c| {
                            let e: f64 = StandardNormal.sample(&mut rng);
                            w * c + indep_sd * e
                        })
                        .collect()
                })
                .collect();
            let (items, _) = comb_on_bench(&channels, &gearbox, &kin, &specs, &[]);
            out.extend(
                items
                    .iter()
                    .filter(|e| e.stage_index.is_none())
                    .map(|e| e.p_value),
            );
        }
        out
    }

    /// Direction fits (stage 1, stage 2) of the intermediate shaft's
    /// sidebands on 50 s at 512 Hz of the bench at 35 r/min: both stages'
    /// mesh harmonics (1..=8, amplitudes 0.8^h) reach the three axes with
    /// different weights, and the mesh of `faulty_stage` (0 or 1) is
    /// amplitude-modulated by a one-tooth Hann pulse of gear 2 or 3 once
    /// per turn of the intermediate shaft; white noise on every axis.
    fn direction_fits(faulty_stage: usize, seed: u64) -> (DirectionFit, DirectionFit) {
        use crate::sidebands::mesh_specs;
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        use std::f64::consts::TAU;
        const FS_HZ: f64 = TEST_FS_HZ;
        const N: usize = TEST_N;
        let gearbox = crate::gearbox::Gearbox::seed_bench();
        let kin = gearbox.kinematics(35.0).unwrap();
        let f_int = kin.shaft_freq_hz("intermediate").unwrap();
        let mesh_hz = [kin.meshes[0].freq_hz, kin.meshes[1].freq_hz];
        let teeth = [60.0, 45.0];
        let weights = [[1.0, 0.3, 0.6], [0.3, 1.0, 0.5]];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let channels: Vec<Vec<f64>> = (0..3)
            .map(|a| {
                (0..N)
                    .map(|i| {
                        let t = i as f64 / FS_HZ;
                        let rev = (f_int * t).fract();
                        let half_width = 0.5 / teeth[faulty_stage];
                        let d = rev - 0.4;
                        let pulse = if d.abs() < half_width {
                            0.5 + 0.5 * (std::f64::consts::PI * d / half_width).cos()
                        } else {
                            0.0
                        };
                        let mut v = 0.0;
                        for stage in 0..2 {
                            let am = if stage == faulty_stage {
                                1.0 + 0.5 * pulse
                            } else {
                                1.0
                            };
                            for h in 1..=8 {
                                let phase = 0.7 * (h * (stage + 1)) as f64;
                                v += weights[stage][a]
                                    * am
                                    * 0.8f64.powi(h as i32)
                                    * (TAU * h as f64 * mesh_hz[stage] * t + phase).cos();
                            }
                        }
                        let e: f64 = StandardNormal.sample(&mut rng);
                        v + 0.05 * e
                    })
                    .collect()
            })
            .collect();
        let specs = mesh_specs(&kin, FS_HZ / 2.0, 8);
        let mesh_lines: Vec<f64> = specs.iter().map(|s| s.expected_hz).collect();
        let (_, modulation) = comb_on_bench(&channels, &gearbox, &kin, &specs, &mesh_lines);
        let fit = |stage: usize| {
            modulation
                .iter()
                .find(|m| m.shaft == "intermediate" && m.stage_index == stage)
                .and_then(|m| m.direction)
                .expect("a direction fit per stage of the intermediate shaft")
        };
        (fit(0), fit(1))
    }

    #[test]
    fn sidebands_direction_tells_the_modulated_mesh() {
        let q = |f: DirectionFit| (f.chi2 - f.dof as f64) / (2.0 * f.dof as f64).sqrt();
        for faulty in [0, 1] {
            let (s1, s2) = direction_fits(faulty, 7 + faulty as u64);
            assert_eq!(s1.lines, s2.lines, "both stages fit the same lines");
            let (right, wrong) = if faulty == 0 {
                (q(s1), q(s2))
            } else {
                (q(s2), q(s1))
            };
            // The modulated mesh's directions fit within noise; the other
            // stage's are far off (its axis weights differ).
            assert!(right < 3.0, "stage {faulty}: right fit {right} sd");
            assert!(
                wrong - right >= crate::evidence::fuse::STAGE_DECISIVE_SD,
                "stage {faulty}: right {right} sd, wrong {wrong} sd"
            );
        }
    }

    #[test]
    fn comb_null_holds_for_noise_every_axis_sees() {
        // Under Gamma(3, 1) for z, noise common to the axes (z three times
        // an exponential) gave 11 of these 60 p-values below 0.05 and 4
        // below 0.01 (down to 8.6e-5); the coherence-matched null must
        // give a uniform tail.
        let p = comb_p_values_on_noise(0..20, 0.1);
        assert_eq!(p.len(), 60, "one comb per shaft and recording");
        let below = |a: f64| p.iter().filter(|&&x| x < a).count();
        // Uniform p: P(count >= 9 | 60, 0.05) = 2.4e-2 and P(count >= 4 | 60, 0.01) = 2.3e-3.
        assert!(below(0.05) <= 8, "{} of 60 below 0.05: {p:?}", below(0.05));
        assert!(below(0.01) <= 3, "{} of 60 below 0.01: {p:?}", below(0.01));
    }

    #[test]
    fn comb_null_keeps_its_power_with_independent_axes() {
        // Independent axes: n_eff stays near 3, so the p-values are those
        // of Gamma(3, 1) (uniform), not inflated towards 1 by a needless
        // heavier null: their mean stays near 1/2.
        let p = comb_p_values_on_noise(100..120, 1.0e3);
        let mean = p.iter().sum::<f64>() / p.len() as f64;
        // 60 uniform p-values: mean 0.5, sd 0.037.
        assert!((mean - 0.5).abs() < 0.12, "mean p {mean}: {p:?}");
    }

    #[test]
    fn capped_moments_match_monte_carlo() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Gamma as G};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let d = G::new(3.0, 1.0).unwrap();
        let c = 5.0;
        let n = 400_000;
        let xs: Vec<f64> = (0..n)
            .map(|_| {
                let x: f64 = d.sample(&mut rng);
                x.min(c)
            })
            .collect();
        let m = xs.iter().sum::<f64>() / n as f64;
        let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n as f64;
        let (mu, var, _) = capped_gamma_moments3(3.0, c);
        assert!((m - mu).abs() < 5e-3, "{m} vs {mu}");
        assert!((v - var).abs() < 1e-2, "{v} vs {var}");
    }
}
