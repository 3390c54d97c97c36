//! Spectrum-only diagnosis: mesh lines, sideband families, envelope lines and
//! a pass/fault verdict naming the suspected gears.
//!
//! Pipeline of [`diagnose`]:
//! 1. Hann amplitude spectrum of every channel (mean removed), combined over
//!    axes as noise-normalised power sums ([`crate::sidebands`]).
//! 2. Input speed: given, or estimated ([`estimate_speed`]: the mesh
//!    harmonics of all stages must hit strong lines jointly). Either way it
//!    is refined by a least-squares fit to the detected mesh lines, so that
//!    sideband positions follow the real speed (the paper measured 14.95 Hz
//!    where 14.58 Hz was computed).
//! 3. Mesh harmonics below Nyquist, sideband families at each meshing
//!    shaft's rate, envelope-spectrum lines at shaft-rate harmonics.
//! 4. The verdict ([`verdict`] module docs: the rule, its thresholds and the
//!    false-alarm and detection rates measured on synthetic populations).
//!
//! The JSON report is [`Diagnosis`] serialised; docs/report-schema.md
//! describes it field by field.

pub mod batch;
pub mod detectability;
pub mod indicators;
pub mod population;
pub mod regime;
pub mod synthetic;
pub mod validate;
pub mod verdict;
pub mod windowed;

use crate::evidence::comb::{comb_evidence, CombOptions, StageModulation};
use crate::evidence::discount::{eccentricity_items, find_discounts};
use crate::evidence::fuse::{fuse, Fusion, RECORDING_FALSE_ALARM_RATE};
use crate::evidence::{Discounted, Evidence, EvidenceInput};
use crate::gearbox::{Gearbox, ShaftRate};
use crate::recording::Recording;
use crate::sidebands::{
    envelope_band_bins, envelope_families, exclusion_mask, known_lines, measure_mesh_lines,
    mesh_specs, sideband_families, CombinedSpectrum, EnvelopeFamily, MeshLine, SidebandFamily,
    SidebandOptions,
};
use crate::spectrum::{SpectrumError, SpectrumPlanner, Window};
use serde::Serialize;

pub use verdict::{Decision, Verdict};

/// Version of the JSON report schema ([`Diagnosis`]); bumped on any
/// incompatible change.
pub const REPORT_SCHEMA_VERSION: u32 = 2;

/// Fewest samples per channel for a diagnosis (a spectrum of fewer bins
/// cannot hold a noise-floor window).
pub const MIN_SAMPLES: usize = 256;

/// Default relative half-width of the speed search around the gearbox
/// file's nominal speed (dimensionless): +-30 % covers slip and load
/// changes while excluding the factor-2 ambiguity of harmonic families.
pub const SPEED_SEARCH_FRACTION: f64 = 0.3;

/// Mesh harmonics per stage used to estimate the speed.
pub const SPEED_HARMONICS: usize = 5;

/// Grid step of the speed search: the highest harmonic used moves by at
/// most this many bins between candidates.
const SPEED_GRID_BINS: f64 = 0.25;

/// Upper limit on speed candidates (keeps a wide search bounded in time).
const MAX_SPEED_CANDIDATES: usize = 2_000_000;

/// Errors of the diagnosis.
#[derive(Debug, thiserror::Error)]
pub enum DiagnoseError {
    #[error("{source_name}: recording has no channels")]
    NoChannels { source_name: String },
    #[error("{source_name}: {found} samples per channel, need at least {expected}")]
    TooShort {
        source_name: String,
        found: usize,
        expected: usize,
    },
    #[error("{source_name}: channel '{channel}': {source}")]
    Spectrum {
        source_name: String,
        channel: String,
        #[source]
        source: SpectrumError,
    },
    #[error("input speed must be positive and finite, found {speed_rpm} r/min")]
    InvalidSpeed { speed_rpm: f64 },
    #[error("gearbox kinematics: {0}")]
    Kinematics(String),
    #[error("{source_name}: no mesh line below the Nyquist frequency {nyquist_hz} Hz at {speed_rpm} r/min")]
    NoMeshBelowNyquist {
        source_name: String,
        nyquist_hz: f64,
        speed_rpm: f64,
    },
    #[error("model validation: {message}")]
    Validation { message: String },
    #[error(transparent)]
    Tracking(#[from] crate::tracking::TrackingError),
    #[error("{source_name}: no mesh line found for input speeds {lo_rpm:.4}-{hi_rpm:.4} r/min; give the speed with --input-rpm")]
    SpeedNotFound {
        source_name: String,
        lo_rpm: f64,
        hi_rpm: f64,
    },
}

/// Options of [`diagnose`], defaults documented per field.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnoseOptions {
    /// Input shaft speed, r/min; `None` (default): estimated from the spectrum.
    pub input_speed_rpm: Option<f64>,
    /// Speed search range, r/min; `None` (default): the gearbox file's nominal
    /// speed +-[`SPEED_SEARCH_FRACTION`], or, without one, every speed whose
    /// stage mesh fundamentals lie between 10 bins and half the Nyquist frequency.
    pub speed_search_rpm: Option<(f64, f64)>,
    /// Line and sideband detection options.
    pub sidebands: SidebandOptions,
    /// Sideband comb evidence options.
    pub comb: CombOptions,
    /// Recording-level false-alarm rate of the verdict (default
    /// [`RECORDING_FALSE_ALARM_RATE`]).
    pub false_alarm_rate: f64,
    /// Compute the time-domain evidence (TSA, demodulation, envelope;
    /// default true). The model validation's simulated populations turn it
    /// off: their features are spectral, and it is most of a diagnosis's cost.
    pub time_domain_evidence: bool,
    /// Tachometer channel (`--tacho CHANNEL --pulses-per-rev N`): split off
    /// the vibration channels, its pulses give the speed profile.
    pub tacho: Option<crate::tracking::TachoChannel>,
    /// Whether the speed profile is estimated (default) or not (the
    /// model's simulated recordings have a constant speed by construction).
    pub speed_tracking: SpeedTracking,
}

impl Default for DiagnoseOptions {
    fn default() -> Self {
        Self {
            input_speed_rpm: None,
            speed_search_rpm: None,
            sidebands: SidebandOptions::default(),
            comb: CombOptions::default(),
            false_alarm_rate: RECORDING_FALSE_ALARM_RATE,
            time_domain_evidence: true,
            tacho: None,
            speed_tracking: SpeedTracking::default(),
        }
    }
}

/// Whether [`diagnose_with`] estimates the speed profile of a recording
/// without a tachometer ([`crate::tracking::estimate_profile`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SpeedTracking {
    /// Estimate it; resample when it varies (default).
    #[default]
    Auto,
    /// Do not (the speed is known to be constant).
    Off,
}

/// Relative half-width of the spectrum's speed search around a varying
/// profile's mean (the resampled recording's constant speed): the mean is
/// known to better than 0.1 % (tests/suite/tracking_estimate.rs), 2 % leaves
/// room and keeps the search to a few hundred candidates.
pub const PROFILE_MEAN_SEARCH_FRACTION: f64 = 0.02;

/// Where the input speed came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SpeedSource {
    /// Given by the user (`--input-rpm`).
    Given,
    /// Estimated from the spectrum.
    Estimated,
}

/// The speed estimate and how well the stages agree on it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpeedEstimate {
    /// Best grid speed, r/min (before the least-squares refinement).
    pub grid_speed_rpm: f64,
    /// Search range, r/min.
    pub search_lo_rpm: f64,
    /// Search range, r/min.
    pub search_hi_rpm: f64,
    /// Mesh lines (stage, harmonic <= [`SPEED_HARMONICS`]) looked at.
    pub lines_tested: usize,
    /// Of those, detected (p < line_alpha).
    pub lines_detected: usize,
    /// Stages with at least one detected line.
    pub stages_agreeing: usize,
    /// Score of the best speed (mean over stages and harmonics of ln(1 + z / n_axes)).
    pub score: f64,
}

