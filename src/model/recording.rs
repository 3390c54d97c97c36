//! Synthetic bench recordings in one call: the model simulated at a fine
//! internal rate ([`mesh_forces_on_grid`]) and synthesised to the
//! acquisition rate ([`Synthesiser`]), with metadata describing the run.
//!
//! The force series is simulated exactly as long as the synthesiser needs
//! ([`Synthesiser::input_len_for`]): its lead-in (housing settling plus the
//! anti-alias half length, ~0.26 s on the bench) and lead-out are simulated
//! too, so the recording has exactly `round(duration * rate)` samples. The
//! lead-in also hides the model's own start-up from static equilibrium: its
//! free vibration decays with the modal damping (time constant ~10 ms on the
//! bench, 1/(zeta w) with zeta ~0.05 at 335 Hz), so it is below 1e-11 of its
//! start by the first output sample.

use super::dynamics::{dead_zone, GearModel, PulseTrain, StiffnessShape};
use super::integrator::IntegratorStats;
use super::simulate::{observe_on_grid, observe_on_grid_periodic, UniformGrid, SYNTHESIS_RTOL};
use super::stream::BiquadLag;
use super::synthesis::{MeshForceSeries, NoiseSpec, Provenance, SynthesisOptions, Synthesiser};
use super::tiled::TiledOrbit;
use super::ModelError;
use crate::gearbox::{Gearbox, SensorPath};
use crate::recording::Recording;

/// Default internal (force) rate over the output rate, dimensionless: 8,
/// i.e. 4096 Hz for a 512 Hz recording. The force series is point-sampled
/// from the integrator's dense output, so what lies above its Nyquist folds
/// back. The model's natural frequencies (335 and 771 Hz on the bench) lie
/// in the anti-alias stopbands (from 768 Hz in the first decimation stage,
/// 1024 - 256 Hz, and from 256 Hz in the last) and lose 90 dB. The fault
/// pulse's force steps are band-limited by
/// [`BenchRecordingOptions::edge_averaging`]; without it they alias and 8x
/// misplaces the faulty sidebands by 13-15 %.
/// Measured at the bench point, noise off, on y, against 64x (32768 Hz),
/// rtol 1e-10 (`tests/suite/fixtures_recording.rs`,
/// `bench_point_rate_and_tolerance_effect`), relative errors of the mesh
/// lines and first sidebands: 8x: healthy < 1e-4, fault 0.4 < 7e-4;
/// 16x: < 3e-5 and < 3e-4; 4x: 3e-4 healthy but 3 % on the faulty sidebands.
pub const DEFAULT_INTERNAL_RATE_FACTOR: usize = 8;

/// Default recorded duration, s: the seed bench's 50 s records.
pub const DEFAULT_DURATION_S: f64 = 50.0;

/// Options of a synthetic recording, with documented defaults ([`Default`]).
#[derive(Debug, Clone, PartialEq)]
pub struct BenchRecordingOptions {
    /// Recorded duration, s. Default [`DEFAULT_DURATION_S`].
    pub duration_s: f64,
    /// Model time simulated before the force series starts, s (>= 0).
    /// Default 0: the synthesiser's lead-in already covers the start-up.
    pub transient_s: f64,
    /// Force rate over the output rate (integer >= 1). Default
    /// [`DEFAULT_INTERNAL_RATE_FACTOR`].
    pub internal_rate_factor: usize,
    /// Relative integration tolerance, also the absolute one in units of b1
    /// (dimensionless). Default [`SYNTHESIS_RTOL`].
    pub rtol: f64,
    /// Band-limit the fault pulse's force steps (default true): the force
    /// sample nearest each pulse edge gets the average of the step over its
    /// sampling interval instead of the point value, see [`RecordingPlan::run`].
    pub edge_averaging: bool,
    /// Evaluate the steady state from stored pieces when the response
    /// repeats (default true): the healthy orbit over one healthy forcing
    /// period and, with a fault, one window per pulse ([`TiledOrbit`]),
    /// streamed into the synthesis ([`Synthesiser::run_streaming`]); when
    /// that does not hold, one stored forcing period
    /// ([`observe_on_grid_periodic`]). A response that does not repeat
    /// within [`super::simulate::PERIODICITY_TOLERANCE`] (chaos,
    /// quasi-periodic orbits, long transients) is integrated in full by the
    /// latter. The result is within the integrator's error of the full
    /// integration (false), not bit-identical to it: the committed fixtures
    /// (fixtures/sim/generate.sh, `--no-periodic-shortcut`) are made by the
    /// full integration. At the bench point it cuts the integrator's steps
    /// 88x healthy, 38x faulty (50 s at 35 r/min; docs/model.md, "Speed").
    pub periodic_shortcut: bool,
    /// Output rate, noise, seed, projection and anti-alias options
    /// (defaults: the sensor path's rate and noise, seed 0).
    pub synthesis: SynthesisOptions,
}

