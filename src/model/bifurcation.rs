//! Bifurcation diagrams over Omega1 (or input speed): for each speed, the
//! strobed x1/b1 and x2/b2 after a transient, healthy and faulty.
//!
//! Every point starts from the static equilibrium at t = 0 (MODEL.md
//! section 2), like every other run of the model: points are independent,
//! so the sweep parallelises over all cores with rayon and its result does
//! not depend on the thread count or the order of evaluation (collected in
//! sweep order). Continuation (starting each point from the previous
//! point's final state) would follow one branch through coexisting
//! attractors and shorten transients, but serialises the sweep and makes
//! each point depend on the sweep direction; it is not used.

use super::analysis::{classify_poincare_with, PoincareOptions, Trig};
use super::integrator::{Dopri5, IntegratorStats, StepperOptions};
use super::orbit::{dimensionless_scale, distinct_points, OrbitClass, OrbitError, Strobe};
use super::simulate::{Span, DEFAULT_ATOL_B1};
use super::{GearModel, ModelParams, Speed, ToothFault};
use rayon::prelude::*;

/// Default transient per point, T1 (the benchmark case).
pub const DEFAULT_BIFURCATION_TRANSIENT_T1: f64 = 1200.0;
/// Default record per point, T1.
pub const DEFAULT_BIFURCATION_RECORD_T1: f64 = 400.0;
/// Default relative (and absolute, in b1) tolerance of a sweep
/// (dimensionless). A diagram shows the attractor, not a trajectory: at
/// 1e-4 a sweep costs ~0.4x the steps of 1e-6 (measured 110k vs 245k steps
/// per point at Omega1 = 0.1, 12.6k vs 32.9k at 1.4, faulty), the strobed
/// x1/b1 of periodic orbits moves by < 1e-3 b1 (below a pixel: a diagram a
/// few b1 high on ~600 px is ~5e-3 b1 per pixel) and the periods found at
/// 0.1, 0.31, 0.64, 1.0, 1.4 are those of 1e-6; at 1e-3 a period-45 orbit
/// at 1.4 reads as period 90.
pub const DEFAULT_BIFURCATION_RTOL: f64 = 1e-4;
/// Default relative tolerance of the transient of a sweep point
/// (dimensionless). The transient only has to reach the attractor, not
/// follow a trajectory; at 1e-3 it costs ~0.65x the steps of 1e-4
/// (measured 70.8k vs 109.6k steps per 1600 T1 at Omega1 = 0.1). The record
/// is then integrated at [`BifurcationOptions::rtol`].
pub const DEFAULT_BIFURCATION_TRANSIENT_RTOL: f64 = 1e-3;
/// Default period tolerance of a sweep relative to the spread of the
/// strobed points (dimensionless): loose enough for [`DEFAULT_BIFURCATION_RTOL`].
pub const DEFAULT_BIFURCATION_PERIOD_TOLERANCE_REL: f64 = 1e-2;
/// Floor of the period tolerance, units of b1 (dimensionless), for
/// sections of near-zero spread (period 1): the shift of strobed x1/b1
/// between rtol 1e-4 and 1e-6 (measured < 8e-4 b1 on periodic orbits) bounds
/// the integration error of a strobe at [`DEFAULT_BIFURCATION_RTOL`].
pub const MIN_PERIOD_TOLERANCE_B1: f64 = 1e-3;
/// Longest period a sweep looks for, strobe points (dimensionless). The
/// record of 400 T1 holds 300 T2 strobes; [`classify_poincare`] accepts
/// periods up to half the points.
pub const DEFAULT_BIFURCATION_MAX_PERIOD: usize = 150;

