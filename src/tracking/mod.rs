//! Order tracking: the input shaft's speed profile of a recording, with or
//! without a tachometer, and angular resampling to an equivalent
//! constant-speed recording.
//!
//! # Tacho-less estimate ([`estimate_profile`])
//! The phase-demodulation method of Bonnardot et al. (2005), in two steps:
//! 1. **Coarse ridge** ([`ridge`]): short-time Hann spectra of every axis
//!    (frames of [`ridge::RIDGE_FRAME_CYCLES`] cycles of the slowest mesh
//!    fundamental); in each frame the speed whose mesh harmonics of all
//!    stages hit strong lines jointly, as [`crate::diagnose::estimate_speed`]
//!    does for the whole record; a 5-frame median removes outliers and a
//!    local linear smoothing makes the starting angle smooth. It follows a
//!    ramp of +-15 % and more (the search spans the nominal speed
//!    +-[`ridge::RIDGE_SEARCH_FRACTION`]).
//! 2. **Phase refinement** ([`phase`]): each strong mesh harmonic (any
//!    stage, any axis) is band-passed around the band the ridge says it
//!    sweeps and made analytic (realfft, positive-frequency bins only,
//!    decimated in the same inverse FFT), demodulated by the current angle
//!    estimate times the harmonic's order, filtered **in the angle domain**
//!    (below), and its unwrapped phase divided by the order is the angle
//!    correction. The corrections of all harmonics are combined with
//!    inverse-variance weights, and the step is iterated until the
//!    correction is below [`phase::ANGLE_TOLERANCE_REV`].
//!
//! **What is tracked, and why a fault is not absorbed into the speed.**
//! The demodulated harmonic is a function of the input angle. Its part
//! synchronous with a shaft at the orders the verdict reads, the terms
//! `exp(i 2 pi q theta)` at the harmonics `q = k / L` of each shaft's rate
//! (`L` the shaft's revolution in input revolutions: 1, 2.4 and 3.2 on the
//! bench) with `k >= 3` ([`phase::MIN_FITTED_SHAFT_ORDER`], the comb's
//! lowest order) and `q >= 1` input order ([`phase::MIN_FITTED_INPUT_ORDER`]),
//! is fitted by least squares over the whole record and removed; the rest
//! is low-passed at [`phase::TRACK_HALF_POWER_ORDERS`] (the band-pass
//! half-width: the phase has no information beyond it) by four passes of
//! one box, whose response `sinc^4` is non-negative (so the iteration
//! `r <- (1 - H) r` of the residual never amplifies) with sidelobes of at
//! most 0.22 %; the fit reaches the box's first null. A broken tooth's
//! once-per-turn phase (transmission-error) pulse or amplitude modulation
//! is thereby never read as speed at the sideband orders the comb counts,
//! nor is another mesh harmonic (a multiple of every meshing shaft's rate).
//! Every other speed change up to the tracked bandwidth is followed: ramps,
//! and a wobble of +-1 % at 0.05-0.5 Hz, which left in the signal would be
//! phase modulation of every mesh harmonic and its sidebands read as a
//! fault, also where it falls on a shaft harmonic slower than the input
//! shaft (the output's first and second, the intermediate's first): motor
//! and load fluctuations are slower than a turn of the input shaft, and
//! eccentricity, which lives at the first orders, is never a fault.
//!
//! **Eccentricity is not speed.** A speed change turns every shaft by its
//! kinematic ratio, so it moves every stage's mesh angle alike; a gear's
//! eccentricity (or run-out) phase-modulates only its own mesh, at its
//! shaft's rate. At the first and second orders of a shaft that are
//! followed as speed ([`phase::SUBSTITUTED_SHAFT_ORDERS`]), the speed is
//! read from the tracked stages with no gear on that shaft (on the bench:
//! the output shaft's from stage 1, the input shaft's from stage 2), and
//! every other harmonic's angle deviation there is set to theirs before
//! the low-pass; each stage keeps [`phase::MIN_HARMONICS_PER_STAGE`]
//! tracked harmonics so that one is there to read. It starts once the
//! deviations are read linearly ([`phase::LINEAR_STEP_REV`]). The
//! intermediate shaft carries a gear of both stages, so no stage reads its
//! orders clean: they are followed from every harmonic, eccentricity
//! included (the limit below). Measured on the generator's healthy
//! recordings with every confounder and a wobble
//! (tests/suite/detection_rates.rs, N = 200): eccentricity followed as
//! speed was most of the estimate's error where the resampling was then
//! refused (3.3e-4 rev rms against a 4.3e-4 rev wobble; 4.8e-5 without
//! eccentricity) and the wobble, left in the signal, was read as a fault;
//! false alarms 2.0 -> 1.0 %, the wobble and ramp rows unchanged.
//!
//! **The limit without a tachometer.** What the tracker follows as speed
//! includes a fault's own first orders below one input order (the
//! intermediate shaft's 1 and 2, the output's 1 to 3, the last passed at
//! a third): when a recording is resampled they shrink in the resampled
//! signal, and the time-domain kinds (the TSA, reported, and the
//! demodulation, fused) see less of them. The estimate's own error lives in the same
//! band: what the tracker follows of noise, knocks and the intermediate
//! shaft's eccentricity (the other shafts' is read from a stage without
//! a gear there, above) is
//! written into the resampled signal as phase modulation of every carrier
//! within about one input order, so the comb does not read that band of
//! a recording resampled to an estimate
//! ([`crate::evidence::EvidenceInput::tracking_error_band_hz`]; with it the
//! generator's healthy recordings with every confounder and a wobble went
//! from 16 % false alarms to 2 %, N = 50). A speed fluctuation faster than the input
//! shaft and within about two record bins of a fitted shaft harmonic is
//! fitted as synchronous and stays in the signal; one near the tracked
//! bandwidth is followed in part (80 % at 0.73 input orders). Only a
//! tachometer resolves these. Measured with the earlier fit of every
//! order (k >= 1): a 1 % wobble 0.9 bins from the output shaft's rate was
//! tracked worse than not at all (0.38 % rms speed error, 5.5 % peak to
//! peak) and 14 % of the generator's healthy wobble recordings were called
//! FAULT; now tracked within 0.1 % (tests/suite/tracking_estimate.rs) and 2 %. A
//! record shorter than [`phase::MIN_SPAN_SHAFT_REVS`] revolutions of its
//! slowest shaft keeps the earlier boxes (too few revolutions to fit the
//! shafts' orders).
//!
//! # Tachometer ([`tacho_profile`])
//! Rising pulse edges with hysteresis ([`tacho`]), crossing instants
//! interpolated linearly, the angle through the edges a monotone cubic
//! (Fritsch-Carlson). The tacho is on the input shaft.
//!
//! # Resampling ([`resample_channels`])
//! Every channel is interpolated with the cubic B-spline of
//! [`crate::indicators`] at the instants the input shaft reaches a uniform
//! angle grid, as many points as samples, and the result is a recording at
//! the original rate whose constant speed is the profile's mean.
//!
//! Sources: C. Bonnardot, M. El Badaoui, R. B. Randall, J. Daniere,
//! F. Guillet, "Use of the acceleration signal of a gearbox in order to
//! perform angular resampling (with limited speed fluctuation)", Mech.
//! Syst. Signal Process. 19(4), 2005; F. N. Fritsch, R. E. Carlson,
//! "Monotone piecewise cubic interpolation", SIAM J. Numer. Anal. 17(2), 1980.