impl Default for BenchRecordingOptions {
    fn default() -> Self {
        Self {
            duration_s: DEFAULT_DURATION_S,
            transient_s: 0.0,
            internal_rate_factor: DEFAULT_INTERNAL_RATE_FACTOR,
            rtol: SYNTHESIS_RTOL,
            edge_averaging: true,
            periodic_shortcut: true,
            synthesis: SynthesisOptions::default(),
        }
    }
}

/// A synthetic recording and the integrator's work for it.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticRecording {
    /// The recording, `round(duration * rate)` samples per axis.
    pub recording: Recording,
    /// Integrator work counters of the run.
    pub stats: IntegratorStats,
}

/// A recording plan set up once (filters designed, grid fixed) for a
/// sensor path and options, run on any number of models: the healthy and
/// faulty simulations of one operating point share it.
#[derive(Debug, Clone)]
pub struct RecordingPlan {
    synthesiser: Synthesiser,
    grid: UniformGrid,
    force_rate_hz: f64,
    options: BenchRecordingOptions,
    sensor: SensorPath,
}

fn parameter(name: &'static str, value: f64, expected: &'static str) -> ModelError {
    ModelError::Parameter {
        name,
        value,
        expected,
    }
}

impl RecordingPlan {
    /// Plans recordings through `sensor` with `options`.
    ///
    /// # Errors
    /// [`ModelError::Parameter`] for a non-positive duration, a negative
    /// transient, a zero rate factor or tolerance, or fewer than one output
    /// sample; [`crate::Error::Synthesis`] for invalid synthesis options.
    pub fn new(sensor: &SensorPath, options: &BenchRecordingOptions) -> Result<Self, crate::Error> {
        let o = options;
        if !(o.duration_s.is_finite() && o.duration_s > 0.0) {
            return Err(parameter("duration_s", o.duration_s, "> 0").into());
        }
        if !(o.transient_s.is_finite() && o.transient_s >= 0.0) {
            return Err(parameter("transient_s", o.transient_s, ">= 0").into());
        }
        if o.internal_rate_factor == 0 {
            return Err(parameter("internal_rate_factor", 0.0, "an integer >= 1").into());
        }
        if !(o.rtol.is_finite() && o.rtol > 0.0) {
            return Err(parameter("rtol", o.rtol, "> 0").into());
        }
        let output_rate_hz = o.synthesis.output_rate_hz.unwrap_or(sensor.sample_rate_hz);
        let force_rate_hz = output_rate_hz * o.internal_rate_factor as f64;
        let synthesiser = Synthesiser::new(sensor, &o.synthesis, force_rate_hz)?;
        let n_out = (o.duration_s * output_rate_hz).round();
        if !(1.0..=1e9).contains(&n_out) {
            return Err(
                parameter("samples (duration_s * rate)", n_out, "between 1 and 1e9").into(),
            );
        }
        let grid = UniformGrid {
            start_s: o.transient_s,
            step_s: 1.0 / force_rate_hz,
            len: synthesiser.input_len_for(n_out as usize),
        };
        Ok(Self {
            synthesiser,
            grid,
            force_rate_hz,
            options: o.clone(),
            sensor: sensor.clone(),
        })
    }

    /// The synthesiser (filters, lead-in).
    pub fn synthesiser(&self) -> &Synthesiser {
        &self.synthesiser
    }

    /// The grid the mesh forces are sampled on (model time, s).
    pub fn force_grid(&self) -> UniformGrid {
        self.grid
    }

