//! Baselines of the same machine: healthy recordings whose windows are the
//! null population of every feature, for machines the model does not
//! describe (issue 10).
//!
//! # What a baseline is
//! Each healthy recording is cut into consecutive windows of
//! [`WINDOW_REVOLUTIONS`] turns of the gearbox's slowest shaft, and each
//! window gives the load-normalised features of [`features`] (mesh-harmonic
//! pattern, first- and higher-order sidebands of every shaft around every
//! mesh it takes part in, kurtosis; all in dB). The baseline keeps every
//! window's values ([`Baseline`], saved as JSON by `gearfault baseline
//! build`), so the population can be reported and recomputed.
//!
//! # The null and the threshold
//! A recording to diagnose is cut into windows the same way; per feature
//! its mean over its `k` windows is compared with the baseline by a
//! one-way random-effects model: a window's value is
//! `mu + b_r + e_rw`, with `b_r ~ N(0, s_b^2)` the recording's offset (day,
//! load, mounting) and `e_rw ~ N(0, s_w^2)` the window's scatter. From `R`
//! baseline recordings of `n_r` windows (`n` in all):
//! - `s_w^2` is the pooled within-recording variance (`n - R` degrees of
//!   freedom);
//! - `s_b^2` is the ANOVA estimate from the recording means (`R - 1` df),
//!   but never below [`MIN_BETWEEN_RECORDING_SD_DB`]^2 (then taken as
//!   known): with one recording, or a few at similar loads, the
//!   between-recording spread is not measured, and a new day's recording
//!   at another load differs by more than its windows do. (Measured on the
//!   independent generator, four recordings of a machine at loads drawn
//!   apart: without this floor 4 % of healthy recordings were called
//!   changed, 9 % with every confounder; with it 0 % and 2 %.)
//! - `mu` is the mean of the recording means.
//!
//! The new recording's mean then differs from `mu` with variance
//! `V = s_b^2 (1 + 1/R) + s_w^2 (1/k + mean(1/n_r) / R)`, and
//! `t = (x - mu) / sqrt(V)` follows Student's t with the
//! Welch-Satterthwaite degrees of freedom of `V` (an assumed floor counts
//! as known). Each feature's p-value is two-sided: a feature that falls as
//! well as one that rises says the machine is not the baseline's. The
//! recording is a FAULT when the smallest Bonferroni-corrected p-value is
//! below the recording-level false-alarm rate (1 %), as in
//! [`crate::evidence::fuse`], for the same reason: the features are
//! dependent in ways that are not modelled.
//!
//! # The noise-only evidence joins when the baseline passes it
//! The model-independent evidence of [`crate::evidence`] tests each
//! sideband family and envelope line against the recording's own noise;
//! that null holds on a machine whose healthy spectrum has no such lines
//! and fails on one that has them (the NREL rig's healthy recordings are
//! FAULT under it). The baseline tests it: when every healthy baseline
//! recording passes under the noise-only null, the noise-only evidence of
//! the recording joins the comparison, each family at half the false-alarm
//! rate (Bonferroni over the two); when any fails, only the baseline
//! features decide. The machine's own recordings thus choose the null.
//!
//! # Naming
//! When the noise-only evidence decides (it is the more significant for
//! its share), its own naming is used. Otherwise the most significant
//! feature names what changed: sidebands of a shaft
//! around a stage name that stage's gear on that shaft; a mesh level names
//! both gears of its stage; kurtosis names no gear.
//!
//! # How far load robustness holds
//! Every feature is a ratio, so a sensor gain or a change of overall level
//! cancels. What a load change does to the *shape* (the harmonic pattern,
//! sidebands relative to the carrier) is machine-specific: on a machine
//! whose pattern moves by more than a few dB with load, a baseline at one
//! load will call another load a change. With one baseline recording the
//! assumed `s_b` tolerates about +-6 dB on one feature (3 sd); build the
//! baseline from healthy recordings at the loads the machine runs at, and
//! `s_b` is measured instead.

pub mod features;

use crate::gearbox::{Gearbox, Kinematics};
use features::{feature_keys, FeatureKey, FeatureKind, WindowAnalyser};
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Windows are this many turns of the gearbox's slowest shaft: the slowest
/// shaft's sidebands are then 4 bins apart in a window's spectrum, clear
/// of the Hann main lobe (+-2 bins) of their neighbours.
pub const WINDOW_REVOLUTIONS: f64 = 4.0;

/// Least between-recording standard deviation of every feature, dB (what
/// is assumed when the baseline cannot measure it). In
/// spectral trend monitoring a change of 6 dB (twice the amplitude) of a
/// machine's line from its baseline is the customary threshold of a
/// significant change, 20 dB a serious one (R. B. Randall, *Vibration-based
/// Condition Monitoring*, Wiley 2011, ch. 1, after the Bruel & Kjaer
/// practice). 2 dB puts 6 dB at 3 sd: day-to-day and load-to-load
/// differences smaller than that are taken as the machine's own.
pub const MIN_BETWEEN_RECORDING_SD_DB: f64 = 2.0;