pub mod phase;
pub mod resample;
pub mod ridge;
pub mod tacho;

use crate::gearbox::{Gearbox, SECONDS_PER_MINUTE};
use crate::recording::Recording;
use serde::Serialize;

pub use resample::{resample_channels, resample_recording};
pub use tacho::{split_tacho, tacho_profile, TachoChannel};

/// Peak-to-peak over mean speed (dimensionless) above which a speed
/// profile "varies" and the recording is resampled: 0.5 %, the issue's
/// threshold for plotting the profile. Below it, a constant-speed Hann
/// spectrum of the bench's 50 s keeps the mesh line's 5th harmonic within
/// about one bin (0.5 % of 73 Hz is 0.36 Hz = 18 bins of 0.02 Hz, spread
/// over the record: the number is a decision, not a derivation).
pub const SPEED_VARIATION_THRESHOLD: f64 = 0.005;

/// Points of the decimated profile kept for the report and its plot.
pub const PROFILE_REPORT_POINTS: usize = 200;

/// Where a speed profile came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ProfileSource {
    /// Tacho-less estimate from the mesh harmonics' phase.
    Estimated,
    /// Tachometer pulses.
    Tachometer,
    /// A given constant speed (`--input-rpm`) on a recording whose
    /// estimate does not vary.
    Given,
}