    /// Simulates `model` and synthesises the recording; `description` goes
    /// into [`Recording::source`] after "simulated: ".
    ///
    /// # Errors
    /// [`crate::Error::Model`] for a failed integration (time and state
    /// named), [`crate::Error::Synthesis`] when the model's stage count
    /// differs from the sensor path's gains.
    pub fn run(
        &self,
        model: &GearModel,
        description: &str,
    ) -> Result<SyntheticRecording, crate::Error> {
        if self.options.periodic_shortcut {
            if let Some(r) = self.run_tiled(model, description)? {
                return Ok(r);
            }
        }
        let mut f12 = vec![0.0; self.grid.len];
        let mut f34 = vec![0.0; self.grid.len];
        let tol = model.tolerances(self.options.rtol, self.options.rtol);
        let mut edges = if self.options.edge_averaging {
            pulse_edges(model, &self.grid)
        } else {
            Vec::new()
        };
        let fault_stage = model.fault_stage().unwrap_or(1);
        let backlash_m = model.params().stages[fault_stage].half_backlash_m;
        let mut next = 0;
        // With the shortcut every later sample is evaluated on the stored
        // orbit and half the work left is the two sin_cos of the forces:
        // advance the mesh angles by rotation instead, re-evaluated every
        // ANGLE_RESYNC_SAMPLES samples (and after any gap) so the rotation's
        // round-off (~1e-16 per sample) stays below 1e-12. The full path
        // keeps one sin_cos per stage and sample (the committed fixtures).
        let shortcut = self.options.periodic_shortcut;
        let rotation = model.mesh_angle_sin_cos(self.grid.step_s);
        let mut angles: Option<(usize, [(f64, f64); 2])> = None;
        let observe = |i: usize, t: f64, y: &[f64; 4]| {
            let [a, b] = if shortcut {
                let a = match angles {
                    Some((j, a)) if j + 1 == i && !i.is_multiple_of(ANGLE_RESYNC_SAMPLES) => {
                        rotate_angles(&a, &rotation)
                    }
                    _ => model.mesh_angle_sin_cos(t),
                };
                angles = Some((i, a));
                model.mesh_forces_from_angles_n(t, &a, y)
            } else {
                model.mesh_forces_n(t, y)
            };
            f12[i] = a;
            f34[i] = b;
            if let Some(edge) = edges.get_mut(next) {
                if edge.sample == i {
                    edge.deflection_m = dead_zone(y[2 * fault_stage], backlash_m);
                    next += 1;
                }
            }
        };
        let stats = if self.options.periodic_shortcut {
            observe_on_grid_periodic(model, &self.grid, tol, u64::MAX, observe)?.0
        } else {
            observe_on_grid(model, &self.grid, tol, u64::MAX, observe)?
        };
        if let Some(fault) = model.fault() {
            let drop_n_per_m =
                fault.degree * model.params().stages[fault_stage].mean_stiffness_n_per_m;
            let series = if fault_stage == 0 { &mut f12 } else { &mut f34 };
            for e in &edges {
                // The force k(t) f(x) + c x' steps by -+ alpha k f(x) at the
                // edge (x is continuous). The point sample holds the value
                // after the edge when t_i >= t_edge; the average over
                // [t_i - dt/2, t_i + dt/2) holds it for the fraction of the
                // interval after the edge.
                let sign = if e.turns_on { -1.0 } else { 1.0 };
                series[e.sample] += edge_average_correction_n(
                    sign * drop_n_per_m * e.deflection_m,
                    e.time_s,
                    self.grid.time_s(e.sample),
                    self.grid.step_s,
                );
            }
        }
        let forces = MeshForceSeries {
            sample_rate_hz: self.force_rate_hz,
            start_time_s: self.grid.start_s,
            stage_forces_n: vec![f12, f34],
        };
        let provenance = Provenance {
            description: description.to_string(),
            metadata: self.run_metadata(model),
        };
        let recording = self.synthesiser.run(&forces, &provenance)?;
        Ok(SyntheticRecording { recording, stats })
    }

