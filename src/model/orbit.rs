//! One operating point of the gear model analysed as a dynamical system:
//! Poincare section, period, largest Lyapunov exponent, 0-1 test, rms and
//! peak-to-peak (MODEL.md sections 6 and 7).
//!
//! ## Poincare section
//! The state is strobed at times `t_k = (k0 + k + phase) T_s` of *absolute*
//! model time (t = 0 is the static-equilibrium start, where every forcing
//! phase is known), with `T_s` the [`Strobe`] period (default T2, the
//! stage-2 mesh period) and `phase` in [0, 1) the [`OrbitOptions::strobe_phase`]
//! (default 0: the strobe sees the stage-2 stiffness at the phase it has at
//! t = 0, and with a fault on gear 3 the strobes fall on the pulse edges,
//! where the state is continuous). `k0` is the first index at or after the
//! transient. Points are dimensionless, as in the paper's eq. 6:
//! `[x1/b1, (dx1/dtau)/b1, x2/b1, (dx2/dtau)/b1]`, tau = w_h t.
//!
//! ## Period detection
//! [`analysis::find_period`], then the 0-1 test (as
//! [`analysis::classify_poincare`] decides), with a tolerance *relative to the
//! attractor size*: `tolerance = period_tolerance_rel * D`, with `D` the
//! largest peak-to-peak over the four dimensionless coordinates of the
//! densely sampled recorded trajectory (not of the strobed points, which
//! collapse to one point for a period-1 orbit). Default
//! [`DEFAULT_PERIOD_TOLERANCE_REL`].
//!
//! ## Largest Lyapunov exponent
//! The 8-state system (state and tangent vector, `d delta/dt = J(t, y) delta`
//! with [`GearModel::jacobian`]) is integrated with the same Dopri5 as the
//! model; every strobe period the tangent's norm (in the dimensionless
//! coordinates above) is recorded by [`BenettinAccumulator`] and reset to 1.
//! The backlash dead zone `f(x, b)` is continuous in `x` (only its slope
//! jumps at `|x| = b`) and the fault pulse is a jump in *time* only, so the
//! flow has no state jumps and no saltation matrices are needed: the
//! variational equation is exact except on the measure-zero set of
//! trajectories that stay on a kink `|x| = b` for a finite time. The
//! Jacobian is piecewise constant in `y`, evaluated at the stage points of
//! each Runge-Kutta step; a step straddling a kink smears the slope over one
//! step, an error controlled by the step-size controller like any other.

use super::analysis::{
    self, zero_one_test, AnalysisError, BenettinAccumulator, Regime, ZeroOneOptions,
};
use super::integrator::{
    Dopri5, IntegratorError, IntegratorStats, OdeSystem, StepperOptions, Tolerances,
};
use super::simulate::{Span, DEFAULT_ATOL_B1, DEFAULT_RTOL};
use super::{GearModel, ModelError};

/// Default transient of a healthy run, stage-1 mesh periods T1 (MODEL.md section 7).
pub const DEFAULT_TRANSIENT_HEALTHY_T1: f64 = 3000.0;
/// Default transient of a faulty run, T1 (MODEL.md section 7: the fault's
/// 60 T1 forcing period needs longer to settle).
pub const DEFAULT_TRANSIENT_FAULTY_T1: f64 = 6000.0;
/// Default recorded length, T1 (MODEL.md section 7).
pub const DEFAULT_RECORD_T1: f64 = 6000.0;
/// Default period tolerance relative to the attractor size (dimensionless).
/// The integration error at [`DEFAULT_RTOL`] is ~1e-5 b1 (tests/suite/model_scipy.rs)
/// on attractors a few b1 wide, so 1e-3 of the size sits two decades above
/// it, and three decades below the spacing of distinct points of a
/// low-period orbit.
pub const DEFAULT_PERIOD_TOLERANCE_REL: f64 = 1e-3;
/// Default time-series samples per T1 (dimensionless): the spectrum then
/// reaches 8 f_m1, beyond the mesh harmonics that matter.
pub const DEFAULT_SAMPLES_PER_T1: usize = 16;

/// Strobe period of the Poincare section (MODEL.md section 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum Strobe {
    /// Stage-2 mesh period T2 = 4 T1 / 3 (default): a healthy period-1
    /// response shows 3 points, a periodic faulty one a multiple of 45.
    #[default]
    T2,
    /// Stage-1 mesh period T1.
    T1,
    /// 4 T1 = 3 T2, the healthy forcing period.
    FourT1,
    /// 60 T1 = 45 T2, the faulty forcing period (one turn of gear 3).
    SixtyT1,
}

