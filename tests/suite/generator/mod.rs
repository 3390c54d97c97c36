//! An independent generator of bench-like triaxial gearbox recordings
//! (issue 9, section 6): the verdict is measured on recordings the
//! project's own model did not make.
//!
//! Test support (`use crate::generator;` from a test file). It uses only the
//! gearbox *kinematics* ([`Gearbox::kinematics`]: tooth counts and shaft
//! ratios) and the [`Recording`] type; nothing from `gearfault::model` or
//! `gearfault::diagnose::synthetic`.
//!
//! # The signal, per recording
//! 1. **Speed.** The input shaft's instantaneous rate `f_in(t)` is constant,
//!    wobbles (`f(1 + a sin(2 pi f_w t + phi))`, `a` up to
//!    [`SpeedProfile::Wobble`]'s `max_rel`, rate `f_w` in
//!    [`WOBBLE_RATE_HZ`]) or ramps linearly (`span_rpm` across the record,
//!    up or down). The input angle is its exact integral; every other shaft
//!    turns at its kinematic ratio of it, so lines smear as on a machine.
//! 2. **Gear signal.** Each stage contributes its mesh harmonics
//!    `sum_h A_h a(t) cos(h (Z theta_drive(t) + p(t)) + phi_h)`, harmonics
//!    up to [`ANTI_ALIAS_FRACTION`] of the sample rate, amplitudes decaying
//!    geometrically with a random ratio ([`HARMONIC_DECAY`]) times a random
//!    jitter ([`HARMONIC_JITTER`]), random phases. `a(t)` and `p(t)` carry
//!    the fault and eccentricity modulations.
//! 3. **Housing path.** Each stage's signal is filtered by
//!    `H(f) = 1 + sum_r g_r (2 i zeta_r f_r f) / (f_r^2 - f^2 + 2 i zeta_r f_r f)`
//!    (a direct path plus one or two resonances in [`RESONANCE_HZ`], peak
//!    gain `1 + g_r`), then mixed onto each axis with random weights
//!    ([`AXIS_STAGE_WEIGHT`]).
//! 4. **Faults** act on the mesh of the stage the faulty gear belongs to,
//!    once per turn of that gear's shaft, over one tooth period of the gear
//!    (a Hann window `w` in the gear's angle, `2 pi / Z` wide, at a random
//!    angle): amplitude `a *= 1 + am_depth w`; transmission-error pulse
//!    `p += phase_rad w` (harmonic `h` moves by `h phase_rad`, amplitude
//!    untouched); an impact at the tooth's centre ringing the first housing
//!    resonance (free decay `A exp(-zeta w t) sin(w_d t)`), peak
//!    `A = impact_rel * rms(mesh signal of the axis)`. The three kinds and
//!    their "moderate" sizes: [`FaultKind::moderate`].
//! 5. **Noise and SNR.** `SNR = 10 log10(P_gear / P_noise)` per axis, in the
//!    time domain over the whole record: `P_gear` the mean square of the gear
//!    signal at the sensor (mesh harmonics with their modulations, plus fault
//!    impacts), `P_noise` that of the broadband noise (white Gaussian, or
//!    with pink noise on, [`PINK_FRACTION`] of its power 1/f-shaped). The
//!    noise is scaled to give exactly the asked SNR on every axis. The
//!    confounders below count in neither.
//! 6. **Confounders** (each scaled to the rms of the axis' mesh signal, so
//!    that they matter at any scale): eccentricity of every gear
//!    (first-order AM [`ECCENTRICITY_AM`] and FM [`ECCENTRICITY_FM_RAD`] at
//!    its shaft's rate); Poisson knocks synchronous with nothing
//!    ([`KNOCK_RATE_PER_S`], peaks [`KNOCK_PEAK_REL`]) ringing a housing
//!    resonance; a rolling-bearing tone at a non-integer order
//!    ([`BEARING_ORDER`] of the input shaft, no shaft harmonic within
//!    [`BEARING_ORDER_CLEARANCE`]): an impulse train (timing jitter
//!    [`BEARING_JITTER`]) ringing the first resonance plus a sinusoid; mains
//!    hum, 50 Hz and/or 60 Hz with harmonics below the anti-alias limit; a DC
//!    offset, a linear drift and a slow sinusoidal wander; pink noise.
//! 7. **Per-axis gains** ([`AXIS_GAIN`]: sensor sensitivities) scale whole
//!    axes; optional 16-bit quantisation puts each axis on the grid of a
//!    16-bit converter whose full scale is [`QUANT_HEADROOM`] times the
//!    axis' peak.
//!
//! Defaults ([`GenOptions::default`]): 512 Hz, 50 s, mean input speed drawn
//! in 30-40 r/min, 3 axes (x, y, z), m/s^2. Everything is drawn from
//! `ChaCha8Rng` streams of one seed, one stream per component
//! ([`Stream`]), every parameter drawn whether used or not: the same seed
//! gives the same recording byte for byte, and switching a component on or
//! off does not change the others (the SNR self-test relies on it).

#![allow(dead_code)]

pub mod envelope;

use gearfault::gearbox::Gearbox;
use gearfault::recording::{Channel, Recording};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Exp, StandardNormal};
use realfft::RealFftPlanner;
use rustfft::num_complex::Complex64;
use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};

