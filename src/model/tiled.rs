//! The steady state of a recording stored as dense-output pieces: the
//! healthy orbit over its own forcing period and, with a broken tooth, one
//! window per pulse on it (issue 13, the recording path's shortcut).
//!
//! Between two passes of the broken tooth the faulty model's equations are
//! the healthy model's: they differ only while the pulse is on. Where the
//! healthy orbit is periodic and attracting, what a pulse leaves decays
//! (the slowest mode by e^-1 in ~0.01 s on the seed bench) and the
//! trajectory rejoins the healthy orbit long before the next pulse (one
//! turn of the faulty gear, 4.1 s at 35 r/min). So instead of a transient
//! and a whole faulty forcing period (60 T1), [`TiledOrbit::build`]
//! integrates the transient, one healthy period (4 T1) and one window per
//! pulse of the faulty period, from the healthy state at the pulse's start
//! until the state is back on the healthy orbit within
//! [`PERIODICITY_TOLERANCE`] for a whole mesh period of the faulty stage.
//! Every later sample is evaluated on those pieces at its phase
//! ([`TiledOrbit::walker`]). The same check as the full forcing period's
//! (`simulate::observe_on_grid_periodic`), applied piecewise: the result
//! differs from a full integration by the integrator's error plus at most
//! the tolerance (tests/suite/model_tiled.rs measures it against rtol 1e-10).
//! The project's validation does the same for its simulations
//! (`diagnose::windowed`).
//!
//! When the healthy orbit does not return within a few periods, or a
//! window does not settle before the next pulse, [`TiledOrbit::build`]
//! returns `None` and the caller falls back to the full forcing period.

use super::dynamics::GearModel;
use super::integrator::{Dopri5, IntegratorStats, StepperOptions, Tolerances};
use super::simulate::{
    PERIODICITY_TOLERANCE, PERIODIC_INITIAL_TRANSIENT_MAX_S, PERIODIC_INITIAL_TRANSIENT_T1,
};
use super::ModelError;

/// Healthy periods tried after the transient before giving up on a tiled
/// steady state (dimensionless): a response that has not returned by then
/// is left to the full forcing period's check (which keeps trying) or the
/// full integration.
pub const HEALTHY_ATTEMPTS: usize = 8;

/// A fault window ends once the state has stayed within
/// [`PERIODICITY_TOLERANCE`] of the healthy orbit at every step end for
/// this many mesh periods of the faulty stage after the pulse (dimensionless):
/// a perturbation passing near zero in every component at one instant is
/// not taken for a decayed one.
pub const WINDOW_SETTLE_MESH_PERIODS: f64 = 1.0;

/// One accepted step's dense output, as [`super::integrator::DenseSegment`]
/// with the reciprocal of the step kept (a multiplication per sample
/// instead of a division: theta differs by at most an ulp).
#[derive(Debug, Clone, Copy)]
struct Seg {
    t_start: f64,
    t_end: f64,
    inv_h: f64,
    r: [[f64; 4]; 5],
}

impl Seg {
    fn of(stepper: &Dopri5<&GearModel, 4>) -> Option<Self> {
        let d = stepper.dense_segment()?;
        let (h, r) = d.coefficients();
        Some(Self {
            t_start: d.t_start,
            t_end: d.t_end,
            inv_h: 1.0 / h,
            r: *r,
        })
    }

    #[inline(always)]
    fn eval_into(&self, t: f64, out: &mut [f64; 4]) {
        let theta = (t - self.t_start) * self.inv_h;
        let theta1 = 1.0 - theta;
        let r = &self.r;
        // r0 + theta (r1 + theta1 (r2 + theta (r3 + theta1 r4))) per
        // component, evaluated row by row (whole rows of four: one vector
        // operation each with AVX2, where the per-component nesting
        // compiled to scalar code); the same operations in the same order.
        let mut acc: [f64; 4] = std::array::from_fn(|i| r[3][i] + theta1 * r[4][i]);
        acc = std::array::from_fn(|i| r[2][i] + theta * acc[i]);
        acc = std::array::from_fn(|i| r[1][i] + theta1 * acc[i]);
        *out = std::array::from_fn(|i| r[0][i] + theta * acc[i]);
    }
}

/// One pulse's window: the dense output from the pulse's start until the
/// state is back on the healthy orbit.
#[derive(Debug, Clone)]
struct Window {
    start_s: f64,
    end_s: f64,
    segments: Vec<Seg>,
}

/// The stored steady state of a periodic recording.
#[derive(Debug, Clone)]
pub struct TiledOrbit {
    /// Every step from t = 0 to `prefix_end_s` (the transient and the
    /// healthy period, whose steps are the suffix `healthy_from..`).
    prefix: Vec<Seg>,
    prefix_end_s: f64,
    healthy_from: usize,
    /// Start of the stored healthy period, s, and its length (the healthy
    /// forcing period).
    healthy_start_s: f64,
    healthy_period_s: f64,
    /// Faulty forcing period, s, and its origin (the first window's start);
    /// no windows when healthy.
    period_s: f64,
    origin_s: f64,
    windows: Vec<Window>,
    /// Largest scaled distance of the healthy return check.
    pub return_distance: f64,
    /// Integrator work.
    pub stats: IntegratorStats,
}