/// The speed used and its provenance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpeedReport {
    /// Input speed used for all expected frequencies, r/min.
    pub input_speed_rpm: f64,
    /// Given or estimated.
    pub source: SpeedSource,
    /// The user's value, when given.
    pub given_rpm: Option<f64>,
    /// The estimate, when estimated.
    pub estimate: Option<SpeedEstimate>,
    /// Whether the speed was refined by fitting detected mesh lines.
    pub refined_from_mesh_lines: bool,
    /// Relative rms deviation of the detected mesh lines from the fitted
    /// speed's predictions (dimensionless): how well the stages agree.
    pub mesh_fit_rel_rms: Option<f64>,
    /// The input speed over the recording (mean, min, max, source and the
    /// decimated curve); `None` when tracking was off or no mesh harmonic
    /// stood out enough to track. When it varies, the spectra are of the
    /// recording resampled to the input-shaft angle, at the mean speed.
    pub profile: Option<crate::tracking::SpeedProfile>,
}

/// What was analysed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordingSummary {
    /// Where the recording came from.
    pub source: String,
    /// Sampling rate, Hz.
    pub sample_rate_hz: f64,
    /// Samples per channel.
    pub samples: usize,
    /// Duration, s.
    pub duration_s: f64,
    /// Channels combined.
    pub channels: Vec<String>,
    /// Bin spacing of the spectra, Hz.
    pub freq_resolution_hz: f64,
    /// Root-sum-square over channels of the mean-removed rms, signal units.
    pub rms: f64,
}

/// Per stage: expected and measured mesh frequency, all harmonics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageReport {
    /// Stage index.
    pub stage_index: usize,
    /// Stage name.
    pub name: String,
    /// Driving gear number.
    pub driving_gear: u32,
    /// Driven gear number.
    pub driven_gear: u32,
    /// Expected mesh fundamental, Hz.
    pub expected_mesh_hz: f64,
    /// Measured (interpolated) mesh fundamental when detected, Hz.
    pub measured_mesh_hz: Option<f64>,
    /// Every harmonic below Nyquist.
    pub mesh_lines: Vec<MeshLine>,
}

/// The spectrum-only diagnosis of one recording: the JSON report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnosis {
    /// [`REPORT_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// gearfault version that wrote it.
    pub tool_version: String,
    /// Pass or fault.
    pub verdict: Verdict,
    /// Numbers of the suspected gears (empty on pass).
    pub suspected_gears: Vec<u32>,
    /// Shaft whose rate spaces the significant families (on fault).
    pub suspected_shaft: Option<String>,
    /// One sentence saying why.
    pub reason: String,
    /// Speed used.
    pub speed: SpeedReport,
    /// What was analysed.
    pub recording: RecordingSummary,
    /// Shaft rotation frequencies at the speed used.
    pub shafts: Vec<ShaftRate>,
    /// Per stage mesh lines.
    pub stages: Vec<StageReport>,
    /// Sideband families (stage, harmonic, shaft).
    pub families: Vec<SidebandFamily>,
    /// Envelope-spectrum lines per shaft (reported, not used in the verdict).
    pub envelope: Vec<EnvelopeFamily>,
    /// The former sideband-count rule's groups (reported, and features of
    /// the model validation; the verdict comes from [`Self::fusion`]).
    pub decision: Decision,
    /// Model-independent evidence, each item with its statistic, null and
    /// p-value: the items the fusion combines.
    pub evidence: Vec<Evidence>,
    /// Evidence computed and reported but not combined (the TSA difference
    /// FM4: its null is still loose in the tail on independent healthy
    /// recordings).
    pub diagnostic_evidence: Vec<Evidence>,
    /// The combiner's outcome: the verdict, the shaft and gears.
    pub fusion: Fusion,
    /// Per (shaft, stage): how strongly the stage's mesh carries the
    /// shaft's near-order sidebands (names the gear on a two-stage shaft).
    pub stage_modulation: Vec<StageModulation>,
    /// What was seen and discounted as not a gear fault.
    pub discounted: Vec<Discounted>,
}

/// Optional pre-processing of each channel before the spectra: the hook
/// where `--denoise` plugs in [`crate::denoise`]. `None`: the raw samples.
pub type Preprocess<'a> = Option<&'a dyn Fn(&[f64]) -> Vec<f64>>;

/// A mesh harmonic counts in [`mesh_line_log_ratios`] when its peak, in
/// either spectrum compared, is at least this many times the spectrum's
/// median power (dimensionless): a noise bin, exponential with the
/// median at `ln 2` of its mean, exceeds it with probability
/// `exp(-10 ln 2) = 1e-3`, so the harmonics compared are lines.
pub const SHARPNESS_LINE_FACTOR: f64 = 10.0;

/// Highest frequency, as a fraction of the sample rate, of the mesh
/// harmonics compared by [`mesh_line_log_ratios`]: a recorder's anti-alias
/// passband edge (delta-sigma converters pass to about 0.45 fs).
pub const SHARPNESS_MAX_FRACTION: f64 = 0.45;

/// Marks the bins of `bands_hz` in `mask`.
fn mark_bands(mask: &mut [bool], df_hz: f64, bands_hz: &[(f64, f64)]) {
    for &(lo, hi) in bands_hz {
        let lo = (lo / df_hz).ceil().max(0.0) as usize;
        let hi = ((hi / df_hz).floor().max(0.0) as usize + 1).min(mask.len());
        mask.iter_mut().take(hi).skip(lo).for_each(|m| *m = true);
    }
}

/// Hann amplitude spectra of `channels` at `fs` (signal units), per
/// channel of `recording` (named in the error).
/// Per axis the Hann amplitude spectrum and the envelope's amplitude
/// spectrum, from one FFT each ([`SpectrumPlanner::hann_amplitude_and_envelope_into`]),
/// the axes side by side (each thread with its own planner; the FFT plans
/// are shared, so the result does not depend on the threads).
#[allow(clippy::type_complexity)]
fn amplitude_and_envelope_spectra<S: AsRef<[f64]> + Sync>(
    recording: &Recording,
    channels: &[S],
    fs: f64,
) -> Result<(Vec<Vec<f64>>, Vec<Vec<f64>>), DiagnoseError> {
    use rayon::prelude::*;
    thread_local! {
        static AXIS_PLANNER: std::cell::RefCell<SpectrumPlanner> =
            std::cell::RefCell::new(SpectrumPlanner::new());
    }
    let per_axis: Vec<(Vec<f64>, Vec<f64>)> = recording
        .channels
        .par_iter()
        .zip(channels.par_iter())
        .map(|(c, x)| {
            let (mut amplitude, mut envelope) = (Vec::new(), Vec::new());
            AXIS_PLANNER
                .with(|p| {
                    p.borrow_mut().hann_amplitude_and_envelope_into(
                        x.as_ref(),
                        fs,
                        &mut amplitude,
                        &mut envelope,
                    )
                })
                .map_err(|e| DiagnoseError::Spectrum {
                    source_name: recording.source.clone(),
                    channel: c.name.clone(),
                    source: e,
                })?;
            Ok((amplitude, envelope))
        })
        .collect::<Result<_, DiagnoseError>>()?;
    Ok(per_axis.into_iter().unzip())
}

fn hann_amplitude_spectra<S: AsRef<[f64]>>(
    recording: &Recording,
    channels: &[S],
    fs: f64,
    planner: &mut SpectrumPlanner,
) -> Result<Vec<Vec<f64>>, DiagnoseError> {
    let opts = crate::spectrum::AmplitudeOptions {
        window: Window::Hann,
        fft_len: None,
        remove_mean: true,
    };
    recording
        .channels
        .iter()
        .zip(channels)
        .map(|(c, x)| {
            let mut a = Vec::new();
            planner
                .amplitude_into(x.as_ref(), fs, &opts, &mut a)
                .map_err(|e| DiagnoseError::Spectrum {
                    source_name: recording.source.clone(),
                    channel: c.name.clone(),
                    source: e,
                })?;
            Ok(a)
        })
        .collect()
}