/// Default sample rate, Hz (the bench's accelerometer recorder).
pub const FS_HZ: f64 = 512.0;
/// Default record length, s.
pub const DURATION_S: f64 = 50.0;
/// Default range of the mean input speed, r/min (issue 9: 30-40 r/min).
pub const SPEED_RANGE_RPM: (f64, f64) = (30.0, 40.0);
/// Axis names of a triaxial accelerometer.
pub const AXES: [&str; 3] = ["x", "y", "z"];
/// Unit of every channel.
pub const UNIT: &str = "m/s^2";

/// Components above this fraction of the sample rate are left out: the
/// passband edge of a recorder's anti-alias filter (delta-sigma converters
/// pass to about 0.45 fs).
pub const ANTI_ALIAS_FRACTION: f64 = 0.45;
/// Amplitude scale of a stage's mesh fundamental, m/s^2: the bench's mesh
/// lines stand 25-40 dB over its 0.005 m/s^2 noise (data/bench-gearbox.json),
/// i.e. about 0.1 m/s^2. Only ratios matter to a detector.
pub const MESH_AMPLITUDE_M_PER_S2: f64 = 0.1;
/// Per-stage factor on [`MESH_AMPLITUDE_M_PER_S2`], uniform.
pub const STAGE_AMPLITUDE: (f64, f64) = (0.5, 1.5);
/// Ratio of consecutive mesh-harmonic amplitudes, uniform per stage.
pub const HARMONIC_DECAY: (f64, f64) = (0.6, 0.85);
/// Random factor on each harmonic's amplitude, uniform.
pub const HARMONIC_JITTER: (f64, f64) = (0.5, 1.5);
/// Housing resonance frequencies, Hz, uniform (issue 9: 60-200 Hz).
pub const RESONANCE_HZ: (f64, f64) = (60.0, 200.0);
/// Housing resonance damping ratios, uniform (light structural damping).
pub const RESONANCE_DAMPING: (f64, f64) = (0.03, 0.08);
/// Resonance gains `g_r` (peak gain `1 + g_r` over the direct path), uniform.
pub const RESONANCE_GAIN: (f64, f64) = (2.0, 6.0);
/// Probability of a second housing resonance.
pub const SECOND_RESONANCE_PROBABILITY: f64 = 0.5;
/// Weight of each stage on each axis, uniform (transfer paths differ per axis).
pub const AXIS_STAGE_WEIGHT: (f64, f64) = (0.3, 1.0);
/// Per-axis sensor gains, uniform.
pub const AXIS_GAIN: (f64, f64) = (0.5, 2.0);

/// Eccentricity: first-order AM depth per gear, uniform.
pub const ECCENTRICITY_AM: (f64, f64) = (0.05, 0.2);
/// Eccentricity: first-order FM of the mesh phase per gear, rad, uniform:
/// 10-50 um of runout over the 6.3 mm circular pitch of module 2 is
/// `2 pi * 10e-6 / 6.3e-3 = 0.01` to 0.05 rad.
pub const ECCENTRICITY_FM_RAD: (f64, f64) = (0.01, 0.05);
/// Knocks: Poisson rate, 1/s, uniform per recording.
pub const KNOCK_RATE_PER_S: (f64, f64) = (0.1, 0.5);
/// Knocks: peak relative to the axis' mesh rms, uniform per knock.
pub const KNOCK_PEAK_REL: (f64, f64) = (0.5, 2.0);
/// Bearing tone: order of the input shaft, uniform (3.57 x is the example).
pub const BEARING_ORDER: (f64, f64) = (3.1, 5.9);
/// Bearing order clearance: its distance to any harmonic (up to
/// [`BEARING_CLEARANCE_HARMONICS`]) of any shaft, in that shaft's orders.
pub const BEARING_ORDER_CLEARANCE: f64 = 0.1;
/// Shaft harmonics checked against the bearing order.
pub const BEARING_CLEARANCE_HARMONICS: f64 = 20.0;
/// Bearing impulse timing jitter, standard deviation as a fraction of the
/// impulse period (rolling elements slip by 1-2 %).
pub const BEARING_JITTER: f64 = 0.01;
/// Bearing impulse peaks relative to the axis' mesh rms, uniform per recording.
pub const BEARING_PEAK_REL: (f64, f64) = (0.2, 0.8);
/// Bearing sinusoid amplitude relative to the axis' mesh rms, uniform.
pub const BEARING_TONE_REL: (f64, f64) = (0.02, 0.1);
/// Mains fundamental amplitude relative to the axis' mesh rms, uniform.
pub const MAINS_REL: (f64, f64) = (0.05, 0.3);
/// Mains harmonic amplitude relative to the fundamental, uniform per harmonic.
pub const MAINS_HARMONIC_REL: (f64, f64) = (0.1, 0.7);
/// DC offset relative to the axis' mesh rms, uniform.
pub const DC_OFFSET_REL: (f64, f64) = (-3.0, 3.0);
/// Linear drift over the record relative to the axis' mesh rms, uniform.
pub const DRIFT_REL: (f64, f64) = (-2.0, 2.0);
/// Slow wander: frequency, Hz, uniform (below every shaft rate of the bench).
pub const WANDER_HZ: (f64, f64) = (0.005, 0.05);
/// Slow wander amplitude relative to the axis' mesh rms, uniform.
pub const WANDER_REL: (f64, f64) = (0.0, 1.0);
/// Share of the noise power that is pink when pink noise is on.
pub const PINK_FRACTION: f64 = 0.7;
/// Speed wobble rate, Hz, uniform.
pub const WOBBLE_RATE_HZ: (f64, f64) = (0.05, 0.5);
/// Wobble amplitude as a fraction of the profile's `max_rel`, uniform.
pub const WOBBLE_DEPTH: (f64, f64) = (0.3, 1.0);
/// Full scale of the 16-bit converter over the axis' peak.
pub const QUANT_HEADROOM: f64 = 1.25;
/// Codes of a signed 16-bit converter on each side of zero.
pub const PCM16_CODES: f64 = 32768.0;
/// Ringing responses are cut where the decay envelope falls below this.
const RING_CUTOFF: f64 = 1e-4;