/// Return tolerance of the periodic shortcut, units of b1 (scaled strobe
/// state, dimensionless): two strobes a whole number of forcing periods
/// apart count as the same point within it. A tenth of
/// [`MIN_PERIOD_TOLERANCE_B1`], the smallest tolerance the classification
/// uses, so an orbit the shortcut takes as periodic is one the
/// classification would call periodic with the same period.
pub const SHORTCUT_RETURN_TOLERANCE_B1: f64 = 0.1 * MIN_PERIOD_TOLERANCE_B1;
/// Consecutive strobes that must return within
/// [`SHORTCUT_RETURN_TOLERANCE_B1`] (at least one whole orbit period, and at
/// least this many stage-1 mesh periods' worth, dimensionless) before the
/// shortcut accepts a period. A chaotic orbit's near-return is expanded by
/// its Lyapunov exponent: at Omega1 = 0.64 (+59 1/s, 0.12 per T1) 60 T1
/// grow a near-return by e^7, far out of the tolerance.
pub const SHORTCUT_CONFIRM_T1: f64 = 60.0;
/// Return tolerance of the transient's tightening probe, units of b1
/// (dimensionless): the classification's floor [`MIN_PERIOD_TOLERANCE_B1`].
/// At the transient's rtol ([`DEFAULT_BIFURCATION_TRANSIENT_RTOL`]) the
/// adaptive step sequence does not repeat with the orbit, so the strobes
/// of a periodic orbit scatter by more than [`SHORTCUT_RETURN_TOLERANCE_B1`]
/// and the shortcut cannot confirm it until the record (measured: 15 of
/// the 75 periodic points of the 100-point one-core sweep integrated their
/// whole 1200 T1 transient and were confirmed 50-110 strobes into the
/// record). Once the strobes repeat within this looser tolerance for
/// [`SHORTCUT_CONFIRM_T1`], the transient goes on at the record's rtol, at
/// which the shortcut can confirm the period.
pub const SHORTCUT_PROBE_TOLERANCE_B1: f64 = MIN_PERIOD_TOLERANCE_B1;

/// What the sweep varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SweepVariable {
    /// Omega1 (dimensionless).
    #[default]
    Omega1,
    /// Input speed, r/min.
    InputRpm,
}

/// Options of [`bifurcation_sweep`].
#[derive(Debug, Clone, PartialEq)]
pub struct BifurcationOptions {
    /// First value of the swept variable.
    pub from: f64,
    /// Last value (inclusive).
    pub to: f64,
    /// Number of values, evenly spaced (>= 1).
    pub points: usize,
    /// The swept variable (default Omega1).
    pub variable: SweepVariable,
    /// Transient per point (default [`DEFAULT_BIFURCATION_TRANSIENT_T1`] T1).
    pub transient: Span,
    /// Record per point (default [`DEFAULT_BIFURCATION_RECORD_T1`] T1).
    pub record: Span,
    /// Strobe (default T2).
    pub strobe: Strobe,
    /// The fault of the faulty sweep; `None` or degree 0: healthy only.
    pub fault: Option<ToothFault>,
    /// Relative tolerance of the record (default [`DEFAULT_BIFURCATION_RTOL`]).
    pub rtol: f64,
    /// Relative tolerance of the transient (default
    /// [`DEFAULT_BIFURCATION_TRANSIENT_RTOL`]; never tighter than needed:
    /// the larger of this and `rtol` is used).
    pub transient_rtol: f64,
    /// Period tolerance relative to the strobed points' spread.
    pub period_tolerance_rel: f64,
    /// Longest period looked for.
    pub max_period: usize,
    /// Periodic shortcut (default true): the transient ends, and the rest
    /// of the record is copied from the last orbit period, as soon as the
    /// strobes repeat with a whole number of forcing periods within
    /// [`SHORTCUT_RETURN_TOLERANCE_B1`] for [`SHORTCUT_CONFIRM_T1`]. Chaotic
    /// and quasi-periodic points never repeat and are integrated in full,
    /// bit for bit as without it. On the 500-point default sweep (0.1-1.5,
    /// healthy and faulty) it cuts the work 1.5x (161.6 M to 108.5 M
    /// right-hand sides); 17 of the 1000 points change class or point
    /// count, all marginal ones (slowly contracting orbits near
    /// bifurcations at Omega1 0.34-0.42, the quasi-periodic band 1.29-1.34)
    /// whose classification moves with a 1-ulp perturbation of the input
    /// torque too (`benches/bifurcation.rs`, docs/model.md "Speed"). The
    /// accuracy target is the tested operating points' classes, not every
    /// marginal point of a sweep (docs/model.md).
    pub periodic_shortcut: bool,
    /// Lockstep ensembles (default true): [`super::ensemble::LANES`] points
    /// per thread integrated at once in SIMD lanes, with a vectorised
    /// polynomial `sin_cos` (~1 ulp, not glibc's bits), polynomial `ln` /
    /// `exp` in the step controller, fused multiply-adds in the stage sums
    /// and the polynomial `sin_cos` in the points' 0-1 tests, otherwise the
    /// same algorithm as [`sweep_point`]. False: one point at a time by
    /// [`sweep_point`], the model's own right-hand side, bit for bit the
    /// arithmetic of `orbit` and `simulate`.
    pub lockstep: bool,
}

