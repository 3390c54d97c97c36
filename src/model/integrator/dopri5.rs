//! Dormand-Prince 5(4) with FSAL, a PI step-size controller, dense output
//! and exact landing on known discontinuities.
//!
//! Tableau: J. R. Dormand and P. J. Prince, "A family of embedded
//! Runge-Kutta formulae", J. Comput. Appl. Math. 6 (1980) 19-26, as printed in
//! E. Hairer, S. P. Norsett, G. Wanner, *Solving Ordinary Differential
//! Equations I*, 2nd ed., Springer 1993 (HNW I), Table II.5.2. Error
//! coefficients, PI controller constants, initial-step heuristic and the
//! continuous extension follow Hairer's reference code `dopri5.f`
//! (version of 2004, <http://www.unige.ch/~hairer/software.html>), whose
//! coefficients are reproduced here as exact rationals.

use super::{IntegratorError, IntegratorStats, OdeSystem, StepperOptions, StopReason};

// Nodes c_i.
pub(crate) const C2: f64 = 1.0 / 5.0;
pub(crate) const C3: f64 = 3.0 / 10.0;
pub(crate) const C4: f64 = 4.0 / 5.0;
pub(crate) const C5: f64 = 8.0 / 9.0;
// c6 = c7 = 1.

// Coupling coefficients a_ij.
pub(crate) const A21: f64 = 1.0 / 5.0;
pub(crate) const A31: f64 = 3.0 / 40.0;
pub(crate) const A32: f64 = 9.0 / 40.0;
pub(crate) const A41: f64 = 44.0 / 45.0;
pub(crate) const A42: f64 = -56.0 / 15.0;
pub(crate) const A43: f64 = 32.0 / 9.0;
pub(crate) const A51: f64 = 19372.0 / 6561.0;
pub(crate) const A52: f64 = -25360.0 / 2187.0;
pub(crate) const A53: f64 = 64448.0 / 6561.0;
pub(crate) const A54: f64 = -212.0 / 729.0;
pub(crate) const A61: f64 = 9017.0 / 3168.0;
pub(crate) const A62: f64 = -355.0 / 33.0;
pub(crate) const A63: f64 = 46732.0 / 5247.0;
pub(crate) const A64: f64 = 49.0 / 176.0;
pub(crate) const A65: f64 = -5103.0 / 18656.0;
// Fifth-order weights b_i = a_7i (first same as last).
pub(crate) const A71: f64 = 35.0 / 384.0;
pub(crate) const A73: f64 = 500.0 / 1113.0;
pub(crate) const A74: f64 = 125.0 / 192.0;
pub(crate) const A75: f64 = -2187.0 / 6784.0;
pub(crate) const A76: f64 = 11.0 / 84.0;
// Error coefficients e_i = b_i - bhat_i (dopri5.f E1..E7).
pub(crate) const E1: f64 = 71.0 / 57600.0;
pub(crate) const E3: f64 = -71.0 / 16695.0;
pub(crate) const E4: f64 = 71.0 / 1920.0;
pub(crate) const E5: f64 = -17253.0 / 339200.0;
pub(crate) const E6: f64 = 22.0 / 525.0;
pub(crate) const E7: f64 = -1.0 / 40.0;
// Continuous extension (dopri5.f D1..D7), order 4 dense output.
pub(crate) const D1: f64 = -12715105075.0 / 11282082432.0;
pub(crate) const D3: f64 = 87487479700.0 / 32700410799.0;
pub(crate) const D4: f64 = -10690763975.0 / 1880347072.0;
pub(crate) const D5: f64 = 701980252875.0 / 199316789632.0;
pub(crate) const D6: f64 = -1453857185.0 / 822651844.0;
pub(crate) const D7: f64 = 69997945.0 / 29380423.0;