impl Strobe {
    /// Parses `t2`, `t1`, `4t1`, `60t1` (case-insensitive).
    pub fn from_name(name: &str) -> Option<Self> {
        match name.to_ascii_lowercase().as_str() {
            "t2" => Some(Self::T2),
            "t1" => Some(Self::T1),
            "4t1" => Some(Self::FourT1),
            "60t1" => Some(Self::SixtyT1),
            _ => None,
        }
    }

    /// The name [`Strobe::from_name`] reads.
    pub fn name(self) -> &'static str {
        match self {
            Self::T2 => "T2",
            Self::T1 => "T1",
            Self::FourT1 => "4T1",
            Self::SixtyT1 => "60T1",
        }
    }

    /// The strobe period for `model`, s.
    pub fn period_s(self, model: &GearModel) -> f64 {
        match self {
            Self::T2 => model.mesh_period_s(1),
            Self::T1 => model.mesh_period_s(0),
            Self::FourT1 => 4.0 * model.mesh_period_s(0),
            Self::SixtyT1 => 60.0 * model.mesh_period_s(0),
        }
    }
}

/// Errors of an orbit analysis.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum OrbitError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("orbit analysis: {0}")]
    Analysis(#[from] AnalysisError),
    #[error("orbit integration: {0}")]
    Integration(#[from] IntegratorError),
    #[error("orbit analysis: {name} = {value} is invalid: expected {expected}")]
    Option {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
}

fn bad(name: &'static str, value: f64, expected: &'static str) -> OrbitError {
    OrbitError::Option {
        name,
        value,
        expected,
    }
}

/// Options of [`analyse_orbit`], defaults from MODEL.md section 7.
#[derive(Debug, Clone, PartialEq)]
pub struct OrbitOptions {
    /// Transient integrated from static equilibrium and discarded; `None`:
    /// [`DEFAULT_TRANSIENT_HEALTHY_T1`] or [`DEFAULT_TRANSIENT_FAULTY_T1`] T1.
    pub transient: Option<Span>,
    /// Recorded length (default [`DEFAULT_RECORD_T1`] T1). Heavy: 6000 T1
    /// is ~1e6 steps; tests use a few hundred T1.
    pub record: Span,
    /// Strobe period (default T2).
    pub strobe: Strobe,
    /// Strobe phase as a fraction of the strobe period, in [0, 1) (default 0).
    pub strobe_phase: f64,
    /// Period tolerance relative to the attractor size (default
    /// [`DEFAULT_PERIOD_TOLERANCE_REL`]).
    pub period_tolerance_rel: f64,
    /// Longest period searched, strobe points (default 400, MODEL.md: "no
    /// repeat within 400").
    pub max_period: usize,
    /// Compute the largest Lyapunov exponent (default true; doubles the
    /// state and roughly the cost).
    pub lyapunov: bool,
    /// Time-series samples per T1 (default [`DEFAULT_SAMPLES_PER_T1`]).
    pub samples_per_t1: usize,
    /// Keep the sampled time series in the result (for plots; default false).
    pub keep_series: bool,
    /// Relative tolerance (default [`DEFAULT_RTOL`]).
    pub rtol: f64,
    /// Absolute tolerance in units of b1 (default [`DEFAULT_ATOL_B1`]).
    pub atol_b1: f64,
    /// 0-1 test options.
    pub zero_one: ZeroOneOptions,
    /// K threshold between quasi-periodic and chaotic (default 0.5).
    pub chaos_threshold_k: f64,
}

impl Default for OrbitOptions {
    fn default() -> Self {
        Self {
            transient: None,
            record: Span::MeshPeriods(DEFAULT_RECORD_T1),
            strobe: Strobe::T2,
            strobe_phase: 0.0,
            period_tolerance_rel: DEFAULT_PERIOD_TOLERANCE_REL,
            max_period: analysis::DEFAULT_MAX_PERIOD,
            lyapunov: true,
            samples_per_t1: DEFAULT_SAMPLES_PER_T1,
            keep_series: false,
            rtol: DEFAULT_RTOL,
            atol_b1: DEFAULT_ATOL_B1,
            zero_one: ZeroOneOptions::default(),
            chaos_threshold_k: analysis::DEFAULT_CHAOS_THRESHOLD_K,
        }
    }
}

impl OrbitOptions {
    /// The transient for `model`, s: the option, or the MODEL.md default
    /// for a healthy or a faulty model.
    pub fn transient_s(&self, model: &GearModel) -> f64 {
        let default_t1 = if model.fault_pulse().is_some() {
            DEFAULT_TRANSIENT_FAULTY_T1
        } else {
            DEFAULT_TRANSIENT_HEALTHY_T1
        };
        self.transient
            .unwrap_or(Span::MeshPeriods(default_t1))
            .seconds(model)
    }
}

/// Classification of an orbit.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum OrbitClass {
    /// The section repeats after `period` strobe points.
    Periodic { period: usize },
    /// No repeat within `max_period`, 0-1 K below the threshold.
    QuasiPeriodic,
    /// No repeat, 0-1 K at or above the threshold.
    Chaotic,
}

impl OrbitClass {
    /// Short label: `period-3`, `quasi-periodic`, `chaotic`.
    pub fn label(&self) -> String {
        match self {
            Self::Periodic { period } => format!("period-{period}"),
            Self::QuasiPeriodic => "quasi-periodic".into(),
            Self::Chaotic => "chaotic".into(),
        }
    }
}

impl From<Regime> for OrbitClass {
    fn from(r: Regime) -> Self {
        match r {
            Regime::Periodic { period } => Self::Periodic { period },
            Regime::QuasiPeriodic => Self::QuasiPeriodic,
            Regime::Chaotic => Self::Chaotic,
        }
    }
}

/// The recorded time series of an orbit (when [`OrbitOptions::keep_series`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct OrbitSeries {
    /// Sample times, s (absolute model time).
    pub time_s: Vec<f64>,
    /// States `[x1 (m), dx1/dt (m/s), x2 (m), dx2/dt (m/s)]`.
    pub states: Vec<[f64; 4]>,
}