/// Hann power spectra of `channels` at `fs` (signal units squared), per channel.
fn power_spectra<S: AsRef<[f64]>>(
    channels: &[S],
    fs: f64,
    planner: &mut SpectrumPlanner,
) -> Vec<Vec<f64>> {
    let opts = crate::spectrum::AmplitudeOptions {
        window: Window::Hann,
        fft_len: None,
        remove_mean: true,
    };
    let mut out = Vec::new();
    channels
        .iter()
        .map(|c| {
            planner
                .amplitude_into(c.as_ref(), fs, &opts, &mut out)
                .map_or(Vec::new(), |_| out.iter().map(|a| a * a).collect())
        })
        .collect()
}

/// One-sided significance at which [`mesh_lines_sharpened`] accepts that a
/// resampling sharpened the mesh lines (dimensionless): the recording-level
/// false-alarm rate of the verdict, so a spurious profile of a
/// constant-speed recording is kept at most this often.
pub const SHARPENING_ALPHA: f64 = 0.01;

/// Largest line count for which the signed-rank null is enumerated
/// exactly; above it the normal approximation (with continuity
/// correction) is within 1e-4 of the exact tail at 1 %.
const SIGNED_RANK_EXACT_MAX: usize = 40;

/// The log ratios of each mesh harmonic's concentration after and before
/// resampling. The concentration of harmonic `h` is the largest power in
/// three adjacent bins (a Hann line's main lobe) over the total power of
/// the band the harmonic could occupy: `h f` times the profile's range
/// `swept_rel` (minimum and maximum over the mean speed), widened by two
/// bins. A speed that varied spreads a harmonic over its band before
/// resampling and gathers it after; a spurious profile of a constant-speed
/// recording spreads a sharp line; the powers are compared within one
/// band, so neither the band's noise level nor where in it the line sits
/// matters. Harmonics of every fundamental in `mesh_hz` below
/// [`SHARPNESS_MAX_FRACTION`] of `fs` whose peak is a line in either
/// spectrum ([`SHARPNESS_LINE_FACTOR`] times the median bin) count.
/// `before` and `after` are power spectra of equal length at resolution
/// `df_hz`, summed over channels ([`channel_sum`]: the axes see one speed,
/// so their ratios are not independent).
fn mesh_line_log_ratios(
    before: &[f64],
    after: &[f64],
    df_hz: f64,
    fs: f64,
    mesh_hz: &[f64],
    swept_rel: (f64, f64),
) -> Vec<f64> {
    let n = before.len().min(after.len());
    let mut ratios = Vec::new();
    let (lo_rel, hi_rel) = swept_rel;
    if n < 8 || !(lo_rel > 0.0 && hi_rel >= lo_rel) {
        return ratios;
    }
    let (b, a) = (&before[..n], &after[..n]);
    let (mb, ma) = (
        crate::dsp::upper_median(&mut b.to_vec()),
        crate::dsp::upper_median(&mut a.to_vec()),
    );
    // (largest three-bin power, total) over bins lo..=hi.
    let concentration = |x: &[f64], lo: usize, hi: usize| {
        let total: f64 = x[lo..=hi].iter().sum();
        let peak = (lo..=hi)
            .map(|k| x[k - 1..=k + 1].iter().sum::<f64>())
            .fold(0.0, f64::max);
        (peak, total)
    };
    let line = 3.0 * SHARPNESS_LINE_FACTOR;
    for &f in mesh_hz.iter().filter(|f| **f > 0.0 && f.is_finite()) {
        let mut h = 1.0;
        while h * f * hi_rel < SHARPNESS_MAX_FRACTION * fs {
            let lo = ((h * f * lo_rel / df_hz).floor() as usize).saturating_sub(2);
            let hi = (h * f * hi_rel / df_hz).ceil() as usize + 2;
            if hi + 1 >= n || lo < 1 {
                break;
            }
            let ((pb, eb), (pa, ea)) = (concentration(b, lo, hi), concentration(a, lo, hi));
            if (pb > line * mb || pa > line * ma) && pb > 0.0 && pa > 0.0 && eb > 0.0 && ea > 0.0 {
                ratios.push(((pa / ea) / (pb / eb)).ln());
            }
            h += 1.0;
        }
    }
    ratios
}

/// One-sided p-value of Wilcoxon's signed-rank test that `x` is centred
/// above zero (zeros dropped, ties given their mean rank): small when most
/// values, and the largest ones, are positive. Exact by enumerating the
/// null distribution of the rank sum for up to [`SIGNED_RANK_EXACT_MAX`]
/// values (ties then use the floor of the mean ranks, a conservative
/// rounding), normal beyond. Written here: statrs has no signed-rank
/// distribution, and the enumeration is a dozen lines.
fn signed_rank_p_above_zero(x: &[f64]) -> f64 {
    let mut v: Vec<f64> = x
        .iter()
        .copied()
        .filter(|d| *d != 0.0 && d.is_finite())
        .collect();
    let n = v.len();
    if n == 0 {
        return 1.0;
    }
    v.sort_by(|a, b| a.abs().total_cmp(&b.abs()));
    // Mean ranks of ties in |x|.
    let mut w_plus = 0.0;
    let mut i = 0;
    while i < n {
        let mut j = i;
        while j + 1 < n && v[j + 1].abs() == v[i].abs() {
            j += 1;
        }
        let rank = 0.5 * ((i + 1) + (j + 1)) as f64;
        w_plus += v[i..=j].iter().filter(|d| **d > 0.0).count() as f64 * rank;
        i = j + 1;
    }
    if n <= SIGNED_RANK_EXACT_MAX {
        // counts[s] = number of sign patterns with rank sum s.
        let max_sum = n * (n + 1) / 2;
        let mut counts = vec![0.0f64; max_sum + 1];
        counts[0] = 1.0;
        for r in 1..=n {
            for s in (r..=max_sum).rev() {
                counts[s] += counts[s - r];
            }
        }
        let total = 2f64.powi(n as i32);
        let from = w_plus.floor() as usize;
        counts[from.min(max_sum)..].iter().sum::<f64>() / total
    } else {
        use statrs::distribution::{ContinuousCDF, Normal};
        let nf = n as f64;
        let mean = nf * (nf + 1.0) / 4.0;
        let sd = (nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0).sqrt();
        let z = (w_plus - 0.5 - mean) / sd;
        Normal::new(0.0, 1.0).map_or(1.0, |d| d.sf(z))
    }
}

/// A resampling that leaves the strongest line of the spectra (summed over
/// channels) below this fraction of its power before is not kept,
/// whatever the mesh harmonics say (dimensionless): a correct profile
/// sharpens or keeps every line (its estimate's noise moves the strongest
/// by a few percent), while a spurious one of a constant-speed recording
/// smears its sharp lines by much more (a +-1 % error spreads the
/// bench's 14.6 Hz line over 15 bins); 1/2 is 3 dB.
pub const STRONGEST_LINE_VETO_RATIO: f64 = 0.5;

/// Per-channel power spectra summed bin by bin (over the shortest length).
fn channel_sum(x: &[Vec<f64>]) -> Vec<f64> {
    let n = x.iter().map(Vec::len).min().unwrap_or(0);
    (0..n).map(|k| x.iter().map(|c| c[k]).sum()).collect()
}