/// Safety factor on the new step (dopri5.f `SAFE`).
pub(crate) const SAFETY: f64 = 0.9;
/// Largest step decrease: h_new >= FAC_MIN h (dopri5.f `FAC1`).
pub(crate) const FAC_MIN: f64 = 0.2;
/// Largest step increase: h_new <= FAC_MAX h (dopri5.f `FAC2`).
pub(crate) const FAC_MAX: f64 = 10.0;
/// PI (Gustafsson) controller: weight of the previous error, dopri5.f
/// `BETA` = 0.04; the current error enters with exponent 1/5 - 0.75 BETA
/// (HNW II, sec. IV.2, eq. 2.43c; HNW I, sec. II.4).
pub(crate) const BETA: f64 = 0.04;
/// Exponent of the current error in the PI controller.
pub(crate) const EXPO1: f64 = 0.2 - BETA * 0.75;
/// Lower bound on the remembered previous error (dopri5.f `FACOLD`).
pub(crate) const FACOLD_MIN: f64 = 1e-4;
/// Order used by the initial-step heuristic (dopri5.f `IORD`).
pub(crate) const ORDER: i32 = 5;
/// A step that would end within this fraction of the step size short of a
/// target (stop time or discontinuity) is stretched to land on it, so no
/// sliver steps are left (dimensionless).
pub(crate) const STRETCH: f64 = 0.01;
/// Distance to a target below which the integrator snaps onto it without a
/// step, in units of `f64::EPSILON * max(|t|, 1)`.
pub(crate) const SNAP_ULPS: f64 = 16.0;

/// The dense output (order 4) of one accepted Dormand-Prince step, valid on
/// `[t_start, t_end]`; evaluates exactly as [`Dopri5::dense_into`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DenseSegment<const N: usize> {
    /// Start of the step.
    pub t_start: f64,
    /// End of the step (where the stepper landed: `t_start + h` up to the
    /// landing on a target).
    pub t_end: f64,
    h: f64,
    rcont: [[f64; N]; 5],
}

impl<const N: usize> DenseSegment<N> {
    /// The step size and the continuous extension's coefficients: the state
    /// at `t_start + theta h` is `r[0] + theta (r[1] + (1 - theta) (r[2] +
    /// theta (r[3] + (1 - theta) r[4])))`, as [`DenseSegment::eval_into`]
    /// evaluates it.
    pub fn coefficients(&self) -> (f64, &[[f64; N]; 5]) {
        (self.h, &self.rcont)
    }

    /// The interpolated state at `t` (meant for `t` in `[t_start, t_end]`;
    /// outside it the polynomial is extrapolated).
    #[inline]
    pub fn eval_into(&self, t: f64, out: &mut [f64; N]) {
        let theta = (t - self.t_start) / self.h;
        let theta1 = 1.0 - theta;
        let r = &self.rcont;
        for i in 0..N {
            out[i] = r[0][i]
                + theta * (r[1][i] + theta1 * (r[2][i] + theta * (r[3][i] + theta1 * r[4][i])));
        }
    }
}

/// An adaptive Dormand-Prince 5(4) stepper owning its system and state.
///
/// ```
/// use gearfault::model::integrator::{Dopri5, OdeSystem, StepperOptions, Tolerances};
/// struct Decay;
/// impl OdeSystem<1> for Decay {
///     fn rhs(&self, _t: f64, y: &[f64; 1], dy: &mut [f64; 1]) { dy[0] = -y[0]; }
/// }
/// let opts = StepperOptions::new(Tolerances::uniform(1e-10, 1e-12));
/// let mut s = Dopri5::new(Decay, 0.0, [1.0], opts).unwrap();
/// s.advance_to(1.0).unwrap();
/// assert!((s.state()[0] - (-1.0f64).exp()).abs() < 1e-9);
/// ```
#[derive(Debug, Clone)]
pub struct Dopri5<S, const N: usize> {
    system: S,
    options: StepperOptions<N>,
    t: f64,
    y: [f64; N],
    /// f(t, y), right-side value at a discontinuity.
    k1: [f64; N],
    /// Proposed next step size.
    h: f64,
    facold: f64,
    reject_last: bool,
    next_disc: Option<f64>,
    /// Dense output of the last accepted step, valid on [t_old, t].
    t_old: f64,
    h_old: f64,
    rcont: [[f64; N]; 5],
    stats: IntegratorStats,
}