    /// The shortcut's fast path: the steady state stored as pieces
    /// ([`TiledOrbit`]: the healthy orbit and one window per fault pulse)
    /// and every force sample evaluated on them block by block straight
    /// into the synthesis ([`Synthesiser::run_streaming`]), with no force
    /// series stored. The samples' forces are those of the full path's
    /// shortcut (the same angle rotation, pulse and edge averaging);
    /// `None` when the response is not periodic that way (the caller then
    /// takes the forcing period's shortcut, or the full integration).
    fn run_tiled(
        &self,
        model: &GearModel,
        description: &str,
    ) -> Result<Option<SyntheticRecording>, crate::Error> {
        let tol = model.tolerances(self.options.rtol, self.options.rtol);
        let Some(orbit) = TiledOrbit::build(model, tol, self.grid.end_s())? else {
            return Ok(None);
        };
        let edges = if self.options.edge_averaging {
            pulse_edges(model, &self.grid)
        } else {
            Vec::new()
        };
        let fault_stage = model.fault_stage().unwrap_or(1);
        let backlash_m = model.params().stages[fault_stage].half_backlash_m;
        let drop_n_per_m = model.fault().map_or(0.0, |f| {
            f.degree * model.params().stages[fault_stage].mean_stiffness_n_per_m
        });
        let mut sampler = ForceSampler {
            model,
            grid: self.grid,
            rotation: model.mesh_angle_sin_cos(self.grid.step_s),
            walker: orbit.walker(),
            edges,
            next_edge: 0,
            fault_stage,
            backlash_m,
            drop_n_per_m,
            pulse: model.fault_pulse(),
            pulse_on: false,
            pulse_next: f64::NEG_INFINITY,
        };
        let fill = |first: usize, f12: &mut [f64], f34: &mut [f64], lag: &mut BiquadLag<'_>| {
            sampler.fill(first, f12, f34, lag);
        };
        let provenance = Provenance {
            description: description.to_string(),
            metadata: self.run_metadata(model),
        };
        let recording = self.synthesiser.run_streaming(
            self.grid.len,
            self.grid.start_s,
            &mean_mesh_forces_n(model),
            fill,
            &provenance,
        )?;
        Ok(Some(SyntheticRecording {
            recording,
            stats: orbit.stats,
        }))
    }

    /// Key/value pairs describing the model and the run (all numbers in
    /// Rust's shortest round-trip form, so they read back exactly).
    fn run_metadata(&self, model: &GearModel) -> Vec<(String, String)> {
        let p = model.params();
        let join = |v: &mut dyn Iterator<Item = f64>| {
            v.map(|x| x.to_string()).collect::<Vec<_>>().join(" ")
        };
        let (fault_gear, fault_degree) = match model.fault() {
            Some(f) if f.degree > 0.0 => (f.gear.to_string(), f.degree),
            _ => ("none".to_string(), 0.0),
        };
        let shape = match model.stiffness_shape() {
            StiffnessShape::FirstHarmonic => "first harmonic".to_string(),
            StiffnessShape::RectangularWave { harmonics } => {
                format!("rectangular wave, {harmonics} harmonics")
            }
        };
        let noise = match self.options.synthesis.noise {
            NoiseSpec::SensorDefault => format!(
                "sensor default {} m/s^2 rms",
                self.sensor.noise_rms_m_per_s2
            ),
            NoiseSpec::Rms(r) => format!("{r} m/s^2 rms"),
            NoiseSpec::SnrDb(s) => format!("snr {s} dB"),
            NoiseSpec::Off => "off".to_string(),
        };
        let stage = |f: fn(&super::StageParams) -> f64| join(&mut p.stages.iter().map(f));
        let kv = |k: &str, v: String| (k.to_string(), v);
        let mut out = vec![
            kv(
                "generator",
                format!("gearfault {}", env!("CARGO_PKG_VERSION")),
            ),
            kv("input_speed_rpm", model.input_speed_rpm().to_string()),
            kv("omega1", model.omega1().to_string()),
            kv("input_torque_n_m", p.input_torque_n_m.to_string()),
            kv("output_torque_n_m", p.output_torque_n_m().to_string()),
            kv("fault_gear", fault_gear),
            kv("fault_degree", fault_degree.to_string()),
            kv("noise", noise),
            kv("duration_s", self.options.duration_s.to_string()),
            kv("transient_s", self.options.transient_s.to_string()),
            kv("rtol", self.options.rtol.to_string()),
            kv("edge_averaging", self.options.edge_averaging.to_string()),
            kv("stiffness_shape", shape),
            kv("teeth", p.teeth.map(|z| z.to_string()).join(" ")),
            kv("inertia_kg_m2", join(&mut p.inertia_kg_m2.into_iter())),
            kv(
                "mesh_stiffness_n_per_m",
                stage(|s| s.mean_stiffness_n_per_m),
            ),
            kv("stiffness_variation", stage(|s| s.stiffness_variation)),
            kv("stiffness_phase_rad", stage(|s| s.stiffness_phase_rad)),
            kv("damping_n_s_per_m", stage(|s| s.damping_n_s_per_m)),
            kv("half_backlash_m", stage(|s| s.half_backlash_m)),
            kv(
                "mesh_error_amplitude_m",
                stage(|s| s.mesh_error_amplitude_m),
            ),
            kv(
                "stage_gains_m_per_s2_per_n",
                join(&mut self.sensor.stage_gains_m_per_s2_per_n.iter().copied()),
            ),
            kv("axial_coupling", self.sensor.axial_coupling.to_string()),
        ];
        // Only when on, so the full integration's files (the committed
        // fixtures) keep their header.
        if self.options.periodic_shortcut {
            out.push(kv("periodic_shortcut", "true".to_string()));
        }
        out
    }
}