/// Format tag of a saved baseline.
pub const BASELINE_FORMAT: &str = "gearfault-baseline";
/// Version of the saved baseline's layout.
pub const BASELINE_FORMAT_VERSION: u32 = 1;

/// Errors of building, reading or using a baseline, each naming the file.
#[derive(Debug, thiserror::Error)]
pub enum BaselineError {
    #[error("{source_name}: {samples} samples at {sample_rate_hz} Hz is shorter than one baseline window ({window_s:.3} s: {revolutions} turns of the {shaft} shaft at {shaft_hz:.4} Hz)")]
    TooShort {
        source_name: String,
        samples: usize,
        sample_rate_hz: f64,
        window_s: f64,
        revolutions: f64,
        shaft: String,
        shaft_hz: f64,
    },
    #[error("a baseline needs at least {needed} windows in all, the recordings give {found}: give more or longer healthy recordings")]
    TooFewWindows { found: usize, needed: usize },
    #[error("{path}: cannot read the baseline: {message}")]
    Read { path: String, message: String },
    #[error("{path}: not a gearfault baseline (expected \"format\": \"{BASELINE_FORMAT}\" version {BASELINE_FORMAT_VERSION}): {message}")]
    Format { path: String, message: String },
    #[error("{source_name}: no feature in common with the baseline (its channels are {baseline_channels}, the recording's {recording_channels})")]
    NoCommonFeatures {
        source_name: String,
        baseline_channels: String,
        recording_channels: String,
    },
    #[error("{source_name}: channel '{channel}' does not match the baseline's channels ({baseline_channels}) and the others do: every channel must be in the baseline")]
    ChannelMismatch {
        source_name: String,
        channel: String,
        baseline_channels: String,
    },
    #[error("{source_name}: feature {feature} is not finite in window {window} (a channel of zeros, or samples that are not numbers?)")]
    NonFinite {
        source_name: String,
        feature: String,
        window: usize,
    },
    #[error("{source_name}: the baseline was built for the gearbox '{baseline_gearbox}', this recording is diagnosed as '{gearbox}'")]
    GearboxMismatch {
        source_name: String,
        baseline_gearbox: String,
        gearbox: String,
    },
    #[error("gearbox kinematics: {0}")]
    Kinematics(String),
}

/// One healthy recording of a baseline: where it came from and its windows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaselineRecording {
    /// File (or description) it came from.
    pub source: String,
    /// Sampling rate, Hz.
    pub sample_rate_hz: f64,
    /// Input speed its features were read at, r/min.
    pub input_speed_rpm: f64,
    /// Samples per window.
    pub window_samples: usize,
    /// Per window, the value of every feature in [`Baseline::features`] order (dB).
    pub windows: Vec<Vec<f64>>,
    /// Smallest corrected p-value of the recording's noise-only evidence
    /// (its spectrum diagnosis without a baseline); below the false-alarm
    /// rate, this healthy recording fails the noise-only null.
    pub noise_min_corrected_p_value: f64,
    /// Its spectrum verdict under the noise-only null was FAULT.
    pub noise_null_fault: bool,
}

/// The healthy population of a machine (saved as JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    /// [`BASELINE_FORMAT`].
    pub format: String,
    /// [`BASELINE_FORMAT_VERSION`].
    pub format_version: u32,
    /// gearfault version that built it.
    pub tool_version: String,
    /// Name of the gearbox file it was built for.
    pub gearbox_name: String,
    /// Window length in turns of the slowest shaft, [`WINDOW_REVOLUTIONS`].
    pub window_revolutions: f64,
    /// Channel names of its recordings.
    pub channels: Vec<String>,
    /// The features, in the order of every window's values.
    pub features: Vec<FeatureKey>,
    /// The recordings.
    pub recordings: Vec<BaselineRecording>,
}

/// One healthy recording's part of a baseline being built.
#[derive(Debug, Clone, PartialEq)]
pub struct BaselineInput {
    /// Where it came from.
    pub source: String,
    /// Sampling rate, Hz.
    pub sample_rate_hz: f64,
    /// Input speed, r/min.
    pub input_speed_rpm: f64,
    /// Its noise-only smallest corrected p-value.
    pub noise_min_corrected_p_value: f64,
    /// Its noise-only verdict was FAULT.
    pub noise_null_fault: bool,
    /// Its window features.
    pub features: RecordingFeatures,
}

