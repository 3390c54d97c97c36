//! Synthetic accelerometer recordings from the model's mesh forces
//! (MODEL.md section 8).
//!
//! The chain, for each output axis, all linear:
//!
//! 1. **Dynamic force.** Each stage's mesh force minus its mean over the
//!    series, N, at the fine rate of the integrator's output.
//! 2. **Projection.** Gears are in the x-y plane; the shafts lie in a row
//!    along x. Stage `i`'s force acts along its line of action, inclined at
//!    the pressure angle `phi` to the common tangent (the y axis):
//!    stage 1 along `(sin phi, cos phi)`. The stage-2 driver (gear 3) sits on
//!    the shaft that stage 1 drives, so it turns the other way and its line
//!    of action is mirrored about the centre line: `(sin phi, -cos phi)`;
//!    stages alternate in general. Angles can be given explicitly in
//!    [`SynthesisOptions::line_of_action_deg`]. Spur gears carry no axial
//!    force; the z axis sees cross-axis coupling, modelled as
//!    `axial_coupling` times each stage's line-of-action force (linear, so
//!    it keeps the line structure; a magnitude would rectify it).
//!    Sensor axes map by position: `axes[0]` = x, `axes[1]` = y, `axes[2]` = z.
//! 3. **Gain.** Per-stage gain, (m/s^2)/N, from the gearbox file.
//! 4. **Housing mode.** One second-order mode as the force transmissibility
//!    of a spring-damper mount, `T(s) = (2 zeta wn s + wn^2) / (s^2 + 2 zeta wn s + wn^2)`
//!    (Rao, *Mechanical Vibrations*, force transmissibility of a
//!    single-degree-of-freedom system): unit gain at low frequency, so the
//!    stage gains keep their meaning at the mesh lines; amplification about
//!    `1/(2 zeta)` at `wn`, so tooth impacts ring in band; roll-off above.
//!    The housing mass then turns the transmitted force into acceleration
//!    (the gain). Discretised by the bilinear transform prewarped at `wn`
//!    (exact at the resonance; `H_d(e^{jwT}) = T(j K tan(wT/2))` elsewhere).
//! 5. **Anti-alias and decimation** to the acquisition rate by
//!    [`crate::dsp::Decimator`]: Kaiser FIR, passband flat (ripple about
//!    `10^(-A/20)`) to `passband_fraction * output rate`, at least
//!    `stopband_attenuation_db` above the output Nyquist, zero group delay.
//!    Output sample `k` is at time `start + lead-in + k / output rate`, where
//!    the lead-in [`Synthesiser::lead_in_s`] is the housing mode's settling
//!    time (its start-up transient down to [`HOUSING_SETTLE_RESIDUAL`]) plus
//!    the filter's half length (the force is faded in over the first half of
//!    the settling time, which no output sample sees); the recording also ends
//!    [`Synthesiser::lead_out_s`] (the filter's half length) before the
//!    force series. Simulate that much longer: [`Synthesiser::input_len_for`].
//! 6. **Shaft lines** (imbalance), optional: a rotating acceleration vector in
//!    the gear plane, `x += A cos(2 pi f t + p)`, `y += A sin(2 pi f t + p)`,
//!    added analytically at the output instants (it is an acceleration at the
//!    sensor already, not a mesh force).
//! 7. **Sensor noise**: white Gaussian, added at the output rate after the
//!    acquisition filter (the sensor and ADC noise floor a real unit records,
//!    with exactly the requested rms), independent per axis, from
//!    `ChaCha8Rng::seed_from_u64(seed)`, axis by axis. For an SNR, one
//!    noise rms for all axes: the pooled rms of the noise-free output over
//!    all axes divided by `10^(snr/20)`.
//!
//! Since everything before the noise is linear and shared by all axes, each
//! stage's force is filtered and decimated once and the axes are combined
//! at the output rate.

use super::stream::StreamFir;
use crate::dsp::{Biquad, Decimator};
use crate::gearbox::SensorPath;
use crate::recording::{Channel, Recording};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;

/// Default pressure angle, degrees (MODEL.md section 1).
pub const DEFAULT_PRESSURE_ANGLE_DEG: f64 = 20.0;
/// Default passband edge as a fraction of the output rate: 0.4 fs, the flat
/// band of common acquisition units (e.g. 0.4 fs of delta-sigma ADCs).
pub const DEFAULT_PASSBAND_FRACTION: f64 = 0.4;
/// Default design stopband attenuation, dB: 10 dB above the 80 dB the
/// recording must guarantee, a margin for Kaiser's approximate length formula.
pub const DEFAULT_STOPBAND_ATTENUATION_DB: f64 = 90.0;
/// Relative tolerance for "the input rate is an integer multiple of the output rate".
const RATE_RATIO_TOLERANCE: f64 = 1e-9;
/// Free decay of the housing mode over the lead-in, `exp(-zeta wn t_settle)`
/// = 1e-4, the same 80 dB as the anti-alias specification. The dynamic force
/// is faded in (raised cosine) over the first half of `t_settle`, so the
/// mode barely rings at all; what it does ring has decayed 1e-2 further by
/// the first output.
pub const HOUSING_SETTLE_RESIDUAL: f64 = 1e-4;
/// Most sensor axes the projection defines (x, y, z).
pub const MAX_AXES: usize = 3;

