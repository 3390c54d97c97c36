//! Trajectories of the gear model on a uniform output grid, and the fast
//! path that samples only the mesh forces (for synthesis).

use super::dynamics::{ContactState, GearModel};
use super::integrator::{
    DenseSegment, Dopri5, IntegratorError, IntegratorStats, StepperOptions, Tolerances,
};
use super::ModelError;

/// A length of simulated time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Span {
    /// Seconds.
    Seconds(f64),
    /// Stage-1 mesh periods T1 (dimensionless count), as MODEL.md counts
    /// transients and records.
    MeshPeriods(f64),
}

impl Span {
    /// The span in seconds for `model`.
    pub fn seconds(self, model: &GearModel) -> f64 {
        match self {
            Self::Seconds(s) => s,
            Self::MeshPeriods(n) => n * model.mesh_period_s(0),
        }
    }
}

/// Default output rate when none is given: samples per stage-1 mesh period
/// (dimensionless), enough to draw the mesh-frequency response smoothly.
pub const DEFAULT_SAMPLES_PER_MESH_PERIOD: f64 = 64.0;

/// Default relative tolerance of model runs (dimensionless). Measured
/// against SciPy DOP853 at 1e-12 over 400 T1 at Omega1 = 0.31 from
/// equilibrium: largest state error ~1e-5 b1 (8.3e-6 healthy, 7.9e-6
/// faulty; the dead-zone kinks make it erratic at the 2x level), ~155 steps
/// per T1 (tests/suite/model_scipy.rs). Each decade of tolerance
/// costs ~1.6x the steps and buys ~7x accuracy.
pub const DEFAULT_RTOL: f64 = 1e-8;

/// Relative (and absolute, in b1) tolerance recommended for
/// [`mesh_forces_on_grid`] when synthesising recordings. Measured at the
/// bench point (35 r/min, 50 s, forces at 4096 Hz) against rtol 1e-11:
/// largest force error 2.4e-3 N healthy, 2.8e-3 N faulty (dynamic F34 rms
/// 0.14 N healthy, 1.5 N faulty; the sensor noise of the bench file is
/// ~0.025 N force-equivalent: 0.005 m/s^2 over the 0.2 (m/s^2)/N gain), with ~150k steps. Below ~1e-5 the step is
/// limited by stability (highest mode 1.004 w_h), not accuracy: ~114k
/// steps for 50 s whatever the tolerance (tests/suite/model_paper.rs,
/// `bench_point_force_accuracy`).
pub const SYNTHESIS_RTOL: f64 = 1e-6;

/// Default absolute tolerance in units of b1 (displacements) and b1 w_h
/// (velocities), dimensionless.
pub const DEFAULT_ATOL_B1: f64 = 1e-8;

/// Options of [`simulate`]. Every run starts from the static equilibrium
/// at t = 0; output starts after the transient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimulationOptions {
    /// Recorded duration (default 1 s).
    pub duration: Span,
    /// Transient integrated but not recorded (default 0).
    pub transient: Span,
    /// Output rate, Hz; `None`: [`DEFAULT_SAMPLES_PER_MESH_PERIOD`] per T1.
    pub output_rate_hz: Option<f64>,
    /// Relative tolerance (default [`DEFAULT_RTOL`]).
    pub rtol: f64,
    /// Absolute tolerance in units of b1 (default [`DEFAULT_ATOL_B1`]).
    pub atol_b1: f64,
    /// Largest number of integrator steps (default 50 million).
    pub max_steps: u64,
}

impl Default for SimulationOptions {
    fn default() -> Self {
        Self {
            duration: Span::Seconds(1.0),
            transient: Span::Seconds(0.0),
            output_rate_hz: None,
            rtol: DEFAULT_RTOL,
            atol_b1: DEFAULT_ATOL_B1,
            max_steps: 50_000_000,
        }
    }
}

/// Sample times `start_s + i step_s` for `i` in `0..len`, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UniformGrid {
    /// First sample time, s (>= 0: runs start at t = 0).
    pub start_s: f64,
    /// Sample spacing, s.
    pub step_s: f64,
    /// Number of samples.
    pub len: usize,
}