/// Fewest windows in a baseline: with two, the within-recording spread has
/// at least one degree of freedom.
pub const MIN_BASELINE_WINDOWS: usize = 2;

/// One recording's window features at its speed.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingFeatures {
    /// Features, in order.
    pub keys: Vec<FeatureKey>,
    /// Samples per window.
    pub window_samples: usize,
    /// Per window, the values in `keys` order.
    pub windows: Vec<Vec<f64>>,
}

/// The slowest shaft of `kin`: (name, rate Hz).
fn slowest_shaft(kin: &Kinematics) -> (String, f64) {
    kin.shafts
        .iter()
        .min_by(|a, b| a.freq_hz.total_cmp(&b.freq_hz))
        .map_or((String::new(), f64::NAN), |s| (s.shaft.clone(), s.freq_hz))
}

/// The window features of channels `axes` (named `names`) at the speed of
/// `kin`: consecutive windows of [`WINDOW_REVOLUTIONS`] turns of the slowest
/// shaft, the remainder left out.
///
/// # Errors
/// [`BaselineError::TooShort`] when not one window fits,
/// [`BaselineError::NonFinite`] when a feature is not a number.
pub fn recording_features(
    axes: &[&[f64]],
    names: &[String],
    sample_rate_hz: f64,
    kin: &Kinematics,
    source_name: &str,
) -> Result<RecordingFeatures, BaselineError> {
    let keys = feature_keys(names, kin, sample_rate_hz);
    let (shaft, shaft_hz) = slowest_shaft(kin);
    let window_s = WINDOW_REVOLUTIONS / shaft_hz;
    let window_samples = (window_s * sample_rate_hz).round() as usize;
    let samples = axes.first().map_or(0, |a| a.len());
    let count = samples.checked_div(window_samples).unwrap_or(0);
    if count == 0 || !window_s.is_finite() {
        return Err(BaselineError::TooShort {
            source_name: source_name.to_string(),
            samples,
            sample_rate_hz,
            window_s,
            revolutions: WINDOW_REVOLUTIONS,
            shaft,
            shaft_hz,
        });
    }
    let mut analyser = WindowAnalyser::new();
    let mut windows = Vec::with_capacity(count);
    let mut slices: Vec<&[f64]> = Vec::with_capacity(axes.len());
    for w in 0..count {
        slices.clear();
        slices.extend(
            axes.iter()
                .map(|a| &a[w * window_samples..(w + 1) * window_samples]),
        );
        let mut values = Vec::with_capacity(keys.len());
        analyser.features(&slices, names, sample_rate_hz, kin, &keys, &mut values);
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(BaselineError::NonFinite {
                source_name: source_name.to_string(),
                feature: keys[i].describe(None),
                window: w,
            });
        }
        windows.push(values);
    }
    Ok(RecordingFeatures {
        keys,
        window_samples,
        windows,
    })
}

impl Baseline {
    /// A baseline of `gearbox` on `channels` from recordings' features.
    /// Features every recording has are kept (in the first recording's
    /// order).
    ///
    /// # Errors
    /// [`BaselineError::TooFewWindows`] with fewer than
    /// [`MIN_BASELINE_WINDOWS`] windows in all.
    pub fn from_features(
        gearbox: &Gearbox,
        channels: Vec<String>,
        recordings: Vec<BaselineInput>,
    ) -> Result<Self, BaselineError> {
        let total: usize = recordings.iter().map(|r| r.features.windows.len()).sum();
        if total < MIN_BASELINE_WINDOWS {
            return Err(BaselineError::TooFewWindows {
                found: total,
                needed: MIN_BASELINE_WINDOWS,
            });
        }
        let keys: Vec<FeatureKey> = recordings[0]
            .features
            .keys
            .iter()
            .filter(|k| recordings.iter().all(|r| r.features.keys.contains(k)))
            .cloned()
            .collect();
        let recordings = recordings
            .into_iter()
            .map(|input| {
                let f = &input.features;
                let index: Vec<usize> = keys
                    .iter()
                    .map(|k| {
                        f.keys
                            .iter()
                            .position(|x| x == k)
                            .expect("kept keys are in every recording")
                    })
                    .collect();
                BaselineRecording {
                    source: input.source.clone(),
                    sample_rate_hz: input.sample_rate_hz,
                    input_speed_rpm: input.input_speed_rpm,
                    noise_min_corrected_p_value: input.noise_min_corrected_p_value,
                    noise_null_fault: input.noise_null_fault,
                    window_samples: f.window_samples,
                    windows: f
                        .windows
                        .iter()
                        .map(|w| index.iter().map(|&i| w[i]).collect())
                        .collect(),
                }
            })
            .collect();
        Ok(Self {
            format: BASELINE_FORMAT.to_string(),
            format_version: BASELINE_FORMAT_VERSION,
            tool_version: env!("CARGO_PKG_VERSION").to_string(),
            gearbox_name: gearbox.name.clone(),
            window_revolutions: WINDOW_REVOLUTIONS,
            channels,
            features: keys,
            recordings,
        })
    }