/// The independent random streams of one seed (`ChaCha8Rng::set_stream`).
#[derive(Debug, Clone, Copy)]
#[repr(u64)]
pub enum Stream {
    /// Speed, gear, path, fault and confounder parameters.
    Params = 1,
    /// Broadband noise.
    Noise = 2,
    /// Knock times and sizes.
    Knocks = 3,
    /// Bearing impulse jitter.
    Bearing = 4,
}

fn rng(seed: u64, stream: Stream) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream as u64);
    r
}

fn uniform(r: &mut ChaCha8Rng, (lo, hi): (f64, f64)) -> f64 {
    lo + (hi - lo) * r.gen::<f64>()
}

/// The three fault kinds of issue 9.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// Amplitude modulation over one tooth period per turn plus an impact.
    AmImpact,
    /// Transmission-error (phase) pulse, no amplitude change.
    Phase,
    /// Impacts with little modulation.
    Impact,
}

/// Sizes of a fault (see module docs, step 4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSize {
    /// Peak relative rise of the mesh amplitude over the tooth period.
    pub am_depth: f64,
    /// Peak transmission-error pulse, rad of the mesh fundamental's phase.
    pub phase_rad: f64,
    /// Impact peak over the rms of the axis' mesh signal.
    pub impact_rel: f64,
}

impl FaultKind {
    /// The "moderate" size of each kind:
    /// - AM + impact: depth 0.5 (the tooth's mesh amplitude rises by half),
    ///   impact peak 3 x the mesh rms;
    /// - phase: a 0.5 rad transmission-error pulse (8 % of a base pitch,
    ///   0.5 mm at module 2), no amplitude change, no impact;
    /// - impact: peak 3 x the mesh rms, AM depth 0.1.
    ///
    /// Why these: at 3 dB the 20-line envelope baseline ([`envelope`]) finds
    /// the AM + impact fault on gear 3 in about 3 of 4 recordings and on
    /// gear 1 in nearly all (30 recordings each; 1 x the mesh rms gave it
    /// chance level on gear 3), the level the issue reports for such a
    /// detector (43-45 of 48); a detector meeting the 95 % target at
    /// 3 dB must do better than the baseline, not the impossible. The phase
    /// pulse changes the mesh signal by about as much as the AM does
    /// (`0.5 A w` at the fundamental, more at harmonics) but leaves the
    /// envelope nearly untouched.
    pub fn moderate(self) -> FaultSize {
        match self {
            FaultKind::AmImpact => FaultSize {
                am_depth: 0.5,
                phase_rad: 0.0,
                impact_rel: 3.0,
            },
            FaultKind::Phase => FaultSize {
                am_depth: 0.0,
                phase_rad: 0.5,
                impact_rel: 0.0,
            },
            FaultKind::Impact => FaultSize {
                am_depth: 0.1,
                phase_rad: 0.0,
                impact_rel: 3.0,
            },
        }
    }

    /// Short name for tables.
    pub fn label(self) -> &'static str {
        match self {
            FaultKind::AmImpact => "AM+impact",
            FaultKind::Phase => "phase",
            FaultKind::Impact => "impact",
        }
    }
}

/// A broken tooth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// Kind.
    pub kind: FaultKind,
    /// Gear number (1-4 on the bench).
    pub gear: u32,
    /// Multiplier of the kind's moderate size (1 = moderate).
    pub scale: f64,
    /// Angle of the tooth on its gear, rad; `None`: drawn.
    pub angle_rad: Option<f64>,
}

impl Fault {
    /// A moderate fault of `kind` on `gear` at a drawn angle.
    pub fn moderate(kind: FaultKind, gear: u32) -> Self {
        Fault {
            kind,
            gear,
            scale: 1.0,
            angle_rad: None,
        }
    }

    /// The sizes used.
    pub fn size(&self) -> FaultSize {
        let m = self.kind.moderate();
        FaultSize {
            am_depth: m.am_depth * self.scale,
            phase_rad: m.phase_rad * self.scale,
            impact_rel: m.impact_rel * self.scale,
        }
    }
}

/// Which confounders are on (module docs, step 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Confounders {
    pub eccentricity: bool,
    pub knocks: bool,
    pub bearing: bool,
    pub mains: bool,
    pub dc_drift: bool,
    pub pink_noise: bool,
}

impl Confounders {
    /// None.
    pub const NONE: Confounders = Confounders {
        eccentricity: false,
        knocks: false,
        bearing: false,
        mains: false,
        dc_drift: false,
        pink_noise: false,
    };
    /// All together.
    pub const ALL: Confounders = Confounders {
        eccentricity: true,
        knocks: true,
        bearing: true,
        mains: true,
        dc_drift: true,
        pink_noise: true,
    };
}

/// The input shaft's speed over the record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpeedProfile {
    /// Constant at the mean speed.
    Constant,
    /// Sinusoidal wobble of relative amplitude up to `max_rel` (0.01 = +-1 %).
    Wobble { max_rel: f64 },
    /// Linear ramp of `span_rpm` across the record around the mean (up or
    /// down, drawn); 10 r/min at a mean of 35 is 30 -> 40 r/min in 50 s.
    Ramp { span_rpm: f64 },
}