/// Dynamic mesh forces from the model at a fine, uniform rate.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshForceSeries {
    /// Sampling rate of the force series, Hz (an integer multiple of the
    /// output rate, e.g. 8192 or 16384 Hz for 512 Hz).
    pub sample_rate_hz: f64,
    /// Time of the first sample, s.
    pub start_time_s: f64,
    /// Mesh force of each stage in stage order, N; the mean is subtracted.
    pub stage_forces_n: Vec<Vec<f64>>,
}

/// Sensor noise.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum NoiseSpec {
    /// The sensor path's `noise_rms_m_per_s2` (default).
    #[default]
    SensorDefault,
    /// Given rms on every axis, m/s^2.
    Rms(f64),
    /// Signal-to-noise ratio, dB, of the noise-free output's pooled rms.
    SnrDb(f64),
    /// No noise.
    Off,
}

/// A shaft-rate line (imbalance), added as a rotating acceleration in the gear plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShaftLine {
    /// Frequency, Hz (the shaft's rotation rate); below the output Nyquist.
    pub freq_hz: f64,
    /// Amplitude, m/s^2.
    pub amplitude_m_per_s2: f64,
    /// Phase at t = 0, rad.
    pub phase_rad: f64,
}

/// Options of the synthesis, with documented defaults ([`Default`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SynthesisOptions {
    /// Output (acquisition) rate, Hz. Default `None`: the sensor path's rate.
    pub output_rate_hz: Option<f64>,
    /// Sensor noise. Default [`NoiseSpec::SensorDefault`].
    pub noise: NoiseSpec,
    /// Noise seed. Default 0.
    pub seed: u64,
    /// Shaft-rate lines. Default none.
    pub shaft_lines: Vec<ShaftLine>,
    /// Pressure angle, degrees. Default [`DEFAULT_PRESSURE_ANGLE_DEG`].
    pub pressure_angle_deg: f64,
    /// Line-of-action angle of each stage from the x axis, degrees. Default
    /// `None`: `90 - phi` for stages 1, 3, ... and `-(90 - phi)` for 2, 4, ...
    pub line_of_action_deg: Option<Vec<f64>>,
    /// Anti-alias passband edge over the output rate (dimensionless).
    /// Default [`DEFAULT_PASSBAND_FRACTION`].
    pub passband_fraction: f64,
    /// Anti-alias design stopband attenuation, dB. Default
    /// [`DEFAULT_STOPBAND_ATTENUATION_DB`].
    pub stopband_attenuation_db: f64,
}

impl Default for SynthesisOptions {
    fn default() -> Self {
        Self {
            output_rate_hz: None,
            noise: NoiseSpec::SensorDefault,
            seed: 0,
            shaft_lines: Vec::new(),
            pressure_angle_deg: DEFAULT_PRESSURE_ANGLE_DEG,
            line_of_action_deg: None,
            passband_fraction: DEFAULT_PASSBAND_FRACTION,
            stopband_attenuation_db: DEFAULT_STOPBAND_ATTENUATION_DB,
        }
    }
}

/// Where a synthetic recording came from: goes into [`Recording::source`]
/// (`"simulated: {description}"`) and, after the synthesiser's own keys,
/// into [`Recording::metadata`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Provenance {
    /// Short description, e.g. "bench 35 r/min, fault 0.4 on gear 3".
    pub description: String,
    /// Caller's key/value pairs (fault degree, speed, model version...).
    pub metadata: Vec<(String, String)>,
}

/// Errors of the synthesis: bad options or a malformed force series.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SynthesisError {
    #[error("synthesis: {name} = {value} is invalid: expected {expected}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("synthesis: force rate {input_hz} Hz is not an integer multiple (at least 1) of the output rate {output_hz} Hz")]
    RateNotMultiple { input_hz: f64, output_hz: f64 },
    #[error("synthesis: force series at {found_hz} Hz, synthesiser planned for {expected_hz} Hz")]
    RateMismatch { expected_hz: f64, found_hz: f64 },
    #[error("synthesis: {found} sensor axes, at most {max} (x, y, z) are defined")]
    TooManyAxes { found: usize, max: usize },
    #[error("synthesis: {found} line-of-action angles for {expected} stages")]
    AngleCountMismatch { expected: usize, found: usize },
    #[error("synthesis: {found} stage force series for {expected} stage gains")]
    StageCountMismatch { expected: usize, found: usize },
    #[error("synthesis: stage {stage} has {found} samples, stage 0 has {expected}")]
    UnequalLengths {
        stage: usize,
        expected: usize,
        found: usize,
    },
    #[error("synthesis: stage {stage} force is not finite at sample {sample}")]
    NonFinite { stage: usize, sample: usize },
    #[error(
        "synthesis: {found} force samples, at least {needed} needed for the anti-alias filter"
    )]
    TooShort { needed: usize, found: usize },
}