/// Errors of order tracking, each naming the recording.
#[derive(Debug, thiserror::Error)]
pub enum TrackingError {
    #[error("{source_name}: tachometer channel '{channel}' not found; channels are: {available}")]
    TachoChannelMissing {
        source_name: String,
        channel: String,
        available: String,
    },
    #[error("{source_name}: tachometer channel '{channel}': no pulses (the signal spans {min} to {max}; expected a pulse train with one rising edge per mark)")]
    NoPulses {
        source_name: String,
        channel: String,
        min: f64,
        max: f64,
    },
    #[error("{source_name}: tachometer channel '{channel}': {found} pulse edges (first at sample {first_sample}, last at sample {last_sample}), need at least {needed} ({min_revolutions} revolutions at {pulses_per_rev} pulses/rev)")]
    TooFewPulses {
        source_name: String,
        channel: String,
        found: usize,
        needed: usize,
        first_sample: usize,
        last_sample: usize,
        min_revolutions: usize,
        pulses_per_rev: u32,
    },
    #[error("{source_name}: tachometer channel '{channel}': sample {index} is {value}, expected a finite number")]
    TachoNonFinite {
        source_name: String,
        channel: String,
        index: usize,
        value: f64,
    },
    #[error("--pulses-per-rev must be at least 1, found {0}")]
    InvalidPulsesPerRev(u32),
    #[error("{source_name}: the tachometer is the only channel; no vibration channel is left")]
    OnlyTacho { source_name: String },
    #[error("gearbox kinematics: {0}")]
    Kinematics(String),
    #[error(
        "{source_name}: {found} samples per channel, order tracking needs at least {expected}"
    )]
    TooShort {
        source_name: String,
        found: usize,
        expected: usize,
    },
    #[error("{source_name}: speed profile has {found} samples, the channels {expected}")]
    ProfileLength {
        source_name: String,
        found: usize,
        expected: usize,
    },
}

/// The input shaft's speed over a recording.
///
/// Serialised into the report (docs/report-schema.md, `speed.profile`)
/// without the per-sample angle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpeedProfile {
    /// Estimated, tachometer or given.
    pub source: ProfileSource,
    /// Whether peak-to-peak over mean exceeds [`SPEED_VARIATION_THRESHOLD`]
    /// (and the recording was resampled).
    pub varies: bool,
    /// Mean input speed, r/min: total angle over duration.
    pub mean_rpm: f64,
    /// Lowest input speed of the profile, r/min.
    pub min_rpm: f64,
    /// Highest input speed of the profile, r/min.
    pub max_rpm: f64,
    /// `(max - min) / mean` (dimensionless).
    pub peak_to_peak_rel: f64,
    /// Mesh harmonics (axis, stage, harmonic) whose phase made the estimate;
    /// 0 for a tachometer or a given speed.
    pub harmonics_used: usize,
    /// Instants of the decimated profile, s from the first sample.
    pub time_s: Vec<f64>,
    /// Input speed at `time_s`, r/min (at most [`PROFILE_REPORT_POINTS`]).
    pub speed_rpm: Vec<f64>,
    /// Input-shaft angle at every sample, revolutions from the first sample
    /// (not serialised; what [`resample_channels`] uses).
    #[serde(skip)]
    pub angle_rev: Vec<f64>,
    /// Sample rate of the recording, Hz.
    #[serde(skip)]
    pub sample_rate_hz: f64,
}