impl<S: OdeSystem<N>, const N: usize> Dopri5<S, N> {
    /// A stepper at `(t0, y0)`.
    ///
    /// # Errors
    /// [`IntegratorError::BadOption`] for non-positive tolerances or step
    /// limits, [`IntegratorError::NonFinite`] when `y0` or `f(t0, y0)` is not
    /// finite.
    pub fn new(
        system: S,
        t0: f64,
        y0: [f64; N],
        options: StepperOptions<N>,
    ) -> Result<Self, IntegratorError> {
        let tol = &options.tolerances;
        let bad = |name, value, expected| {
            Err(IntegratorError::BadOption {
                name,
                value,
                expected,
            })
        };
        if !(tol.rtol.is_finite() && tol.rtol >= 0.0) {
            return bad("rtol", tol.rtol, "finite and >= 0");
        }
        for &a in &tol.atol {
            if !(a.is_finite() && a >= 0.0) {
                return bad("atol", a, "finite and >= 0");
            }
        }
        if tol.rtol == 0.0 && tol.atol.contains(&0.0) {
            return bad("rtol", 0.0, "> 0 when some atol is 0");
        }
        if options.max_step.is_nan() || options.max_step <= 0.0 {
            return bad("max_step", options.max_step, "> 0");
        }
        if !(options.min_step_rel >= 0.0 && options.min_step_abs > 0.0) {
            return bad("min_step", options.min_step_abs, "> 0");
        }
        if let Some(h) = options.initial_step {
            if !(h.is_finite() && h > 0.0) {
                return bad("initial_step", h, "finite and > 0");
            }
        }
        if !t0.is_finite() {
            return bad("t0", t0, "finite");
        }
        let mut s = Self {
            system,
            options,
            t: t0,
            y: y0,
            k1: [0.0; N],
            h: 0.0,
            facold: FACOLD_MIN,
            reject_last: false,
            next_disc: None,
            t_old: t0,
            h_old: 0.0,
            rcont: [[0.0; N]; 5],
            stats: IntegratorStats::default(),
        };
        s.reset(t0, y0)?;
        Ok(s)
    }

    /// Restarts from `(t, y)`: re-evaluates the derivative, forgets the
    /// controller history and the dense output, keeps the counters. Call it
    /// after changing the system through [`Dopri5::system_mut`].
    ///
    /// # Errors
    /// [`IntegratorError::NonFinite`] when `y` or `f(t, y)` is not finite.
    pub fn reset(&mut self, t: f64, y: [f64; N]) -> Result<(), IntegratorError> {
        self.t = t;
        self.y = y;
        self.t_old = t;
        self.h_old = 0.0;
        self.facold = FACOLD_MIN;
        self.reject_last = false;
        self.system.rhs(t, &y, &mut self.k1);
        self.stats.rhs_evaluations += 1;
        if !all_finite(&y) || !all_finite(&self.k1) {
            return Err(IntegratorError::NonFinite {
                t,
                state: y.to_vec(),
            });
        }
        self.next_disc = self.system.next_discontinuity(t);
        self.h = match self.options.initial_step {
            Some(h) => h,
            None => self.initial_step(),
        };
        Ok(())
    }

    /// Current time.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// Current state.
    pub fn state(&self) -> &[f64; N] {
        &self.y
    }

    /// Derivative at the current time and state.
    pub fn derivative(&self) -> &[f64; N] {
        &self.k1
    }

    /// Step size the controller proposes next.
    pub fn step_size(&self) -> f64 {
        self.h
    }

    /// Work counters since construction.
    pub fn stats(&self) -> IntegratorStats {
        self.stats
    }

    /// The integrated system.
    pub fn system(&self) -> &S {
        &self.system
    }

    /// Mutable access to the system; call [`Dopri5::reset`] afterwards.
    pub fn system_mut(&mut self) -> &mut S {
        &mut self.system
    }

    /// The interval `[t_start, t_end]` the dense output currently covers
    /// (the last accepted step; a single point before the first step).
    pub fn dense_interval(&self) -> (f64, f64) {
        (self.t_old, self.t)
    }

    /// Dense output (order 4) at `t` inside [`Dopri5::dense_interval`],
    /// written into `out`; `false` and `out` untouched when `t` is outside.
    pub fn dense_into(&self, t: f64, out: &mut [f64; N]) -> bool {
        if t == self.t {
            *out = self.y;
            return true;
        }
        if !(t >= self.t_old && t <= self.t) || self.h_old == 0.0 {
            return false;
        }
        let theta = (t - self.t_old) / self.h_old;
        let theta1 = 1.0 - theta;
        let r = &self.rcont;
        for i in 0..N {
            out[i] = r[0][i]
                + theta * (r[1][i] + theta1 * (r[2][i] + theta * (r[3][i] + theta1 * r[4][i])));
        }
        true
    }