/// A synthesiser set up once for a sensor path, options and force rate
/// (filters designed, projections computed) and run on many force series.
#[derive(Debug, Clone)]
pub struct Synthesiser {
    input_rate_hz: f64,
    output_rate_hz: f64,
    axes: Vec<String>,
    /// `projection[axis][stage]`: (m/s^2)/N from stage force to axis, before the housing mode.
    projection: Vec<Vec<f64>>,
    housing: Biquad,
    /// Fine samples skipped while the housing mode settles.
    settle_samples: usize,
    decimator: Decimator,
    noise: NoiseSpec,
    sensor_noise_rms_m_per_s2: f64,
    seed: u64,
    shaft_lines: Vec<ShaftLine>,
    metadata: Vec<(String, String)>,
}

fn check(
    name: &'static str,
    value: f64,
    ok: bool,
    expected: &'static str,
) -> Result<(), SynthesisError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(SynthesisError::InvalidParameter {
            name,
            value,
            expected,
        })
    }
}

impl Synthesiser {
    /// Designs the chain for forces sampled at `input_rate_hz`.
    ///
    /// # Errors
    /// [`SynthesisError`] for a non-integer rate ratio, more than three axes,
    /// a wrong number of line-of-action angles, or an out-of-range parameter
    /// (named, with its value).
    pub fn new(
        sensor: &SensorPath,
        options: &SynthesisOptions,
        input_rate_hz: f64,
    ) -> Result<Self, SynthesisError> {
        let output_rate_hz = options.output_rate_hz.unwrap_or(sensor.sample_rate_hz);
        check(
            "input_rate_hz",
            input_rate_hz,
            input_rate_hz > 0.0,
            "a positive rate",
        )?;
        check(
            "output_rate_hz",
            output_rate_hz,
            output_rate_hz > 0.0,
            "a positive rate",
        )?;
        let ratio = input_rate_hz / output_rate_hz;
        let factor = ratio.round();
        if factor < 1.0 || (ratio - factor).abs() > RATE_RATIO_TOLERANCE * ratio {
            return Err(SynthesisError::RateNotMultiple {
                input_hz: input_rate_hz,
                output_hz: output_rate_hz,
            });
        }
        if sensor.axes.len() > MAX_AXES {
            return Err(SynthesisError::TooManyAxes {
                found: sensor.axes.len(),
                max: MAX_AXES,
            });
        }
        let pf = options.passband_fraction;
        check("passband_fraction", pf, pf > 0.0 && pf < 0.5, "in (0, 0.5)")?;
        let att = options.stopband_attenuation_db;
        check(
            "stopband_attenuation_db",
            att,
            att >= 21.0,
            "at least 21 dB",
        )?;
        let phi = options.pressure_angle_deg;
        check(
            "pressure_angle_deg",
            phi,
            (0.0..90.0).contains(&phi),
            "in [0, 90)",
        )?;
        let fn_hz = sensor.housing_resonance_hz;
        check(
            "housing_resonance_hz",
            fn_hz,
            fn_hz > 0.0 && fn_hz < input_rate_hz / 2.0,
            "positive and below the force series' Nyquist",
        )?;
        let zeta = sensor.housing_damping_ratio;
        check("housing_damping_ratio", zeta, zeta > 0.0, "positive")?;
        check(
            "axial_coupling",
            sensor.axial_coupling,
            true,
            "a finite number",
        )?;
        for &g in &sensor.stage_gains_m_per_s2_per_n {
            check("stage_gains_m_per_s2_per_n", g, true, "finite gains")?;
        }
        let noise_default = sensor.noise_rms_m_per_s2;
        check(
            "noise_rms_m_per_s2",
            noise_default,
            noise_default >= 0.0,
            "non-negative",
        )?;
        match options.noise {
            NoiseSpec::Rms(r) => check("noise rms", r, r >= 0.0, "non-negative")?,
            NoiseSpec::SnrDb(s) => check("snr_db", s, true, "a finite number")?,
            NoiseSpec::SensorDefault | NoiseSpec::Off => {}
        }
        for line in &options.shaft_lines {
            check(
                "shaft line freq_hz",
                line.freq_hz,
                line.freq_hz >= 0.0 && line.freq_hz < output_rate_hz / 2.0,
                "non-negative and below the output Nyquist",
            )?;
            check(
                "shaft line amplitude",
                line.amplitude_m_per_s2,
                true,
                "finite",
            )?;
            check("shaft line phase", line.phase_rad, true, "finite")?;
        }

        let n_stages = sensor.stage_gains_m_per_s2_per_n.len();
        let angles_deg: Vec<f64> = match &options.line_of_action_deg {
            Some(a) if a.len() != n_stages => {
                return Err(SynthesisError::AngleCountMismatch {
                    expected: n_stages,
                    found: a.len(),
                })
            }
            Some(a) => a.clone(),
            None => (0..n_stages)
                .map(|i| {
                    if i % 2 == 0 {
                        90.0 - phi
                    } else {
                        -(90.0 - phi)
                    }
                })
                .collect(),
        };
        let projection = (0..sensor.axes.len())
            .map(|axis| {
                sensor
                    .stage_gains_m_per_s2_per_n
                    .iter()
                    .zip(&angles_deg)
                    .map(|(g, a)| {
                        let a = a.to_radians();
                        g * match axis {
                            0 => a.cos(),
                            1 => a.sin(),
                            _ => sensor.axial_coupling,
                        }
                    })
                    .collect()
            })
            .collect();

        let wn = 2.0 * PI * fn_hz;
        let housing = Biquad::bilinear(
            [0.0, 2.0 * zeta * wn, wn * wn],
            [1.0, 2.0 * zeta * wn, wn * wn],
            input_rate_hz,
            wn,
        );
        let settle_s = (1.0 / HOUSING_SETTLE_RESIDUAL).ln() / (zeta * wn);
        let settle_samples = (settle_s * input_rate_hz).ceil() as usize;
        let decimator = Decimator::design(input_rate_hz, factor as usize, pf * output_rate_hz, att);
        let metadata = vec![
            ("input_rate_hz".to_string(), input_rate_hz.to_string()),
            ("output_rate_hz".to_string(), output_rate_hz.to_string()),
            ("housing_resonance_hz".to_string(), fn_hz.to_string()),
            ("housing_damping_ratio".to_string(), zeta.to_string()),
            ("pressure_angle_deg".to_string(), phi.to_string()),
            (
                "line_of_action_deg".to_string(),
                angles_deg
                    .iter()
                    .map(|a| a.to_string())
                    .collect::<Vec<_>>()
                    .join(" "),
            ),
            (
                "anti_alias_passband_hz".to_string(),
                (pf * output_rate_hz).to_string(),
            ),
            ("anti_alias_attenuation_db".to_string(), att.to_string()),
            ("seed".to_string(), options.seed.to_string()),
        ];
        Ok(Self {
            input_rate_hz,
            output_rate_hz,
            axes: sensor.axes.clone(),
            projection,
            housing,
            settle_samples,
            decimator,
            noise: options.noise,
            sensor_noise_rms_m_per_s2: noise_default,
            seed: options.seed,
            shaft_lines: options.shaft_lines.clone(),
            metadata,
        })
    }