impl Default for BifurcationOptions {
    fn default() -> Self {
        Self {
            from: 0.1,
            to: 1.5,
            points: 200,
            variable: SweepVariable::Omega1,
            transient: Span::MeshPeriods(DEFAULT_BIFURCATION_TRANSIENT_T1),
            record: Span::MeshPeriods(DEFAULT_BIFURCATION_RECORD_T1),
            strobe: Strobe::T2,
            fault: None,
            rtol: DEFAULT_BIFURCATION_RTOL,
            transient_rtol: DEFAULT_BIFURCATION_TRANSIENT_RTOL,
            period_tolerance_rel: DEFAULT_BIFURCATION_PERIOD_TOLERANCE_REL,
            max_period: DEFAULT_BIFURCATION_MAX_PERIOD,
            periodic_shortcut: true,
            lockstep: true,
        }
    }
}

/// One speed of one gearbox state.
#[derive(Debug, Clone, PartialEq)]
pub struct BifurcationPoint {
    /// Omega1 (dimensionless).
    pub omega1: f64,
    /// Input speed, r/min.
    pub input_speed_rpm: f64,
    /// Faulty (true) or healthy.
    pub faulty: bool,
    /// Strobed x1/b1 (dimensionless); empty when the run failed.
    pub x1_over_b1: Vec<f64>,
    /// Strobed x2/b2 (dimensionless).
    pub x2_over_b2: Vec<f64>,
    /// Period or not (`None` when the run failed or the 0-1 test could not run).
    pub class: Option<OrbitClass>,
    /// Distinct strobe points within the tolerance.
    pub distinct_points: usize,
    /// 0-1 K of the strobed x1/b1 when not periodic.
    pub zero_one_k: Option<f64>,
    /// Why the run failed (e.g. an unbounded response), if it did.
    pub error: Option<String>,
    /// Accepted integrator steps.
    pub steps: u64,
    /// Rejected integrator steps.
    pub rejected_steps: u64,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: u64,
}

/// The sweep values, evenly spaced from `from` to `to` inclusive.
pub fn sweep_values(options: &BifurcationOptions) -> Vec<f64> {
    let n = options.points;
    (0..n)
        .map(|i| {
            if n == 1 {
                options.from
            } else {
                options.from + (options.to - options.from) * i as f64 / (n - 1) as f64
            }
        })
        .collect()
}