/// Whether resampling sharpened the mesh lines of `before` into `after`:
/// the log ratios of [`mesh_line_log_ratios`], every stage's together, of
/// the channel-summed spectra are centred above zero by a one-sided signed-rank test at
/// [`SHARPENING_ALPHA`]. Resampling a machine whose speed varied sharpens
/// every mesh harmonic of every stage, the high ones most (a speed change
/// of `a` moves harmonic `h` by `h a`); a spurious profile of a
/// constant-speed recording smears them, and one that followed a single
/// mesh's modulation (a fault's once-per-turn phase pulse) as if it were
/// speed sharpens that mesh and smears the other. Each line counts by its
/// rank, so a small wobble, which barely moves the strongest (lowest)
/// lines, is judged by the higher harmonics it does smear, and a handful
/// of lines cannot make the case (the exact tail of `n` lines is at least
/// `2^-n`). Before it, the strongest line must keep at least
/// [`STRONGEST_LINE_VETO_RATIO`] of its power. On the NREL rig's healthy
/// recording the tracker's 1.5 % profile fails it (most harmonics less
/// concentrated after: the profile is the estimate's error, not the rig's
/// speed), so that recording is not resampled.
fn mesh_lines_sharpened(
    before: &[Vec<f64>],
    after: &[Vec<f64>],
    df_hz: f64,
    fs: f64,
    mesh_hz: &[f64],
    swept_rel: (f64, f64),
) -> bool {
    let (before, after) = (channel_sum(before), channel_sum(after));
    let strongest = |x: &[f64]| x.iter().copied().fold(0.0, f64::max);
    if strongest(&after) < STRONGEST_LINE_VETO_RATIO * strongest(&before) {
        return false;
    }
    let ratios = mesh_line_log_ratios(&before, &after, df_hz, fs, mesh_hz, swept_rel);
    signed_rank_p_above_zero(&ratios) < SHARPENING_ALPHA
}

fn combined_rms<S: AsRef<[f64]>>(channels: &[S]) -> f64 {
    channels
        .iter()
        .map(|x| {
            let x = x.as_ref();
            let n = x.len() as f64;
            let mean = crate::dsp::sum_lanes(x, |v| v) / n;
            crate::dsp::sum_lanes(x, |v| (v - mean) * (v - mean)) / n
        })
        .sum::<f64>()
        .sqrt()
}

/// Diagnoses a recording of `gearbox` from its spectrum.
///
/// # Errors
/// [`DiagnoseError`] for an empty or too short recording, non-finite
/// samples, a bad speed, no mesh line below Nyquist, or a speed that
/// cannot be estimated.
pub fn diagnose(
    recording: &Recording,
    gearbox: &Gearbox,
    options: &DiagnoseOptions,
) -> Result<Diagnosis, DiagnoseError> {
    diagnose_with(
        recording,
        gearbox,
        options,
        None,
        &mut SpectrumPlanner::new(),
    )
}

/// [`diagnose`] with a pre-processing hook and a caller's planner (reused
/// across recordings of one length, plans are built once).
///
/// # Errors
/// As [`diagnose`].
pub fn diagnose_with(
    recording: &Recording,
    gearbox: &Gearbox,
    options: &DiagnoseOptions,
    preprocess: Preprocess<'_>,
    planner: &mut SpectrumPlanner,
) -> Result<Diagnosis, DiagnoseError> {
    diagnose_with_beside(recording, gearbox, options, preprocess, planner, |_, _| ())
        .map(|(d, ())| d)
}