/// What to generate; defaults documented per field.
#[derive(Debug, Clone, PartialEq)]
pub struct GenOptions {
    /// Sample rate, Hz (default [`FS_HZ`]).
    pub fs_hz: f64,
    /// Length, s (default [`DURATION_S`]).
    pub duration_s: f64,
    /// Mean input speed, r/min; `None` (default): drawn in `speed_range_rpm`.
    pub mean_speed_rpm: Option<f64>,
    /// Range of the drawn mean speed, r/min (default [`SPEED_RANGE_RPM`]).
    pub speed_range_rpm: (f64, f64),
    /// Speed profile (default constant).
    pub speed: SpeedProfile,
    /// SNR, dB (module docs, step 5); `None`: no noise (default 12 dB).
    pub snr_db: Option<f64>,
    /// The fault, if any (default none).
    pub fault: Option<Fault>,
    /// Confounders (default none).
    pub confounders: Confounders,
    /// Axes, 1-3 (default 3).
    pub n_axes: usize,
    /// Housing resonances on (default); off: a flat path, `H = 1`.
    pub resonances: bool,
    /// A fault's impacts ring every housing resonance (each with the same
    /// peak) instead of the first only (default off).
    pub ring_every_resonance: bool,
    /// Mesh harmonics per stage at most (default: all below the anti-alias limit).
    pub max_harmonics: Option<usize>,
    /// Only these stages sound (default all); for analytic tests.
    pub stages: Option<Vec<usize>>,
    /// Per-axis gains drawn (default); off: 1.
    pub axis_gains: bool,
    /// 16-bit quantisation (default off).
    pub quantise_16bit: bool,
    /// One machine, several recordings: when set, every machine parameter
    /// (gear sound, housing path, axis mixing, eccentricity, bearing, fault
    /// angle, and the drawn speed unless `mean_speed_rpm` is given) comes
    /// from this seed, and only the noise, knocks and bearing jitter from
    /// the recording's (default `None`: everything from the recording's seed).
    pub machine_seed: Option<u64>,
}

impl Default for GenOptions {
    fn default() -> Self {
        GenOptions {
            fs_hz: FS_HZ,
            duration_s: DURATION_S,
            mean_speed_rpm: None,
            speed_range_rpm: SPEED_RANGE_RPM,
            speed: SpeedProfile::Constant,
            snr_db: Some(12.0),
            fault: None,
            confounders: Confounders::NONE,
            n_axes: 3,
            resonances: true,
            ring_every_resonance: false,
            max_harmonics: None,
            stages: None,
            axis_gains: true,
            quantise_16bit: false,
            machine_seed: None,
        }
    }
}

/// One housing resonance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resonance {
    /// Natural frequency, Hz.
    pub freq_hz: f64,
    /// Damping ratio.
    pub damping: f64,
    /// Gain `g_r` (peak gain `1 + g_r` over the direct path).
    pub gain: f64,
}

impl Resonance {
    /// `H_r(f)` of the module docs (step 3), without the direct path.
    fn response(&self, f_hz: f64) -> Complex64 {
        let num = Complex64::new(0.0, 2.0 * self.damping * self.freq_hz * f_hz);
        let den = Complex64::new(self.freq_hz * self.freq_hz - f_hz * f_hz, 0.0) + num;
        self.gain * num / den
    }

    /// Adds `peak exp(-zeta w (t - t0)) sin(w_d (t - t0))` for `t >= t0` to `x`.
    fn ring(&self, x: &mut [f64], fs_hz: f64, t0_s: f64, peak: f64) {
        let w = TAU * self.freq_hz;
        let decay = self.damping * w;
        let wd = w * (1.0 - self.damping * self.damping).sqrt();
        let len_s = -RING_CUTOFF.ln() / decay;
        let first = (t0_s * fs_hz).ceil().max(0.0) as usize;
        let last = (((t0_s + len_s) * fs_hz).ceil() as usize).min(x.len());
        for (n, v) in x.iter_mut().enumerate().take(last).skip(first) {
            let tau = n as f64 / fs_hz - t0_s;
            *v += peak * (-decay * tau).exp() * (wd * tau).sin();
        }
    }
}

/// What the generator knows about a recording (for tests and tables).
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// Seed.
    pub seed: u64,
    /// Mean input speed, r/min (the time average of the profile).
    pub mean_speed_rpm: f64,
    /// Lowest and highest instantaneous input speed, r/min.
    pub speed_span_rpm: (f64, f64),
    /// Instantaneous input shaft rate per sample, Hz.
    pub input_rate_hz: Vec<f64>,
    /// Housing resonances (the first is the one impacts ring).
    pub resonances: Vec<Resonance>,
    /// The fault, with its drawn angle.
    pub fault: Option<Fault>,
    /// Shaft of the faulty gear.
    pub fault_shaft: Option<String>,
    /// Bearing order of the input shaft (drawn whether on or not).
    pub bearing_order: f64,
    /// Per axis: the gear signal at the sensor (after the axis gain).
    pub gear_signal: Vec<Vec<f64>>,
    /// Per axis: the broadband noise (after the axis gain).
    pub noise: Vec<Vec<f64>>,
    /// Per axis: the quantisation step when quantised.
    pub quant_step: Option<Vec<f64>>,
}

/// A recording and its truth.
#[derive(Debug, Clone)]
pub struct Generated {
    pub recording: Recording,
    pub truth: Truth,
}