    /// Reads a saved baseline.
    ///
    /// # Errors
    /// [`BaselineError::Read`] or [`BaselineError::Format`] naming `path`.
    pub fn from_path(path: &std::path::Path) -> Result<Self, BaselineError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| BaselineError::Read {
            path: shown.clone(),
            message: e.to_string(),
        })?;
        Self::from_json_str(&text, &shown)
    }

    /// Parses a saved baseline; `path` names it in errors.
    ///
    /// # Errors
    /// [`BaselineError::Format`] for JSON that is not a baseline of this version.
    pub fn from_json_str(text: &str, path: &str) -> Result<Self, BaselineError> {
        let format_err = |message: String| BaselineError::Format {
            path: path.to_string(),
            message,
        };
        let b: Baseline = serde_json::from_str(text).map_err(|e| format_err(e.to_string()))?;
        if b.format != BASELINE_FORMAT || b.format_version != BASELINE_FORMAT_VERSION {
            return Err(format_err(format!(
                "found \"format\": \"{}\" version {}",
                b.format, b.format_version
            )));
        }
        let n = b.features.len();
        for (r, rec) in b.recordings.iter().enumerate() {
            for (w, win) in rec.windows.iter().enumerate() {
                if win.len() != n {
                    return Err(format_err(format!(
                        "recording {r} window {w} has {} values, the baseline {n} features",
                        win.len()
                    )));
                }
                if let Some(i) = win.iter().position(|v| !v.is_finite()) {
                    return Err(format_err(format!(
                        "recording {r} window {w} feature {i} is not a finite number"
                    )));
                }
            }
        }
        let total: usize = b.recordings.iter().map(|r| r.windows.len()).sum();
        if total < MIN_BASELINE_WINDOWS {
            return Err(format_err(format!(
                "{total} windows, a baseline needs at least {MIN_BASELINE_WINDOWS}"
            )));
        }
        Ok(b)
    }

    /// Whether every baseline recording passed under the noise-only null:
    /// the noise-only evidence is then valid for this machine.
    pub fn noise_null_holds(&self) -> bool {
        self.recordings.iter().all(|r| !r.noise_null_fault)
    }

    /// Windows in all.
    pub fn window_count(&self) -> usize {
        self.recordings.iter().map(|r| r.windows.len()).sum()
    }

    /// The random-effects population of feature `j` (module docs).
    pub fn population(&self, j: usize) -> Population {
        let groups: Vec<Vec<f64>> = self
            .recordings
            .iter()
            .filter(|r| !r.windows.is_empty())
            .map(|r| r.windows.iter().map(|w| w[j]).collect())
            .collect();
        Population::from_groups(&groups)
    }

    /// Compares a recording's features with the baseline at
    /// false-alarm rate `alpha` (module docs).
    ///
    /// # Errors
    /// [`BaselineError::NoCommonFeatures`] when the recording shares no
    /// feature with the baseline, [`BaselineError::ChannelMismatch`] when
    /// some but not all of its channels are the baseline's.
    pub fn compare(
        &self,
        recording: &RecordingFeatures,
        recording_channels: &[String],
        gearbox: &Gearbox,
        alpha: f64,
        source_name: &str,
        noise: Option<&crate::evidence::fuse::Fusion>,
    ) -> Result<BaselineComparison, BaselineError> {
        if gearbox.name != self.gearbox_name {
            return Err(BaselineError::GearboxMismatch {
                source_name: source_name.to_string(),
                baseline_gearbox: self.gearbox_name.clone(),
                gearbox: gearbox.name.clone(),
            });
        }
        if let Some(c) = recording_channels
            .iter()
            .find(|c| !self.channels.contains(c))
        {
            if recording_channels.iter().any(|c| self.channels.contains(c)) {
                return Err(BaselineError::ChannelMismatch {
                    source_name: source_name.to_string(),
                    channel: c.clone(),
                    baseline_channels: self.channels.join(", "),
                });
            }
        }
        let k = recording.windows.len() as f64;
        let mut items = Vec::new();
        for (j, key) in self.features.iter().enumerate() {
            let Some(i) = recording.keys.iter().position(|x| x == key) else {
                continue;
            };
            let value = recording.windows.iter().map(|w| w[i]).sum::<f64>() / k;
            let pop = self.population(j);
            let (sd, df) = pop.prediction_sd(recording.windows.len());
            let t = (value - pop.mean) / sd;
            let p_value = match StudentsT::new(0.0, 1.0, df) {
                Ok(dist) => (2.0 * dist.sf(t.abs())).min(1.0),
                Err(_) => 1.0,
            };
            items.push(FeatureComparison {
                feature: key.clone(),
                description: key.describe(Some(gearbox)),
                value_db: value,
                baseline_mean_db: pop.mean,
                baseline_min_db: pop.min,
                baseline_max_db: pop.max,
                prediction_sd_db: sd,
                degrees_of_freedom: df,
                t,
                p_value,
                corrected_p_value: 1.0,
                significant: false,
            });
        }
        if items.is_empty() {
            return Err(BaselineError::NoCommonFeatures {
                source_name: source_name.to_string(),
                baseline_channels: self.channels.join(", "),
                recording_channels: recording_channels.join(", "),
            });
        }
        // The noise-only evidence joins when every healthy recording of the
        // baseline passed under it; the false-alarm rate is then split
        // between the two families (Bonferroni again).
        let noise = noise.filter(|_| self.noise_null_holds());
        let feature_alpha = if noise.is_some() { alpha / 2.0 } else { alpha };
        let m = items.len() as f64;
        for it in &mut items {
            it.corrected_p_value = (it.p_value * m).min(1.0);
            it.significant = it.corrected_p_value < feature_alpha;
        }
        let best = significance_order(&items)[0];
        let features_fault = items[best].significant;
        let noise_fault = noise.is_some_and(|f| f.min_corrected_p_value < alpha / 2.0);
        // The family whose evidence is stronger for its share names the gear.
        let noise_decides = noise_fault
            && (!features_fault
                || noise.map_or(1.0, |f| f.min_corrected_p_value) <= items[best].corrected_p_value);
        let fault = features_fault || noise_fault;
        let (suspected_shaft, suspected_gears) = match (noise_decides, fault) {
            (true, _) => {
                let f = noise.expect("noise decides only when present");
                (f.suspected_shaft.clone(), f.suspected_gears.clone())
            }
            (false, true) => name_gears(&items[best].feature, gearbox),
            (false, false) => (None, Vec::new()),
        };
        let b = &items[best];
        let direction = if b.t > 0.0 { "above" } else { "below" };
        let range = format!(
            "baseline {:.1} to {:.1} dB over {} windows of {} recording{}",
            b.baseline_min_db,
            b.baseline_max_db,
            self.window_count(),
            self.recordings.len(),
            if self.recordings.len() == 1 { "" } else { "s" }
        );
        let noise_note = match (noise, self.noise_null_holds()) {
            (Some(f), _) => format!(
                " The noise-only evidence, which every baseline recording passed, {} (smallest corrected p {:.2e}, at {}).",
                if noise_fault { "also finds a fault" } else { "finds none" },
                f.min_corrected_p_value,
                alpha / 2.0
            ),
            (None, false) => " The noise-only evidence does not decide: the baseline's own healthy recordings fail it.".to_string(),
            (None, true) => String::new(),
        };
        let reason = if noise_decides {
            let f = noise.expect("noise decides only when present");
            format!(
                "Fault against the noise-only null, which this machine's healthy baseline recordings all pass: {}{}",
                f.reason,
                if features_fault {
                    format!(" The baseline features also changed: {} is {:.1} dB ({range}).", b.description, b.value_db)
                } else {
                    String::new()
                }
            )
        } else if fault {
            format!(
                "Changed from the healthy baseline: {} is {:.1} dB, {:.1} dB {direction} the baseline mean ({range}); corrected p = {:.2e} < {alpha} over {} features.",
                b.description,
                b.value_db,
                (b.value_db - b.baseline_mean_db).abs(),
                b.corrected_p_value,
                items.len()
            )
        } else {
            format!(
                "Within the healthy baseline: none of {} features differs at the {} % false-alarm rate (the most extreme, {}, is {:.1} dB, {range}; corrected p = {:.2}).",
                items.len(),
                100.0 * alpha,
                b.description,
                b.value_db,
                b.corrected_p_value
            )
        };
        let reason = if noise_decides {
            reason
        } else {
            format!("{reason}{noise_note}")
        };
        Ok(BaselineComparison {
            method: "random-effects t, two-sided, bonferroni",
            alpha,
            noise_null_holds: self.noise_null_holds(),
            noise_min_corrected_p_value: noise.map(|f| f.min_corrected_p_value),
            decided_by: if noise_decides {
                "noise-only evidence"
            } else {
                "baseline features"
            },
            windows: recording.windows.len(),
            window_samples: recording.window_samples,
            baseline_windows: self.window_count(),
            baseline_recordings: self.recordings.len(),
            min_between_recording_sd_db: MIN_BETWEEN_RECORDING_SD_DB,
            fault,
            suspected_shaft,
            suspected_gears,
            most_significant: best,
            reason,
            features: items,
        })
    }
}