/// Result of [`analyse_orbit`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OrbitAnalysis {
    /// Omega1 (dimensionless).
    pub omega1: f64,
    /// Input speed, r/min.
    pub input_speed_rpm: f64,
    /// Whether a tooth fault pulse was active.
    pub faulty: bool,
    /// Strobe used.
    pub strobe: Strobe,
    /// Strobe period, s.
    pub strobe_period_s: f64,
    /// Period, multiple-of-45 or not: the classification.
    pub class: OrbitClass,
    /// Distinct Poincare points within the tolerance (greedy clustering):
    /// the period for a periodic orbit, up to the number of strobes otherwise.
    pub distinct_points: usize,
    /// Number of strobe points recorded.
    pub strobe_points: usize,
    /// Absolute period tolerance used, dimensionless (units of b1).
    pub period_tolerance: f64,
    /// Attractor size D (largest peak-to-peak of a dimensionless coordinate).
    pub attractor_size: f64,
    /// Largest Lyapunov exponent, 1/s (`None` when not computed).
    pub lyapunov_per_s: Option<f64>,
    /// The same per forcing period (dimensionless): `lambda * T_f`, with T_f
    /// the model's forcing period (4 T1 healthy, 60 T1 with a gear-3 fault).
    pub lyapunov_per_forcing_period: Option<f64>,
    /// 0-1 test K of the strobed x1/b1 series (dimensionless, 0 regular, 1
    /// chaotic); `None` with fewer than 100 strobes (then only a periodic
    /// section can be classified).
    pub zero_one_k: Option<f64>,
    /// rms about the mean of x1/b1 (dimensionless, MODEL.md section 7).
    pub rms_x1_over_b1: f64,
    /// rms about the mean of x2/b2 (dimensionless).
    pub rms_x2_over_b2: f64,
    /// Peak-to-peak of x1/b1 (dimensionless).
    pub peak_to_peak_x1_over_b1: f64,
    /// Peak-to-peak of x2/b2 (dimensionless).
    pub peak_to_peak_x2_over_b2: f64,
    /// Integrator work of the whole run (transient, record, tangent).
    #[serde(skip)]
    pub stats: IntegratorStats,
    /// Poincare points `[x1/b1, dx1/dtau/b1, x2/b1, dx2/dtau/b1]`.
    #[serde(skip)]
    pub poincare: Vec<[f64; 4]>,
    /// The time series, when kept.
    #[serde(skip)]
    pub series: Option<OrbitSeries>,
}