/// Samples between exact re-evaluations of the mesh angles in
/// [`RecordingPlan::run`]'s shortcut path (dimensionless): 4096 rotations
/// accumulate ~4096 x 1.1e-16 = 5e-13 of round-off in sin and cos: a
/// relative stiffness error of eps 5e-13, ~1e-11 N of the bench's ~70 N
/// static mesh force, far below the integrator's 2.4e-3 N at
/// [`SYNTHESIS_RTOL`].
const ANGLE_RESYNC_SAMPLES: usize = 4096;

/// `(sin, cos)` of both mesh angles advanced by the angles whose `(sin,
/// cos)` is `rotation` (angle addition).
#[inline]
fn rotate_angles(angles: &[(f64, f64); 2], rotation: &[(f64, f64); 2]) -> [(f64, f64); 2] {
    [0, 1].map(|s| {
        let ((sn, cs), (sr, cr)) = (angles[s], rotation[s]);
        (sn * cr + cs * sr, cs * cr - sn * sr)
    })
}

/// The mesh forces of [`RecordingPlan::run_tiled`], block by block: the
/// state from the stored steady state, the mesh angles by rotation (exact
/// at every [`ANGLE_RESYNC_SAMPLES`]-th sample, as the forcing period's
/// shortcut does), the pulse tracked from edge to edge, and the pulse edges'
/// averaging correction added at their samples.
struct ForceSampler<'a> {
    model: &'a GearModel,
    grid: UniformGrid,
    rotation: [(f64, f64); 2],
    walker: crate::model::tiled::Walker<'a>,
    edges: Vec<PulseEdge>,
    next_edge: usize,
    fault_stage: usize,
    backlash_m: f64,
    drop_n_per_m: f64,
    pulse: Option<PulseTrain>,
    pulse_on: bool,
    pulse_next: f64,
}