/// [`diagnose_with`], running `beside(input_speed_rpm, profile)` alongside
/// the evidence once the speed is refined and the profile settled (the
/// values the report's [`SpeedReport`] will hold): work that needs those,
/// like the report's gear indicators, overlaps the evidence on another
/// core instead of waiting for the whole diagnosis.
///
/// # Errors
/// As [`diagnose`]; `beside` runs only when no error came first.
pub fn diagnose_with_beside<T: Send>(
    recording: &Recording,
    gearbox: &Gearbox,
    options: &DiagnoseOptions,
    preprocess: Preprocess<'_>,
    planner: &mut SpectrumPlanner,
    beside: impl FnOnce(f64, Option<&crate::tracking::SpeedProfile>) -> T + Send,
) -> Result<(Diagnosis, T), DiagnoseError> {
    // Order tracking, part 1: a tachometer channel is split off the
    // vibration channels before anything else sees them.
    let split;
    let (recording, tacho_profile) = match &options.tacho {
        Some(t) => {
            split = crate::tracking::split_tacho(recording, t)?;
            (&split.0, Some(split.1.clone()))
        }
        None => (recording, None),
    };
    let source_name = recording.source.clone();
    if recording.channels.is_empty() {
        return Err(DiagnoseError::NoChannels { source_name });
    }
    let n = recording.len_samples();
    if n < MIN_SAMPLES {
        return Err(DiagnoseError::TooShort {
            source_name,
            found: n,
            expected: MIN_SAMPLES,
        });
    }
    let fs = recording.sample_rate_hz;
    let opts = &options.sidebands;
    let signals: Vec<std::borrow::Cow<[f64]>> = recording
        .channels
        .iter()
        .map(|c| match preprocess {
            Some(f) => std::borrow::Cow::Owned(f(&c.samples)),
            None => std::borrow::Cow::Borrowed(c.samples.as_slice()),
        })
        .collect();
    // Order tracking, part 2: the speed profile (tachometer, or estimated
    // around the given or nominal speed). When it varies, every channel is
    // resampled to the input-shaft angle: an equivalent constant-speed
    // recording of the same length at the profile's mean speed, which the
    // rest of the pipeline sees instead. A given speed is that mean
    // (the nominal); without one the spectrum's speed search is narrowed
    // around the mean. A profile that does not vary changes nothing.
    // Beside the profile's estimate, the spectra of the recording as it
    // is: what the rest sees unless the profile varies (the common case).
    let (estimated, as_recorded) = rayon::join(
        || match (&tacho_profile, options.speed_tracking) {
            (None, SpeedTracking::Auto) => Some(crate::tracking::estimate_profile(
                &signals,
                fs,
                gearbox,
                &crate::tracking::EstimateOptions {
                    nominal_rpm: options.input_speed_rpm,
                    search_rpm: options.speed_search_rpm,
                },
                &source_name,
            )),
            _ => None,
        },
        || amplitude_and_envelope_spectra(recording, &signals, fs),
    );
    let profile = match tacho_profile {
        Some(p) => Some(p),
        None if options.speed_tracking == SpeedTracking::Auto => {
            let est = estimated.expect("estimated when tracking is automatic")?;
            match (est, options.input_speed_rpm) {
                (Some(p), Some(given)) if !p.varies => {
                    Some(crate::tracking::SpeedProfile::constant(
                        given,
                        n,
                        fs,
                        crate::tracking::ProfileSource::Given,
                    ))
                }
                (est, _) => est,
            }
        }
        None => None,
    };
    // An estimated profile is kept only when resampling to it sharpens the
    // mesh lines (`mesh_lines_sharpened`: those of a machine whose speed
    // varied are smeared before and sharp after); a spurious profile of a
    // constant-speed recording smears them instead, and is dropped. (The
    // earlier test, the single strongest line of each channel getting
    // stronger, dropped real profiles of small wobbles, which barely move
    // the lowest mesh harmonics: 1 of 4 wobble false alarms on a
    // fast-check seed set.)
    // The Hann amplitude spectra of the recording as it was, when it is
    // resampled: the profile check's "before" and, after it, where mains
    // is still a line.
    let mut original_axes = None;
    let resampled = match &profile {
        Some(p) if p.varies => {
            let r = crate::tracking::resample_channels(&signals, p, &source_name)?;
            let axes = hann_amplitude_spectra(recording, &signals, fs, planner)?;
            let trusted = p.source == crate::tracking::ProfileSource::Tachometer || {
                let mesh_hz: Vec<f64> = gearbox
                    .mesh_orders()
                    .iter()
                    .map(|o| o * p.mean_rpm / crate::gearbox::SECONDS_PER_MINUTE)
                    .collect();
                let before: Vec<Vec<f64>> = axes
                    .iter()
                    .map(|a| a.iter().map(|v| v * v).collect())
                    .collect();
                let after = power_spectra(&r, fs, planner);
                let df_hz = fs / n as f64;
                let swept = (p.min_rpm / p.mean_rpm, p.max_rpm / p.mean_rpm);
                mesh_lines_sharpened(&before, &after, df_hz, fs, &mesh_hz, swept)
            };
            original_axes = Some(axes);
            trusted.then_some(r)
        }
        _ => None,
    };
    let profile = match (profile, &resampled) {
        (Some(p), None) if p.varies => None,
        (p, _) => p,
    };
    // Resampled to an estimated profile: its error is phase modulation of
    // every carrier within the tracked band (`EvidenceInput::tracking_error_band_hz`).
    let resampled_to_estimate = matches!(
        (&profile, &resampled),
        (Some(p), Some(_)) if p.source == crate::tracking::ProfileSource::Estimated
    );
    // Resampled: the fastest moment's Nyquist, mapped to the mean speed, is
    // the top of what the resampled record holds (`EvidenceInput::faithful_band_hz`).
    let faithful_band_hz = match (&profile, &resampled) {
        (Some(p), Some(_)) if p.max_rpm > 0.0 && p.mean_rpm > 0.0 => {
            0.5 * fs * (p.mean_rpm / p.max_rpm).min(1.0)
        }
        _ => 0.5 * fs,
    };
    // Mains is a line before the resampling and a smeared band after it:
    // found on the recording as it was, its bands are discounted.
    let (smeared_bands, smeared_items) = match (&profile, &resampled, &original_axes) {
        (Some(p), Some(_), Some(axes)) => {
            let original = CombinedSpectrum::from_axes(
                axes,
                fs / n as f64,
                Window::Hann,
                None,
                opts.floor_half_window_bins,
                &[],
            );
            crate::evidence::discount::smeared_tone_bands(&original, &p.angle_rev, fs)
        }
        _ => (Vec::new(), Vec::new()),
    };
    let tracked_options;
    let (signals, options, (axes, mut env_axes)) = match (&profile, resampled) {
        (Some(p), Some(resampled)) => {
            tracked_options = DiagnoseOptions {
                speed_search_rpm: match options.input_speed_rpm {
                    Some(_) => options.speed_search_rpm,
                    None => Some((
                        p.mean_rpm * (1.0 - PROFILE_MEAN_SEARCH_FRACTION),
                        p.mean_rpm * (1.0 + PROFILE_MEAN_SEARCH_FRACTION),
                    )),
                },
                ..options.clone()
            };
            let signals: Vec<std::borrow::Cow<[f64]>> =
                resampled.into_iter().map(std::borrow::Cow::Owned).collect();
            let spectra = amplitude_and_envelope_spectra(recording, &signals, fs)?;
            (signals, &tracked_options, spectra)
        }
        (_, _) => (signals, options, as_recorded?),
    };
    let df = fs / n as f64;
    let nyquist_hz = fs / 2.0;
    let rms = combined_rms(&signals);
    let half_window = opts.floor_half_window_bins;
    let coarse = CombinedSpectrum::from_axes(&axes, df, Window::Hann, None, half_window, &[]);

    // Speed: given or estimated, then refined on the detected mesh lines.
    let (mut speed_rpm, source, estimate) = match options.input_speed_rpm {
        Some(r) if r.is_finite() && r > 0.0 => (r, SpeedSource::Given, None),
        Some(r) => return Err(DiagnoseError::InvalidSpeed { speed_rpm: r }),
        None => {
            let est = estimate_speed(&coarse, gearbox, options, &source_name)?;
            (est.grid_speed_rpm, SpeedSource::Estimated, Some(est))
        }
    };
    let kin0 = gearbox
        .kinematics(speed_rpm)
        .map_err(DiagnoseError::Kinematics)?;
    let specs0 = mesh_specs(&kin0, nyquist_hz, opts.max_harmonics);
    if specs0.is_empty() {
        return Err(DiagnoseError::NoMeshBelowNyquist {
            source_name,
            nyquist_hz,
            speed_rpm,
        });
    }
    // A given speed may be off by slip: search +-mesh_search_rel. An
    // estimated one is already within a fraction of a bin: search narrowly.
    let search_rel = match source {
        SpeedSource::Given => opts.mesh_search_rel,
        SpeedSource::Estimated => 0.0,
    };
    let lines0 = measure_mesh_lines(&coarse, &specs0, opts, search_rel);
    let (refined, fit_rms) = refine_speed(speed_rpm, &lines0, df);
    let refined_from_mesh_lines = refined.is_some();
    if let Some(r) = refined {
        speed_rpm = r;
    }

    let kin = gearbox
        .kinematics(speed_rpm)
        .map_err(DiagnoseError::Kinematics)?;
    let specs = mesh_specs(&kin, nyquist_hz, opts.max_harmonics);
    let mask = exclusion_mask(
        axes[0].len(),
        df,
        &known_lines(&specs, opts.max_order),
        opts.exclusion_bins,
    );
    let mesh_hz: Vec<f64> = specs.iter().map(|s| s.expected_hz).collect();
    let mut spec =
        CombinedSpectrum::from_axes(&axes, df, Window::Hann, Some(&mask), half_window, &mesh_hz);
    // Lines that are not a gear's (mains, non-synchronous tones): found on
    // this spectrum, then their leakage joins the floor as the mesh lines'
    // does, and their bins are masked out of it.
    let mut discounts = find_discounts(&spec, &kin, &mesh_hz, &smeared_bands);
    discounts.items.splice(0..0, smeared_items);
    if !discounts.lines_hz.is_empty() || !discounts.bands_hz.is_empty() {
        let mut strong = mesh_hz.clone();
        strong.extend_from_slice(&discounts.lines_hz);
        let mut all_known = known_lines(&specs, opts.max_order);
        all_known.extend_from_slice(&discounts.lines_hz);
        let mut mask = exclusion_mask(axes[0].len(), df, &all_known, opts.exclusion_bins);
        mark_bands(&mut mask, df, &discounts.bands_hz);
        spec =
            CombinedSpectrum::from_axes(&axes, df, Window::Hann, Some(&mask), half_window, &strong);
    }
    let lines = measure_mesh_lines(&spec, &specs, opts, 0.0);
    let families = sideband_families(&spec, &specs, &lines, rms, opts);

    // Envelope spectra: shaft-rate harmonics.
    let env_lines: Vec<f64> = kin
        .shafts
        .iter()
        .flat_map(|s| (1..=opts.envelope_harmonics).map(move |h| s.freq_hz * h as f64))
        .collect();
    let band = envelope_band_bins(&kin, opts, df, env_axes[0].len());
    env_axes.iter_mut().for_each(|a| a.truncate(band));
    let env_mask = exclusion_mask(band, df, &env_lines, opts.exclusion_bins);
    let env_spec = CombinedSpectrum::from_axes(
        &env_axes,
        df,
        Window::Hann,
        Some(&env_mask),
        half_window,
        &[],
    );
    let envelope = envelope_families(&env_spec, &kin, opts);

    let decision = verdict::decide(&families, opts);

    // Model-independent evidence and the one combiner.
    let channel_refs: Vec<&[f64]> = signals.iter().map(|c| c.as_ref()).collect();
    let tracking_error_band_hz = if resampled_to_estimate {
        crate::tracking::phase::MIN_FITTED_INPUT_ORDER
            * kin.shafts.first().map_or(0.0, |s| s.freq_hz)
    } else {
        0.0
    };
    let input = EvidenceInput {
        channels: &channel_refs,
        sample_rate_hz: fs,
        kinematics: &kin,
        gearbox,
        spectrum: &spec,
        discounted_hz: &discounts.lines_hz,
        discounted_bands_hz: &discounts.bands_hz,
        tracking_error_band_hz,
        faithful_band_hz,
    };
    // The kinds are independent given the input: computed side by side
    // (each is deterministic, so the result does not depend on the
    // threads).
    let (((mut evidence, stage_modulation), time_domain), beside_result) = rayon::join(
        || {
            rayon::join(
                || comb_evidence(&input, &specs, &options.comb),
                || {
                    options
                        .time_domain_evidence
                        .then(|| time_domain_evidence(&input))
                },
            )
        },
        || beside(speed_rpm, profile.as_ref()),
    );
    let mut discounted = discounts.items;
    let mut diagnostic_evidence = Vec::new();
    if let Some((more, reported, seen)) = time_domain {
        evidence.extend(more);
        diagnostic_evidence = reported;
        discounted.extend(seen);
    }
    let fusion = fuse(&evidence, &stage_modulation, &kin, options.false_alarm_rate);
    // First orders at the faulty shaft are the fault's own; elsewhere they
    // are what eccentricity gives.
    discounted.extend(eccentricity_items(
        &families,
        fusion.suspected_shaft.as_deref(),
    ));
    let stages = kin
        .meshes
        .iter()
        .map(|m| {
            let mesh_lines: Vec<MeshLine> = lines
                .iter()
                .filter(|l| l.stage_index == m.stage_index)
                .cloned()
                .collect();
            StageReport {
                stage_index: m.stage_index,
                name: m.stage.clone(),
                driving_gear: m.driving_gear,
                driven_gear: m.driven_gear,
                expected_mesh_hz: m.freq_hz,
                measured_mesh_hz: mesh_lines
                    .iter()
                    .find(|l| l.harmonic == 1 && l.detected)
                    .map(|l| l.measured_hz),
                mesh_lines,
            }
        })
        .collect();
    let diagnosis = Diagnosis {
        schema_version: REPORT_SCHEMA_VERSION,
        tool_version: env!("CARGO_PKG_VERSION").to_string(),
        verdict: if fusion.fault {
            Verdict::Fault
        } else {
            Verdict::Pass
        },
        suspected_gears: fusion.suspected_gears.clone(),
        suspected_shaft: fusion.suspected_shaft.clone(),
        reason: fusion.reason.clone(),
        speed: SpeedReport {
            input_speed_rpm: speed_rpm,
            source,
            given_rpm: options.input_speed_rpm,
            estimate,
            refined_from_mesh_lines,
            mesh_fit_rel_rms: fit_rms,
            profile,
        },
        recording: RecordingSummary {
            source: recording.source.clone(),
            sample_rate_hz: fs,
            samples: n,
            duration_s: n as f64 / fs,
            channels: recording.channels.iter().map(|c| c.name.clone()).collect(),
            freq_resolution_hz: df,
            rms,
        },
        shafts: kin.shafts.clone(),
        stages,
        families,
        envelope,
        decision,
        evidence,
        diagnostic_evidence,
        fusion,
        stage_modulation,
        discounted,
    };
    Ok((diagnosis, beside_result))
}