/// Scale from SI state to the paper's dimensionless coordinates:
/// `[1/b1, 1/(b1 w_h), 1/b1, 1/(b1 w_h)]`.
pub fn dimensionless_scale(model: &GearModel) -> [f64; 4] {
    let b1 = model.params().half_backlash_scale_m();
    let v = b1 * model.time_scale_rad_per_s();
    [1.0 / b1, 1.0 / v, 1.0 / b1, 1.0 / v]
}

/// A 4-state system with a Jacobian, for variational equations.
pub trait Linearised: OdeSystem<4> {
    /// `d f / d y` at `(t, y)`.
    fn jacobian(&self, t: f64, y: &[f64; 4]) -> [[f64; 4]; 4];
}

impl Linearised for GearModel {
    fn jacobian(&self, t: f64, y: &[f64; 4]) -> [[f64; 4]; 4] {
        GearModel::jacobian(self, t, y)
    }
}

impl<S: Linearised + ?Sized> Linearised for &S {
    fn jacobian(&self, t: f64, y: &[f64; 4]) -> [[f64; 4]; 4] {
        (**self).jacobian(t, y)
    }
}

/// State and tangent vector: `y' = f(t, y)`, `delta' = J(t, y) delta`,
/// packed `[y; delta]`. Discontinuities of the system pass through.
#[derive(Debug, Clone, Copy)]
pub struct Variational<S>(pub S);

impl<S: Linearised> OdeSystem<8> for Variational<S> {
    #[inline]
    fn rhs(&self, t: f64, y: &[f64; 8], dydt: &mut [f64; 8]) {
        let state: [f64; 4] = [y[0], y[1], y[2], y[3]];
        let mut f = [0.0; 4];
        self.0.rhs(t, &state, &mut f);
        let j = self.0.jacobian(t, &state);
        for i in 0..4 {
            dydt[i] = f[i];
            dydt[4 + i] = (0..4).map(|k| j[i][k] * y[4 + k]).sum();
        }
    }

    fn next_discontinuity(&self, t: f64) -> Option<f64> {
        self.0.next_discontinuity(t)
    }
}

fn scaled_norm(delta: &[f64], scale: &[f64; 4]) -> f64 {
    delta
        .iter()
        .zip(scale)
        .map(|(d, s)| (d * s) * (d * s))
        .sum::<f64>()
        .sqrt()
}

/// Initial tangent direction in dimensionless coordinates (unit norm, all
/// components excited so no direction is missed by symmetry).
const INITIAL_TANGENT: [f64; 4] = [0.5, 0.5, 0.5, 0.5];

/// Largest Lyapunov exponent of a [`Linearised`] system from `(t0, y0)` by
/// the variational equation: `intervals` renormalisations every
/// `interval_s`, norms weighted by `scale` (per-component factors making
/// the state dimensionless). Returns the exponent in 1/s and the work.
///
/// # Errors
/// [`OrbitError`] for bad options or a failed integration.
pub fn lyapunov_variational<S: Linearised>(
    system: S,
    t0: f64,
    y0: [f64; 4],
    scale: [f64; 4],
    interval_s: f64,
    intervals: usize,
    tolerances: Tolerances<4>,
) -> Result<(f64, IntegratorStats), OrbitError> {
    if !(interval_s > 0.0 && interval_s.is_finite()) || intervals == 0 {
        return Err(bad(
            "interval_s / intervals",
            interval_s,
            "> 0 and at least one interval",
        ));
    }
    let mut stepper = variational_stepper(system, t0, y0, &scale, tolerances, u64::MAX)?;
    let mut acc = BenettinAccumulator::new(1.0)?;
    for k in 1..=intervals {
        let t = t0 + k as f64 * interval_s;
        stepper.advance_to(t)?;
        renormalise(&mut stepper, &scale, &mut acc, interval_s)?;
    }
    Ok((acc.exponent().unwrap_or(f64::NAN), stepper.stats()))
}