impl UniformGrid {
    /// Time of sample `i`, s.
    #[inline]
    pub fn time_s(&self, i: usize) -> f64 {
        self.start_s + i as f64 * self.step_s
    }

    /// Last sample time, s (the start when empty).
    pub fn end_s(&self) -> f64 {
        self.time_s(self.len.saturating_sub(1))
    }
}

/// A simulated trajectory on a uniform grid (absolute model time: t = 0 is
/// the static-equilibrium start, so the forcing phases can be recomputed).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Sample times, s.
    pub time_s: Vec<f64>,
    /// States [x1 (m), dx1/dt (m/s), x2 (m), dx2/dt (m/s)].
    pub states: Vec<[f64; 4]>,
    /// Dynamic mesh forces [F12, F34], N.
    pub forces_n: Vec<[f64; 2]>,
    /// Contact states of both meshes.
    pub contact: Vec<[ContactState; 2]>,
    /// Integrator work counters of the whole run.
    pub stats: IntegratorStats,
}

impl Trajectory {
    /// Root-mean-square of state component `i` over the samples, in the
    /// component's unit.
    pub fn rms(&self, i: usize) -> f64 {
        let n = self.states.len().max(1) as f64;
        (self.states.iter().map(|y| y[i] * y[i]).sum::<f64>() / n).sqrt()
    }

    /// Mean of state component `i` over the samples.
    pub fn mean(&self, i: usize) -> f64 {
        self.states.iter().map(|y| y[i]).sum::<f64>() / self.states.len().max(1) as f64
    }