/// Runs the sweep in parallel (rayon's global pool), healthy then, when the
/// options carry a fault of degree > 0, faulty at every value, calling
/// `progress()` once per finished point (from any thread). Results are in
/// sweep order, healthy and faulty interleaved per value. A point whose
/// integration fails is kept with its `error` set; the sweep goes on.
///
/// # Errors
/// [`OrbitError::Option`] for bad sweep options;
/// [`OrbitError::Model`] for parameters no speed can be built from.
pub fn bifurcation_sweep<F>(
    params: &ModelParams,
    options: &BifurcationOptions,
    progress: F,
) -> Result<Vec<BifurcationPoint>, OrbitError>
where
    F: Fn() + Sync,
{
    let bad = |name, value, expected| OrbitError::Option {
        name,
        value,
        expected,
    };
    if options.points == 0 {
        return Err(bad("points", 0.0, ">= 1"));
    }
    for (name, v) in [("from", options.from), ("to", options.to)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(name, v, "finite and > 0"));
        }
    }
    for (name, v) in [
        ("rtol", options.rtol),
        ("transient_rtol", options.transient_rtol),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(name, v, "finite and > 0"));
        }
    }
    let faulty = options.fault.filter(|f| f.degree > 0.0);
    let mut jobs = Vec::new();
    for v in sweep_values(options) {
        let speed = match options.variable {
            SweepVariable::Omega1 => Speed::Omega1(v),
            SweepVariable::InputRpm => Speed::InputRpm(v),
        };
        // Build the models up front so parameter errors surface before the sweep.
        jobs.push(GearModel::new(params.clone(), speed, None)?);
        if let Some(f) = faulty {
            jobs.push(GearModel::new(params.clone(), speed, Some(f))?);
        }
    }
    // Check the lengths on the first model (the same for spans in T1).
    if let Some(model) = jobs.first() {
        let transient_s = options.transient.seconds(model);
        if transient_s.is_nan() || transient_s < 0.0 {
            return Err(bad("transient", transient_s, "a duration >= 0"));
        }
        let strobes = options.record.seconds(model) / options.strobe.period_s(model);
        if strobes.is_nan() || strobes < 2.0 {
            return Err(bad("record", strobes, "at least two strobe periods"));
        }
    }
    if options.lockstep {
        use super::ensemble::{sweep_lockstep, PolyMath};
        return Ok(sweep_lockstep::<PolyMath>(jobs, options, &progress));
    }
    Ok(jobs
        .par_iter()
        .map(|model| {
            let point = sweep_point(model, options);
            progress();
            point
        })
        .collect())
}

/// One point of a sweep: transient, then strobes only (no stops, no time
/// series), then classification.
pub fn sweep_point(model: &GearModel, options: &BifurcationOptions) -> BifurcationPoint {
    let mut point = BifurcationPoint {
        omega1: model.omega1(),
        input_speed_rpm: model.input_speed_rpm(),
        faulty: model.fault_pulse().is_some(),
        x1_over_b1: Vec::new(),
        x2_over_b2: Vec::new(),
        class: None,
        distinct_points: 0,
        zero_one_k: None,
        error: None,
        steps: 0,
        rejected_steps: 0,
        rhs_evaluations: 0,
    };
    if let Err(e) = run_point(model, options, &mut point) {
        point.error = Some(e.to_string());
        point.x1_over_b1.clear();
        point.x2_over_b2.clear();
    }
    point
}