fn variational_stepper<S: Linearised>(
    system: S,
    t0: f64,
    y0: [f64; 4],
    scale: &[f64; 4],
    tolerances: Tolerances<4>,
    max_steps: u64,
) -> Result<Dopri5<Variational<S>, 8>, OrbitError> {
    let mut atol = [0.0; 8];
    atol[..4].copy_from_slice(&tolerances.atol);
    // Tangent of unit dimensionless norm: components of order 1/scale, the
    // state's own scale, so the state's absolute tolerances fit.
    atol[4..].copy_from_slice(&tolerances.atol);
    let mut y = [0.0; 8];
    y[..4].copy_from_slice(&y0);
    for i in 0..4 {
        y[4 + i] = INITIAL_TANGENT[i] / scale[i];
    }
    let mut options = StepperOptions::new(Tolerances {
        rtol: tolerances.rtol,
        atol,
    });
    options.max_steps = max_steps;
    Ok(Dopri5::new(Variational(system), t0, y, options)?)
}

fn renormalise<S: Linearised>(
    stepper: &mut Dopri5<Variational<S>, 8>,
    scale: &[f64; 4],
    acc: &mut BenettinAccumulator,
    dt: f64,
) -> Result<(), OrbitError> {
    let mut y = *stepper.state();
    let norm = scaled_norm(&y[4..], scale);
    acc.record(1.0, norm, dt)?;
    y[4..].iter_mut().for_each(|d| *d /= norm);
    stepper.reset(stepper.t(), y)?;
    Ok(())
}

/// Largest Lyapunov exponent of the gear model by two nearby trajectories
/// (Benettin et al. 1980): a copy displaced by `d0` (dimensionless norm) is
/// integrated beside the reference; every `interval_s` the separation is
/// measured, recorded and rescaled back to `d0` along itself. Independent of
/// the Jacobian: the check of [`lyapunov_variational`] on the gear model.
///
/// # Errors
/// [`OrbitError`] for bad options or a failed integration.
pub fn lyapunov_two_trajectory(
    model: &GearModel,
    t0: f64,
    y0: [f64; 4],
    d0: f64,
    interval_s: f64,
    intervals: usize,
    tolerances: Tolerances<4>,
) -> Result<f64, OrbitError> {
    if !(d0 > 0.0 && d0.is_finite()) {
        return Err(bad("d0", d0, "finite and > 0"));
    }
    let scale = dimensionless_scale(model);
    let options = StepperOptions::new(tolerances);
    let mut reference = Dopri5::new(model, t0, y0, options)?;
    let mut y1 = y0;
    for i in 0..4 {
        y1[i] += d0 * INITIAL_TANGENT[i] / scale[i];
    }
    let mut perturbed = Dopri5::new(model, t0, y1, options)?;
    let mut acc = BenettinAccumulator::new(d0)?;
    for k in 1..=intervals {
        let t = t0 + k as f64 * interval_s;
        reference.advance_to(t)?;
        perturbed.advance_to(t)?;
        let (a, b) = (reference.state(), perturbed.state());
        let diff: [f64; 4] = std::array::from_fn(|i| b[i] - a[i]);
        let d1 = scaled_norm(&diff, &scale);
        acc.record(d0, d1, interval_s)?;
        let rescaled: [f64; 4] = std::array::from_fn(|i| a[i] + diff[i] * d0 / d1);
        perturbed.reset(t, rescaled)?;
    }
    Ok(acc.exponent().unwrap_or(f64::NAN))
}

/// Greedy count of distinct points: a point joins the first earlier cluster
/// centre within `tolerance`, else starts a new one. Stops counting at `cap`.
pub fn distinct_points(points: &[[f64; 4]], tolerance: f64, cap: usize) -> usize {
    let tol_sq = tolerance * tolerance;
    let mut centres: Vec<&[f64; 4]> = Vec::new();
    for p in points {
        let near = centres
            .iter()
            .any(|c| c.iter().zip(p).map(|(a, b)| (a - b) * (a - b)).sum::<f64>() <= tol_sq);
        if !near {
            centres.push(p);
            if centres.len() >= cap {
                break;
            }
        }
    }
    centres.len()
}

/// Times of the record: strobes and samples.
struct Plan {
    t_start: f64,
    strobe_s: f64,
    strobes: usize,
    sample_dt: f64,
    samples: usize,
}