    /// A copy of the dense output of the last accepted step (`None` before
    /// the first step or right after landing without a step), to be kept and
    /// evaluated later: the periodic shortcut stores one forcing period of
    /// them and evaluates every later sample at its phase.
    pub fn dense_segment(&self) -> Option<DenseSegment<N>> {
        (self.h_old > 0.0).then_some(DenseSegment {
            t_start: self.t_old,
            t_end: self.t,
            h: self.h_old,
            rcont: self.rcont,
        })
    }

    /// Dense output at `t` inside [`Dopri5::dense_interval`].
    pub fn dense_state(&self, t: f64) -> Option<[f64; N]> {
        let mut out = [0.0; N];
        self.dense_into(t, &mut out).then_some(out)
    }

    /// Integrates up to exactly `t_end`.
    ///
    /// # Errors
    /// Any [`IntegratorError`]: non-finite state, step too small, more than
    /// `max_steps` steps, `t_end` before the current time.
    pub fn advance_to(&mut self, t_end: f64) -> Result<(), IntegratorError> {
        self.check_stop_time(t_end)?;
        let first = self.attempts();
        while self.t < t_end {
            self.check_max_steps(first, t_end)?;
            self.step(t_end)?;
        }
        Ok(())
    }

    /// Integrates up to exactly `t_end`, calling `observe(t, &y)` with the
    /// dense output at every time of `times` (increasing, within
    /// `[dense_interval().0, t_end]`), in order, without allocating. Use it
    /// for uniform output grids and Poincare strobes.
    ///
    /// # Errors
    /// As [`Dopri5::advance_to`]; [`IntegratorError::BadSampleTime`] for a
    /// sample time outside the range or out of order.
    pub fn advance_sampled<I, F>(
        &mut self,
        t_end: f64,
        times: I,
        mut observe: F,
    ) -> Result<(), IntegratorError>
    where
        I: IntoIterator<Item = f64>,
        F: FnMut(f64, &[f64; N]),
    {
        self.check_stop_time(t_end)?;
        let first = self.attempts();
        let mut times = times.into_iter().peekable();
        let mut last_sample = f64::NEG_INFINITY;
        let mut y = [0.0; N];
        loop {
            while let Some(&ts) = times.peek() {
                if ts > self.t {
                    break;
                }
                if ts.is_nan() || ts < last_sample || !self.dense_into(ts, &mut y) {
                    return Err(IntegratorError::BadSampleTime {
                        t_sample: ts,
                        t_start: self.t_old,
                        t_end,
                    });
                }
                observe(ts, &y);
                last_sample = ts;
                times.next();
            }
            if self.t >= t_end {
                break;
            }
            self.check_max_steps(first, t_end)?;
            self.step(t_end)?;
        }
        match times.next() {
            Some(ts) => Err(IntegratorError::BadSampleTime {
                t_sample: ts,
                t_start: self.t_old,
                t_end,
            }),
            None => Ok(()),
        }
    }