/// The time-domain kinds of evidence: the TSA difference signal's FM4 and
/// the narrowband demodulation of the mesh bands (sharing one order
/// spectrum per shaft), and the envelope of the most impulsive band, with
/// what the envelope discounted (bearing impacts, knocks).
///
/// Returns the items that enter the fusion (the envelope and the
/// demodulation, whose null holds on the independent generator's healthy
/// recordings of every confounder: tests/suite/evidence_null.rs), the items that
/// are reported but do not decide (the TSA difference FM4, whose
/// Student-t null on ln FM4 is still loose in its tail: 5 of 2400 items
/// below 1e-3 where 2.4 are expected), and what the envelope discounted.
fn time_domain_evidence(input: &EvidenceInput) -> (Vec<Evidence>, Vec<Evidence>, Vec<Discounted>) {
    let ((tsa, demod), (envelope, discounted)) = rayon::join(
        || {
            crate::evidence::demod::tsa_and_demod_evidence(
                input,
                &crate::evidence::tsa::TsaEvidenceOptions::default(),
                &crate::evidence::demod::DemodOptions::default(),
            )
        },
        || {
            crate::evidence::envelope::envelope_evidence(
                input,
                &crate::evidence::envelope::EnvelopeOptions::default(),
            )
        },
    );
    let mut fused = envelope;
    fused.extend(demod);
    (fused, tsa, discounted)
}

/// Agreement width of the speed fit, in frequency bins: a mesh line agrees
/// with a speed when its measured frequency lies within this many bins of
/// the frequency the speed predicts. The interpolated Hann peak of a line
/// that stands out of the floor is within about a tenth of a bin of its
/// true frequency (Jain, Collins and Davis 1979 give ~0.1 bin at 10 dB), so
/// one bin keeps weak lines and the residual smear of a tracked speed while
/// rejecting a line of something else in the search window (a mains line
/// 0.3 Hz from a mesh harmonic is 15 bins away at 50 s).
const SPEED_AGREEMENT_BINS: f64 = 1.0;

/// Fewest agreeing lines for the consensus speed fit. In +-3 % windows
/// around a given speed a window is 20-110 bins wide at the bench's first
/// five harmonics, so two unrelated lines agree within
/// [`SPEED_AGREEMENT_BINS`] with probability ~1/50 (a coin toss somewhere
/// among the 45 pairs of ten lines), three with ~1/2500 per triple (~5 %
/// among 120 triples).
const SPEED_CONSENSUS_MIN_LINES: usize = 3;

/// Least-squares input speed from the detected mesh lines (harmonics up to
/// [`SPEED_HARMONICS`], not coincident: a chance detection among dozens of
/// high harmonics would otherwise dominate the fit) that agree with one
/// another. The model is `f_measured = r * (f_expected / r0)`, so
/// `r = r0 sum(f_e f_m) / sum(f_e^2)` over the agreeing lines.
///
/// Each search window (+-`mesh_search_rel` around a given speed) holds its
/// strongest line, which need not be the mesh harmonic: a mains line, a
/// bearing tone, a fault's sideband. Such a line pulls a plain least-squares
/// fit by its own offset (a 50 Hz line taken for the stage-1 harmonic 4 at
/// 50.3 Hz moved the speed by -0.15 %, enough to move the stage-2 harmonic 9
/// a whole order on the TSA grid). So the fit is a consensus: every line in
/// turn proposes the speed it implies; the lines within
/// [`SPEED_AGREEMENT_BINS`] of that proposal (widened by the proposer's own
/// uncertainty carried to their frequency) are fitted, and the fitted speed
/// counts the lines within [`SPEED_AGREEMENT_BINS`] of its own predictions;
/// the largest such set (ties: the smaller residual) gives the speed. Lines
/// of other origins agree with the mesh harmonics only by chance (their
/// frequencies do not scale with the speed). The set must hold at least
/// [`SPEED_CONSENSUS_MIN_LINES`] lines and at least half of the detected
/// ones; otherwise (a wrong given speed whose windows hold only other
/// lines, a speed that varied and was not tracked and smears every line,
/// a recording with few true mesh lines) the fit is the plain least
/// squares over them all, as no line is more credible than another, and
/// its residual says how well the speed explains them.
///
/// Returns the refined speed and the relative rms residual of the lines
/// used, or `None` when no line was detected.
fn refine_speed(r0: f64, lines: &[MeshLine], df_hz: f64) -> (Option<f64>, Option<f64>) {
    let detected: Vec<&MeshLine> = lines
        .iter()
        .filter(|l| {
            l.detected
                && !l.coincident
                && l.harmonic <= SPEED_HARMONICS
                && l.measured_hz.is_finite()
                && l.expected_hz > 0.0
        })
        .collect();
    if detected.is_empty() {
        return (None, None);
    }
    let tol_hz = SPEED_AGREEMENT_BINS * df_hz;
    // Least-squares scale (r / r0) of a set of lines, and its relative rms.
    let fit = |set: &[&MeshLine]| -> (f64, f64) {
        let num: f64 = set.iter().map(|l| l.expected_hz * l.measured_hz).sum();
        let den: f64 = set.iter().map(|l| l.expected_hz * l.expected_hz).sum();
        let scale = num / den;
        let rel_rms = (set
            .iter()
            .map(|l| ((l.measured_hz - scale * l.expected_hz) / (scale * l.expected_hz)).powi(2))
            .sum::<f64>()
            / set.len() as f64)
            .sqrt();
        (scale, rel_rms)
    };
    let mut best: Option<(Vec<&MeshLine>, f64, f64)> = None;
    for proposer in &detected {
        let proposed = proposer.measured_hz / proposer.expected_hz;
        let near: Vec<&MeshLine> = detected
            .iter()
            .copied()
            .filter(|l| {
                let widened = tol_hz * (1.0 + l.expected_hz / proposer.expected_hz);
                (l.measured_hz - proposed * l.expected_hz).abs() <= widened
            })
            .collect();
        let (scale, _) = fit(&near);
        let agreeing: Vec<&MeshLine> = detected
            .iter()
            .copied()
            .filter(|l| (l.measured_hz - scale * l.expected_hz).abs() <= tol_hz)
            .collect();
        if agreeing.is_empty() {
            continue;
        }
        let (scale, rel_rms) = fit(&agreeing);
        let better = match &best {
            None => true,
            Some((set, _, rms)) => {
                agreeing.len() > set.len() || (agreeing.len() == set.len() && rel_rms < *rms)
            }
        };
        if better {
            best = Some((agreeing, scale, rel_rms));
        }
    }
    let (scale, rel_rms) = match best {
        Some((set, scale, rel_rms))
            if set.len() >= SPEED_CONSENSUS_MIN_LINES && 2 * set.len() >= detected.len() =>
        {
            (scale, rel_rms)
        }
        _ => fit(&detected),
    };
    (Some(r0 * scale), Some(rel_rms))
}