impl Plan {
    fn new(model: &GearModel, options: &OrbitOptions) -> Result<Self, OrbitError> {
        let transient_s = options.transient_s(model);
        let record_s = options.record.seconds(model);
        let strobe_s = options.strobe.period_s(model);
        if !(transient_s >= 0.0 && transient_s.is_finite()) {
            return Err(bad("transient_s", transient_s, ">= 0"));
        }
        if !(record_s > 0.0 && record_s.is_finite()) {
            return Err(bad("record_s", record_s, "> 0"));
        }
        if !(0.0..1.0).contains(&options.strobe_phase) {
            return Err(bad("strobe_phase", options.strobe_phase, "in [0, 1)"));
        }
        if options.samples_per_t1 == 0 {
            return Err(bad("samples_per_t1", 0.0, ">= 1"));
        }
        if !(options.period_tolerance_rel >= 0.0 && options.period_tolerance_rel.is_finite()) {
            return Err(bad(
                "period_tolerance_rel",
                options.period_tolerance_rel,
                ">= 0",
            ));
        }
        let strobes = (record_s / strobe_s).round() as usize;
        if strobes < 2 {
            return Err(bad("record_s", record_s, "at least two strobe periods"));
        }
        let k0 = (transient_s / strobe_s - options.strobe_phase)
            .ceil()
            .max(0.0);
        let sample_dt = model.mesh_period_s(0) / options.samples_per_t1 as f64;
        let record_s = (strobes - 1) as f64 * strobe_s;
        Ok(Self {
            t_start: (k0 + options.strobe_phase) * strobe_s,
            strobe_s,
            strobes,
            sample_dt,
            samples: (record_s / sample_dt).floor() as usize + 1,
        })
    }

    fn strobe_time(&self, k: usize) -> f64 {
        self.t_start + k as f64 * self.strobe_s
    }

    fn sample_time(&self, i: usize) -> f64 {
        self.t_start + i as f64 * self.sample_dt
    }
}