impl ForceSampler<'_> {
    /// The forces of samples `first..first + len` into `f12` and `f34`,
    /// through [`Self::fill_avx2`] on a CPU with AVX2.
    /// One step of `lag` (the housing filter of the previous block) per
    /// sample rides in the serial pass.
    fn fill(&mut self, first: usize, f12: &mut [f64], f34: &mut [f64], lag: &mut BiquadLag<'_>) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2 (checked just above).
                unsafe { self.fill_avx2(first, f12, f34, lag) };
                return;
            }
        }
        self.fill_impl(first, f12, f34, lag);
    }

    /// [`Self::fill_impl`] compiled for AVX2: the dense-output polynomials
    /// and the forces in four-wide vectors instead of SSE2's two (the same
    /// operations in the same order, no FMA contraction: the bits equal
    /// the portable build's, so the recordings are unchanged).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn fill_avx2(
        &mut self,
        first: usize,
        f12: &mut [f64],
        f34: &mut [f64],
        lag: &mut BiquadLag<'_>,
    ) {
        self.fill_impl(first, f12, f34, lag);
    }

    #[inline(always)]
    fn fill_impl(
        &mut self,
        first: usize,
        f12: &mut [f64],
        f34: &mut [f64],
        lag: &mut BiquadLag<'_>,
    ) {
        // In chunks of SUB samples, two passes: the states, angles and pulse
        // flags (the serial part: the walker and the rotation), then the
        // forces (independent per sample). Locals, not fields behind `&mut
        // self`, in the loops: they stay in registers.
        const SUB: usize = 256;
        let model = self.model;
        let grid = self.grid;
        let rotation = self.rotation;
        let mut walker = self.walker.clone();
        // The lag as a local too (its state in registers, not stored and
        // reloaded through the reference at every step).
        let mut lag_local = std::mem::replace(lag, BiquadLag::idle());
        let (mut pulse_on, mut pulse_next) = (self.pulse_on, self.pulse_next);
        let mut ys = [[0.0; 4]; SUB];
        let mut angles = [[(0.0, 0.0); 2]; SUB];
        let mut on = [false; SUB];
        let mut a = model.mesh_angle_sin_cos(grid.time_s(first));
        let len = f12.len().min(f34.len());
        let mut c0 = 0;
        while c0 < len {
            let n = SUB.min(len - c0);
            for j in 0..n {
                let i = first + c0 + j;
                let t = grid.time_s(i);
                if i > first {
                    if i.is_multiple_of(ANGLE_RESYNC_SAMPLES) {
                        a = model.mesh_angle_sin_cos(t);
                    } else {
                        a = rotate_angles(&a, &rotation);
                    }
                }
                angles[j] = a;
                lag_local.step();
                walker.state_at(t, &mut ys[j]);
                if let Some(p) = &self.pulse {
                    // `is_on` and `next_edge` share one formula: this is
                    // `is_on(t)` exactly.
                    if t >= pulse_next {
                        pulse_on = p.is_on(t);
                        pulse_next = p.next_edge(t);
                    }
                }
                on[j] = pulse_on;
            }
            model.mesh_forces_block_n(
                &angles[..n],
                &on[..n],
                &ys[..n],
                &mut f12[c0..c0 + n],
                &mut f34[c0..c0 + n],
            );
            while let Some(e) = self.edges.get_mut(self.next_edge) {
                if e.sample >= first + c0 + n {
                    break;
                }
                let j = e.sample - first - c0;
                e.deflection_m = dead_zone(ys[j][2 * self.fault_stage], self.backlash_m);
                let sign = if e.turns_on { -1.0 } else { 1.0 };
                let c = edge_average_correction_n(
                    sign * self.drop_n_per_m * e.deflection_m,
                    e.time_s,
                    grid.time_s(e.sample),
                    grid.step_s,
                );
                if self.fault_stage == 0 {
                    f12[c0 + j] += c;
                } else {
                    f34[c0 + j] += c;
                }
                self.next_edge += 1;
            }
            c0 += n;
        }
        self.walker = walker;
        *lag = lag_local;
        (self.pulse_on, self.pulse_next) = (pulse_on, pulse_next);
    }
}

/// The mean mesh forces [F12, F34] of a periodic steady state, N: over a
/// period the shafts' accelerations average to zero, so the mesh forces
/// average to the load's, `Tin / r1` and `Tout / r4 = (r2 / r3) Tin / r1`
/// (the static equilibrium's forces, MODEL.md section 2.6).
fn mean_mesh_forces_n(model: &GearModel) -> [f64; 2] {
    let p = model.params();
    let [r1, r2, r3, _] = p.pitch_radius_m;
    let f12 = p.input_torque_n_m / r1;
    [f12, r2 / r3 * f12]
}

/// A fault-pulse edge and the force sample nearest to it.
#[derive(Debug, Clone, Copy)]
struct PulseEdge {
    sample: usize,
    time_s: f64,
    /// The pulse switches on (the stiffness drops) at this edge.
    turns_on: bool,
    /// Dead-zone deflection f(x, b) of the faulty stage at the sample, m.
    deflection_m: f64,
}