impl SpeedProfile {
    /// A constant speed over `n` samples at `sample_rate_hz`.
    pub fn constant(speed_rpm: f64, n: usize, sample_rate_hz: f64, source: ProfileSource) -> Self {
        let rev_per_sample = speed_rpm / SECONDS_PER_MINUTE / sample_rate_hz;
        let duration_s = n.saturating_sub(1) as f64 / sample_rate_hz;
        Self {
            source,
            varies: false,
            mean_rpm: speed_rpm,
            min_rpm: speed_rpm,
            max_rpm: speed_rpm,
            peak_to_peak_rel: 0.0,
            harmonics_used: 0,
            time_s: vec![0.0, duration_s],
            speed_rpm: vec![speed_rpm, speed_rpm],
            angle_rev: (0..n).map(|k| k as f64 * rev_per_sample).collect(),
            sample_rate_hz,
        }
    }

    /// Builds the profile from the angle at every sample (revolutions,
    /// increasing) and a speed curve `(time_s, speed_rpm)` at any
    /// resolution: mean from the total angle, min/max from the curve,
    /// decimated to [`PROFILE_REPORT_POINTS`] by averaging.
    pub(crate) fn from_angle(
        mut angle_rev: Vec<f64>,
        curve_time_s: &[f64],
        curve_rpm: &[f64],
        sample_rate_hz: f64,
        source: ProfileSource,
        harmonics_used: usize,
    ) -> Self {
        let n = angle_rev.len();
        let a0 = angle_rev[0];
        angle_rev.iter_mut().for_each(|a| *a -= a0);
        let duration_s = (n - 1) as f64 / sample_rate_hz;
        let mean_rpm = angle_rev[n - 1] / duration_s * SECONDS_PER_MINUTE;
        let (time_s, speed_rpm) = decimate_curve(curve_time_s, curve_rpm, PROFILE_REPORT_POINTS);
        let (min_rpm, max_rpm) = speed_rpm
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let peak_to_peak_rel = (max_rpm - min_rpm) / mean_rpm;
        Self {
            source,
            varies: peak_to_peak_rel > SPEED_VARIATION_THRESHOLD,
            mean_rpm,
            min_rpm,
            max_rpm,
            peak_to_peak_rel,
            harmonics_used,
            time_s,
            speed_rpm,
            angle_rev,
            sample_rate_hz,
        }
    }
}

/// Averages `(t, v)` into at most `points` equal-count segments.
fn decimate_curve(t: &[f64], v: &[f64], points: usize) -> (Vec<f64>, Vec<f64>) {
    let n = t.len().min(v.len());
    if n <= points {
        return (t[..n].to_vec(), v[..n].to_vec());
    }
    let mut out_t = Vec::with_capacity(points);
    let mut out_v = Vec::with_capacity(points);
    for p in 0..points {
        let lo = p * n / points;
        let hi = ((p + 1) * n / points).max(lo + 1);
        let k = (hi - lo) as f64;
        out_t.push(t[lo..hi].iter().sum::<f64>() / k);
        out_v.push(v[lo..hi].iter().sum::<f64>() / k);
    }
    (out_t, out_v)
}

/// Options of the tacho-less estimate (a given `--input-rpm` is the nominal).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EstimateOptions {
    /// Nominal input speed, r/min, centre of the ridge search; `None`: the
    /// gearbox file's operating point, else every speed whose mesh
    /// fundamentals lie between 10 frame bins and half the Nyquist frequency.
    pub nominal_rpm: Option<f64>,
    /// Ridge search range, r/min; `None`: the nominal
    /// +-[`ridge::RIDGE_SEARCH_FRACTION`].
    pub search_rpm: Option<(f64, f64)>,
}