fn run_point(
    model: &GearModel,
    options: &BifurcationOptions,
    point: &mut BifurcationPoint,
) -> Result<(), OrbitError> {
    let strobe_s = options.strobe.period_s(model);
    let transient_s = options.transient.seconds(model);
    let strobes = (options.record.seconds(model) / strobe_s).round() as usize;
    if strobes < 2 || transient_s.is_nan() || transient_s < 0.0 {
        return Err(OrbitError::Option {
            name: "record",
            value: strobes as f64,
            expected: "at least two strobes and a transient >= 0",
        });
    }
    let k0 = (transient_s / strobe_s).ceil();
    let k0_index = k0 as usize;
    let transient_rtol = options.transient_rtol.max(options.rtol);
    let scale = dimensionless_scale(model);
    let to_point = |y: &[f64; 4]| -> [f64; 4] { std::array::from_fn(|i| y[i] * scale[i]) };
    let mut transient = Dopri5::new(
        model,
        0.0,
        model.static_equilibrium(),
        StepperOptions::new(model.tolerances(transient_rtol, DEFAULT_ATOL_B1)),
    )?;
    let t_record = k0 * strobe_s;
    let detector = options
        .periodic_shortcut
        .then(|| ReturnDetector::new(model, strobe_s, options.max_period))
        .flatten();
    let mut y_record = None;
    // Work of transient steppers replaced by a tightened one.
    let mut earlier = IntegratorStats::default();
    if let Some(mut det) = detector.clone() {
        // The tightening probe (only when the record's rtol is tighter).
        let mut probe = (transient_rtol > options.rtol)
            .then(|| det.with_tolerance(SHORTCUT_PROBE_TOLERANCE_B1));
        // The strobe at which the transient tightens, once the probe
        // accepted a period and the shortcut did not confirm one for as
        // many strobes again.
        let mut tighten_at: Option<usize> = None;
        // Strobe the transient; on a confirmed period Q, integrate on to
        // the next strobe index congruent to k0 mod Q and start the record
        // there (the same state as at k0 on a Q-periodic orbit).
        let mut target: Option<usize> = None;
        let mut k = 1usize;
        let mut y = [0.0; 4];
        'transient: while k < k0_index && transient.t() < t_record {
            transient.step(t_record)?;
            while k < k0_index && (k as f64) * strobe_s <= transient.t() {
                let ts = k as f64 * strobe_s;
                if !transient.dense_into(ts, &mut y) {
                    y = *transient.state();
                }
                if target == Some(k) {
                    y_record = Some(y);
                    break;
                }
                if target.is_none() {
                    let p = to_point(&y);
                    if let Some(q) = det.push(p) {
                        target = Some(k + (k0_index - k) % q);
                        if target == Some(k) {
                            y_record = Some(y);
                            break;
                        }
                    } else if tighten_at == Some(k) {
                        // Periodic at the probe's tolerance, not at the
                        // shortcut's: go on from this strobe at the
                        // record's rtol.
                        tighten_at = None;
                        let s = transient.stats();
                        earlier.accepted_steps += s.accepted_steps;
                        earlier.rejected_steps += s.rejected_steps;
                        earlier.rhs_evaluations += s.rhs_evaluations;
                        transient = Dopri5::new(
                            model,
                            ts,
                            y,
                            StepperOptions::new(model.tolerances(options.rtol, DEFAULT_ATOL_B1)),
                        )?;
                        k += 1;
                        continue 'transient;
                    } else if let Some(q) = probe.as_mut().and_then(|d| d.push(p)) {
                        tighten_at = Some(k + probe.as_ref().map_or(0, |d| d.run_needed(q)));
                        probe = None;
                    }
                }
                k += 1;
            }
            if y_record.is_some() {
                break;
            }
        }
    }
    let y_record = match y_record {
        Some(y) => y,
        None => {
            transient.advance_to(t_record)?;
            *transient.state()
        }
    };
    let mut stepper = Dopri5::new(
        model,
        t_record,
        y_record,
        StepperOptions::new(model.tolerances(options.rtol, DEFAULT_ATOL_B1)),
    )?;
    let mut section: Vec<[f64; 4]> = Vec::with_capacity(strobes);
    let t_last = (k0 + (strobes - 1) as f64) * strobe_s;
    let mut det = detector;
    let mut lag = None;
    let mut y = [0.0; 4];
    // Strobes of the record by dense output, until done or a period is
    // confirmed; then the rest repeats the last period.
    while section.len() < strobes && lag.is_none() {
        let ts = (k0 + section.len() as f64) * strobe_s;
        while stepper.t() < ts {
            stepper.step(t_last)?;
        }
        if !stepper.dense_into(ts, &mut y) {
            y = *stepper.state();
        }
        let p = to_point(&y);
        section.push(p);
        lag = det.as_mut().and_then(|d| d.push(p));
    }
    if let Some(q) = lag {
        while section.len() < strobes {
            section.push(section[section.len() - q]);
        }
    }
    let (a, b) = (transient.stats(), stepper.stats());
    point.steps = earlier.accepted_steps + a.accepted_steps + b.accepted_steps;
    point.rejected_steps = earlier.rejected_steps + a.rejected_steps + b.rejected_steps;
    point.rhs_evaluations = earlier.rhs_evaluations + a.rhs_evaluations + b.rhs_evaluations;
    finish_point(model, options, &section, point, Trig::Std);
    Ok(())
}