    /// Root-mean-square of state component `i` about its mean (the
    /// standard deviation), in the component's unit. This is the rms that
    /// MODEL.md section 7 tabulates (x1/b1 = 0.731 at Omega1 = 0.31).
    pub fn rms_about_mean(&self, i: usize) -> f64 {
        let mean = self.mean(i);
        let n = self.states.len().max(1) as f64;
        (self
            .states
            .iter()
            .map(|y| (y[i] - mean).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    }
}

fn grid_of(model: &GearModel, options: &SimulationOptions) -> Result<UniformGrid, ModelError> {
    let duration_s = options.duration.seconds(model);
    let transient_s = options.transient.seconds(model);
    let rate_hz = options
        .output_rate_hz
        .unwrap_or(DEFAULT_SAMPLES_PER_MESH_PERIOD / model.mesh_period_s(0));
    let check = |name, value: f64, ok: bool, expected| {
        if ok && value.is_finite() {
            Ok(())
        } else {
            Err(ModelError::Parameter {
                name,
                value,
                expected,
            })
        }
    };
    check("duration_s", duration_s, duration_s > 0.0, "> 0")?;
    check("transient_s", transient_s, transient_s >= 0.0, ">= 0")?;
    check("output_rate_hz", rate_hz, rate_hz > 0.0, "> 0")?;
    let len = (duration_s * rate_hz).round();
    check(
        "samples (duration_s * output_rate_hz)",
        len,
        (1.0..=1e9).contains(&len),
        "between 1 and 1e9",
    )?;
    Ok(UniformGrid {
        start_s: transient_s,
        step_s: 1.0 / rate_hz,
        len: len as usize,
    })
}

/// Integrates `model` from its static equilibrium at t = 0 and calls
/// `observe(i, t_s, &y)` for every grid sample with the dense-output state,
/// without allocating per step. The building block of [`simulate`] and
/// [`mesh_forces_on_grid`].
///
/// # Errors
/// [`ModelError::Integration`] saying where and when the integration
/// failed; [`ModelError::Parameter`] for a grid starting before 0.
pub fn observe_on_grid<F>(
    model: &GearModel,
    grid: &UniformGrid,
    tolerances: Tolerances<4>,
    max_steps: u64,
    mut observe: F,
) -> Result<IntegratorStats, ModelError>
where
    F: FnMut(usize, f64, &[f64; 4]),
{
    if !(grid.start_s >= 0.0 && grid.step_s > 0.0 && grid.end_s().is_finite()) {
        return Err(ModelError::Parameter {
            name: "grid start_s / step_s",
            value: grid.start_s,
            expected: "start >= 0, step > 0",
        });
    }
    let mut options = StepperOptions::new(tolerances);
    options.max_steps = max_steps;
    let mut stepper = Dopri5::new(model, 0.0, model.static_equilibrium(), options)?;
    stepper.advance_to(grid.start_s)?;
    let mut i = 0;
    stepper.advance_sampled(
        grid.end_s(),
        (0..grid.len).map(|i| grid.time_s(i)),
        |t, y| {
            observe(i, t, y);
            i += 1;
        },
    )?;
    Ok(stepper.stats())
}

/// Simulates `model` from its static equilibrium: states, mesh forces and
/// contact states on a uniform grid after the transient.
///
/// # Errors
/// [`ModelError::Parameter`] for a non-positive duration or rate;
/// [`ModelError::Integration`] for a failed run.
pub fn simulate(model: &GearModel, options: &SimulationOptions) -> Result<Trajectory, ModelError> {
    let grid = grid_of(model, options)?;
    let tolerances = model.tolerances(options.rtol, options.atol_b1);
    let mut traj = Trajectory {
        time_s: Vec::with_capacity(grid.len),
        states: Vec::with_capacity(grid.len),
        forces_n: Vec::with_capacity(grid.len),
        contact: Vec::with_capacity(grid.len),
        stats: IntegratorStats::default(),
    };
    traj.stats = observe_on_grid(model, &grid, tolerances, options.max_steps, |_, t, y| {
        traj.time_s.push(t);
        traj.states.push(*y);
        traj.forces_n.push(model.mesh_forces_n(t, y));
        traj.contact.push(model.contact_states(y));
    })?;
    Ok(traj)
}

/// Fast path for synthesis: the dynamic mesh forces F12, F34 (N) on `grid`,
/// written into `f12_n` and `f34_n` (each `grid.len` long), from a run that
/// starts at the static equilibrium at t = 0.
///
/// # Errors
/// [`ModelError::Parameter`] when a slice length differs from `grid.len`;
/// as [`observe_on_grid`].
pub fn mesh_forces_on_grid(
    model: &GearModel,
    grid: &UniformGrid,
    tolerances: Tolerances<4>,
    f12_n: &mut [f64],
    f34_n: &mut [f64],
) -> Result<IntegratorStats, ModelError> {
    if f12_n.len() != grid.len || f34_n.len() != grid.len {
        return Err(ModelError::Parameter {
            name: "force buffer length",
            value: f12_n.len().min(f34_n.len()) as f64,
            expected: "equal to the grid length",
        });
    }
    observe_on_grid(model, grid, tolerances, u64::MAX, |i, t, y| {
        let [a, b] = model.mesh_forces_n(t, y);
        f12_n[i] = a;
        f34_n[i] = b;
    })
}

/// Largest distance between the states at `t0` and `t0 + P` (P the forcing
/// period) for [`observe_on_grid_periodic`] to take the response as
/// periodic, in the scaled state (displacements over b1, velocities over
/// b1 w_h; dimensionless). 1e-5 b1 is a mesh-force error of k b1 1e-5 =
/// 7e-4 N on the seed bench, below the 2.4e-3 N the integrator itself makes
/// at [`SYNTHESIS_RTOL`] (the validation's shortcut uses the same value,
/// `diagnose::regime::PERIODICITY_TOLERANCE`).
pub const PERIODICITY_TOLERANCE: f64 = 1e-5;

/// Transient before the first periodicity check of
/// [`observe_on_grid_periodic`], stage-1 mesh periods T1 (dimensionless):
/// the slowest linear mode (0.437 w_h, damping ratio ~0.05) decays by e^-1
/// in ~0.01 s, and 20 T1 is 1.4 s at 35 r/min. A check that fails extends
/// the transient by one forcing period.
pub const PERIODIC_INITIAL_TRANSIENT_T1: f64 = 20.0;

/// Cap on the transient before the first periodicity check of
/// [`observe_on_grid_periodic`], s: at low speed 20 T1 is long (1.4 s at
/// 35 r/min) against the decay of the start-up from static equilibrium
/// (time constant ~10 ms on the bench, 1/(zeta w) with zeta ~0.05 at
/// 335 Hz: the note of `model::recording`), and a faulty run must
/// integrate the transient plus one forcing period (60 T1) before it can
/// tile. 0.25 s is 25 time constants (e^-25 ~ 1e-11). The return check
/// guards the result either way: a residual transient fails it and costs
/// one more period.
pub const PERIODIC_INITIAL_TRANSIENT_MAX_S: f64 = 0.25;

/// How [`observe_on_grid_periodic`] produced its samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodicRun {
    /// Whether the samples after `tile_start_s + forcing_period_s` were
    /// evaluated from one stored forcing period (else: all integrated).
    pub periodic: bool,
    /// Start of the stored period, s (the end of the transient).
    pub tile_start_s: f64,
    /// Forcing period P, s.
    pub forcing_period_s: f64,
    /// Scaled distance between the states at `tile_start_s` and one period
    /// later at the last check (dimensionless; infinite when none was made).
    pub return_distance: f64,
}

/// [`observe_on_grid`] with the periodic shortcut: after a transient of
/// [`PERIODIC_INITIAL_TRANSIENT_T1`] (at most
/// [`PERIODIC_INITIAL_TRANSIENT_MAX_S`]), one forcing period `P` is integrated
/// and its dense-output steps kept; when the state returns within
/// [`PERIODICITY_TOLERANCE`], every later sample `t_i` gets the stored
/// orbit's state at its phase `t0 + (t_i - t0) mod P` (the state is
/// continuous in time, so the round-off of the phase is harmless) and
/// `observe` receives the sample's own time `t_i`, so time-dependent terms
/// (the stiffness, the fault pulse's on/off) are evaluated exactly where
/// the full run would. A check that fails extends the transient by `P`,
/// while the simulated time stays below half the grid; then the rest is
/// integrated in full. Samples before the tile are integrated directly.
/// `observe` is called once per sample in increasing index order.
///
/// The result differs from [`observe_on_grid`] by the integrator's own
/// error plus at most the return distance: a different step sequence, not
/// bit-identical (so the committed fixtures keep the full path).
///
/// # Errors
/// As [`observe_on_grid`].
pub fn observe_on_grid_periodic<F>(
    model: &GearModel,
    grid: &UniformGrid,
    tolerances: Tolerances<4>,
    max_steps: u64,
    mut observe: F,
) -> Result<(IntegratorStats, PeriodicRun), ModelError>
where
    F: FnMut(usize, f64, &[f64; 4]),
{
    if !(grid.start_s >= 0.0 && grid.step_s > 0.0 && grid.end_s().is_finite()) {
        return Err(ModelError::Parameter {
            name: "grid start_s / step_s",
            value: grid.start_s,
            expected: "start >= 0, step > 0",
        });
    }
    let p = model.forcing_period_s();
    let mut options = StepperOptions::new(tolerances);
    options.max_steps = max_steps;
    let mut stepper = Dopri5::new(model, 0.0, model.static_equilibrium(), options)?;
    let scale = super::orbit::dimensionless_scale(model);
    let end = grid.end_s();
    let mut run = PeriodicRun {
        periodic: false,
        tile_start_s: f64::NAN,
        forcing_period_s: p,
        return_distance: f64::INFINITY,
    };
    let mut next = 0usize;
    let mut steps = 0u64;
    let t_init = (PERIODIC_INITIAL_TRANSIENT_T1 * model.mesh_period_s(0))
        .min(PERIODIC_INITIAL_TRANSIENT_MAX_S)
        .max(grid.start_s);
    // The shortcut pays when at least two periods remain after the transient.
    let budget = t_init + 0.5 * (end - t_init);
    if t_init + 2.0 * p <= end {
        advance(
            &mut stepper,
            t_init,
            grid,
            &mut next,
            &mut steps,
            max_steps,
            None,
            &mut observe,
        )?;
        let mut t0 = t_init;
        let mut segments: Vec<DenseSegment<4>> = Vec::new();
        while t0 + p <= budget.max(t_init + p) {
            let y0 = *stepper.state();
            segments.clear();
            advance(
                &mut stepper,
                t0 + p,
                grid,
                &mut next,
                &mut steps,
                max_steps,
                Some(&mut segments),
                &mut observe,
            )?;
            let y1 = stepper.state();
            run.return_distance = (0..4)
                .map(|i| ((y1[i] - y0[i]) * scale[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            if run.return_distance <= PERIODICITY_TOLERANCE && !segments.is_empty() {
                run.periodic = true;
                run.tile_start_s = t0;
                tile(&segments, t0, p, grid, next, &mut observe);
                return Ok((stepper.stats(), run));
            }
            t0 += p;
        }
    }
    advance(
        &mut stepper,
        end,
        grid,
        &mut next,
        &mut steps,
        max_steps,
        None,
        &mut observe,
    )?;
    Ok((stepper.stats(), run))
}

/// Integrates to `target`, observing the grid samples up to it, and keeping
/// each accepted step's dense output in `segments` when given.
#[allow(clippy::too_many_arguments)]
fn advance<F>(
    stepper: &mut Dopri5<&GearModel, 4>,
    target: f64,
    grid: &UniformGrid,
    next: &mut usize,
    steps: &mut u64,
    max_steps: u64,
    mut segments: Option<&mut Vec<DenseSegment<4>>>,
    observe: &mut F,
) -> Result<(), ModelError>
where
    F: FnMut(usize, f64, &[f64; 4]),
{
    let mut y = [0.0; 4];
    while stepper.t() < target {
        if *steps >= max_steps {
            return Err(IntegratorError::MaxSteps {
                t: stepper.t(),
                t_end: target,
                max_steps,
                state: stepper.state().to_vec(),
            }
            .into());
        }
        stepper.step(target)?;
        *steps += 1;
        if let (Some(s), Some(seg)) = (segments.as_deref_mut(), stepper.dense_segment()) {
            s.push(seg);
        }
        while *next < grid.len && grid.time_s(*next) <= stepper.t() {
            let ts = grid.time_s(*next);
            // A sample inside a snap onto the target (no step) is the state.
            if !stepper.dense_into(ts, &mut y) {
                y = *stepper.state();
            }
            observe(*next, ts, &y);
            *next += 1;
        }
    }
    Ok(())
}

/// Evaluates samples `first..grid.len` of `grid` on the stored period
/// `segments` (covering `[t0, t0 + p]` in order) at their phases.
fn tile<F>(
    segments: &[DenseSegment<4>],
    t0: f64,
    p: f64,
    grid: &UniformGrid,
    first: usize,
    observe: &mut F,
) where
    F: FnMut(usize, f64, &[f64; 4]),
{
    let last = segments.len() - 1;
    let mut k = 0usize;
    let mut y = [0.0; 4];
    // Whole periods between t0 and the current sample: counted as the
    // phase wraps (the grid step is below p), not by a floor and a
    // division per sample.
    let mut wraps = ((grid.time_s(first) - t0) / p).floor().max(0.0);
    for i in first..grid.len {
        let t = grid.time_s(i);
        let mut tau = t - wraps * p;
        while tau > t0 + p {
            wraps += 1.0;
            tau = t - wraps * p;
            // The phase wrapped: search from the start of the period.
            k = 0;
        }
        let tau = tau.clamp(t0, t0 + p);
        if tau < segments[k].t_start {
            k = segments.partition_point(|s| s.t_end < tau).min(last);
        }
        while k < last && segments[k].t_end < tau {
            k += 1;
        }
        segments[k].eval_into(tau, &mut y);
        observe(i, t, &y);
    }
}