/// Fewest samples per channel for a tacho-less estimate: four ridge frames
/// of the shortest length [`ridge::MIN_FRAME_LEN`].
pub const MIN_TRACKING_SAMPLES: usize = 4 * ridge::MIN_FRAME_LEN;

/// Estimates the input shaft's speed profile from the mesh harmonics'
/// phase (module docs). `channels` are the vibration channels (equal
/// lengths, finite samples).
///
/// Returns `Ok(None)` when no mesh harmonic stands out enough to track
/// (the caller keeps its constant-speed path).
///
/// # Errors
/// [`TrackingError::TooShort`], [`TrackingError::Kinematics`].
pub fn estimate_profile<S: AsRef<[f64]> + Sync>(
    channels: &[S],
    sample_rate_hz: f64,
    gearbox: &Gearbox,
    options: &EstimateOptions,
    source_name: &str,
) -> Result<Option<SpeedProfile>, TrackingError> {
    let n = channels.first().map_or(0, |c| c.as_ref().len());
    if n < MIN_TRACKING_SAMPLES {
        return Err(TrackingError::TooShort {
            source_name: source_name.to_string(),
            found: n,
            expected: MIN_TRACKING_SAMPLES,
        });
    }
    let kin = gearbox.kinematics(1.0).map_err(TrackingError::Kinematics)?;
    let per_rpm_hz = 1.0 / SECONDS_PER_MINUTE;
    // Orders (cycles per input revolution) of the stage mesh fundamentals
    // and revolution lengths (input revolutions) of every shaft.
    let mesh_orders: Vec<f64> = kin.meshes.iter().map(|m| m.freq_hz / per_rpm_hz).collect();
    let shaft_revs: Vec<f64> = kin.shafts.iter().map(|s| per_rpm_hz / s.freq_hz).collect();
    let nominal = options
        .nominal_rpm
        .or_else(|| gearbox.operating_point.as_ref().map(|o| o.input_speed_rpm))
        .filter(|r| r.is_finite() && *r > 0.0);
    let ridge = match ridge::coarse_ridge(
        channels,
        sample_rate_hz,
        &mesh_orders,
        nominal,
        options.search_rpm,
    ) {
        Some(r) => r,
        None => return Ok(None),
    };
    let stage_shafts: Vec<Vec<usize>> = kin
        .meshes
        .iter()
        .map(|m| {
            kin.shafts
                .iter()
                .enumerate()
                .filter(|(_, s)| s.shaft == m.driving_shaft || s.shaft == m.driven_shaft)
                .map(|(i, _)| i)
                .collect()
        })
        .collect();
    let refined = phase::refine(channels, sample_rate_hz, &shaft_revs, &stage_shafts, &ridge);
    Ok(refined.map(|r| {
        SpeedProfile::from_angle(
            r.angle_rev,
            &r.curve_time_s,
            &r.curve_rpm,
            sample_rate_hz,
            ProfileSource::Estimated,
            r.harmonics_used,
        )
    }))
}

/// The recording as the diagnosis analysed it: without the tachometer
/// channel, resampled to the input-shaft angle when `profile` varies.
/// `None` when that is the recording itself.
///
/// # Errors
/// [`TrackingError`] for a missing tacho channel or a profile of another length.
pub fn tracked_recording(
    recording: &Recording,
    tacho: Option<&TachoChannel>,
    profile: Option<&SpeedProfile>,
) -> Result<Option<Recording>, TrackingError> {
    let without = match tacho {
        Some(t) => {
            let i = tacho::find_channel(recording, t)?;
            let mut r = recording.clone();
            r.channels.remove(i);
            Some(r)
        }
        None => None,
    };
    match profile {
        Some(p) if p.varies => Ok(Some(resample_recording(
            without.as_ref().unwrap_or(recording),
            p,
        )?)),
        _ => Ok(without),
    }
}