/// The window features of a recording already diagnosed: the channels the
/// spectra saw (the tachometer split off, resampled to the input-shaft
/// angle when the speed varied) at the diagnosis' speed.
///
/// # Errors
/// Tracking errors (as the diagnosis had none, only a changed recording
/// gives them), [`BaselineError::TooShort`], [`BaselineError::NonFinite`].
pub fn features_of_diagnosed(
    recording: &crate::recording::Recording,
    diagnosis: &crate::diagnose::Diagnosis,
    gearbox: &Gearbox,
    tacho: Option<&crate::tracking::TachoChannel>,
) -> Result<RecordingFeatures, crate::Error> {
    let tracked =
        crate::tracking::tracked_recording(recording, tacho, diagnosis.speed.profile.as_ref())
            .map_err(crate::diagnose::DiagnoseError::from)?;
    let rec = tracked.as_ref().unwrap_or(recording);
    let kin = gearbox
        .kinematics(diagnosis.speed.input_speed_rpm)
        .map_err(BaselineError::Kinematics)?;
    let axes: Vec<&[f64]> = rec.channels.iter().map(|c| c.samples.as_slice()).collect();
    let names: Vec<String> = rec.channels.iter().map(|c| c.name.clone()).collect();
    Ok(recording_features(
        &axes,
        &names,
        rec.sample_rate_hz,
        &kin,
        &rec.source,
    )?)
}