/// Analyses one operating point: integrates from static equilibrium through
/// the transient, records the strobe points and a time series, and derives
/// the classification, Lyapunov exponent, 0-1 K, rms and peak-to-peak.
///
/// ```no_run
/// use gearfault::gearbox::Gearbox;
/// use gearfault::model::{GearModel, ModelParams, Speed};
/// use gearfault::model::orbit::{analyse_orbit, OrbitOptions};
/// let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
/// let m = GearModel::new(p, Speed::Omega1(0.31), None).unwrap();
/// let a = analyse_orbit(&m, &OrbitOptions::default()).unwrap();
/// println!("{} with {} points", a.class.label(), a.distinct_points);
/// ```
///
/// # Errors
/// [`OrbitError::Option`] for bad options, [`OrbitError::Integration`] for
/// a failed run (an unbounded response), also [`OrbitError::Option`] when a
/// section that does not repeat has fewer than 100 strobes (too few for the
/// 0-1 test).
pub fn analyse_orbit(
    model: &GearModel,
    options: &OrbitOptions,
) -> Result<OrbitAnalysis, OrbitError> {
    let plan = Plan::new(model, options)?;
    let scale = dimensionless_scale(model);
    let tolerances = model.tolerances(options.rtol, options.atol_b1);
    let mut transient = Dopri5::new(
        model,
        0.0,
        model.static_equilibrium(),
        StepperOptions::new(tolerances),
    )?;
    transient.advance_to(plan.t_start)?;
    let y_start = *transient.state();
    let mut stats = transient.stats();

    let mut poincare = Vec::with_capacity(plan.strobes);
    let mut series = OrbitSeries {
        time_s: Vec::with_capacity(plan.samples),
        states: Vec::with_capacity(plan.samples),
    };
    let mut lyapunov_per_s = None;
    let mut next_sample = 0usize;
    let strobe_point = |y: &[f64]| -> [f64; 4] { std::array::from_fn(|i| y[i] * scale[i]) };
    if options.lyapunov {
        let mut stepper =
            variational_stepper(model, plan.t_start, y_start, &scale, tolerances, u64::MAX)?;
        let mut acc = BenettinAccumulator::new(1.0)?;
        for k in 0..plan.strobes {
            let t = plan.strobe_time(k);
            let first = next_sample;
            let count = (first..plan.samples)
                .take_while(|&i| plan.sample_time(i) <= t)
                .count();
            stepper.advance_sampled(
                t,
                (first..first + count).map(|i| plan.sample_time(i)),
                |ts, y| {
                    series.time_s.push(ts);
                    series.states.push([y[0], y[1], y[2], y[3]]);
                },
            )?;
            next_sample += count;
            poincare.push(strobe_point(&stepper.state()[..4]));
            if k > 0 {
                renormalise(&mut stepper, &scale, &mut acc, plan.strobe_s)?;
            }
        }
        lyapunov_per_s = acc.exponent();
        add_stats(&mut stats, stepper.stats());
    } else {
        let mut stepper = Dopri5::new(
            model,
            plan.t_start,
            y_start,
            StepperOptions::new(tolerances),
        )?;
        for k in 0..plan.strobes {
            let t = plan.strobe_time(k);
            let first = next_sample;
            let count = (first..plan.samples)
                .take_while(|&i| plan.sample_time(i) <= t)
                .count();
            stepper.advance_sampled(
                t,
                (first..first + count).map(|i| plan.sample_time(i)),
                |ts, y| {
                    series.time_s.push(ts);
                    series.states.push(*y);
                },
            )?;
            next_sample += count;
            poincare.push(strobe_point(stepper.state()));
        }
        add_stats(&mut stats, stepper.stats());
    }

    let mut lo = [f64::INFINITY; 4];
    let mut hi = [f64::NEG_INFINITY; 4];
    for y in &series.states {
        for i in 0..4 {
            lo[i] = lo[i].min(y[i] * scale[i]);
            hi[i] = hi[i].max(y[i] * scale[i]);
        }
    }
    let attractor_size = (0..4).map(|i| hi[i] - lo[i]).fold(0.0, f64::max);
    let tolerance = options.period_tolerance_rel * attractor_size;
    // classify_poincare's rule (period first, then the 0-1 test), with K
    // also for periodic sections when there are enough strobes.
    let period = analysis::find_period(&poincare, tolerance, options.max_period)?;
    let x1: Vec<f64> = poincare.iter().map(|p| p[0]).collect();
    let zero_one_k = if x1.len() >= analysis::ZERO_ONE_MIN_SAMPLES {
        Some(zero_one_test(&x1, &options.zero_one)?.k)
    } else {
        None
    };
    let class = match (period, zero_one_k) {
        (Some(period), _) => OrbitClass::Periodic { period },
        (None, Some(k)) if k >= options.chaos_threshold_k => OrbitClass::Chaotic,
        (None, Some(_)) => OrbitClass::QuasiPeriodic,
        (None, None) => {
            return Err(bad(
                "record (strobe periods)",
                x1.len() as f64,
                "at least 100 strobes for the 0-1 test when the section does not repeat",
            ))
        }
    };
    let distinct = match class {
        OrbitClass::Periodic { period } => period,
        _ => distinct_points(&poincare, tolerance, poincare.len()),
    };
    let b = model.params().stages.map(|s| s.half_backlash_m);
    let (rms1, pp1) = rms_and_peak_to_peak(series.states.iter().map(|y| y[0] / b[0]));
    let (rms2, pp2) = rms_and_peak_to_peak(series.states.iter().map(|y| y[2] / b[1]));
    Ok(OrbitAnalysis {
        omega1: model.omega1(),
        input_speed_rpm: model.input_speed_rpm(),
        faulty: model.fault_pulse().is_some(),
        strobe: options.strobe,
        strobe_period_s: plan.strobe_s,
        class,
        distinct_points: distinct,
        strobe_points: poincare.len(),
        period_tolerance: tolerance,
        attractor_size,
        lyapunov_per_s,
        lyapunov_per_forcing_period: lyapunov_per_s.map(|l| l * model.forcing_period_s()),
        zero_one_k,
        rms_x1_over_b1: rms1,
        rms_x2_over_b2: rms2,
        peak_to_peak_x1_over_b1: pp1,
        peak_to_peak_x2_over_b2: pp2,
        stats,
        poincare,
        series: options.keep_series.then_some(series),
    })
}

/// rms about the mean and peak-to-peak of a series (0 for an empty one).
pub fn rms_and_peak_to_peak(values: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let (mut n, mut sum, mut lo, mut hi) = (0usize, 0.0, f64::INFINITY, f64::NEG_INFINITY);
    for v in values.clone() {
        n += 1;
        sum += v;
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if n == 0 {
        return (0.0, 0.0);
    }
    let mean = sum / n as f64;
    let var = values.map(|v| (v - mean) * (v - mean)).sum::<f64>() / n as f64;
    (var.sqrt(), hi - lo)
}

fn add_stats(total: &mut IntegratorStats, more: IntegratorStats) {
    total.accepted_steps += more.accepted_steps;
    total.rejected_steps += more.rejected_steps;
    total.rhs_evaluations += more.rhs_evaluations;
    total.discontinuities += more.discontinuities;
}