    /// Takes one accepted step towards `t_stop`, never past it and never
    /// across a discontinuity of the system: a step that would cross one is
    /// shortened to end exactly on it. Rejected trials are retried inside.
    ///
    /// # Errors
    /// [`IntegratorError::NonFinite`] or [`IntegratorError::StepTooSmall`]
    /// (both name `t` and the state), [`IntegratorError::BadStopTime`].
    pub fn step(&mut self, t_stop: f64) -> Result<StopReason, IntegratorError> {
        self.check_stop_time(t_stop)?;
        if self.t == t_stop {
            return Ok(StopReason::StopTimeReached);
        }
        let (target, reason) = match self.next_disc {
            Some(d) if d <= t_stop => (d, StopReason::Discontinuity),
            _ => (t_stop, StopReason::StopTimeReached),
        };
        let remaining = target - self.t;
        if remaining <= SNAP_ULPS * f64::EPSILON * self.t.abs().max(1.0) {
            // Already on the target up to rounding: no step needed.
            self.t = target;
            self.t_old = target;
            self.h_old = 0.0;
            self.after_landing(reason)?;
            return Ok(reason);
        }
        loop {
            let min_step =
                (self.options.min_step_rel * self.t.abs()).max(self.options.min_step_abs);
            let mut h = self.h.min(self.options.max_step);
            let lands = h * (1.0 + STRETCH) >= remaining;
            if lands {
                h = remaining;
            }
            if h < min_step {
                return Err(IntegratorError::StepTooSmall {
                    t: self.t,
                    step: h,
                    min_step,
                    state: self.y.to_vec(),
                });
            }
            // Stages at t + h must see the left-side right-hand side when
            // the step ends on a discontinuity.
            let t_cap = if lands && reason == StopReason::Discontinuity {
                target.next_down()
            } else {
                f64::INFINITY
            };
            let (y_new, k, err) = self.trial(h, t_cap);
            self.stats.rhs_evaluations += 6;
            let finite = err.is_finite() && all_finite(&y_new) && all_finite(&k[6]);
            if finite && err <= 1.0 {
                let fac11 = err.powf(EXPO1);
                let fac =
                    (fac11 / self.facold.powf(BETA) / SAFETY).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
                let mut h_new = h / fac;
                self.facold = err.max(FACOLD_MIN);
                if self.reject_last {
                    h_new = h_new.min(h);
                }
                self.reject_last = false;
                self.stats.accepted_steps += 1;
                self.set_dense(h, &y_new, &k);
                self.t_old = self.t;
                self.h_old = h;
                self.t = if lands { target } else { self.t + h };
                self.y = y_new;
                self.k1 = k[6];
                // After a step shortened to land, keep the larger proposal.
                self.h = if lands { h_new.max(self.h) } else { h_new };
                if lands {
                    self.after_landing(reason)?;
                    return Ok(reason);
                }
                return Ok(StopReason::InternalStep);
            }
            self.stats.rejected_steps += 1;
            self.reject_last = true;
            let shrink = if finite {
                (err.powf(EXPO1) / SAFETY).min(1.0 / FAC_MIN)
            } else {
                1.0 / FAC_MIN
            };
            self.h = h / shrink;
            if !finite && self.h < min_step {
                return Err(IntegratorError::NonFinite {
                    t: self.t,
                    state: self.y.to_vec(),
                });
            }
        }
    }

    fn after_landing(&mut self, reason: StopReason) -> Result<(), IntegratorError> {
        if reason == StopReason::Discontinuity {
            self.stats.discontinuities += 1;
            // The right-hand side jumps here: the FSAL derivative is the
            // left-side value, re-evaluate on the right side.
            self.system.rhs(self.t, &self.y, &mut self.k1);
            self.stats.rhs_evaluations += 1;
            if !all_finite(&self.k1) {
                return Err(IntegratorError::NonFinite {
                    t: self.t,
                    state: self.y.to_vec(),
                });
            }
            self.next_disc = self.system.next_discontinuity(self.t);
        }
        Ok(())
    }

    /// One trial step of size `h`: the new state, the stages and the
    /// weighted rms error estimate. Stage times are capped at `t_cap`.
    fn trial(&self, h: f64, t_cap: f64) -> ([f64; N], [[f64; N]; 7], f64) {
        let t = self.t;
        let y = &self.y;
        let sys = &self.system;
        let mut k = [[0.0; N]; 7];
        k[0] = self.k1;
        let mut ys = [0.0; N];
        let tc = |c: f64| (t + c * h).min(t_cap);
        for i in 0..N {
            ys[i] = y[i] + h * A21 * k[0][i];
        }
        sys.rhs(tc(C2), &ys, &mut k[1]);
        for i in 0..N {
            ys[i] = y[i] + h * (A31 * k[0][i] + A32 * k[1][i]);
        }
        sys.rhs(tc(C3), &ys, &mut k[2]);
        for i in 0..N {
            ys[i] = y[i] + h * (A41 * k[0][i] + A42 * k[1][i] + A43 * k[2][i]);
        }
        sys.rhs(tc(C4), &ys, &mut k[3]);
        for i in 0..N {
            ys[i] = y[i] + h * (A51 * k[0][i] + A52 * k[1][i] + A53 * k[2][i] + A54 * k[3][i]);
        }
        sys.rhs(tc(C5), &ys, &mut k[4]);
        for i in 0..N {
            ys[i] = y[i]
                + h * (A61 * k[0][i]
                    + A62 * k[1][i]
                    + A63 * k[2][i]
                    + A64 * k[3][i]
                    + A65 * k[4][i]);
        }
        sys.rhs(tc(1.0), &ys, &mut k[5]);
        let mut y_new = [0.0; N];
        for i in 0..N {
            y_new[i] = y[i]
                + h * (A71 * k[0][i]
                    + A73 * k[2][i]
                    + A74 * k[3][i]
                    + A75 * k[4][i]
                    + A76 * k[5][i]);
        }
        sys.rhs(tc(1.0), &y_new, &mut k[6]);
        let tol = &self.options.tolerances;
        let mut sum = 0.0;
        for i in 0..N {
            let e = h
                * (E1 * k[0][i]
                    + E3 * k[2][i]
                    + E4 * k[3][i]
                    + E5 * k[4][i]
                    + E6 * k[5][i]
                    + E7 * k[6][i]);
            let sk = tol.atol[i] + tol.rtol * y[i].abs().max(y_new[i].abs());
            sum += (e / sk) * (e / sk);
        }
        (y_new, k, (sum / N as f64).sqrt())
    }

