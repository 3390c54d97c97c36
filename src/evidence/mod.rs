//! Model-independent evidence of a localised gear fault, each kind with its
//! own null distribution, and one combiner ([`fuse`]) that turns them into
//! a verdict with a stated recording-level false-alarm rate.
//!
//! Every kind of evidence is computed from the recording alone (after the
//! optional order tracking of [`crate::tracking`]): its null distribution is
//! analytic or drawn from surrogates of the same recording, never from the
//! project's model or fixtures. An [`Evidence`] carries the statistic, the
//! null it is compared with, the p-value, and what backs it in the report
//! (lines, bands).
//!
//! Kinds:
//! - [`EvidenceKind::SidebandComb`]: the summed normalised power of all the
//!   sideband orders `|j| >= 3` of one shaft around every mesh harmonic of
//!   one stage ([`comb`]).
//! - [`EvidenceKind::TsaDifference`] / [`EvidenceKind::TsaResidual`]: FM4,
//!   NA4, M6A or kurtosis of a shaft's time-synchronous average after the
//!   mesh components are removed.
//! - [`EvidenceKind::Demodulation`]: narrowband amplitude and phase
//!   demodulation of a mesh harmonic band per revolution of a shaft
//!   (McFadden 1986, 1987).
//! - [`EvidenceKind::Envelope`]: the squared-envelope spectrum of the most
//!   impulsive band (spectral kurtosis) at a shaft's rate and harmonics.
//!
//! What is not a gear fault (mains, non-synchronous lines, knocks, drift) is
//! recorded as a [`Discounted`] item and said in the report.

pub mod comb;
pub mod demod;
pub mod discount;
pub mod envelope;
pub mod fuse;
pub mod tsa;

use serde::Serialize;

/// The kinds of evidence (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum EvidenceKind {
    /// Summed sideband power of a shaft's comb around one stage's mesh harmonics.
    SidebandComb,
    /// Statistic of the TSA difference signal (regular components and first-order sidebands removed).
    TsaDifference,
    /// Statistic of the TSA residual signal (regular mesh components removed).
    TsaResidual,
    /// Narrowband demodulation (amplitude and phase) of a mesh band.
    Demodulation,
    /// Squared-envelope spectrum of the most impulsive band.
    Envelope,
}

impl EvidenceKind {
    /// Short human-readable name for the report.
    pub fn label(self) -> &'static str {
        match self {
            Self::SidebandComb => "sideband comb",
            Self::TsaDifference => "TSA difference",
            Self::TsaResidual => "TSA residual",
            Self::Demodulation => "mesh demodulation",
            Self::Envelope => "envelope",
        }
    }
}

/// The null distribution a statistic is compared with.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "family", rename_all = "kebab-case")]
pub enum Null {
    /// `Gamma(shape, scale)`: a sum of `shape` independent unit exponentials
    /// (noise-normalised bin powers) has `Gamma(shape, 1)`.
    Gamma {
        /// Shape (dimensionless).
        shape: f64,
        /// Scale (units of the statistic).
        scale: f64,
    },
    /// `shift + Gamma(shape, scale)`: a skewed null matched to a mean, a
    /// variance and a skewness (a weighted sum of capped Gamma powers).
    ShiftedGamma {
        /// Shape (dimensionless), `4 / skewness^2`.
        shape: f64,
        /// Scale (units of the statistic).
        scale: f64,
        /// Location (units of the statistic): the null mean minus `shape * scale`.
        shift: f64,
    },
    /// Normal with the given mean and standard deviation (an asymptotic
    /// null, e.g. the sample kurtosis of Gaussian noise with an effective
    /// sample size).
    Normal {
        /// Mean (units of the statistic).
        mean: f64,
        /// Standard deviation (units of the statistic).
        sd: f64,
    },
    /// A location and scale fitted to surrogates of the recording itself
    /// (e.g. synchronous averages at incommensurate periods), with the
    /// p-value from a normal tail on `ln(statistic)` or the statistic.
    SurrogateFit {
        /// How the surrogates were made.
        surrogate: String,
        /// Number of surrogates.
        draws: usize,
        /// Fitted mean (of the transformed statistic).
        mean: f64,
        /// Fitted standard deviation (of the transformed statistic).
        sd: f64,
        /// True when the fit is on `ln(statistic)`.
        log: bool,
    },
    /// An empirical (permutation or surrogate rank) null: `p = (1 + exceedances) / (1 + draws)`.
    Empirical {
        /// How the null draws were made.
        surrogate: String,
        /// Number of draws.
        draws: usize,
        /// Draws at least as large as the statistic.
        exceedances: usize,
    },
}