/// The strobed series and the classification of a point from its record
/// section (scaled states, [`dimensionless_scale`]); shared by
/// [`sweep_point`] and the lockstep ensemble.
pub(crate) fn finish_point(
    model: &GearModel,
    options: &BifurcationOptions,
    section: &[[f64; 4]],
    point: &mut BifurcationPoint,
    trig: Trig,
) {
    let scale = dimensionless_scale(model);
    let b2 = model.params().stages[1].half_backlash_m;
    point.x1_over_b1 = section.iter().map(|p| p[0]).collect();
    point.x2_over_b2 = section
        .iter()
        .map(|p| p[2] * scale[2].recip() / b2)
        .collect();
    let spread = (0..4)
        .map(|i| {
            let (lo, hi) = section
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                    (l.min(p[i]), h.max(p[i]))
                });
            hi - lo
        })
        .fold(0.0, f64::max);
    // A period-1 section has zero spread: floor the tolerance.
    let tolerance = (options.period_tolerance_rel * spread).max(MIN_PERIOD_TOLERANCE_B1);
    let c = classify_poincare_with(
        section,
        &PoincareOptions {
            tolerance,
            max_period: options.max_period,
            ..PoincareOptions::default()
        },
        trig,
    );
    match c {
        Ok(c) => {
            point.class = Some(c.regime.into());
            point.zero_one_k = c.zero_one_k;
            point.distinct_points = match c.regime {
                super::analysis::Regime::Periodic { period } => period,
                _ => distinct_points(section, tolerance, section.len()),
            };
        }
        // Too few strobes for the 0-1 test: leave the class open.
        Err(_) => point.distinct_points = distinct_points(section, tolerance, section.len()),
    }
}

/// Return distance below which a period is accepted whatever the
/// contraction, units of b1 (dimensionless): the shortcut's floor, a
/// hundredth of [`SHORTCUT_RETURN_TOLERANCE_B1`].
const SHORTCUT_CONVERGED_B1: f64 = 0.01 * SHORTCUT_RETURN_TOLERANCE_B1;

/// Finds a strobe period that is a whole number of forcing periods: keeps
/// the last `max_period` strobe points and, per lag `Q` (a multiple of the
/// strobes per forcing period, up to `max_period`), counts the consecutive
/// strobes that return within [`SHORTCUT_RETURN_TOLERANCE_B1`] of the point
/// `Q` strobes earlier. A return distance `d` is not the distance to the
/// attractor when the orbit contracts slowly (a Floquet multiplier `mu`
/// near 1 per period leaves `d mu / (1 - mu)` to go), so a run is accepted
/// only when that estimate, with `mu` measured over the run, is within the
/// tolerance, or `d` is below [`SHORTCUT_CONVERGED_B1`]. Near-returns of a
/// chaotic orbit grow and those of a quasi-periodic one do not shrink:
/// neither is accepted.
#[derive(Debug, Clone)]
pub(crate) struct ReturnDetector {
    /// Strobes per forcing period.
    per_forcing: usize,
    /// Consecutive returns required at every lag (before the one period).
    confirm: usize,
    /// Return tolerance, b1 ([`SHORTCUT_RETURN_TOLERANCE_B1`] unless
    /// [`Self::with_tolerance`] set another).
    tolerance: f64,
    history: Vec<[f64; 4]>,
    /// Per lag index (lag = (index + 1) per_forcing): consecutive returns
    /// and the return distance at the start of the run.
    runs: Vec<(usize, f64)>,
    pushed: usize,
}