fn distance(scale: &[f64; 4], a: &[f64; 4], b: &[f64; 4]) -> f64 {
    (0..4)
        .map(|i| ((a[i] - b[i]) * scale[i]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Evaluates `segments` (in time order, covering `t`) at `t`, starting the
/// search at `*k` (monotonic callers move it forward only).
#[inline(always)]
fn eval_at(segments: &[Seg], k: &mut usize, t: f64, y: &mut [f64; 4]) {
    let last = segments.len() - 1;
    if t < segments[*k].t_start {
        *k = segments.partition_point(|s| s.t_end < t).min(last);
    }
    while *k < last && segments[*k].t_end < t {
        *k += 1;
    }
    segments[*k].eval_into(t, y);
}

impl TiledOrbit {
    /// Integrates `model` from its static equilibrium at t = 0 and stores
    /// its steady state as pieces, or `None` when it is not periodic
    /// within the limits above (or the record, up to `end_s`, is too short
    /// for the shortcut to pay).
    ///
    /// # Errors
    /// [`ModelError::Integration`] for a failed integration.
    pub fn build(
        model: &GearModel,
        tolerances: Tolerances<4>,
        end_s: f64,
    ) -> Result<Option<Self>, ModelError> {
        let healthy_period_s = model.healthy_forcing_period_s();
        let period_s = model.forcing_period_s();
        let pulse = model.fault_pulse();
        let scale = super::orbit::dimensionless_scale(model);
        let mut stepper = Dopri5::new(
            model,
            0.0,
            model.static_equilibrium(),
            StepperOptions::new(tolerances),
        )?;
        let t_init = (PERIODIC_INITIAL_TRANSIENT_T1 * model.mesh_period_s(0))
            .min(PERIODIC_INITIAL_TRANSIENT_MAX_S);
        if t_init + 2.0 * period_s.max(healthy_period_s) > end_s {
            return Ok(None);
        }
        let mut prefix: Vec<Seg> = Vec::new();
        let push_steps = |stepper: &mut Dopri5<&GearModel, 4>,
                          target: f64,
                          out: &mut Vec<Seg>|
         -> Result<(), ModelError> {
            while stepper.t() < target {
                stepper.step(target)?;
                if let Some(seg) = Seg::of(stepper) {
                    out.push(seg);
                }
            }
            Ok(())
        };
        // Phase A: a pulse-free healthy period that returns.
        let mut t0 = t_init;
        let mut found = None;
        for _ in 0..HEALTHY_ATTEMPTS {
            if let Some(p) = pulse {
                // Skip a pulse overlapping [t0, t0 + Ph]: start after it.
                let on = p.is_on(t0);
                let next = p.next_edge(t0);
                if on {
                    t0 = next;
                } else if next < t0 + healthy_period_s {
                    t0 = p.next_edge(next);
                }
                if p.next_edge(t0) < t0 + healthy_period_s {
                    // The gap between pulses is shorter than a healthy
                    // period: no pulse-free period to store.
                    return Ok(None);
                }
            }
            if t0 + healthy_period_s + period_s > end_s {
                break;
            }
            push_steps(&mut stepper, t0, &mut prefix)?;
            let y0 = *stepper.state();
            let from = prefix.len();
            push_steps(&mut stepper, t0 + healthy_period_s, &mut prefix)?;
            let d = distance(&scale, stepper.state(), &y0);
            if d <= PERIODICITY_TOLERANCE && prefix.len() > from {
                found = Some((t0, from, d));
                break;
            }
            t0 += healthy_period_s;
        }
        let Some((healthy_start_s, healthy_from, return_distance)) = found else {
            return Ok(None);
        };
        let prefix_end_s = healthy_start_s + healthy_period_s;
        let mut tiled = Self {
            prefix,
            prefix_end_s,
            healthy_from,
            healthy_start_s,
            healthy_period_s,
            period_s,
            origin_s: prefix_end_s,
            windows: Vec::new(),
            return_distance,
            stats: IntegratorStats::default(),
        };
        // Phase B: one window per pulse of the faulty period.
        if let Some(p) = pulse {
            let stage = model.fault_stage().unwrap_or(0);
            let settle_s = WINDOW_SETTLE_MESH_PERIODS * model.mesh_period_s(stage);
            let mut start = if p.is_on(prefix_end_s) {
                // Cannot be: [t0, t0 + Ph] is pulse-free and the pulse is
                // right-continuous; be safe.
                return Ok(None);
            } else {
                p.next_edge(prefix_end_s)
            };
            tiled.origin_s = start;
            let mut k = 0;
            let mut yh = [0.0; 4];
            while start < tiled.origin_s + period_s * (1.0 - 1e-12) {
                let next_pulse = p.next_edge(p.next_edge(start));
                tiled.healthy_at(start, &mut k, &mut yh);
                stepper.reset(start, yh)?;
                let mut segments = Vec::new();
                let pulse_end = p.next_edge(start);
                let mut settled_since = f64::NAN;
                let mut end = None;
                let mut kh = 0;
                while stepper.t() < next_pulse {
                    stepper.step(next_pulse)?;
                    if let Some(seg) = Seg::of(&stepper) {
                        segments.push(seg);
                    }
                    let t = stepper.t();
                    if t <= pulse_end {
                        continue;
                    }
                    tiled.healthy_at(t, &mut kh, &mut yh);
                    if distance(&scale, stepper.state(), &yh) <= PERIODICITY_TOLERANCE {
                        if settled_since.is_nan() {
                            settled_since = t;
                        }
                        if t - settled_since >= settle_s {
                            end = Some(t);
                            break;
                        }
                    } else {
                        settled_since = f64::NAN;
                    }
                }
                let Some(end_s) = end else {
                    return Ok(None);
                };
                tiled.windows.push(Window {
                    start_s: start,
                    end_s,
                    segments,
                });
                start = next_pulse;
            }
        }
        tiled.stats = stepper.stats();
        Ok(Some(tiled))
    }

    /// The state on the stored healthy period at `t` (any `t` >= its start).
    #[inline]
    fn healthy_at(&self, t: f64, k: &mut usize, y: &mut [f64; 4]) {
        let tau =
            self.healthy_start_s + (t - self.healthy_start_s).rem_euclid(self.healthy_period_s);
        eval_at(&self.prefix[self.healthy_from..], k, tau, y);
    }

    /// Where the integrated part ends, s: samples up to it come from the
    /// integration itself.
    pub fn prefix_end_s(&self) -> f64 {
        self.prefix_end_s
    }

    /// Fault windows stored (one per pulse of the forcing period).
    pub fn window_count(&self) -> usize {
        self.windows.len()
    }

    /// Longest window, s.
    pub fn longest_window_s(&self) -> f64 {
        self.windows
            .iter()
            .map(|w| w.end_s - w.start_s)
            .fold(0.0, f64::max)
    }

    /// A cursor evaluating the steady state at increasing times.
    pub fn walker(&self) -> Walker<'_> {
        Walker {
            orbit: self,
            k_prefix: 0,
            k_healthy: 0,
            healthy_wraps: 0.0,
            period_wraps: 0.0,
            piece: Piece::Healthy,
            k_window: 0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Piece {
    Healthy,
    Window(usize),
}

/// Evaluates a [`TiledOrbit`] at non-decreasing times.
#[derive(Debug, Clone)]
pub struct Walker<'a> {
    orbit: &'a TiledOrbit,
    k_prefix: usize,
    k_healthy: usize,
    /// Whole healthy periods between its start and the current sample.
    healthy_wraps: f64,
    /// Whole faulty periods between the origin and the current sample.
    period_wraps: f64,
    piece: Piece,
    k_window: usize,
}

impl Walker<'_> {
    /// The state at `t` (not before the previous call's `t`).
    #[inline(always)]
    pub fn state_at(&mut self, t: f64, y: &mut [f64; 4]) {
        let o = self.orbit;
        if t <= o.prefix_end_s {
            eval_at(&o.prefix, &mut self.k_prefix, t, y);
            return;
        }
        let mut tau = t;
        if !o.windows.is_empty() && t >= o.origin_s {
            // The phase in the faulty period, as wraps counted (the sample
            // step is far below the period).
            let mut phase = t - self.period_wraps * o.period_s;
            if phase >= o.origin_s + o.period_s {
                self.period_wraps = ((t - o.origin_s) / o.period_s).floor();
                phase = t - self.period_wraps * o.period_s;
                self.piece = Piece::Healthy;
            }
            let phase = phase.max(o.origin_s);
            // Which window, if any, holds the phase (windows are in order
            // and few: the pulses of one forcing period).
            let j = o
                .windows
                .iter()
                .position(|w| phase >= w.start_s && phase < w.end_s);
            if let Some(j) = j {
                if self.piece != Piece::Window(j) {
                    self.piece = Piece::Window(j);
                    self.k_window = 0;
                }
                let w = &o.windows[j];
                eval_at(&w.segments, &mut self.k_window, phase.min(w.end_s), y);
                return;
            }
            self.piece = Piece::Healthy;
            tau = phase;
        }
        // On the healthy orbit at the phase of tau.
        let h0 = o.healthy_start_s;
        let p = o.healthy_period_s;
        let mut phase = tau - self.healthy_wraps * p;
        if !(phase >= h0 && phase <= h0 + p) {
            self.healthy_wraps = ((tau - h0) / p).floor();
            phase = tau - self.healthy_wraps * p;
            self.k_healthy = 0;
        }
        let phase = phase.clamp(h0, h0 + p);
        eval_at(&o.prefix[o.healthy_from..], &mut self.k_healthy, phase, y);
    }
}