/// Estimates the input speed: over a grid of candidate speeds, scores how
/// strongly the first [`SPEED_HARMONICS`] mesh harmonics of every stage hit
/// lines at once (mean of `ln(1 + z / n_axes)` at the largest `z` within
/// +-`search_bins` of each predicted line, `z` the noise-normalised power),
/// and keeps the best. A speed that explains one stage but not the other
/// scores low, so all stages must agree.
///
/// # Errors
/// [`DiagnoseError::SpeedNotFound`] when no mesh line is detected at the best speed.
pub fn estimate_speed(
    spec: &CombinedSpectrum,
    gearbox: &Gearbox,
    options: &DiagnoseOptions,
    source_name: &str,
) -> Result<SpeedEstimate, DiagnoseError> {
    let opts = &options.sidebands;
    let per_rpm: Vec<f64> = gearbox
        .kinematics(1.0)
        .map_err(DiagnoseError::Kinematics)?
        .meshes
        .iter()
        .map(|m| m.freq_hz)
        .collect();
    let df = spec.freq_step_hz;
    let nyquist_hz = (spec.len() - 1) as f64 * df;
    let (c_min, c_max) = per_rpm
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), c| (a.min(*c), b.max(*c)));
    let (lo, hi) = options.speed_search_rpm.unwrap_or_else(|| {
        match gearbox.operating_point.as_ref().map(|o| o.input_speed_rpm) {
            Some(r) if r > 0.0 => (
                r * (1.0 - SPEED_SEARCH_FRACTION),
                r * (1.0 + SPEED_SEARCH_FRACTION),
            ),
            _ => (10.0 * df / c_min, 0.5 * nyquist_hz / c_max),
        }
    });
    let not_found = || DiagnoseError::SpeedNotFound {
        source_name: source_name.to_string(),
        lo_rpm: lo,
        hi_rpm: hi,
    };
    if !(lo > 0.0 && hi > lo && lo.is_finite() && hi.is_finite()) {
        return Err(not_found());
    }
    let n_axes = spec.n_axes.max(1) as f64;
    let z_at = |f: f64| -> Option<f64> {
        if f >= nyquist_hz {
            return None;
        }
        let c = (f / df).round() as usize;
        let lo_b = c.saturating_sub(opts.search_bins);
        let hi_b = (c + opts.search_bins).min(spec.len() - 1);
        (lo_b <= hi_b).then(|| spec.z[lo_b..=hi_b].iter().cloned().fold(0.0, f64::max))
    };
    let score = |r: f64| -> f64 {
        let mut total = 0.0;
        let mut count = 0usize;
        for c in &per_rpm {
            for h in 1..=SPEED_HARMONICS {
                if let Some(z) = z_at(h as f64 * c * r) {
                    total += (1.0 + z / n_axes).ln();
                    count += 1;
                }
            }
        }
        if count == 0 {
            0.0
        } else {
            total / count as f64
        }
    };
    let step = SPEED_GRID_BINS * df / (SPEED_HARMONICS as f64 * c_max);
    let candidates = (((hi - lo) / step).ceil() as usize + 1).clamp(2, MAX_SPEED_CANDIDATES);
    let step = (hi - lo) / (candidates - 1) as f64;
    let (best_r, best_score) = (0..candidates)
        .map(|i| {
            let r = lo + i as f64 * step;
            (r, score(r))
        })
        .fold(
            (lo, f64::NEG_INFINITY),
            |a, b| if b.1 > a.1 { b } else { a },
        );
    // Agreement at the best speed.
    let mut tested = 0;
    let mut detected = 0;
    let mut stages_agreeing = 0;
    for c in &per_rpm {
        let mut any = false;
        for h in 1..=SPEED_HARMONICS {
            let f = h as f64 * c * best_r;
            if f >= nyquist_hz {
                continue;
            }
            if let Some(t) = spec.test_line(f, opts.search_bins) {
                tested += 1;
                if t.p_value < opts.line_alpha {
                    detected += 1;
                    any = true;
                }
            }
        }
        stages_agreeing += any as usize;
    }
    if detected == 0 {
        return Err(not_found());
    }
    Ok(SpeedEstimate {
        grid_speed_rpm: best_r,
        search_lo_rpm: lo,
        search_hi_rpm: hi,
        lines_tested: tested,
        lines_detected: detected,
        stages_agreeing,
        score: best_score,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    /// Input orders of the two bench meshes (25 and 45 x 25 / 60 teeth).
    const ORDERS: [f64; 2] = [25.0, 18.75];
    const F_IN_HZ: f64 = 35.0 / 60.0;
    /// The band a +-1 % wobble sweeps, over the mean speed.
    const SWEPT: (f64, f64) = (0.99, 1.01);

    /// Mesh harmonics 1-10 of both bench stages at 35 r/min, 512 Hz, 50 s;
    /// `wobble_rel[s]` a sinusoidal speed wobble at 0.3 Hz seen by stage
    /// `s` (phase modulation of harmonic `h` of index `h Z a f_in / f_w`),
    /// plus a little noise.
    fn mesh_signal(wobble_rel: [f64; 2]) -> Vec<f64> {
        let (fs, n, f_w) = (512.0, 25_600, 0.3);
        (0..n)
            .map(|k| {
                let t = k as f64 / fs;
                let noise = 1e-3 * ((k as f64 * 0.618_034).fract() - 0.5);
                ORDERS
                    .iter()
                    .zip(wobble_rel)
                    .map(|(&z, a)| {
                        // Input angle, rev: f_in (t - a cos(2 pi f_w t) / (2 pi f_w)).
                        let theta = F_IN_HZ * (t - a * (TAU * f_w * t).cos() / (TAU * f_w));
                        (1..=10)
                            .map(|h| (TAU * h as f64 * z * theta).cos() / h as f64)
                            .sum::<f64>()
                    })
                    .sum::<f64>()
                    + noise
            })
            .collect()
    }

    #[test]
    fn mesh_lines_sharpened_accepts_the_resampling_that_sharpens_the_lines() {
        let (fs, df) = (512.0, 512.0 / 25_600.0);
        let mut planner = SpectrumPlanner::new();
        let mut spectra = |w: [f64; 2]| power_spectra(&[mesh_signal(w)], fs, &mut planner);
        let steady = spectra([0.0, 0.0]);
        let wobbly = spectra([0.01, 0.01]);
        let (first, second) = (spectra([0.01, 0.0]), spectra([0.0, 0.01]));
        let mesh_hz = ORDERS.map(|o| o * F_IN_HZ);
        assert!(mesh_lines_sharpened(
            &wobbly, &steady, df, fs, &mesh_hz, SWEPT
        ));
        assert!(!mesh_lines_sharpened(
            &steady, &wobbly, df, fs, &mesh_hz, SWEPT
        ));
        assert!(!mesh_lines_sharpened(
            &steady, &steady, df, fs, &mesh_hz, SWEPT
        ));
        // One stage sharpened, the other smeared: not a speed change.
        assert!(!mesh_lines_sharpened(
            &first, &second, df, fs, &mesh_hz, SWEPT
        ));
        // Two lines cannot reach 1 % (a fundamental at 5 x the first
        // mesh's has 2 harmonics below 0.45 fs: the exact tail is 1/4).
        let few = [5.0 * mesh_hz[0]];
        // The veto: an 'after' whose strongest line lost over half its
        // power is not kept even when its harmonics look concentrated.
        let halved: Vec<Vec<f64>> = steady
            .iter()
            .map(|c| c.iter().map(|p| 0.4 * p).collect())
            .collect();
        // Concentrated, as the steady spectrum is, but the strongest line
        // keeps 0.4 / 0.88 (J0^2 of its wobble) of its power: vetoed.
        let concentrated = mesh_line_log_ratios(
            &channel_sum(&wobbly),
            &channel_sum(&halved),
            df,
            fs,
            &mesh_hz,
            SWEPT,
        );
        assert!(signed_rank_p_above_zero(&concentrated) < SHARPENING_ALPHA);
        assert!(!mesh_lines_sharpened(
            &wobbly, &halved, df, fs, &mesh_hz, SWEPT
        ));
        assert!(!mesh_lines_sharpened(&wobbly, &steady, df, fs, &few, SWEPT));
    }

    #[test]
    fn signed_rank_p_matches_the_exact_small_cases() {
        // n = 3, all positive: W+ = 6, P(W+ >= 6) = 1/8.
        assert!((signed_rank_p_above_zero(&[1.0, 2.0, 3.0]) - 0.125).abs() < 1e-12);
        // n = 3, ranks 1 (+), 2 (-), 3 (+): W+ = 4; the rank subsets with
        // sum >= 4 are {1,3}, {2,3}, {1,2,3}: 3 of 8.
        assert!((signed_rank_p_above_zero(&[1.0, -2.0, 3.0]) - 0.375).abs() < 1e-12);
        assert_eq!(signed_rank_p_above_zero(&[]), 1.0);
        // The normal branch (45 values, a third of them negative) against
        // its own approximation: W+ = 675 of 1035, mean 517.5, sd 88.59.
        let x: Vec<f64> = (1..=45)
            .map(|k| if k % 3 == 0 { -(k as f64) } else { k as f64 })
            .collect();
        let p = signed_rank_p_above_zero(&x);
        let z: f64 = (675.0 - 0.5 - 517.5) / 88.593_171;
        let expected = 0.5 * statrs::function::erf::erfc(z / std::f64::consts::SQRT_2);
        assert!((p - expected).abs() < 1e-6, "{p} vs {expected}");
    }
    /// A detected mesh line of `stage`, harmonic `h`, expected at `h f` Hz
    /// and measured at `measured_hz`.
    fn line(stage: usize, h: usize, f: f64, measured_hz: f64) -> MeshLine {
        MeshLine {
            stage_index: stage,
            harmonic: h,
            expected_hz: h as f64 * f,
            measured_hz,
            amplitude: 1.0,
            snr_db: 20.0,
            p_value: 1e-9,
            detected: true,
            coincident: false,
        }
    }

    #[test]
    fn a_line_of_something_else_in_a_window_does_not_move_the_speed() {
        // Mesh lines of a machine at 30.18 r/min looked for at a given
        // 30 r/min: every harmonic measured at 30.18 / 30 of its expected
        // frequency, except that the window of the stage-1 harmonic 4
        // holds a stronger 50 Hz mains line (50.3 Hz expected).
        let (r0, r_true, df) = (30.0, 30.18, 0.02);
        let f1 = 25.0 * r0 / 60.0;
        let f2 = f1 * 45.0 / 60.0;
        let mut lines = Vec::new();
        for h in 1..=SPEED_HARMONICS {
            let true1 = h as f64 * f1 * r_true / r0;
            lines.push(line(0, h, f1, if h == 4 { 50.0 } else { true1 }));
            lines.push(line(1, h, f2, h as f64 * f2 * r_true / r0));
        }
        let (r, rms) = refine_speed(r0, &lines, df);
        let r = r.unwrap();
        assert!((r - r_true).abs() < 1e-9, "speed {r} r/min, true {r_true}");
        assert!(rms.unwrap() < 1e-12);
        // The plain least-squares fit over every line is pulled away by
        // the mains line (the error this consensus removes).
        let num: f64 = lines.iter().map(|l| l.expected_hz * l.measured_hz).sum();
        let den: f64 = lines.iter().map(|l| l.expected_hz * l.expected_hz).sum();
        assert!((r0 * num / den - r_true).abs() > 0.02);
    }

    #[test]
    fn lines_that_agree_with_none_fall_back_to_the_plain_fit() {
        // Two lines, each 5 bins off its own way: no consensus; the fit is
        // the least squares over both. (Two lines could not make one
        // anyway: fewer than SPEED_CONSENSUS_MIN_LINES.)
        let (r0, df) = (35.0, 0.02);
        let f1 = 25.0 * r0 / 60.0;
        let lines = [
            line(0, 1, f1, f1 + 5.0 * df),
            line(0, 2, f1, 2.0 * f1 - 5.0 * df),
        ];
        let (r, _) = refine_speed(r0, &lines, df);
        let num = f1 * (f1 + 5.0 * df) + 2.0 * f1 * (2.0 * f1 - 5.0 * df);
        let den = f1 * f1 + 4.0 * f1 * f1;
        assert!((r.unwrap() - r0 * num / den).abs() < 1e-12);
        assert_eq!(refine_speed(r0, &[], df), (None, None));
    }
    #[test]
    fn a_pair_that_agrees_by_chance_is_no_consensus() {
        // A wrong given speed: the ten windows hold lines of other origins
        // at scattered offsets, two of which happen to imply the same speed.
        // The fit stays the plain one, whose residual shows the misfit.
        let (r0, df) = (66.0, 0.02);
        let f1 = 25.0 * r0 / 60.0;
        let f2 = f1 * 45.0 / 60.0;
        let offsets_rel = [-0.021, 0.013, -0.008, 0.027, -0.017];
        let mut lines = Vec::new();
        for h in 1..=SPEED_HARMONICS {
            let o = offsets_rel[h - 1];
            lines.push(line(0, h, f1, h as f64 * f1 * (1.0 + o)));
            // Stage 2 scattered the other way, except harmonic 1, which
            // agrees with stage 1's harmonic 1.
            let o2 = if h == 1 { o } else { -o / 2.0 };
            lines.push(line(1, h, f2, h as f64 * f2 * (1.0 + o2)));
        }
        let (_, rms) = refine_speed(r0, &lines, df);
        assert!(rms.unwrap() > 0.005, "{rms:?}");
    }
}