/// Builds a baseline from healthy recordings of `gearbox`: each is
/// diagnosed (spectrum only, for its speed and speed profile) with
/// `options`, then cut into windows ([`BaselineBuilder`]).
///
/// # Errors
/// The first recording's diagnosis or feature error; channels that differ
/// between recordings; too few windows.
pub fn build(
    recordings: &[crate::recording::Recording],
    gearbox: &Gearbox,
    options: &crate::diagnose::DiagnoseOptions,
) -> Result<Baseline, crate::Error> {
    let mut builder = BaselineBuilder::new();
    for rec in recordings {
        builder.add(rec, gearbox, options)?;
    }
    builder.finish(gearbox)
}

/// Diagnoses `rec` (spectrum only, with `options`) and compares it with
/// `baseline` at the recording-level false-alarm rate of `options`.
///
/// # Errors
/// The diagnosis' errors and [`Baseline::compare`]'s.
pub fn diagnose_against(
    rec: &crate::recording::Recording,
    gearbox: &Gearbox,
    options: &crate::diagnose::DiagnoseOptions,
    baseline: &Baseline,
) -> Result<(crate::diagnose::Diagnosis, BaselineComparison), crate::Error> {
    let d = crate::diagnose::diagnose(rec, gearbox, options)?;
    let f = features_of_diagnosed(rec, &d, gearbox, options.tacho.as_ref())?;
    let c = baseline.compare(
        &f,
        &feature_axes(&f.keys),
        gearbox,
        options.false_alarm_rate,
        &rec.source,
        Some(&d.fusion),
    )?;
    Ok((d, c))
}

/// Channel names of a feature list, in first-seen order.
pub fn feature_axes(keys: &[FeatureKey]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for k in keys {
        if !out.contains(&k.axis) {
            out.push(k.axis.clone());
        }
    }
    out
}

/// Accumulates healthy recordings, each with its own diagnosis options
/// (a recording's given speed, tachometer), into a [`Baseline`].
#[derive(Default)]
pub struct BaselineBuilder {
    planner: crate::spectrum::SpectrumPlanner,
    channels: Option<Vec<String>>,
    parts: Vec<BaselineInput>,
}

impl BaselineBuilder {
    /// An empty builder.
    pub fn new() -> Self {
        Self::default()
    }

    /// Diagnoses `rec` (spectrum only) and adds its windows.
    ///
    /// # Errors
    /// Its diagnosis or feature error, or channels that differ from the
    /// first recording's.
    pub fn add(
        &mut self,
        rec: &crate::recording::Recording,
        gearbox: &Gearbox,
        options: &crate::diagnose::DiagnoseOptions,
    ) -> Result<(), crate::Error> {
        let d = crate::diagnose::diagnose_with(rec, gearbox, options, None, &mut self.planner)?;
        let f = features_of_diagnosed(rec, &d, gearbox, options.tacho.as_ref())?;
        let names = feature_axes(&f.keys);
        match &self.channels {
            None => self.channels = Some(names),
            Some(c) if *c != names => {
                return Err(BaselineError::ChannelMismatch {
                    source_name: rec.source.clone(),
                    channel: names.join(", "),
                    baseline_channels: c.join(", "),
                }
                .into())
            }
            Some(_) => {}
        }
        self.parts.push(BaselineInput {
            source: rec.source.clone(),
            sample_rate_hz: rec.sample_rate_hz,
            input_speed_rpm: d.speed.input_speed_rpm,
            noise_min_corrected_p_value: d.fusion.min_corrected_p_value,
            noise_null_fault: d.fusion.fault,
            features: f,
        });
        Ok(())
    }