    /// Output rate, Hz.
    pub fn output_rate_hz(&self) -> f64 {
        self.output_rate_hz
    }

    /// The discretised housing mode at the force rate.
    pub fn housing(&self) -> &Biquad {
        &self.housing
    }

    /// The anti-alias decimator.
    pub fn decimator(&self) -> &Decimator {
        &self.decimator
    }

    /// Time from the first force sample to the first output sample, s:
    /// housing settling plus the anti-alias filter's half length.
    pub fn lead_in_s(&self) -> f64 {
        self.lead_in_samples() as f64 / self.input_rate_hz
    }

    /// Time from the last output sample to the last force sample, s: the
    /// anti-alias filter's half length.
    pub fn lead_out_s(&self) -> f64 {
        self.decimator.margin_input_samples() as f64 / self.input_rate_hz
    }

    fn lead_in_samples(&self) -> usize {
        self.settle_samples + self.decimator.margin_input_samples()
    }

    /// Force samples needed for `n_out` output samples.
    pub fn input_len_for(&self, n_out: usize) -> usize {
        if n_out == 0 {
            return 0;
        }
        self.settle_samples
            + 2 * self.decimator.margin_input_samples()
            + (n_out - 1) * self.decimator.factor()
            + 1
    }

    /// Synthesises the recording.
    ///
    /// # Errors
    /// [`SynthesisError`] when the series' rate differs from the planned one,
    /// the number of stages differs from the gains, stages differ in length,
    /// a force is not finite (stage and sample named), or the series is
    /// shorter than the filter.
    pub fn run(
        &self,
        forces: &MeshForceSeries,
        provenance: &Provenance,
    ) -> Result<Recording, SynthesisError> {
        if (forces.sample_rate_hz - self.input_rate_hz).abs()
            > RATE_RATIO_TOLERANCE * self.input_rate_hz
        {
            return Err(SynthesisError::RateMismatch {
                expected_hz: self.input_rate_hz,
                found_hz: forces.sample_rate_hz,
            });
        }
        if !forces.start_time_s.is_finite() {
            return Err(SynthesisError::InvalidParameter {
                name: "start_time_s",
                value: forces.start_time_s,
                expected: "a finite time",
            });
        }
        let n_stages = self.projection.first().map_or(0, |p| p.len());
        if forces.stage_forces_n.len() != n_stages {
            return Err(SynthesisError::StageCountMismatch {
                expected: n_stages,
                found: forces.stage_forces_n.len(),
            });
        }
        let n_in = forces.stage_forces_n.first().map_or(0, |f| f.len());
        for (stage, f) in forces.stage_forces_n.iter().enumerate() {
            if f.len() != n_in {
                return Err(SynthesisError::UnequalLengths {
                    stage,
                    expected: n_in,
                    found: f.len(),
                });
            }
            if let Some(sample) = f.iter().position(|v| !v.is_finite()) {
                return Err(SynthesisError::NonFinite { stage, sample });
            }
        }
        let needed = self.input_len_for(1);
        if n_in < needed {
            return Err(SynthesisError::TooShort {
                needed,
                found: n_in,
            });
        }
        let n_out = self.decimator.output_len(n_in - self.settle_samples);

        // Filter and decimate each stage's dynamic force once.
        let mut work = Vec::with_capacity(n_in);
        let mut scratch = Vec::with_capacity(n_in);
        let mut decimated = Vec::with_capacity(n_out);
        let mut axes: Vec<Vec<f64>> = vec![vec![0.0; n_out]; self.axes.len()];
        for (stage, f) in forces.stage_forces_n.iter().enumerate() {
            let mean = f.iter().sum::<f64>() / n_in as f64;
            work.clear();
            work.extend(f.iter().map(|v| v - mean));
            fade_in(&mut work[..self.settle_samples / 2]);
            self.housing.filter_in_place(&mut work);
            self.decimator
                .process(&work[self.settle_samples..], &mut scratch, &mut decimated);
            for (axis, out) in axes.iter_mut().enumerate() {
                let p = self.projection[axis][stage];
                out.iter_mut()
                    .zip(&decimated)
                    .for_each(|(o, d)| *o += p * d);
            }
        }

        Ok(self.finish(axes, forces.start_time_s, provenance))
    }