/// Per-sample input angle (rad) and rate (Hz) of a profile.
struct SpeedLaw {
    mean_hz: f64,
    profile: SpeedProfile,
    wobble_rel: f64,
    wobble_hz: f64,
    wobble_phase: f64,
    ramp_sign: f64,
    duration_s: f64,
}

impl SpeedLaw {
    fn rate_hz(&self, t: f64) -> f64 {
        match self.profile {
            SpeedProfile::Constant => self.mean_hz,
            SpeedProfile::Wobble { .. } => {
                self.mean_hz
                    * (1.0 + self.wobble_rel * (TAU * self.wobble_hz * t + self.wobble_phase).sin())
            }
            SpeedProfile::Ramp { span_rpm } => {
                let span_hz = self.ramp_sign * span_rpm / 60.0;
                self.mean_hz + span_hz * (t / self.duration_s - 0.5)
            }
        }
    }

    /// The exact integral of `2 pi rate_hz` from 0 to `t`.
    fn angle_rad(&self, t: f64) -> f64 {
        match self.profile {
            SpeedProfile::Constant => TAU * self.mean_hz * t,
            SpeedProfile::Wobble { .. } => {
                let (a, fw, ph) = (self.wobble_rel, self.wobble_hz, self.wobble_phase);
                TAU * self.mean_hz * t
                    - self.mean_hz * a / fw * ((TAU * fw * t + ph).cos() - ph.cos())
            }
            SpeedProfile::Ramp { span_rpm } => {
                let span_hz = self.ramp_sign * span_rpm / 60.0;
                let f0 = self.mean_hz - 0.5 * span_hz;
                TAU * (f0 * t + span_hz * t * t / (2.0 * self.duration_s))
            }
        }
    }
}

/// Kinematic description of one gear: shaft ratio to the input, teeth, stage.
struct GearKin {
    number: u32,
    shaft: String,
    ratio: f64,
    teeth: f64,
    stage: usize,
}

/// Hann window over one tooth period of a gear whose angle is `theta`,
/// the tooth starting at `start`: `sin^2(pi u)` for `u` in `[0, 1)`.
fn tooth_window(theta: f64, start: f64, teeth: f64) -> f64 {
    let u = (theta - start).rem_euclid(TAU) * teeth / TAU;
    if u < 1.0 {
        (PI * u).sin().powi(2)
    } else {
        0.0
    }
}

/// Times (s) where `angle` (sampled, increasing) crosses `offset + 2 pi m`
/// (linear interpolation between samples).
fn crossing_times(angle: &[f64], offset: f64, fs_hz: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut m = ((angle[0] - offset) / TAU).ceil();
    for n in 0..angle.len() - 1 {
        loop {
            let target = offset + TAU * m;
            if target >= angle[n] && target < angle[n + 1] {
                let frac = (target - angle[n]) / (angle[n + 1] - angle[n]);
                out.push((n as f64 + frac) / fs_hz);
                m += 1.0;
            } else {
                break;
            }
        }
    }
    out
}

fn mean_square(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64
}

/// Filters `x` by `H(f) = 1 + sum_r H_r(f)` (circular; the ringing is over
/// in a fraction of a second, so the wrap-around is negligible).
fn housing_filter(x: &mut [f64], fs_hz: f64, resonances: &[Resonance]) {
    if resonances.is_empty() {
        return;
    }
    let n = x.len();
    let mut planner = RealFftPlanner::<f64>::new();
    let fwd = planner.plan_fft_forward(n);
    let inv = planner.plan_fft_inverse(n);
    let mut spec = fwd.make_output_vec();
    fwd.process(x, &mut spec).expect("FFT length");
    let df = fs_hz / n as f64;
    for (k, c) in spec.iter_mut().enumerate() {
        let f = k as f64 * df;
        let h =
            Complex64::new(1.0, 0.0) + resonances.iter().map(|r| r.response(f)).sum::<Complex64>();
        *c *= h / n as f64;
    }
    // The DC and Nyquist bins of a real signal's spectrum are real.
    spec[0].im = 0.0;
    if n & 1 == 0 {
        let last = spec.len() - 1;
        spec[last].im = 0.0;
    }
    inv.process(&mut spec, x).expect("FFT length");
}

/// Unit-variance pink (1/f power) Gaussian noise of length `n`: white
/// Gaussian shaped by `1/sqrt(f)` in the frequency domain, DC removed.
pub fn pink_noise(n: usize, r: &mut ChaCha8Rng) -> Vec<f64> {
    let mut x: Vec<f64> = (0..n).map(|_| StandardNormal.sample(r)).collect();
    let mut planner = RealFftPlanner::<f64>::new();
    let fwd = planner.plan_fft_forward(n);
    let inv = planner.plan_fft_inverse(n);
    let mut spec = fwd.make_output_vec();
    fwd.process(&mut x, &mut spec).expect("FFT length");
    spec[0] = Complex64::new(0.0, 0.0);
    for (k, c) in spec.iter_mut().enumerate().skip(1) {
        *c /= (k as f64).sqrt();
    }
    if n & 1 == 0 {
        let last = spec.len() - 1;
        spec[last].im = 0.0;
    }
    inv.process(&mut spec, &mut x).expect("FFT length");
    let rms = mean_square(&x).sqrt();
    x.iter_mut().for_each(|v| *v /= rms);
    x
}