    /// The baseline.
    ///
    /// # Errors
    /// [`BaselineError::TooFewWindows`].
    pub fn finish(self, gearbox: &Gearbox) -> Result<Baseline, crate::Error> {
        Ok(Baseline::from_features(
            gearbox,
            self.channels.unwrap_or_default(),
            self.parts,
        )?)
    }
}

/// What a changed feature names: (shaft, gears).
fn name_gears(key: &FeatureKey, gearbox: &Gearbox) -> (Option<String>, Vec<u32>) {
    let stage = key.stage_index.and_then(|i| gearbox.stages.get(i));
    match (key.kind, stage) {
        (FeatureKind::FirstOrderSidebands | FeatureKind::HigherOrderSidebands, Some(st)) => {
            let shaft = key.shaft.clone();
            let gear = [st.driving_gear, st.driven_gear]
                .into_iter()
                .find(|g| gearbox.gear(*g).map(|g| &g.shaft) == shaft.as_ref());
            (shaft, gear.into_iter().collect())
        }
        (FeatureKind::MeshLevel, Some(st)) => (None, vec![st.driving_gear, st.driven_gear]),
        _ => (None, Vec::new()),
    }
}

/// A feature's healthy population: the random-effects fit (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Population {
    /// Mean of the recording means, dB.
    pub mean: f64,
    /// Pooled within-recording variance, dB^2.
    pub within_var: f64,
    /// Its degrees of freedom (`n - R`).
    pub within_df: f64,
    /// Between-recording variance, dB^2 (at least the floor's square).
    pub between_var: f64,
    /// Its degrees of freedom; infinite when the floor is used.
    pub between_df: f64,
    /// Recordings `R`.
    pub recordings: usize,
    /// `mean(1 / n_r)`.
    pub mean_inverse_size: f64,
    /// Smallest and largest window value, dB.
    pub min: f64,
    /// Largest window value, dB.
    pub max: f64,
}

impl Population {
    /// Fits the random-effects model to per-recording window values.
    pub fn from_groups(groups: &[Vec<f64>]) -> Self {
        let r = groups.len();
        let n: usize = groups.iter().map(Vec::len).sum();
        let means: Vec<f64> = groups
            .iter()
            .map(|g| g.iter().sum::<f64>() / g.len() as f64)
            .collect();
        let mean = means.iter().sum::<f64>() / r as f64;
        let ss_within: f64 = groups
            .iter()
            .zip(&means)
            .map(|(g, m)| g.iter().map(|v| (v - m).powi(2)).sum::<f64>())
            .sum();
        let within_df = (n - r) as f64;
        let mean_inverse_size = groups.iter().map(|g| 1.0 / g.len() as f64).sum::<f64>() / r as f64;
        let floor = MIN_BETWEEN_RECORDING_SD_DB * MIN_BETWEEN_RECORDING_SD_DB;
        // Without within-recording replication (one window per recording)
        // the recording means carry both components.
        let within_var = if within_df > 0.0 {
            ss_within / within_df
        } else {
            0.0
        };
        let (between_var, between_df) = if r >= 2 {
            let var_means = means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (r - 1) as f64;
            let est = var_means - within_var * mean_inverse_size;
            if est > floor {
                (est, (r - 1) as f64)
            } else {
                (floor, f64::INFINITY)
            }
        } else {
            (floor, f64::INFINITY)
        };
        let (min, max) = groups
            .iter()
            .flatten()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        Self {
            mean,
            within_var,
            within_df,
            between_var,
            between_df,
            recordings: r,
            mean_inverse_size,
            min,
            max,
        }
    }

    /// Standard deviation (dB) of a new recording's `k`-window mean about
    /// the population mean, and its Welch-Satterthwaite degrees of freedom.
    pub fn prediction_sd(&self, k: usize) -> (f64, f64) {
        let r = self.recordings as f64;
        let a_b = self.between_var * (1.0 + 1.0 / r);
        let a_w = self.within_var * (1.0 / k.max(1) as f64 + self.mean_inverse_size / r);
        let v = a_b + a_w;
        let mut denom = 0.0;
        if self.between_df.is_finite() {
            denom += a_b * a_b / self.between_df;
        }
        if self.within_df > 0.0 {
            denom += a_w * a_w / self.within_df;
        }
        let df = if denom > 0.0 {
            (v * v / denom).max(1.0)
        } else {
            f64::INFINITY
        };
        // statrs' Student's t needs a finite df; 1e6 is a normal to 1e-6.
        (v.sqrt(), df.min(1e6))
    }
}