    /// Streaming form of [`Synthesiser::run`] for exactly two stages: the
    /// force samples `0..n_in` are pulled block by block from
    /// `fill(first, f12, f34, lag)` (the stage forces of samples `first..first +
    /// len`, N) straight into the chain, so no force series is stored.
    /// `lag` is the housing filter of the previous block: `fill` may call
    /// its [`super::stream::BiquadLag::step`] once per sample to run that
    /// recursion beside its own work (what is left runs after `fill`
    /// returns), so a `fill` that ignores it gets the same result.
    ///
    /// The chain is [`Synthesiser::run`]'s with two differences of
    /// arithmetic, both at round-off: the anti-alias stages run in
    /// polyphase form ([`super::stream`], a different summation order),
    /// and the series' mean, unknown until the last sample, is removed in
    /// two parts: `mean_estimate_n` before the fade-in and the housing
    /// mode, and the rest (the residual mean, accumulated as the samples
    /// pass) at the output through the chain's DC gain, as
    /// [`Synthesiser::increment_axes`] does (exact once the chain has
    /// settled, as it has at every output sample). The fade-in of the
    /// residual rings the housing mode by about 3e-5 of the residual at
    /// the first output; with the periodic steady state's exact mean force
    /// as the estimate (`Tin / r1`, `Tout / r4`) the residual is the
    /// partial period's and the start-up's share of the series (~1e-2 N at
    /// the faulty bench point), so that ringing is ~1e-7 m/s^2, two orders
    /// below the shortcut's own difference from the full integration.
    ///
    /// # Errors
    /// As [`Synthesiser::run`]: [`SynthesisError::StageCountMismatch`]
    /// unless the sensor path has two stage gains and `mean_estimate_n`
    /// two values, [`SynthesisError::TooShort`], [`SynthesisError::NonFinite`].
    pub fn run_streaming<F>(
        &self,
        n_in: usize,
        start_time_s: f64,
        mean_estimate_n: &[f64],
        mut fill: F,
        provenance: &Provenance,
    ) -> Result<Recording, SynthesisError>
    where
        F: FnMut(usize, &mut [f64], &mut [f64], &mut super::stream::BiquadLag<'_>),
    {
        const BLOCK: usize = 4096;
        let n_stages = self.projection.first().map_or(0, |p| p.len());
        if n_stages != 2 || mean_estimate_n.len() != 2 {
            return Err(SynthesisError::StageCountMismatch {
                expected: n_stages,
                found: 2,
            });
        }
        if !start_time_s.is_finite() {
            return Err(SynthesisError::InvalidParameter {
                name: "start_time_s",
                value: start_time_s,
                expected: "a finite time",
            });
        }
        let needed = self.input_len_for(1);
        if n_in < needed {
            return Err(SynthesisError::TooShort {
                needed,
                found: n_in,
            });
        }
        let settle = self.settle_samples;
        let n_out = self.decimator.output_len(n_in - settle);
        let fade_len = settle / 2;
        let kernel = super::stream::pick_kernel();
        let mut cascades: [Vec<StreamFir>; 2] =
            std::array::from_fn(|_| self.decimator.stages().iter().map(StreamFir::new).collect());
        // Two pairs of blocks: the forces of one block are computed while
        // the housing filter runs over the previous one, stepped from the
        // sampler's loop (`BiquadLag`); then the previous block goes
        // through the cascades. Per sample the same operations in the same
        // order as filtering each block after its forces.
        let mut blocks = [vec![0.0; BLOCK], vec![0.0; BLOCK]];
        let mut lagging = [vec![0.0; BLOCK], vec![0.0; BLOCK]];
        // (first sample, length) of the block in `lagging`.
        let mut lagging_at: Option<(usize, usize)> = None;
        let mut decimated: [Vec<f64>; 2] = std::array::from_fn(|_| Vec::with_capacity(n_out));
        let (mut mid_in, mut mid_out) = (Vec::new(), Vec::new());
        let mut residual = [0.0; 2];
        let mut state: Option<[[f64; 2]; 2]> = None;
        let mut first = 0;
        let mut push = |blocks: &[Vec<f64>; 2], first: usize, len: usize| {
            let skip = settle.saturating_sub(first).min(len);
            for (stage, block) in blocks.iter().enumerate() {
                let input = &block[skip..len];
                let cascade = &mut cascades[stage];
                let out = &mut decimated[stage];
                match cascade.as_mut_slice() {
                    [] => out.extend_from_slice(input),
                    [only] => {
                        only.push(input);
                        only.drain_outputs(kernel, out);
                    }
                    [head, rest @ ..] => {
                        head.push(input);
                        mid_in.clear();
                        head.drain_outputs(kernel, &mut mid_in);
                        let last = rest.len() - 1;
                        for (i, st) in rest.iter_mut().enumerate() {
                            st.push(&mid_in);
                            if i == last {
                                st.drain_outputs(kernel, out);
                            } else {
                                mid_out.clear();
                                st.drain_outputs(kernel, &mut mid_out);
                                std::mem::swap(&mut mid_in, &mut mid_out);
                            }
                        }
                    }
                }
            }
        };
        while first < n_in {
            let len = BLOCK.min(n_in - first);
            {
                let [a, b] = &mut blocks;
                match (lagging_at, state.as_mut()) {
                    (Some((_, lag_len)), Some(s)) => {
                        let [la, lb] = &mut lagging;
                        let mut lag = super::stream::BiquadLag::new(
                            &self.housing,
                            *s,
                            &mut la[..lag_len],
                            &mut lb[..lag_len],
                        );
                        fill(first, &mut a[..len], &mut b[..len], &mut lag);
                        *s = lag.finish();
                    }
                    _ => fill(
                        first,
                        &mut a[..len],
                        &mut b[..len],
                        &mut super::stream::BiquadLag::idle(),
                    ),
                }
            }
            if let Some((lag_first, lag_len)) = lagging_at {
                push(&lagging, lag_first, lag_len);
            }
            for (stage, block) in blocks.iter_mut().enumerate() {
                let x = &mut block[..len];
                if let Some(i) = crate::dsp::first_non_finite(x) {
                    return Err(SynthesisError::NonFinite {
                        stage,
                        sample: first + i,
                    });
                }
                let m = mean_estimate_n[stage];
                x.iter_mut().for_each(|v| *v -= m);
                residual[stage] += crate::dsp::sum_lanes(x, |v| v);
                if first < fade_len {
                    let n = fade_len as f64;
                    for (j, v) in x.iter_mut().take(fade_len - first).enumerate() {
                        *v *= 0.5 - 0.5 * (PI * (first + j) as f64 / n).cos();
                    }
                }
            }
            state.get_or_insert_with(|| {
                [0, 1].map(|stage| {
                    super::stream::biquad_steady_state(&self.housing, blocks[stage][0])
                })
            });
            std::mem::swap(&mut blocks, &mut lagging);
            lagging_at = Some((first, len));
            first += len;
        }
        if let (Some((lag_first, lag_len)), Some(s)) = (lagging_at, state.as_mut()) {
            super::stream::biquad_pair_in_place(&self.housing, &mut lagging, lag_len, s);
            push(&lagging, lag_first, lag_len);
        }
        debug_assert!(decimated.iter().all(|d| d.len() == n_out));
        let chain_dc_gain = self.housing.dc_gain()
            * self
                .decimator
                .stages()
                .iter()
                .map(|s| s.taps().iter().sum::<f64>())
                .product::<f64>();
        // Each axis is ((0 + p0 d0) + p1 d1) - p0 m0 - p1 m1 (the stages'
        // projections, then their mean responses), in the order of the
        // per-axis loops this replaced. The first two axes overwrite
        // the stages' series in place, sample by sample (both read before
        // either is written); only further axes get a buffer of their own:
        // for three axes one allocation instead of three zeroed ones (~100
        // fewer page faults and one pass less for a 50 s recording).
        let mean_response: [f64; 2] =
            std::array::from_fn(|stage| residual[stage] / n_in as f64 * chain_dc_gain);
        let axis_value = |axis: usize, d0: f64, d1: f64| -> f64 {
            let [p0, p1] = [self.projection[axis][0], self.projection[axis][1]];
            (((0.0 + p0 * d0) + p1 * d1) - p0 * mean_response[0]) - p1 * mean_response[1]
        };
        let [mut d0, mut d1] = decimated;
        let n_axes = self.axes.len();
        let mut further: Vec<Vec<f64>> = (2..n_axes)
            .map(|axis| {
                d0.iter()
                    .zip(&d1)
                    .map(|(&a, &b)| axis_value(axis, a, b))
                    .collect()
            })
            .collect();
        let mut axes: Vec<Vec<f64>> = Vec::with_capacity(n_axes);
        if n_axes >= 2 {
            for (a, b) in d0.iter_mut().zip(d1.iter_mut()) {
                let (x, y) = (*a, *b);
                *a = axis_value(0, x, y);
                *b = axis_value(1, x, y);
            }
            axes.push(d0);
            axes.push(d1);
            axes.append(&mut further);
        } else if n_axes == 1 {
            for (a, &b) in d0.iter_mut().zip(&d1) {
                *a = axis_value(0, *a, b);
            }
            axes.push(d0);
        }
        Ok(self.finish(axes, start_time_s, provenance))
    }

    /// Shaft lines, sensor noise and metadata on the noise-free axes (the
    /// end of [`Synthesiser::run`] and [`Synthesiser::run_streaming`]).
    fn finish(
        &self,
        mut axes: Vec<Vec<f64>>,
        start_time_s: f64,
        provenance: &Provenance,
    ) -> Recording {
        let start_s = start_time_s + self.lead_in_s();
        let n_out = axes.first().map_or(0, Vec::len);
        let dt_s = 1.0 / self.output_rate_hz;
        for line in &self.shaft_lines {
            let w = 2.0 * PI * line.freq_hz;
            for k in 0..n_out {
                let phase = w * (start_s + k as f64 * dt_s) + line.phase_rad;
                let (s, c) = phase.sin_cos();
                if let Some(x) = axes.get_mut(0) {
                    x[k] += line.amplitude_m_per_s2 * c;
                }
                if let Some(y) = axes.get_mut(1) {
                    y[k] += line.amplitude_m_per_s2 * s;
                }
            }
        }

        let noise_rms = match self.noise {
            NoiseSpec::SensorDefault => self.sensor_noise_rms_m_per_s2,
            NoiseSpec::Rms(r) => r,
            NoiseSpec::Off => 0.0,
            NoiseSpec::SnrDb(snr_db) => {
                let count = (n_out * axes.len()).max(1) as f64;
                let ms = axes.iter().flatten().map(|v| v * v).sum::<f64>() / count;
                ms.sqrt() / 10f64.powf(snr_db / 20.0)
            }
        };
        if noise_rms > 0.0 {
            let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
            for out in axes.iter_mut() {
                for v in out.iter_mut() {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    *v += noise_rms * z;
                }
            }
        }

        let mut metadata = self.metadata.clone();
        metadata.push(("start_time_s".into(), start_s.to_string()));
        metadata.push(("noise_rms_m_per_s2".into(), noise_rms.to_string()));
        metadata.extend(provenance.metadata.iter().cloned());
        Recording {
            sample_rate_hz: self.output_rate_hz,
            channels: self
                .axes
                .iter()
                .zip(axes)
                .map(|(name, samples)| Channel {
                    name: name.clone(),
                    unit: Some("m/s^2".into()),
                    samples,
                })
                .collect(),
            source: format!("simulated: {}", provenance.description),
            metadata,
        }
    }
}

/// Housing ring-out kept after a force increment, in settle times
/// (dimensionless): the free decay falls to [`HOUSING_SETTLE_RESIDUAL`]
/// (1e-4), as the recording's own start-up has (on the bench about 1e-4
/// m/s^2 after a broken tooth's window, 50 times below the sensor noise).
pub const INCREMENT_RING_SETTLE_TIMES: usize = 1;

/// A force change confined to one stretch of a force series: stage forces
/// (N) at fine samples `start_sample..start_sample + len`, zero elsewhere.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceIncrement {
    /// First fine sample of the stretch.
    pub start_sample: usize,
    /// Per stage, the force increment at each sample of the stretch, N.
    pub stage_forces_n: Vec<Vec<f64>>,
}