/// The pulse edges within half a sample of the grid, in time order.
/// Correction (N) that turns the point sample at `sample_s` of a force
/// stepping by `step_n` at `edge_s` into the force's average over
/// `[sample_s - step_s / 2, sample_s + step_s / 2)`: the point sample holds
/// the value after the edge when `sample_s >= edge_s` (the model's pulse is
/// right-continuous); the average holds it for the fraction of the interval
/// after the edge. Band-limits the fault pulse's steps so that they do not
/// alias at the force rate ([`BenchRecordingOptions::edge_averaging`]).
pub fn edge_average_correction_n(step_n: f64, edge_s: f64, sample_s: f64, step_s: f64) -> f64 {
    let after_fraction = ((sample_s + step_s / 2.0 - edge_s) / step_s).clamp(0.0, 1.0);
    let point_after = if sample_s >= edge_s { 1.0 } else { 0.0 };
    step_n * (after_fraction - point_after)
}

/// Fraction of the sample interval `[sample_s - step_s / 2, sample_s +
/// step_s / 2)` during which `pulse` is on (dimensionless, 0 to 1).
pub fn pulse_on_fraction(pulse: &PulseTrain, sample_s: f64, step_s: f64) -> f64 {
    let end = sample_s + step_s / 2.0;
    let mut t = sample_s - step_s / 2.0;
    let mut on = pulse.is_on(t);
    let mut on_s = 0.0;
    while t < end {
        let next = pulse.next_edge(t).min(end);
        if on {
            on_s += next - t;
        }
        t = next;
        on = !on;
    }
    (on_s / step_s).clamp(0.0, 1.0)
}

/// Correction (N) of a mesh force evaluated at a time where the pulse was
/// `counted_on` (what [`GearModel::mesh_forces_n`] used), turning it into
/// the average over the sample interval with the pulse on for
/// `on_fraction` of it: the pulse lowers the force by `drop_n_per_m`
/// times the mesh deflection `deflection_m` (x is continuous at an edge).
/// Deciding `counted_on` at the evaluation time itself keeps a sample that
/// falls on an edge right whichever side round-off puts it.
pub fn pulse_average_correction_n(
    drop_n_per_m: f64,
    deflection_m: f64,
    counted_on: bool,
    on_fraction: f64,
) -> f64 {
    drop_n_per_m * deflection_m * (f64::from(u8::from(counted_on)) - on_fraction)
}

fn pulse_edges(model: &GearModel, grid: &UniformGrid) -> Vec<PulseEdge> {
    let Some(pulse) = model.fault_pulse() else {
        return Vec::new();
    };
    let half = grid.step_s / 2.0;
    let mut edges = Vec::new();
    let mut t = pulse.next_edge(grid.start_s - half);
    while t < grid.end_s() + half {
        let sample = ((t - grid.start_s) / grid.step_s).round();
        if sample >= 0.0 && (sample as usize) < grid.len {
            edges.push(PulseEdge {
                sample: sample as usize,
                time_s: t,
                turns_on: pulse.is_on(t),
                deflection_m: 0.0,
            });
        }
        t = pulse.next_edge(t);
    }
    edges
}

/// Simulates `model` and synthesises a recording through `gearbox`'s
/// sensor path in one call (plans with [`RecordingPlan::new`]; build the
/// plan once to run many models).
///
/// # Errors
/// [`crate::Error::Model`] when the gearbox has no sensor section or the
/// run fails; as [`RecordingPlan::new`] and [`RecordingPlan::run`].
pub fn synthesise_recording(
    model: &GearModel,
    gearbox: &Gearbox,
    options: &BenchRecordingOptions,
    description: &str,
) -> Result<SyntheticRecording, crate::Error> {
    let sensor = gearbox.sensor.as_ref().ok_or_else(|| ModelError::Gearbox {
        message: format!(
            "{}: no \"sensor\" section, needed to synthesise a recording",
            gearbox.name
        ),
    })?;
    RecordingPlan::new(sensor, options)?.run(model, description)
}