/// One feature of a recording against the baseline (in the JSON report).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FeatureComparison {
    /// Which feature.
    pub feature: FeatureKey,
    /// In words.
    pub description: String,
    /// The recording's mean over its windows, dB.
    pub value_db: f64,
    /// Baseline mean (of recording means), dB.
    pub baseline_mean_db: f64,
    /// Smallest baseline window value, dB.
    pub baseline_min_db: f64,
    /// Largest baseline window value, dB.
    pub baseline_max_db: f64,
    /// Standard deviation of the prediction, dB.
    pub prediction_sd_db: f64,
    /// Degrees of freedom of the t null.
    pub degrees_of_freedom: f64,
    /// `(value - mean) / sd`.
    pub t: f64,
    /// Two-sided p-value.
    pub p_value: f64,
    /// Bonferroni-corrected p-value, `min(1, p m)`.
    pub corrected_p_value: f64,
    /// `corrected_p_value < alpha`.
    pub significant: bool,
}

/// A recording against a baseline (in the JSON report: `spectrum.baseline`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BaselineComparison {
    /// The test.
    pub method: &'static str,
    /// Recording-level false-alarm rate.
    pub alpha: f64,
    /// Windows of the recording.
    pub windows: usize,
    /// Samples per window.
    pub window_samples: usize,
    /// Windows of the baseline.
    pub baseline_windows: usize,
    /// Recordings of the baseline.
    pub baseline_recordings: usize,
    /// [`MIN_BETWEEN_RECORDING_SD_DB`].
    pub min_between_recording_sd_db: f64,
    /// Every baseline recording passed under the noise-only null, so the
    /// noise-only evidence joins the comparison (at half the false-alarm
    /// rate, the features at the other half).
    pub noise_null_holds: bool,
    /// The recording's smallest corrected p-value under the noise-only
    /// null, when that evidence joined.
    pub noise_min_corrected_p_value: Option<f64>,
    /// "baseline features" or "noise-only evidence": which family names the gear.
    pub decided_by: &'static str,
    /// Changed from the baseline.
    pub fault: bool,
    /// Shaft named by the most significant feature (sidebands only).
    pub suspected_shaft: Option<String>,
    /// Gears named (empty on pass, or when kurtosis changed).
    pub suspected_gears: Vec<u32>,
    /// Index of the most significant feature in `features`.
    pub most_significant: usize,
    /// One sentence.
    pub reason: String,
    /// Every feature compared.
    pub features: Vec<FeatureComparison>,
}

impl BaselineComparison {
    /// Indices of [`Self::features`], most significant first (corrected
    /// p-value, then `|t|`, then the feature order): the order reports
    /// list them in.
    pub fn by_significance(&self) -> Vec<usize> {
        significance_order(&self.features)
    }
}

/// Indices of `f`, most significant first: corrected p-value, then `|t|`,
/// then the feature order.
fn significance_order(f: &[FeatureComparison]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..f.len()).collect();
    order.sort_by(|&i, &j| {
        f[i].corrected_p_value
            .total_cmp(&f[j].corrected_p_value)
            .then(f[j].t.abs().total_cmp(&f[i].t.abs()))
            .then(i.cmp(&j))
    });
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_recording_uses_the_floor_and_the_within_spread() {
        let p = Population::from_groups(&[vec![1.0, 2.0, 3.0]]);
        assert_eq!(p.mean, 2.0);
        assert!((p.within_var - 1.0).abs() < 1e-12);
        assert_eq!(p.between_var, MIN_BETWEEN_RECORDING_SD_DB.powi(2));
        let (sd, df) = p.prediction_sd(3);
        // V = 4 (1 + 1) + 1 (1/3 + 1/3) = 8.667
        assert!((sd * sd - (8.0 + 2.0 / 3.0)).abs() < 1e-9, "{sd}");
        // Only the within part has finite df (2): df = V^2 / (a_w^2 / 2).
        let a_w = 2.0 / 3.0;
        assert!((df - (8.0f64 + a_w).powi(2) / (a_w * a_w / 2.0)).abs() < 1e-6);
    }

    #[test]
    fn a_measured_between_spread_above_the_floor_is_used() {
        // Recording means 0, 10, 20 (var 100), within var 1 with n_r = 2:
        // s_b^2 = 100 - 1/2 = 99.5 with 2 df.
        let p = Population::from_groups(&[vec![-0.5, 0.5], vec![9.5, 10.5], vec![19.5, 20.5]]);
        assert!((p.within_var - 0.5).abs() < 1e-12);
        assert!((p.between_var - (100.0 - 0.25)).abs() < 1e-9);
        assert_eq!(p.between_df, 2.0);
    }
}