impl Synthesiser {
    /// The change of [`Synthesiser::run`]'s noise-free axes when `n_in`
    /// force samples change by `increments` (zero elsewhere): per axis,
    /// `n_out` values to add to a run of the unchanged series.
    ///
    /// The chain (mean removal, fade-in, housing mode, anti-alias decimation,
    /// projection) is linear and time-invariant, so the change is the chain
    /// applied to the increment alone. Each stretch is filtered from rest and
    /// rung out for [`INCREMENT_RING_SETTLE_TIMES`] settle times, then
    /// decimated over just the outputs it reaches; the increment's mean over
    /// the series, which [`Synthesiser::run`] removes, enters as a constant
    /// through the chain's DC gain (exact after the settle time, as every
    /// output sample is). Cost: proportional to the stretches, not the series.
    ///
    /// # Errors
    /// [`SynthesisError::StageCountMismatch`], [`SynthesisError::TooShort`],
    /// [`SynthesisError::NonFinite`], or [`SynthesisError::UnequalLengths`]
    /// when a stretch's stages differ in length or run past `n_in`.
    pub fn increment_axes(
        &self,
        n_in: usize,
        increments: &[ForceIncrement],
    ) -> Result<Vec<Vec<f64>>, SynthesisError> {
        let n_stages = self.projection.first().map_or(0, |p| p.len());
        let needed = self.input_len_for(1);
        if n_in < needed {
            return Err(SynthesisError::TooShort {
                needed,
                found: n_in,
            });
        }
        for inc in increments {
            if inc.stage_forces_n.len() != n_stages {
                return Err(SynthesisError::StageCountMismatch {
                    expected: n_stages,
                    found: inc.stage_forces_n.len(),
                });
            }
            for (stage, f) in inc.stage_forces_n.iter().enumerate() {
                let expected = inc.stage_forces_n[0].len();
                if f.len() != expected || inc.start_sample + f.len() > n_in {
                    return Err(SynthesisError::UnequalLengths {
                        stage,
                        expected: expected.min(n_in.saturating_sub(inc.start_sample)),
                        found: f.len(),
                    });
                }
                if let Some(sample) = f.iter().position(|v| !v.is_finite()) {
                    return Err(SynthesisError::NonFinite {
                        stage,
                        sample: inc.start_sample + sample,
                    });
                }
            }
        }
        let n_out = self.decimator.output_len(n_in - self.settle_samples);
        let factor = self.decimator.factor();
        let margin = self.decimator.margin_input_samples();
        let settle = self.settle_samples;
        let fade_len = settle / 2;
        let ring = INCREMENT_RING_SETTLE_TIMES * settle;
        let chain_dc_gain = self.housing.dc_gain()
            * self
                .decimator
                .stages()
                .iter()
                .map(|s| s.taps().iter().sum::<f64>())
                .product::<f64>();
        let mut axes = vec![vec![0.0; n_out]; self.axes.len()];
        let mut work = Vec::new();
        let mut buffer = Vec::new();
        let mut scratch = Vec::new();
        let mut decimated = Vec::new();
        for stage in 0..n_stages {
            let mut sum = 0.0;
            for inc in increments {
                let f = &inc.stage_forces_n[stage];
                if f.is_empty() {
                    continue;
                }
                sum += f.iter().sum::<f64>();
                // Filter from rest: a leading zero makes the DC-steady
                // initial state of `filter_in_place` the zero state.
                work.clear();
                work.push(0.0);
                work.extend(f.iter().enumerate().map(|(j, v)| {
                    let i = inc.start_sample + j;
                    if i < fade_len {
                        v * (0.5 - 0.5 * (PI * i as f64 / fade_len as f64).cos())
                    } else {
                        *v
                    }
                }));
                work.resize(1 + f.len() + ring, 0.0);
                self.housing.filter_in_place(&mut work);
                // Fine indices lo..hi hold work[1..]; output k reads fine
                // samples settle + k factor ..= settle + k factor + 2 margin.
                let lo = inc.start_sample;
                let hi = (lo + f.len() + ring).min(n_in);
                if hi <= settle || lo >= n_in {
                    continue;
                }
                let k0 = (lo.saturating_sub(settle + 2 * margin)).div_ceil(factor);
                let k1 = ((hi - 1 - settle) / factor).min(n_out.saturating_sub(1));
                if k0 > k1 || k0 >= n_out {
                    continue;
                }
                let b0 = settle + k0 * factor;
                let len = (k1 - k0) * factor + 2 * margin + 1;
                buffer.clear();
                buffer.resize(len, 0.0);
                for (j, v) in work[1..].iter().enumerate() {
                    let i = lo + j;
                    if i >= b0 && i < b0 + len {
                        buffer[i - b0] = *v;
                    }
                }
                self.decimator
                    .process(&buffer, &mut scratch, &mut decimated);
                for (axis, out) in axes.iter_mut().enumerate() {
                    let p = self.projection[axis][stage];
                    out[k0..=k1]
                        .iter_mut()
                        .zip(&decimated)
                        .for_each(|(o, d)| *o += p * d);
                }
            }
            let mean_response = sum / n_in as f64 * chain_dc_gain;
            if mean_response != 0.0 {
                for (axis, out) in axes.iter_mut().enumerate() {
                    let p = self.projection[axis][stage];
                    out.iter_mut().for_each(|o| *o -= p * mean_response);
                }
            }
        }
        Ok(axes)
    }
}