/// Generates one recording of `gearbox` (only its kinematics are used).
///
/// Panics on a fault gear the gearbox does not have or a gearbox whose
/// kinematics fail (test support: the caller's mistake).
pub fn generate(gearbox: &Gearbox, options: &GenOptions, seed: u64) -> Generated {
    let fs = options.fs_hz;
    let n = (options.duration_s * fs).round() as usize;
    let nyq_limit = ANTI_ALIAS_FRACTION * fs;
    let mut p = rng(options.machine_seed.unwrap_or(seed), Stream::Params);

    // ---- Parameters, all drawn in a fixed order whether used or not ----
    let drawn_mean_rpm = uniform(&mut p, options.speed_range_rpm);
    let mean_rpm = options.mean_speed_rpm.unwrap_or(drawn_mean_rpm);
    let wobble_depth = uniform(&mut p, WOBBLE_DEPTH);
    let wobble_hz = uniform(&mut p, WOBBLE_RATE_HZ);
    let wobble_phase = uniform(&mut p, (0.0, TAU));
    let ramp_sign = if p.gen::<bool>() { 1.0 } else { -1.0 };
    let law = SpeedLaw {
        mean_hz: mean_rpm / 60.0,
        profile: options.speed,
        wobble_rel: match options.speed {
            SpeedProfile::Wobble { max_rel } => max_rel * wobble_depth,
            _ => 0.0,
        },
        wobble_hz,
        wobble_phase,
        ramp_sign,
        duration_s: options.duration_s,
    };

    // Kinematics at 60 r/min: a shaft's rate in Hz is its ratio to the input.
    let kin = gearbox.kinematics(60.0).expect("gearbox kinematics");
    let gears: Vec<GearKin> = gearbox
        .gears
        .iter()
        .map(|g| GearKin {
            number: g.number,
            shaft: g.shaft.clone(),
            ratio: kin.shaft_freq_hz(&g.shaft).expect("shaft of a gear"),
            teeth: g.teeth as f64,
            stage: gearbox
                .stages
                .iter()
                .position(|s| s.driving_gear == g.number || s.driven_gear == g.number)
                .expect("every gear meshes"),
        })
        .collect();
    let gear = |number: u32| gears.iter().find(|g| g.number == number).expect("gear");
    let n_stages = gearbox.stages.len();

    struct StageSound {
        amplitudes: Vec<f64>,
        phases: Vec<f64>,
    }
    let max_rate_hz = (0..n)
        .map(|i| law.rate_hz(i as f64 / fs))
        .fold(0.0f64, f64::max);
    let stage_sound: Vec<StageSound> = gearbox
        .stages
        .iter()
        .map(|s| {
            let mesh_order = gear(s.driving_gear).teeth * gear(s.driving_gear).ratio;
            let amp = MESH_AMPLITUDE_M_PER_S2 * uniform(&mut p, STAGE_AMPLITUDE);
            let decay = uniform(&mut p, HARMONIC_DECAY);
            let all = (nyq_limit / (mesh_order * max_rate_hz)).floor() as usize;
            let h_max = options.max_harmonics.map_or(all, |m| m.min(all));
            // Draw a fixed count so that the harmonic limit does not shift the stream.
            let draws: Vec<(f64, f64)> = (0..64)
                .map(|_| {
                    (
                        uniform(&mut p, HARMONIC_JITTER),
                        uniform(&mut p, (0.0, TAU)),
                    )
                })
                .collect();
            StageSound {
                amplitudes: (0..h_max)
                    .map(|h| amp * decay.powi(h as i32) * draws[h % 64].0)
                    .collect(),
                phases: (0..h_max).map(|h| draws[h % 64].1).collect(),
            }
        })
        .collect();

    let n_res_draw = p.gen::<f64>() < SECOND_RESONANCE_PROBABILITY;
    let mut resonances: Vec<Resonance> = (0..2)
        .map(|_| Resonance {
            freq_hz: uniform(&mut p, RESONANCE_HZ),
            damping: uniform(&mut p, RESONANCE_DAMPING),
            gain: uniform(&mut p, RESONANCE_GAIN),
        })
        .collect();
    resonances.truncate(if n_res_draw { 2 } else { 1 });
    if !options.resonances {
        resonances.clear();
    }
    let n_axes = options.n_axes.clamp(1, AXES.len());
    let axis_weights: Vec<Vec<f64>> = (0..AXES.len())
        .map(|_| {
            (0..n_stages)
                .map(|_| uniform(&mut p, AXIS_STAGE_WEIGHT))
                .collect()
        })
        .collect();
    let axis_gains: Vec<f64> = (0..AXES.len())
        .map(|_| uniform(&mut p, AXIS_GAIN))
        .map(|g| if options.axis_gains { g } else { 1.0 })
        .collect();

    let fault_angle_draw = uniform(&mut p, (0.0, TAU));
    let fault = options.fault.map(|f| Fault {
        angle_rad: Some(f.angle_rad.unwrap_or(fault_angle_draw)),
        ..f
    });
    // Eccentricity per gear: (AM depth, AM phase, FM rad, FM phase).
    let ecc: Vec<(f64, f64, f64, f64)> = gears
        .iter()
        .map(|_| {
            (
                uniform(&mut p, ECCENTRICITY_AM),
                uniform(&mut p, (0.0, TAU)),
                uniform(&mut p, ECCENTRICITY_FM_RAD),
                uniform(&mut p, (0.0, TAU)),
            )
        })
        .collect();
    let knock_rate = uniform(&mut p, KNOCK_RATE_PER_S);
    let bearing_order = loop {
        let o = uniform(&mut p, BEARING_ORDER);
        let clear = kin.shafts.iter().all(|s| {
            let k = o / s.freq_hz;
            k > BEARING_CLEARANCE_HARMONICS || (k - k.round()).abs() >= BEARING_ORDER_CLEARANCE
        });
        if clear {
            break o;
        }
    };
    let bearing_peak = uniform(&mut p, BEARING_PEAK_REL);
    let bearing_tone = uniform(&mut p, BEARING_TONE_REL);
    let bearing_tone_phase = uniform(&mut p, (0.0, TAU));
    let mains_fundamentals: Vec<f64> = match p.gen_range(0..3) {
        0 => vec![50.0],
        1 => vec![60.0],
        _ => vec![50.0, 60.0],
    };
    let mains: Vec<(f64, f64, f64)> = mains_fundamentals
        .iter()
        .flat_map(|&f0| {
            let base = uniform(&mut p, MAINS_REL);
            (1..=5)
                .map(|k| {
                    let rel = if k == 1 {
                        1.0
                    } else {
                        uniform(&mut p, MAINS_HARMONIC_REL)
                    };
                    (f0 * k as f64, base * rel, uniform(&mut p, (0.0, TAU)))
                })
                .collect::<Vec<_>>()
        })
        .filter(|(f, _, _)| *f < nyq_limit)
        .collect();
    let dc: Vec<(f64, f64, f64, f64, f64)> = (0..AXES.len())
        .map(|_| {
            (
                uniform(&mut p, DC_OFFSET_REL),
                uniform(&mut p, DRIFT_REL),
                uniform(&mut p, WANDER_HZ),
                uniform(&mut p, WANDER_REL),
                uniform(&mut p, (0.0, TAU)),
            )
        })
        .collect();

    // ---- Angles ----
    let t: Vec<f64> = (0..n).map(|i| i as f64 / fs).collect();
    let theta_in: Vec<f64> = t.iter().map(|&ti| law.angle_rad(ti)).collect();
    let input_rate_hz: Vec<f64> = t.iter().map(|&ti| law.rate_hz(ti)).collect();

    // ---- Gear signal per stage at the source ----
    let fault_gear = fault.map(|f| gear(f.gear));
    let size = fault.map(|f| f.size());
    let mut stage_signals: Vec<Vec<f64>> = Vec::with_capacity(n_stages);
    for (k, stage) in gearbox.stages.iter().enumerate() {
        let sound = &stage_sound[k];
        let on = !matches!(&options.stages, Some(s) if !s.contains(&k));
        let drive = gear(stage.driving_gear);
        let members: Vec<usize> = gears
            .iter()
            .enumerate()
            .filter(|(_, g)| g.stage == k)
            .map(|(i, _)| i)
            .collect();
        let faulty_here = fault_gear.filter(|g| g.stage == k);
        let mut x = vec![0.0; n];
        if on {
            for (i, v) in x.iter_mut().enumerate() {
                let th = theta_in[i];
                let mut amp = 1.0;
                let mut phase = 0.0;
                if options.confounders.eccentricity {
                    for &gi in &members {
                        let (am, am_ph, fm, fm_ph) = ecc[gi];
                        let shaft_angle = gears[gi].ratio * th;
                        amp += am * (shaft_angle + am_ph).cos();
                        phase += fm * (shaft_angle + fm_ph).sin();
                    }
                }
                if let (Some(g), Some(s), Some(f)) = (faulty_here, size, fault) {
                    let w = tooth_window(g.ratio * th, f.angle_rad.unwrap_or(0.0), g.teeth);
                    amp += s.am_depth * w;
                    phase += s.phase_rad * w;
                }
                let mesh = drive.teeth * drive.ratio * th + phase;
                let mut sum = 0.0;
                for (h, (a, ph)) in sound.amplitudes.iter().zip(&sound.phases).enumerate() {
                    sum += a * ((h + 1) as f64 * mesh + ph).cos();
                }
                *v = amp * sum;
            }
        }
        housing_filter(&mut x, fs, &resonances);
        stage_signals.push(x);
    }

    // ---- Per axis: mix, impacts, noise, confounders, gain ----
    let mut noise_rng = rng(seed, Stream::Noise);
    let mut knock_rng = rng(seed, Stream::Knocks);
    let mut bearing_rng = rng(seed, Stream::Bearing);
    // Common event times (one physical event is seen by every axis).
    let fault_impacts: Vec<f64> = match (fault_gear, fault, size) {
        (Some(g), Some(f), Some(s)) if s.impact_rel > 0.0 => {
            let centre = f.angle_rad.unwrap_or(0.0) + PI / g.teeth;
            let shaft_angle: Vec<f64> = theta_in.iter().map(|th| g.ratio * th).collect();
            crossing_times(&shaft_angle, centre, fs)
        }
        _ => Vec::new(),
    };
    let knocks: Vec<(f64, f64, usize)> = {
        let exp = Exp::new(knock_rate).expect("positive rate");
        let mut out = Vec::new();
        let mut time = exp.sample(&mut knock_rng);
        while time < options.duration_s {
            let peak = uniform(&mut knock_rng, KNOCK_PEAK_REL);
            let which = knock_rng.gen_range(0..2usize);
            out.push((time, peak, which));
            time += exp.sample(&mut knock_rng);
        }
        out
    };
    let bearing_impacts: Vec<f64> = {
        let angle: Vec<f64> = theta_in.iter().map(|th| bearing_order * th).collect();
        let period_s = 1.0 / (bearing_order * law.mean_hz);
        crossing_times(&angle, 0.0, fs)
            .into_iter()
            .map(|ti| {
                let z: f64 = StandardNormal.sample(&mut bearing_rng);
                ti + BEARING_JITTER * period_s * z
            })
            .collect()
    };

    let mut channels = Vec::with_capacity(n_axes);
    let mut gear_out = Vec::with_capacity(n_axes);
    let mut noise_out = Vec::with_capacity(n_axes);
    let mut steps = Vec::with_capacity(n_axes);
    for a in 0..AXES.len() {
        // Noise is drawn for every axis so that n_axes does not shift streams.
        let white: Vec<f64> = (0..n)
            .map(|_| StandardNormal.sample(&mut noise_rng))
            .collect();
        let pink = pink_noise(n, &mut noise_rng);
        if a >= n_axes {
            continue;
        }
        let mut gear_sig = vec![0.0; n];
        for (k, s) in stage_signals.iter().enumerate() {
            let w = axis_weights[a][k];
            gear_sig.iter_mut().zip(s).for_each(|(g, v)| *g += w * v);
        }
        let mesh_rms = mean_square(&gear_sig).sqrt();
        let ring_res = resonances.first().copied();
        if let (Some(r), Some(s)) = (ring_res, size) {
            let rung: &[Resonance] = if options.ring_every_resonance {
                &resonances
            } else {
                std::slice::from_ref(&r)
            };
            for r in rung {
                for &ti in &fault_impacts {
                    r.ring(&mut gear_sig, fs, ti, s.impact_rel * mesh_rms);
                }
            }
        }
        let p_gear = mean_square(&gear_sig);
        let mut noise: Vec<f64> = if options.confounders.pink_noise {
            white
                .iter()
                .zip(&pink)
                .map(|(w, p)| (1.0 - PINK_FRACTION).sqrt() * w + PINK_FRACTION.sqrt() * p)
                .collect()
        } else {
            white
        };
        match options.snr_db {
            Some(snr) => {
                let scale = (p_gear / 10f64.powf(snr / 10.0) / mean_square(&noise)).sqrt();
                noise.iter_mut().for_each(|v| *v *= scale);
            }
            None => noise.iter_mut().for_each(|v| *v = 0.0),
        }
        let mut x: Vec<f64> = gear_sig.iter().zip(&noise).map(|(g, v)| g + v).collect();
        let c = &options.confounders;
        if c.knocks {
            for &(ti, peak, which) in &knocks {
                if let Some(r) = resonances.get(which).or(resonances.first()) {
                    r.ring(&mut x, fs, ti, peak * mesh_rms);
                }
            }
        }
        if c.bearing {
            if let Some(r) = resonances.first() {
                for &ti in &bearing_impacts {
                    r.ring(&mut x, fs, ti, bearing_peak * mesh_rms);
                }
            }
            for (v, th) in x.iter_mut().zip(&theta_in) {
                *v += bearing_tone * mesh_rms * (bearing_order * th + bearing_tone_phase).cos();
            }
        }
        if c.mains {
            for &(f, rel, ph) in &mains {
                for (v, ti) in x.iter_mut().zip(&t) {
                    *v += rel * mesh_rms * (TAU * f * ti + ph).cos();
                }
            }
        }
        if c.dc_drift {
            let (off, drift, wf, wa, wph) = dc[a];
            for (v, ti) in x.iter_mut().zip(&t) {
                *v += mesh_rms
                    * (off + drift * ti / options.duration_s + wa * (TAU * wf * ti + wph).sin());
            }
        }
        let g = axis_gains[a];
        x.iter_mut().for_each(|v| *v *= g);
        gear_sig.iter_mut().for_each(|v| *v *= g);
        noise.iter_mut().for_each(|v| *v *= g);
        if options.quantise_16bit {
            let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let step = QUANT_HEADROOM * peak / PCM16_CODES;
            x.iter_mut().for_each(|v| {
                *v = (*v / step).round().clamp(-PCM16_CODES, PCM16_CODES - 1.0) * step
            });
            steps.push(step);
        }
        channels.push(Channel {
            name: AXES[a].to_string(),
            unit: Some(UNIT.to_string()),
            samples: x,
        });
        gear_out.push(gear_sig);
        noise_out.push(noise);
    }

    let (lo, hi) = input_rate_hz
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), r| (l.min(*r), h.max(*r)));
    // The time average of the profile over the record.
    let mean_speed_rpm = 60.0 * law.angle_rad(options.duration_s) / (TAU * options.duration_s);
    Generated {
        recording: Recording {
            sample_rate_hz: fs,
            channels,
            source: format!("generator seed {seed}"),
            metadata: vec![(
                "generator".into(),
                format!("tests/suite/generator, seed {seed}"),
            )],
        },
        truth: Truth {
            seed,
            mean_speed_rpm,
            speed_span_rpm: (60.0 * lo, 60.0 * hi),
            input_rate_hz,
            resonances,
            fault,
            fault_shaft: fault_gear.map(|g| g.shaft.clone()),
            bearing_order,
            gear_signal: gear_out,
            noise: noise_out,
            quant_step: options.quantise_16bit.then_some(steps),
        },
    }
}

impl Generated {
    /// Writes the recording as `dir/NAME` (`.csv`, `.csv.gz` or `.wav`, by
    /// the name's extension) with gearfault's writer; returns the path.
    ///
    /// # Errors
    /// gearfault's error when the file cannot be written.
    pub fn write(&self, dir: &Path, name: &str) -> Result<PathBuf, gearfault::Error> {
        let path = dir.join(name);
        gearfault::recording::write_path(&path, &self.recording)?;
        Ok(path)
    }
}