impl Null {
    /// Upper-tail p-value of `statistic` under this null, in `[0, 1]`.
    /// Distributions come from statrs.
    pub fn upper_tail(&self, statistic: f64) -> f64 {
        use statrs::distribution::{ContinuousCDF, Gamma, Normal};
        if statistic.is_nan() {
            return 1.0;
        }
        let p = match self {
            Self::Gamma { shape, scale } => {
                if statistic <= 0.0 {
                    return 1.0;
                }
                match Gamma::new(*shape, 1.0 / *scale) {
                    Ok(g) => g.sf(statistic),
                    Err(_) => 1.0,
                }
            }
            Self::ShiftedGamma {
                shape,
                scale,
                shift,
            } => {
                let x = statistic - shift;
                if x <= 0.0 {
                    return 1.0;
                }
                match Gamma::new(*shape, 1.0 / *scale) {
                    Ok(g) => g.sf(x),
                    Err(_) => 1.0,
                }
            }
            Self::Normal { mean, sd } => match Normal::new(*mean, *sd) {
                Ok(n) => n.sf(statistic),
                Err(_) => 1.0,
            },
            Self::SurrogateFit { mean, sd, log, .. } => {
                let x = if *log {
                    if statistic <= 0.0 {
                        return 1.0;
                    }
                    statistic.ln()
                } else {
                    statistic
                };
                match Normal::new(*mean, *sd) {
                    Ok(n) => n.sf(x),
                    Err(_) => 1.0,
                }
            }
            Self::Empirical {
                draws, exceedances, ..
            } => (1 + exceedances) as f64 / (1 + draws) as f64,
        };
        p.clamp(0.0, 1.0)
    }
}

/// Something in the report that backs a piece of evidence.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum Backing {
    /// A spectral line.
    Line {
        /// Frequency, Hz.
        freq_hz: f64,
        /// Sideband order relative to its mesh harmonic (0: not a sideband).
        order: i32,
        /// Power over the local noise floor, dB.
        snr_db: f64,
    },
    /// A frequency band.
    Band {
        /// Lower edge, Hz.
        lo_hz: f64,
        /// Upper edge, Hz.
        hi_hz: f64,
    },
    /// A named number (e.g. the revolution of largest phase excursion).
    Value {
        /// What it is, with its unit.
        name: String,
        /// Its value.
        value: f64,
    },
}

/// One piece of evidence: a statistic, its null and p-value, for one shaft
/// (and, when it can tell, one mesh).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evidence {
    /// Kind.
    pub kind: EvidenceKind,
    /// Shaft whose rotation the statistic is synchronous with.
    pub shaft: String,
    /// Stage whose mesh carries it, when the kind tells the mesh.
    pub stage_index: Option<usize>,
    /// Gear of that stage on the shaft, when the stage is known.
    pub gear: Option<u32>,
    /// Name of the statistic ("comb power", "FM4", "kurtosis", ...).
    pub statistic_name: String,
    /// Value of the statistic (units per kind; normalised powers are dimensionless).
    pub statistic: f64,
    /// Null distribution of the statistic.
    pub null: Null,
    /// Upper-tail p-value under the null (not corrected for multiplicity).
    pub p_value: f64,
    /// Effect size for the report and for naming the gear: the statistic's
    /// excess over its null mean in the null's standard deviations
    /// (dimensionless; 0 when not defined).
    pub excess_sd: f64,
    /// Lines, bands or numbers that back it.
    pub backing: Vec<Backing>,
}