/// Raised-cosine fade-in over the whole slice: the housing mode then starts
/// smoothly instead of ringing from a step in the force or its slope.
fn fade_in(x: &mut [f64]) {
    let n = x.len() as f64;
    for (i, v) in x.iter_mut().enumerate() {
        *v *= 0.5 - 0.5 * (PI * i as f64 / n).cos();
    }
}

/// One-shot convenience: [`Synthesiser::new`] at the series' rate, then
/// [`Synthesiser::run`]. Build a [`Synthesiser`] once to run many series.
///
/// # Errors
/// As [`Synthesiser::new`] and [`Synthesiser::run`].
pub fn synthesise(
    forces: &MeshForceSeries,
    sensor: &SensorPath,
    options: &SynthesisOptions,
    provenance: &Provenance,
) -> Result<Recording, SynthesisError> {
    Synthesiser::new(sensor, options, forces.sample_rate_hz)?.run(forces, provenance)
}

/// The analog housing transmissibility `T(j 2 pi f)` as (re, im)
/// (dimensionless), the reference the discretised mode approximates.
///
/// ```
/// use gearfault::model::synthesis::housing_transmissibility;
/// // At resonance |T| = sqrt(1 + 4 zeta^2) / (2 zeta): 10.05 for zeta = 0.05.
/// let (re, im) = housing_transmissibility(150.0, 150.0, 0.05);
/// assert!((re.hypot(im) - 1.01f64.sqrt() / 0.1).abs() < 1e-12);
/// ```
pub fn housing_transmissibility(freq_hz: f64, resonance_hz: f64, damping_ratio: f64) -> (f64, f64) {
    let r = freq_hz / resonance_hz;
    // T = (1 + j 2 zeta r) / (1 - r^2 + j 2 zeta r)
    let (nr, ni) = (1.0, 2.0 * damping_ratio * r);
    let (dr, di) = (1.0 - r * r, 2.0 * damping_ratio * r);
    let d = dr * dr + di * di;
    ((nr * dr + ni * di) / d, (ni * dr - nr * di) / d)
}