impl ReturnDetector {
    /// `None` when the forcing period is not a whole number of strobes.
    pub(crate) fn new(model: &GearModel, strobe_s: f64, max_period: usize) -> Option<Self> {
        let ratio = model.forcing_period_s() / strobe_s;
        let per_forcing = ratio.round();
        if !(per_forcing >= 1.0 && (ratio - per_forcing).abs() < 1e-9 * ratio) {
            return None;
        }
        let per_forcing = per_forcing as usize;
        let lags = max_period / per_forcing;
        if lags == 0 {
            return None;
        }
        let confirm_strobes = SHORTCUT_CONFIRM_T1 * model.mesh_period_s(0) / strobe_s;
        Some(Self {
            per_forcing,
            confirm: confirm_strobes.ceil() as usize,
            tolerance: SHORTCUT_RETURN_TOLERANCE_B1,
            history: vec![[0.0; 4]; lags * per_forcing],
            runs: vec![(0, 0.0); lags],
            pushed: 0,
        })
    }

    /// The same detector, empty, with another return tolerance (b1); the
    /// converged floor scales with it.
    pub(crate) fn with_tolerance(&self, tolerance_b1: f64) -> Self {
        Self {
            tolerance: tolerance_b1,
            history: vec![[0.0; 4]; self.history.len()],
            runs: vec![(0, 0.0); self.runs.len()],
            pushed: 0,
            ..*self
        }
    }

    /// Consecutive returns a period of `lag` strobes needs.
    pub(crate) fn run_needed(&self, lag: usize) -> usize {
        self.confirm.max(lag)
    }

    /// Adds the next strobe point; returns the smallest accepted lag.
    pub(crate) fn push(&mut self, p: [f64; 4]) -> Option<usize> {
        let len = self.history.len();
        let cur = self.pushed % len;
        let far2 = self.tolerance * self.tolerance * (1.0 + 1e-12);
        let mut found = None;
        for (j, (run, d_first)) in self.runs.iter_mut().enumerate() {
            let lag = (j + 1) * self.per_forcing;
            if self.pushed < lag {
                break;
            }
            // (pushed - lag) mod len without a division per lag (lag <= len).
            let old = &self.history[if cur >= lag {
                cur - lag
            } else {
                cur + len - lag
            }];
            let d2 = (0..4)
                .map(|i| (p[i] - old[i]) * (p[i] - old[i]))
                .sum::<f64>();
            // Far returns skip the square root: d2 above tolerance^2 with a
            // margin means d = sqrt(d2) > tolerance, as the test below.
            if d2 > far2 {
                *run = 0;
                continue;
            }
            let d = d2.sqrt();
            if d > self.tolerance {
                *run = 0;
                continue;
            }
            if *run == 0 {
                *d_first = d;
            }
            *run += 1;
            if found.is_some() || *run < self.confirm.max(lag) {
                continue;
            }
            let converged =
                d <= SHORTCUT_CONVERGED_B1 * (self.tolerance / SHORTCUT_RETURN_TOLERANCE_B1) || {
                    // Contraction per lag over the run (run - 1 strobes).
                    let periods = (*run - 1) as f64 / lag as f64;
                    let mu = (d / *d_first).powf(1.0 / periods);
                    mu < 1.0 && d * mu / (1.0 - mu) <= self.tolerance
                };
            if converged {
                found = Some(lag);
            }
        }
        self.history[self.pushed % len] = p;
        self.pushed += 1;
        found
    }
}