    fn set_dense(&mut self, h: f64, y_new: &[f64; N], k: &[[f64; N]; 7]) {
        for i in 0..N {
            let ydiff = y_new[i] - self.y[i];
            let bspl = h * k[0][i] - ydiff;
            self.rcont[0][i] = self.y[i];
            self.rcont[1][i] = ydiff;
            self.rcont[2][i] = bspl;
            self.rcont[3][i] = ydiff - h * k[6][i] - bspl;
            self.rcont[4][i] = h
                * (D1 * k[0][i]
                    + D3 * k[2][i]
                    + D4 * k[3][i]
                    + D5 * k[4][i]
                    + D6 * k[5][i]
                    + D7 * k[6][i]);
        }
    }

    /// Hairer's initial step heuristic (dopri5.f `HINIT`; HNW I, sec. II.4).
    fn initial_step(&mut self) -> f64 {
        let tol = self.options.tolerances;
        let h_max = self.options.max_step;
        let (mut dnf, mut dny) = (0.0, 0.0);
        for i in 0..N {
            let sk = tol.atol[i] + tol.rtol * self.y[i].abs();
            dnf += (self.k1[i] / sk).powi(2);
            dny += (self.y[i] / sk).powi(2);
        }
        let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
            1e-6
        } else {
            (dny / dnf).sqrt() * 0.01
        };
        h = h.min(h_max);
        let y1: [f64; N] = std::array::from_fn(|i| self.y[i] + h * self.k1[i]);
        let mut f1 = [0.0; N];
        self.system.rhs(self.t + h, &y1, &mut f1);
        self.stats.rhs_evaluations += 1;
        let der2: f64 = (0..N)
            .map(|i| {
                let sk = tol.atol[i] + tol.rtol * self.y[i].abs();
                ((f1[i] - self.k1[i]) / sk).powi(2)
            })
            .sum();
        let der2 = der2.sqrt() / h;
        let der12 = der2.abs().max(dnf.sqrt());
        let h1 = if der12 <= 1e-15 || !der12.is_finite() {
            (h * 1e-3).max(1e-6)
        } else {
            (0.01 / der12).powf(1.0 / ORDER as f64)
        };
        (100.0 * h).min(h1).min(h_max)
    }

    fn attempts(&self) -> u64 {
        self.stats.accepted_steps + self.stats.rejected_steps
    }

    fn check_max_steps(&self, first: u64, t_end: f64) -> Result<(), IntegratorError> {
        if self.attempts() - first >= self.options.max_steps {
            return Err(IntegratorError::MaxSteps {
                t: self.t,
                t_end,
                max_steps: self.options.max_steps,
                state: self.y.to_vec(),
            });
        }
        Ok(())
    }

    fn check_stop_time(&self, t_end: f64) -> Result<(), IntegratorError> {
        if !t_end.is_finite() || t_end < self.t {
            return Err(IntegratorError::BadStopTime { t: self.t, t_end });
        }
        Ok(())
    }
}

fn all_finite<const N: usize>(y: &[f64; N]) -> bool {
    y.iter().all(|v| v.is_finite())
}