impl Evidence {
    /// Builds an evidence item, computing the p-value from the null.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        kind: EvidenceKind,
        shaft: impl Into<String>,
        stage_index: Option<usize>,
        gear: Option<u32>,
        statistic_name: impl Into<String>,
        statistic: f64,
        null: Null,
        excess_sd: f64,
        backing: Vec<Backing>,
    ) -> Self {
        let p_value = null.upper_tail(statistic);
        Self {
            kind,
            shaft: shaft.into(),
            stage_index,
            gear,
            statistic_name: statistic_name.into(),
            statistic,
            null,
            p_value,
            excess_sd,
            backing,
        }
    }
}

/// Something seen in the recording and discounted as not a gear fault.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Discounted {
    /// What kind of thing it is ("mains", "non-synchronous line", "knocks", "drift", ...).
    pub what: String,
    /// Where, Hz (0 when not a line).
    pub freq_hz: f64,
    /// One sentence for the report, e.g. "impacts at 3.57 x input shaft,
    /// synchronous with no gear: not a gear fault (a bearing?)".
    pub sentence: String,
}

/// What every kind of evidence reads: the recording's channels at a
/// constant (or order-tracked) speed, the kinematics at that speed and the
/// combined spectrum the line tests use.
#[derive(Debug, Clone, Copy)]
pub struct EvidenceInput<'a> {
    /// Per-axis samples after pre-processing and, when the speed varies,
    /// angular resampling to the constant mean speed; signal units.
    pub channels: &'a [&'a [f64]],
    /// Sampling rate of `channels`, Hz.
    pub sample_rate_hz: f64,
    /// Shaft and mesh rates at the speed used.
    pub kinematics: &'a crate::gearbox::Kinematics,
    /// The gearbox (tooth counts of every gear).
    pub gearbox: &'a crate::gearbox::Gearbox,
    /// Hann amplitude spectra of `channels`, combined over axes with their noise floor.
    pub spectrum: &'a crate::sidebands::CombinedSpectrum,
    /// Frequencies of lines found and discounted as not gear lines (mains,
    /// non-synchronous tones), Hz: tests skip bins near them.
    pub discounted_hz: &'a [f64],
    /// Bands discounted as a tone smeared by the angular resampling
    /// (`(lo_hz, hi_hz)`, [`discount::smeared_tone_bands`]): tests skip them.
    pub discounted_bands_hz: &'a [(f64, f64)],
    /// Half-width, Hz, of the band around every mesh harmonic where an
    /// estimated speed profile's error lives when `channels` were
    /// resampled to it ([`crate::tracking::phase::MIN_FITTED_INPUT_ORDER`]
    /// input orders: the tracker follows as speed whatever it sees slower
    /// than that, noise included, and the resampling writes its error into
    /// the signal as phase modulation of every carrier); 0 when the speed
    /// was constant, given or measured by a tachometer. Line tests skip it.
    pub tracking_error_band_hz: f64,
    /// Highest frequency, Hz, that `channels` hold faithfully: the sample
    /// rate's Nyquist, or, when they were resampled to a varying speed,
    /// the Nyquist of the fastest moment mapped to the mean speed
    /// (`fs / 2 x mean / max`). Above it the resampled record is empty
    /// while the shaft turns fast and full while it turns slowly (and the
    /// interpolation's error grows there), so its amplitude follows the
    /// speed: measured on the independent generator with a 30-40 r/min
    /// ramp, the envelope chose 248-256 Hz and read that modulation at
    /// shaft rates. Tests read nothing above it.
    pub faithful_band_hz: f64,
}
