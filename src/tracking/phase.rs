//! Phase refinement of the coarse ridge: the input-shaft angle from the
//! phase of the strong mesh harmonics (the method and why a fault is not
//! absorbed: [`super`] module docs).
//!
//! Per harmonic `(axis, stage, h)` of order `o` (cycles per input
//! revolution): the bins of the axis' spectrum in the band the ridge says
//! the harmonic sweeps (plus [`BAND_MARGIN_ORDERS`] each side) are shifted
//! to baseband and inverse-transformed at a decimated length `M` (the
//! analytic, band-passed signal, decimated; Hilbert transform and
//! band-pass in one FFT). With `theta` the current angle estimate (rev),
//! `z = a exp(-i 2 pi o theta)` is filtered in the angle domain by
//! [`NonSyncFilter`]: its part synchronous with a shaft is fitted and
//! removed, and the rest low-passed; the increments `arg(zf[m] conj(zf[m-1])) / (2 pi o)` of all
//! harmonics, weighted by `o^2 |zf[m]| |zf[m-1]| / sigma^2` (inverse
//! variance of the angle increment, `sigma^2` the power of `z - zf`), are
//! averaged and summed into the angle correction. Harmonic `h` joins at
//! iteration `h` (the fundamentals pull in the coarse error, which the
//! higher harmonics' narrower pull-in range could not).

use super::ridge::{HarmonicStrength, Ridge};
use crate::gearbox::SECONDS_PER_MINUTE;
use crate::indicators::CubicSpline;
use realfft::num_complex::Complex;
use std::f64::consts::TAU;

/// Iterations stop when the largest angle correction is below this, in
/// input revolutions (1e-6 rev is 0.02 % of a tooth of a 25-tooth pinion).
pub const ANGLE_TOLERANCE_REV: f64 = 1e-5;

/// Most refinement iterations.
pub const MAX_ITERATIONS: usize = 16;

/// Fewest iterations (every harmonic up to the ridge's has joined).
const MIN_ITERATIONS: usize = 3;

/// A harmonic is tracked when its mean line power along the ridge is at
/// least this many times the local median (10 dB): its phase noise in the
/// angle-domain band is then a few mrad.
pub const MIN_HARMONIC_SNR: f64 = 10.0;

/// Most harmonics tracked at once (the strongest), before those added so
/// that every stage has [`MIN_HARMONICS_PER_STAGE`].
pub const MAX_TRACKED: usize = 6;

/// Distinct mesh harmonics of each stage tracked when the stage has them
/// above [`MIN_HARMONIC_SNR`], added beyond [`MAX_TRACKED`] when the
/// strongest lines are all of another stage (or other axes of the same
/// harmonics): a stage with no gear on a shaft is what reads the speed at
/// that shaft's low orders ([`NonSyncFilter`]), and two harmonics, at two
/// frequencies, average the housing path's distortion of a harmonic's
/// sidebands.
pub const MIN_HARMONICS_PER_STAGE: usize = 2;

/// Band margin each side of the swept band, in orders of the input shaft at
/// the fastest speed: one order, so that the band holds the first-order
/// sidebands of every shaft (the slowest's, 1/3.2 of an input order on the
/// bench, up to the input's own, 1) and the tracked bandwidth
/// ([`TRACK_HALF_POWER_ORDERS`]) lies inside it with the low-pass's
/// transition. It also covers the ridge's error (0.3 % of the speed, a
/// fraction of an order at the mesh harmonics) with room to spare.
pub const BAND_MARGIN_ORDERS: f64 = 1.0;

/// Band margin of the earlier filter (one-revolution boxes), kept with it
/// for short records ([`MIN_SPAN_SHAFT_REVS`]).
pub const BOX_BAND_MARGIN_ORDERS: f64 = 0.75;

/// The synchronous fit is used only when the record spans at least this
/// many revolutions of its slowest shaft (the fit of a shaft needs two
/// revolutions to tell its orders from a drift: [`NonSyncFilter::new`]);
/// shorter records keep the earlier cascade of one-revolution boxes.
/// Measured on an 8 s record of 3.4 input revolutions (the slowest shaft
/// 1.1): the fit over the input shaft alone gave a spurious 5.8 % profile
/// that the diagnosis kept (tests/suite/sidecar_precedence.rs).
pub const MIN_SPAN_SHAFT_REVS: f64 = 2.0;

/// Half-power point of the angle-domain low-pass of the non-synchronous
/// part, orders of the input shaft: the tracked bandwidth. 0.75 orders
/// (0.37-0.5 Hz at 30-40 r/min) is the band margin the tracker had before
/// it tracked non-synchronous changes, kept as the bandwidth: the speed
/// noise grows as its 3/2 power (a derivative of band-limited phase
/// noise). Measured on the wobble rows of tests/suite/detection_rates.rs (N=50):
/// 0.3, 0.5, 0.75 and 1.0 orders give 26, 22, 14 and 14 % false alarms
/// with a wobble alone, 28, 24, 22 and 24 % with every confounder; 1.0
/// doubles a ramp's speed error (tests/suite/tracking_estimate.rs) over 0.75.
pub const TRACK_HALF_POWER_ORDERS: f64 = 0.75;

/// Lowest order of each shaft that the synchronous fit takes out of the
/// speed estimate (and leaves in the signal as modulation): 3, the lowest
/// sideband order the verdict reads (`evidence::comb::CombOptions::min_order`).
/// Orders 1 and 2 of a shaft are where eccentricity lives, so no evidence
/// counts them as a fault; they are followed as speed.
pub const MIN_FITTED_SHAFT_ORDER: f64 = 3.0;

/// Lowest rate, in input orders, that the synchronous fit takes out of the
/// speed estimate: the input shaft's own rate. Slower changes are followed
/// as speed even where they fall on a shaft harmonic (motor and load
/// fluctuations are slower than a turn of the input shaft; the tracked
/// band's half power is at [`TRACK_HALF_POWER_ORDERS`]); faster ones at a
/// shaft harmonic are kept as modulation, so the low-pass's transition band
/// does not eat a fault's comb. With every order fitted, a wobble near a
/// shaft harmonic inside the tracked band (the output shaft's 0.31 and
/// 0.63 input orders, the intermediate's 0.42) was fitted as synchronous
/// and left in the signal, and read as a fault: tests/suite/detection_rates.rs,
/// healthy wobble row, N = 50, 14 % false alarms; with this bound 2 %
/// (orders 3 and up without it: 8 %; no fit at all: 2 %), the fault rows
/// with a wobble or ramp within 2 of 50 of before. A fault's own orders
/// below it (the intermediate shaft's 1 and 2, the output's 1 to 3) are
/// then partly read as speed when the recording is resampled: its first
/// sideband orders shrink in the resampled signal, and the output shaft's
/// third (0.94 input orders, passed at a third by the low-pass) with them.
pub const MIN_FITTED_INPUT_ORDER: f64 = 1.0;

/// The substitution of the speed at the low shaft orders
/// ([`NonSyncFilter`]) starts in the iteration after the angle's largest
/// correction is first below this, input revolutions (every harmonic
/// admitted): the deviations left are then read linearly (`2 pi o d`
/// under 0.13 rad up to the 200th order, the first-order term within
/// 0.2 % of it). Before, they are not: the coarse angle's error (1e-2 rev
/// after the first iteration) or a 1 % wobble at 0.17 Hz before it is
/// followed (5e-3 rev, 1.7 rad at the 50th order) gives first-order terms
/// that differ between harmonics by their Bessel factors; substituting
/// them from the first iteration made 4.5 % of the generator's healthy
/// wobble recordings and 9.5 % of its ramps false alarms (0.5 % and 1.5 %
/// without). A refinement that converges slowly never gets there and
/// keeps the average of every stage: a 1 % wobble at the output shaft's
/// second order still corrects by 2e-4 rev at the last of
/// [`MAX_ITERATIONS`] (tests/suite/tracking_estimate.rs `probe_wobble`;
/// the step is at the first points beside the extrapolated end, the
/// wobble's own part 3e-6 rev; its speed error, 1.1e-3 rms, is the speed
/// curve's central difference, below). With 1e-3 instead, the
/// generator's healthy recordings with every confounder and a wobble gave
/// 1.5 % false alarms against 1.0 % (N = 200).
pub const LINEAR_STEP_REV: f64 = 1e-4;

/// Highest harmonic of a shaft at which the speed is substituted from the
/// stages with no gear on it ([`NonSyncFilter`]): the second, the
/// eccentricity orders no evidence reads
/// ([`crate::evidence::tsa::ECCENTRICITY_SIDEBAND_ORDERS`]). The
/// substitute comes from fewer, often weaker, harmonics, so its noise is
/// larger; at an order the verdict reads (the output shaft's third, 0.94
/// input orders, still inside the tracked band) that noise was written
/// into the other stage as phase modulation and read as a fault: 9.5 % of
/// the generator's healthy ramps were false alarms (1.5 % without).
pub const SUBSTITUTED_SHAFT_ORDERS: usize = crate::evidence::tsa::ECCENTRICITY_SIDEBAND_ORDERS;

/// `x` where `sinc(x)^4 = 1/2` (`sinc(x) = sin(pi x) / (pi x)`; bisection):
/// a box of length `l` revolutions applied four times has its half-power
/// point at `x / l` orders.
const SINC4_HALF_POWER: f64 = 0.318_916_7;

/// Terms of the synchronous fit that are kept, not removed: `1, u, u^2`
/// of the normalised angle `u` (the mean, and a slow drift of amplitude or
/// phase over the record, fitted so that they do not leak into the
/// synchronous terms).
const KEPT_TERMS: usize = 3;

/// Relative Tikhonov term on the synchronous fit's normal equations (times
/// the total weight, the Gram matrix's diagonal): keeps orders closer than
/// the record's resolution solvable (they share the fit) and moves a
/// well-conditioned fit by about this fraction.
const SYNC_FIT_RIDGE: f64 = 1e-9;

/// Within this many input revolutions of either end of the record the
/// angle is extrapolated (the centred windows have no room there).
pub const EDGE_REV: f64 = 0.5;

/// Length of the stretch next to each edge that the extrapolation fits,
/// input revolutions.
pub const EDGE_FIT_REV: f64 = 2.0;

/// Factor on the coarse angle grid's largest step when the filter's
/// highest order is capped at the grid's Nyquist order: the refined speed
/// may exceed the coarse one by the ridge's error (0.3 %), 5 % is ample.
const STEP_ROOM: f64 = 1.05;

/// Smallest decimated length.
const MIN_DECIMATED: usize = 64;

/// The refined angle.
#[derive(Debug, Clone)]
pub struct Refined {
    /// Angle at every sample, revolutions.
    pub angle_rev: Vec<f64>,
    /// Speed curve instants, s.
    pub curve_time_s: Vec<f64>,
    /// Speed curve, r/min.
    pub curve_rpm: Vec<f64>,
    /// Harmonics tracked.
    pub harmonics_used: usize,
    /// Iterations run.
    pub iterations: usize,
}

/// A cascade of centred moving averages in the angle domain.
#[derive(Debug, Clone)]
struct BoxCascade {
    /// Box lengths, revolutions; each applied twice.
    lengths_rev: Vec<f64>,
}

impl BoxCascade {
    /// Filters `z` sampled at increasing angles `theta` into `out`,
    /// `prefix` and `tmp` scratch of the same length. Near the ends the
    /// window shrinks symmetrically (stays zero-phase).
    fn apply(
        &self,
        theta: &[f64],
        z: &[Complex<f64>],
        out: &mut [Complex<f64>],
        prefix: &mut [Complex<f64>],
        tmp: &mut [Complex<f64>],
    ) {
        out.copy_from_slice(z);
        for &len in &self.lengths_rev {
            for _ in 0..2 {
                tmp.copy_from_slice(out);
                moving_average(theta, tmp, 0.5 * len, out, prefix);
            }
        }
    }
}

/// Centred moving average over `[theta_m - h, theta_m + h]` of the
/// piecewise-linear `z(theta)`, `h` at most `half_rev` and shrunk at the
/// ends. Two monotone pointers: O(len).
fn moving_average(
    theta: &[f64],
    z: &[Complex<f64>],
    half_rev: f64,
    out: &mut [Complex<f64>],
    prefix: &mut [Complex<f64>],
) {
    let n = theta.len();
    prefix[0] = Complex::new(0.0, 0.0);
    for j in 1..n {
        prefix[j] = prefix[j - 1] + (z[j] + z[j - 1]) * (0.5 * (theta[j] - theta[j - 1]));
    }
    // Integral from theta[0] to `at`, searching forward from interval *j.
    let integral = |j: &mut usize, at: f64| -> Complex<f64> {
        while *j + 2 < n && theta[*j + 1] <= at {
            *j += 1;
        }
        let span = theta[*j + 1] - theta[*j];
        let w = ((at - theta[*j]) / span).clamp(0.0, 1.0);
        let z_at = z[*j] + (z[*j + 1] - z[*j]) * w;
        prefix[*j] + (z[*j] + z_at) * (0.5 * (at - theta[*j]))
    };
    let (first, last) = (theta[0], theta[n - 1]);
    let h_min = EDGE_REV.min(half_rev).min(0.5 * (last - first));
    let (mut jl, mut jh) = (0usize, 0usize);
    for m in 0..n {
        let h = half_rev.min(theta[m] - first).min(last - theta[m]);
        // Within EDGE_REV of an end: the window of half-width EDGE_REV
        // inside the record (these points are extrapolated afterwards).
        let (a, b) = if h >= h_min {
            (theta[m] - h, theta[m] + h)
        } else if theta[m] - first < last - theta[m] {
            (first, first + 2.0 * h_min)
        } else {
            (last - 2.0 * h_min, last)
        };
        let lo = integral(&mut jl, a);
        let hi = integral(&mut jh, b);
        out[m] = (hi - lo) / (b - a);
    }
}

/// The angle-domain filter: the synchronous fit, or (short records,
/// [`MIN_SPAN_SHAFT_REVS`]) the earlier one-revolution boxes.
enum AngleFilter {
    Fit(Box<NonSyncFilter>),
    Boxes(BoxCascade),
}

/// The angle-domain filter of a demodulated harmonic `z(theta)` (module
/// docs of [`super`]): least-squares fit, over the whole record, of the
/// mean and of `exp(i 2 pi q theta)` at every order `q` (both signs)
/// synchronous with a shaft up to [`NonSyncFilter::max_order`]; the terms
/// from [`MIN_FITTED_SHAFT_ORDER`] and [`MIN_FITTED_INPUT_ORDER`] are
/// subtracted (the mean is kept), the lower ones only read (the harmonic's
/// angle deviation there, [`NonSyncFilter::low_order_deviations`], for
/// the speed read from the stages with no gear on the shaft), and what is left
/// is low-passed by four passes of a box of `SINC4_HALF_POWER /
/// TRACK_HALF_POWER_ORDERS` revolutions (response `sinc^4`, sidelobes at
/// most 0.217^4 = 0.22 %). The fit reaches the box's first null, so a
/// fitted synchronous component passes neither (it is fitted below the null and
/// under the sidelobes above it).
///
/// The fit is a small complex Cholesky solve written here (it predates the
/// crate's nalgebra dependency): the system is a few dozen unknowns,
/// factored once per iteration and solved in place for every harmonic,
/// where nalgebra's would allocate per solve.
#[derive(Debug, Clone)]
struct NonSyncFilter {
    /// Fitted orders, cycles per input revolution: the first
    /// [`KEPT_TERMS`] slots are the kept polynomial terms, then each
    /// synchronous order with both signs, then (from `low_start`) each
    /// low shaft order with both signs.
    orders: Vec<f64>,
    /// First slot of the low shaft orders: those below
    /// [`MIN_FITTED_SHAFT_ORDER`] or [`MIN_FITTED_INPUT_ORDER`], followed
    /// as speed; fitted only to read each harmonic's deviation there.
    low_start: usize,
    /// Per low order (pair of slots), the shafts (indices into the
    /// revolution lengths) it is a harmonic of.
    low_shafts: Vec<Vec<usize>>,
    /// Per low order, the highest harmonic number it is of those shafts.
    low_shaft_harmonic: Vec<f64>,
    /// `sum w^2 / (sum w)^2` of the fit's weights: a coefficient's variance
    /// over the residual's weighted mean power (white residual, nearly
    /// orthogonal basis).
    coef_variance_factor: f64,
    /// `sum w` of [`Self::weights`] (input revolutions).
    total_weight: f64,
    /// The right-hand side `B^H W z` of the last fit (for its residual).
    rhs: Vec<Complex<f64>>,
    lowpass: BoxCascade,
    /// `exp(i 2 pi q_p (theta_m - theta_0))`, row `p`, `orders.len() * m`.
    basis: Vec<Complex<f64>>,
    /// The basis times [`Self::weights`], same layout.
    weighted_basis: Vec<Complex<f64>>,
    /// Trapezoid weights of the angle grid (the fit is over angle) times a
    /// `sin^2` (Hann) taper over the record: a non-synchronous component
    /// leaks onto a synchronous term only through the Hann window's
    /// transform (main lobe two record bins wide each side, sidelobes
    /// under -31 dB) instead of the rectangle's `sinc`.
    weights: Vec<f64>,
    /// Lower Cholesky factor of the weighted Gram matrix, row-major.
    chol: Vec<Complex<f64>>,
    /// Right-hand side, then the fitted coefficients.
    coef: Vec<Complex<f64>>,
}

impl NonSyncFilter {
    /// Orders up to the low-pass's first null, `1 / l`.
    fn max_order(box_rev: f64) -> f64 {
        1.0 / box_rev
    }

    /// The filter for `m` angle samples whose largest step is
    /// `max_step_rev`, the shafts' revolution lengths `shaft_revs`
    /// (input revolutions; shafts of at least half the record `span_rev`
    /// are left out: their orders are within two bins of the mean, where a
    /// synchronous modulation cannot be told from a speed drift).
    fn new(shaft_revs: &[f64], span_rev: f64, max_step_rev: f64, m: usize) -> Self {
        let box_rev = SINC4_HALF_POWER / TRACK_HALF_POWER_ORDERS;
        // Orders above the angle grid's Nyquist order would alias onto
        // lower ones; the band signal has nothing there.
        let q_max = Self::max_order(box_rev).min(0.5 / max_step_rev);
        let mut sync: Vec<f64> = Vec::new();
        let mut low: Vec<(f64, Vec<usize>, f64)> = Vec::new();
        for (shaft, &l) in shaft_revs.iter().enumerate() {
            if !(l.is_finite() && l > 0.0 && l < 0.5 * span_rev) {
                continue;
            }
            let mut k = 1.0;
            while k / l <= q_max {
                let q = k / l;
                if k >= MIN_FITTED_SHAFT_ORDER && q >= MIN_FITTED_INPUT_ORDER {
                    sync.push(q);
                } else if let Some((_, owners, top)) =
                    low.iter_mut().find(|(o, _, _)| same_order(*o, q))
                {
                    owners.push(shaft);
                    *top = top.max(k);
                } else {
                    low.push((q, vec![shaft], k));
                }
                k += 1.0;
            }
        }
        sync.sort_by(f64::total_cmp);
        sync.dedup_by(|a, b| same_order(*a, *b));
        // An order synchronous with one shaft and low for another is fitted.
        low.retain(|(q, _, _)| !sync.iter().any(|s| same_order(*q, *s)));
        low.sort_by(|a, b| a.0.total_cmp(&b.0));
        // The kept terms' slots (their "orders" are unused).
        let mut orders = vec![0.0; KEPT_TERMS];
        for &q in &sync {
            orders.push(q);
            orders.push(-q);
        }
        let low_start = orders.len();
        for (q, _, _) in &low {
            orders.push(*q);
            orders.push(-q);
        }
        let p = orders.len();
        Self {
            orders,
            low_start,
            low_shaft_harmonic: low.iter().map(|(_, _, k)| *k).collect(),
            low_shafts: low.into_iter().map(|(_, s, _)| s).collect(),
            coef_variance_factor: 0.0,
            total_weight: 0.0,
            rhs: vec![Complex::new(0.0, 0.0); p],
            lowpass: BoxCascade {
                lengths_rev: vec![box_rev, box_rev],
            },
            basis: vec![Complex::new(0.0, 0.0); p * m],
            weighted_basis: vec![Complex::new(0.0, 0.0); p * m],
            weights: vec![0.0; m],
            chol: vec![Complex::new(0.0, 0.0); p * p],
            coef: vec![Complex::new(0.0, 0.0); p],
        }
    }

    /// Builds the basis and factors the normal equations at the angles
    /// `theta` (once per iteration).
    fn prepare(&mut self, theta: &[f64]) {
        let m = theta.len();
        let p = self.orders.len();
        let span = theta[m - 1] - theta[0];
        for j in 0..m {
            let lo = theta[j.saturating_sub(1)];
            let hi = theta[(j + 1).min(m - 1)];
            let taper = (std::f64::consts::PI * (theta[j] - theta[0]) / span)
                .sin()
                .powi(2);
            self.weights[j] = 0.5 * (hi - lo) * taper;
        }
        for (row, &q) in self.orders.iter().enumerate() {
            let (done, out) = self.basis.split_at_mut(row * m);
            let out = &mut out[..m];
            if row >= KEPT_TERMS && Self::partner(row) < row {
                // The -q row is the conjugate of the +q row before it.
                let plus = &done[(row - 1) * m..];
                for (e, p) in out.iter_mut().zip(plus) {
                    *e = p.conj();
                }
                continue;
            }
            for (e, &a) in out.iter_mut().zip(theta) {
                *e = if row < KEPT_TERMS {
                    // 1, u, u^2 of u in [-1/2, 1/2] over the record.
                    Complex::new(((a - theta[0]) / span - 0.5).powi(row as i32), 0.0)
                } else {
                    let c = q * (a - theta[0]);
                    let (sn, cs) = ((c - c.floor()) * TAU).sin_cos();
                    Complex::new(cs, sn)
                };
            }
        }
        for row in 0..p {
            let (b, wb) = (
                &self.basis[row * m..(row + 1) * m],
                &mut self.weighted_basis[row * m..(row + 1) * m],
            );
            for ((o, e), &w) in wb.iter_mut().zip(b).zip(&self.weights) {
                *o = e * w;
            }
        }
        let total: f64 = self.weights.iter().sum();
        self.total_weight = total;
        self.coef_variance_factor = self.weights.iter().map(|w| w * w).sum::<f64>()
            / (total * total).max(f64::MIN_POSITIVE);
        // Gram G[r][c] = sum w conj(e_r) e_c into the lower triangle, then
        // its Cholesky factor in place. With partners r', c' (the rows of
        // the opposite orders; a polynomial row is its own), G[r'][c'] =
        // conj(G[r][c]), so about half the entries are copies: an entry
        // whose mirror comes first (row-major) was written with it.
        for r in 0..p {
            for c in 0..=r {
                let (pr, pc) = (Self::partner(r), Self::partner(c));
                // The mirror entry in the lower triangle: (pr, pc) holds
                // conj(g); if above the diagonal, (pc, pr) holds g.
                let (mirror, conjugated) = if pc <= pr {
                    (pr * p + pc, true)
                } else {
                    (pc * p + pr, false)
                };
                if mirror < r * p + c {
                    continue;
                }
                let (er, ec) = (
                    &self.weighted_basis[r * m..(r + 1) * m],
                    &self.basis[c * m..(c + 1) * m],
                );
                let mut g = Complex::new(0.0, 0.0);
                for (a, b) in er.iter().zip(ec) {
                    g += a.conj() * b;
                }
                self.chol[r * p + c] = g;
                self.chol[mirror] = if conjugated { g.conj() } else { g };
            }
        }
        for r in 0..p {
            self.chol[r * p + r] += SYNC_FIT_RIDGE * total;
        }
        for j in 0..p {
            let mut d = self.chol[j * p + j].re;
            for k in 0..j {
                d -= self.chol[j * p + k].norm_sqr();
            }
            let d = d.max(SYNC_FIT_RIDGE * total).sqrt();
            self.chol[j * p + j] = Complex::new(d, 0.0);
            for i in j + 1..p {
                let mut v = self.chol[i * p + j];
                for k in 0..j {
                    v -= self.chol[i * p + k] * self.chol[j * p + k].conj();
                }
                self.chol[i * p + j] = v / d;
            }
        }
    }

    /// The slot of the opposite order to slot `r` (a kept polynomial term
    /// is its own): orders come in `+q, -q` pairs after [`KEPT_TERMS`].
    fn partner(r: usize) -> usize {
        if r < KEPT_TERMS {
            r
        } else if (r - KEPT_TERMS).is_multiple_of(2) {
            r + 1
        } else {
            r - 1
        }
    }

    /// Whether slot `r` is removed from the signal: a synchronous order.
    fn removed(&self, r: usize) -> bool {
        r >= KEPT_TERMS && r < self.low_start
    }

    /// `z` without its removed part (coefficients `coef` of its
    /// [`Self::fit`]), low-passed, into `out` (`sync_free`, `prefix`,
    /// `tmp` scratch of `z`'s length).
    #[allow(clippy::too_many_arguments)]
    fn subtract_and_lowpass(
        &self,
        theta: &[f64],
        z: &[Complex<f64>],
        coef: &[Complex<f64>],
        out: &mut [Complex<f64>],
        sync_free: &mut [Complex<f64>],
        prefix: &mut [Complex<f64>],
        tmp: &mut [Complex<f64>],
    ) {
        let m = theta.len();
        sync_free.copy_from_slice(z);
        for (r, &c) in coef.iter().enumerate().filter(|(r, _)| self.removed(*r)) {
            for (s, e) in sync_free.iter_mut().zip(&self.basis[r * m..(r + 1) * m]) {
                *s -= c * e;
            }
        }
        self.lowpass.apply(theta, sync_free, out, prefix, tmp);
    }

    /// Number of low shaft orders.
    fn low_orders(&self) -> usize {
        self.low_shafts.len()
    }

    /// After [`Self::fit`] of a harmonic of order `order` (its `z`'s
    /// weighted power `z_power`, `sum w |z|^2`): the angle deviation, input
    /// revolutions, at each low order `q` (the complex amplitude of
    /// `exp(i 2 pi q theta)`), with its variance, into `out`. With `z =
    /// a (1 + m + i 2 pi order d)` for a real amplitude modulation `m` and
    /// angle deviation `d`, the terms at `+q` and `-q` over `a` are
    /// `M + i 2 pi order D` and `conj(M) + i 2 pi order conj(D)`, so
    /// `D = (c+ / a - conj(c- / a)) / (4 pi i order)`, free of the
    /// amplitude modulation. The variance is the residual's weighted mean
    /// power times [`Self::coef_variance_factor`], for both terms.
    fn low_order_deviations(&self, order: f64, z_power: f64, out: &mut [(Complex<f64>, f64)]) {
        let a = self.coef[0];
        let total = self.total_weight;
        // sum w |z - B c|^2 = sum w |z|^2 - Re(b^H c) for least squares.
        let explained: f64 = self
            .rhs
            .iter()
            .zip(&self.coef)
            .map(|(b, c)| (b.conj() * c).re)
            .sum();
        let residual = ((z_power - explained) / total).max(0.0);
        let scale = 2.0 * TAU * order;
        let var_c = residual * self.coef_variance_factor;
        let var = 2.0 * var_c / (a.norm_sqr() * scale * scale).max(f64::MIN_POSITIVE);
        for (k, o) in out.iter_mut().enumerate().take(self.low_orders()) {
            let r = self.low_start + 2 * k;
            let (plus, minus) = (self.coef[r] / a, self.coef[r + 1] / a);
            let d = (plus - minus.conj()) / Complex::new(0.0, scale);
            *o = (d, var);
        }
    }

    /// Sets the angle deviation of a demodulated harmonic `z` (order
    /// `order`, constant term `a` of its fit) at each low order `k` to
    /// `delta[k]` more than it is: adds `a i 2 pi order (delta e+ +
    /// conj(delta) e-)`, the phase modulation of that size at `+-q`
    /// ([`Self::low_order_deviations`] then reads `D + delta`; the
    /// amplitude modulation is untouched).
    fn shift_low_orders(
        &self,
        z: &mut [Complex<f64>],
        a: Complex<f64>,
        order: f64,
        delta: &[Complex<f64>],
    ) {
        let m = z.len();
        let scale = a * Complex::new(0.0, TAU * order);
        for (k, d) in delta.iter().enumerate().take(self.low_orders()) {
            if d.norm_sqr() == 0.0 {
                continue;
            }
            let r = self.low_start + 2 * k;
            let (cp, cm) = (scale * d, scale * d.conj());
            let (ep, em) = (
                &self.basis[r * m..(r + 1) * m],
                &self.basis[(r + 1) * m..(r + 2) * m],
            );
            for ((v, p), q) in z.iter_mut().zip(ep).zip(em) {
                *v += cp * p + cm * q;
            }
        }
    }

    /// Removes from the angle `theta` (at `times`, s) the part of its
    /// deviation from a constant speed that is synchronous with a shaft
    /// (`scratch` of its length): a starting angle's error, or one made
    /// while the first iterations were far from the angle, at a shaft
    /// order would otherwise never be corrected (the filter does not read
    /// it). The basis is the one [`Self::prepare`]d at about this angle.
    fn clean_angle(&mut self, theta: &mut [f64], times: &[f64], scratch: &mut [Complex<f64>]) {
        let m = theta.len();
        let p = self.orders.len();
        let rate = (theta[m - 1] - theta[0]) / times[m - 1];
        for ((d, &a), &t) in scratch.iter_mut().zip(theta.iter()).zip(times) {
            *d = Complex::new(a - theta[0] - rate * t, 0.0);
        }
        self.fit(scratch);
        for r in (KEPT_TERMS..p).filter(|r| self.removed(*r)) {
            let c = self.coef[r];
            for (a, e) in theta.iter_mut().zip(&self.basis[r * m..(r + 1) * m]) {
                *a -= (c * e).re;
            }
        }
    }

    /// Least-squares coefficients of `z` on the prepared basis, into `coef`.
    fn fit(&mut self, z: &[Complex<f64>]) {
        let m = z.len();
        let p = self.orders.len();
        for r in 0..p {
            let er = &self.weighted_basis[r * m..(r + 1) * m];
            let mut b = Complex::new(0.0, 0.0);
            for (e, v) in er.iter().zip(z) {
                b += e.conj() * v;
            }
            self.coef[r] = b;
        }
        self.rhs.copy_from_slice(&self.coef);
        // L y = b, then L^H c = y.
        for i in 0..p {
            let mut v = self.coef[i];
            for k in 0..i {
                v -= self.chol[i * p + k] * self.coef[k];
            }
            self.coef[i] = v / self.chol[i * p + i].re;
        }
        for i in (0..p).rev() {
            let mut v = self.coef[i];
            for k in i + 1..p {
                v -= self.chol[k * p + i].conj() * self.coef[k];
            }
            self.coef[i] = v / self.chol[i * p + i].re;
        }
    }
}

/// Whether two orders (any unit, the same for both) are the same up to
/// round-off of their ratios of tooth counts (relative 1e-9).
fn same_order(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

/// Replaces the angle within [`EDGE_REV`] of either end by the
/// constant-acceleration (quadratic) least-squares fit over the next
/// [`EDGE_FIT_REV`] inside.
fn extrapolate_ends(theta: &mut [f64], times: &[f64]) {
    let n = theta.len();
    let (first, last) = (theta[0], theta[n - 1]);
    let inner_lo = theta.partition_point(|&a| a < first + EDGE_REV);
    let fit_lo = theta.partition_point(|&a| a < first + EDGE_REV + EDGE_FIT_REV);
    let inner_hi = theta.partition_point(|&a| a <= last - EDGE_REV);
    let fit_hi = theta.partition_point(|&a| a <= last - EDGE_REV - EDGE_FIT_REV);
    if !(inner_lo < fit_lo && fit_lo <= fit_hi && fit_hi < inner_hi && inner_hi <= n) {
        return;
    }
    let fit = |range: std::ops::Range<usize>, t0: f64| -> Option<[f64; 3]> {
        // Normal equations of a + b u + c u^2, u = t - t0.
        let mut s = [0.0f64; 5];
        let mut r = [0.0f64; 3];
        for m in range {
            let u = times[m] - t0;
            let mut p = 1.0;
            for k in s.iter_mut() {
                *k += p;
                p *= u;
            }
            r[0] += theta[m];
            r[1] += theta[m] * u;
            r[2] += theta[m] * u * u;
        }
        let a = [[s[0], s[1], s[2]], [s[1], s[2], s[3]], [s[2], s[3], s[4]]];
        let det = |m: [[f64; 3]; 3]| {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        };
        let d = det(a);
        if d.abs() < f64::MIN_POSITIVE {
            return None;
        }
        let mut out = [0.0; 3];
        for (k, o) in out.iter_mut().enumerate() {
            let mut b = a;
            for (row, rv) in b.iter_mut().zip(r) {
                row[k] = rv;
            }
            *o = det(b) / d;
        }
        Some(out)
    };
    let t0 = times[inner_lo];
    let t1 = times[inner_hi - 1];
    let head = fit(inner_lo..fit_lo, t0);
    let tail = fit(fit_hi..inner_hi, t1);
    if let Some([a, b, c]) = head {
        for m in 0..inner_lo {
            let u = times[m] - t0;
            theta[m] = a + b * u + c * u * u;
        }
    }
    if let Some([a, b, c]) = tail {
        for m in inner_hi..n {
            let u = times[m] - t1;
            theta[m] = a + b * u + c * u * u;
        }
    }
}

/// One tracked harmonic: its decimated analytic band signal.
struct Tracked {
    strength: HarmonicStrength,
    /// Decimated band signal, shifted by `shift_bins` full-record bins.
    band: Vec<Complex<f64>>,
    shift_bins: usize,
    /// Added for [`MIN_HARMONICS_PER_STAGE`]: it reads the speed at the
    /// low shaft orders and adds nothing to the angle's average.
    reads_low_orders_only: bool,
}

/// Refines the ridge into the angle at every sample (module docs).
/// `shaft_revs` are the shafts' revolution lengths in input revolutions;
/// `stage_shafts[s]` the shafts (indices into `shaft_revs`) that stage
/// `s`'s gears turn on.
/// Returns `None` when no harmonic is strong enough.
pub fn refine<S: AsRef<[f64]>>(
    channels: &[S],
    sample_rate_hz: f64,
    shaft_revs: &[f64],
    stage_shafts: &[Vec<usize>],
    ridge: &Ridge,
) -> Option<Refined> {
    let n = channels.first()?.as_ref().len();
    let fs = sample_rate_hz;
    let n_ext = n;
    let duration_s = n_ext as f64 / fs;
    let df = 1.0 / duration_s;
    let (r_min, r_max) = ridge
        .speed_rpm
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
    let (f_min, f_max) = (r_min / SECONDS_PER_MINUTE, r_max / SECONDS_PER_MINUTE);
    let nyquist = 0.5 * fs;
    let mut chosen: Vec<HarmonicStrength> = ridge
        .strengths
        .iter()
        .filter(|s| s.snr >= MIN_HARMONIC_SNR)
        .cloned()
        .collect();
    chosen.sort_by(|a, b| b.snr.total_cmp(&a.snr));
    // A line where two stages' harmonics coincide (orders 75, 150 on the
    // bench: 25 x 3 = 18.75 x 4) is one line: tracked once, under the
    // first stage listed, and never read as one stage's speed.
    let shared = |o: f64, stage: usize| {
        ridge
            .strengths
            .iter()
            .any(|r| r.stage != stage && same_order(r.order, o))
    };
    let mut seen: Vec<(usize, f64)> = Vec::new();
    chosen.retain(|s| {
        let dup = seen
            .iter()
            .any(|(c, o)| *c == s.channel && same_order(*o, s.order));
        seen.push((s.channel, s.order));
        !dup
    });
    let mut extra: Vec<HarmonicStrength> = Vec::new();
    if chosen.len() > MAX_TRACKED {
        // Every stage with trackable lines gets MIN_HARMONICS_PER_STAGE
        // distinct harmonics (the strongest axis of each), so that the
        // speed at each shaft's low orders has a stage to read it from.
        let (top, rest) = chosen.split_at(MAX_TRACKED);
        let mut distinct: Vec<(usize, usize)> = top.iter().map(|s| (s.stage, s.harmonic)).collect();
        distinct.sort_unstable();
        distinct.dedup();
        for s in rest {
            let have = distinct.iter().filter(|(st, _)| *st == s.stage).count();
            if have < MIN_HARMONICS_PER_STAGE && !distinct.contains(&(s.stage, s.harmonic)) {
                distinct.push((s.stage, s.harmonic));
                extra.push(s.clone());
            }
        }
    }
    chosen.truncate(MAX_TRACKED);
    let readers_from = chosen.len();
    chosen.extend(extra);
    // Bands in full-record bins.
    // The filter: the synchronous fit when the record holds enough
    // revolutions of every shaft (at the slowest ridge speed), else boxes.
    let slowest_rev = shaft_revs
        .iter()
        .cloned()
        .filter(|l| l.is_finite() && *l > 0.0)
        .fold(0.0f64, f64::max);
    let use_fit = f_min * duration_s >= MIN_SPAN_SHAFT_REVS * slowest_rev;
    let margin_hz = if use_fit {
        BAND_MARGIN_ORDERS
    } else {
        BOX_BAND_MARGIN_ORDERS
    } * f_max;
    let bands: Vec<(usize, usize)> = chosen
        .iter()
        .map(|s| {
            let lo = (s.order * f_min - margin_hz).max(df);
            let hi = (s.order * f_max + margin_hz).min(nyquist - df);
            ((lo / df).floor() as usize, (hi / df).ceil() as usize)
        })
        .collect();
    let keep: Vec<bool> = bands.iter().map(|&(a, b)| b > a + 2).collect();
    let mut kept = Vec::new();
    let mut kept_bands = Vec::new();
    let mut kept_readers = Vec::new();
    for (i, ((s, b), k)) in chosen.into_iter().zip(bands).zip(keep).enumerate() {
        if k {
            kept.push(s);
            kept_bands.push(b);
            kept_readers.push(i >= readers_from);
        }
    }
    if kept.is_empty() {
        return None;
    }
    let widest = kept_bands.iter().map(|&(a, b)| b - a + 1).max()?;
    let m_len = ((widest as f64 * 1.25).ceil() as usize)
        .next_power_of_two()
        .max(MIN_DECIMATED);

    // Spectra of the channels that carry a tracked harmonic, then the
    // decimated analytic band signals.
    let mut planner = crate::dsp::plans::RealPlans;
    let fft = planner.plan_fft_forward(n_ext);
    let mut cplanner = crate::dsp::plans::ComplexPlans;
    let ifft = cplanner.plan_fft_inverse(m_len);
    let mut time = fft.make_input_vec();
    let mut freq = fft.make_output_vec();
    let mut scratch = fft.make_scratch_vec();
    let mut tracked: Vec<Tracked> = Vec::with_capacity(kept.len());
    let mut channel_done: Vec<Option<Vec<Complex<f64>>>> = vec![None; channels.len()];
    for ((s, &(k_lo, k_hi)), &reads_low_orders_only) in
        kept.iter().zip(&kept_bands).zip(&kept_readers)
    {
        if channel_done[s.channel].is_none() {
            let x = channels[s.channel].as_ref();
            let mean = x.iter().sum::<f64>() / n as f64;
            for (t, &v) in time.iter_mut().zip(x) {
                *t = v - mean;
            }
            fft.process_with_scratch(&mut time, &mut freq, &mut scratch)
                .expect("buffer lengths match the plan");
            channel_done[s.channel] = Some(freq.clone());
        }
        let spec = channel_done[s.channel].as_ref()?;
        let mut band = vec![Complex::new(0.0, 0.0); m_len];
        let scale = 2.0 / n_ext as f64;
        for (k, z) in spec.iter().enumerate().take(k_hi + 1).skip(k_lo) {
            band[(k - k_lo) % m_len] = *z * scale;
        }
        ifft.process(&mut band);
        tracked.push(Tracked {
            strength: s.clone(),
            band,
            shift_bins: k_lo,
            reads_low_orders_only,
        });
    }

    // Decimated instants inside the record: t_m = m N / (M fs).
    let dt = duration_s / m_len as f64;
    let last_t = (n - 1) as f64 / fs;
    let m_used = ((last_t / dt).floor() as usize + 1).min(m_len);
    let times: Vec<f64> = (0..m_used).map(|m| m as f64 * dt).collect();
    // Coarse angle from the ridge speed (trapezoid on the decimated grid).
    let mut theta = vec![0.0; m_used];
    for m in 1..m_used {
        let r = 0.5 * (ridge.speed_at(times[m - 1]) + ridge.speed_at(times[m]));
        theta[m] = theta[m - 1] + r / SECONDS_PER_MINUTE * dt;
    }
    // The angle grid's largest step, with room for the refinement to
    // speed it up (a ramp's coarse error is well under this).
    let max_step_rev = theta.windows(2).map(|w| w[1] - w[0]).fold(0.0f64, f64::max) * STEP_ROOM;
    let mut filter = if use_fit {
        AngleFilter::Fit(Box::new(NonSyncFilter::new(
            shaft_revs,
            theta[m_used - 1],
            max_step_rev,
            m_used,
        )))
    } else {
        let mut lengths: Vec<f64> = shaft_revs
            .iter()
            .cloned()
            .filter(|l| l.is_finite() && *l > 0.0 && *l < 0.5 * theta[m_used - 1])
            .collect();
        lengths.sort_by(f64::total_cmp);
        lengths.dedup_by(|a, b| (*a - *b).abs() < 1e-9 * *b);
        AngleFilter::Boxes(BoxCascade {
            lengths_rev: lengths,
        })
    };

    let zero = Complex::new(0.0, 0.0);
    let mut demodulated = vec![vec![zero; m_used]; tracked.len()];
    let n_terms = match &filter {
        AngleFilter::Fit(f) => f.orders.len(),
        AngleFilter::Boxes(_) => 0,
    };
    let (low_shafts, low_shaft_harmonic): (&[Vec<usize>], &[f64]) = match &filter {
        AngleFilter::Fit(f) => (&f.low_shafts, &f.low_shaft_harmonic),
        AngleFilter::Boxes(_) => (&[], &[]),
    };
    let n_low = low_shafts.len();
    let mut coefs = vec![vec![zero; n_terms]; tracked.len()];
    // Per tracked harmonic and low order: whether its deviation there is
    // replaced by the speed read from the other stages: at a shaft's
    // first and second orders, when its stage has a gear on that shaft
    // (the deviation holds the gear's eccentricity, not only speed). A
    // line two stages share is replaced at every such order.
    let replaced: Vec<Vec<bool>> = tracked
        .iter()
        .map(|t| {
            let on_shafts = stage_shafts.get(t.strength.stage);
            let is_shared = shared(t.strength.order, t.strength.stage);
            low_shafts
                .iter()
                .zip(low_shaft_harmonic)
                .map(|(owners, &k)| {
                    k <= SUBSTITUTED_SHAFT_ORDERS as f64
                        && (is_shared
                            || on_shafts.is_none_or(|sh| sh.iter().any(|x| owners.contains(x))))
                })
                .collect()
        })
        .collect();
    let mut deviations = vec![vec![(zero, 0.0); n_low]; tracked.len()];
    let mut speed_reading = vec![(zero, 0.0); n_low];
    let mut delta = vec![zero; n_low];
    // The low orders' substitution starts once the deviations are read
    // linearly (`LINEAR_STEP_REV`).
    let mut substitute = false;
    let mut zf = vec![zero; m_used];
    let mut prefix = vec![zero; m_used];
    let mut tmp = vec![zero; m_used];
    let mut sync_free = vec![zero; m_used];
    let mut num = vec![0.0; m_used];
    let mut den = vec![0.0; m_used];
    let mut before = vec![0.0; m_used];
    let max_h = tracked.iter().map(|t| t.strength.harmonic).max()?;
    let min_h = tracked.iter().map(|t| t.strength.harmonic).min()?;
    let mut iterations = 0;
    if let AngleFilter::Fit(f) = &mut filter {
        f.prepare(&theta);
    }
    for it in 1..=MAX_ITERATIONS {
        iterations = it;
        num.iter_mut().for_each(|v| *v = 0.0);
        den.iter_mut().for_each(|v| *v = 0.0);
        let admit = it.max(min_h);
        // Pass 1: every admitted harmonic demodulated by the current angle
        // and fitted, with its angle deviation at each low shaft order.
        for (i, t) in tracked.iter().enumerate() {
            if t.strength.harmonic > admit {
                continue;
            }
            let o = t.strength.order;
            let z = &mut demodulated[i];
            for m in 0..m_used {
                // Phase of the shift exp(i 2 pi k0 m / M), exact in integers.
                let shift =
                    ((t.shift_bins as u128 * m as u128) % m_len as u128) as f64 / m_len as f64;
                let ph = o * theta[m];
                let cyc = (shift - (ph - ph.floor())) * TAU;
                let (sn, cs) = cyc.sin_cos();
                z[m] = t.band[m] * Complex::new(cs, sn);
            }
            if let AngleFilter::Fit(f) = &mut filter {
                f.fit(z);
                coefs[i].copy_from_slice(&f.coef);
                if n_low > 0 {
                    let z_power: f64 = z
                        .iter()
                        .zip(&f.weights)
                        .map(|(v, w)| w * v.norm_sqr())
                        .sum();
                    f.low_order_deviations(o, z_power, &mut deviations[i]);
                }
            }
        }
        // The speed at a low order of a shaft is read from the stages with
        // no gear on it (inverse-variance mean of their harmonics); each
        // other harmonic's deviation there is set to it.
        speed_reading.iter_mut().for_each(|c| *c = (zero, 0.0));
        for (i, t) in tracked.iter().enumerate() {
            if t.strength.harmonic > admit {
                continue;
            }
            for (k, c) in speed_reading.iter_mut().enumerate() {
                let (d, v) = deviations[i][k];
                if !replaced[i][k]
                    && v > 0.0
                    && v.is_finite()
                    && d.re.is_finite()
                    && d.im.is_finite()
                {
                    c.0 += d / v;
                    c.1 += 1.0 / v;
                }
            }
        }
        // Pass 2: the removed part subtracted, the rest low-passed, and
        // the harmonics' angle increments combined.
        for (i, t) in tracked.iter().enumerate() {
            if t.strength.harmonic > admit || t.reads_low_orders_only {
                continue;
            }
            let o = t.strength.order;
            let z = &mut demodulated[i];
            match &mut filter {
                AngleFilter::Fit(f) => {
                    for (k, d) in delta.iter_mut().enumerate() {
                        let (sum, w) = speed_reading[k];
                        *d = if substitute && replaced[i][k] && w > 0.0 {
                            sum / w - deviations[i][k].0
                        } else {
                            zero
                        };
                    }
                    f.shift_low_orders(z, coefs[i][0], o, &delta);
                    f.subtract_and_lowpass(
                        &theta,
                        z,
                        &coefs[i],
                        &mut zf,
                        &mut sync_free,
                        &mut prefix,
                        &mut tmp,
                    )
                }
                AngleFilter::Boxes(b) => {
                    b.apply(&theta, z, &mut zf, &mut prefix, &mut tmp);
                    sync_free.copy_from_slice(z);
                }
            }
            // Noise power: what the filter left out of the synchronous-free part.
            let sigma2 = sync_free
                .iter()
                .zip(&zf)
                .map(|(a, b)| (a - b).norm_sqr())
                .sum::<f64>()
                / m_used as f64;
            let sigma2 = sigma2.max(f64::MIN_POSITIVE);
            for m in 1..m_used {
                let c = zf[m] * zf[m - 1].conj();
                let w = o * o * c.norm() / sigma2;
                num[m] += w * c.arg() / (TAU * o);
                den[m] += w;
            }
        }
        let mut correction = 0.0;
        before.copy_from_slice(&theta);
        for m in 1..m_used {
            if den[m] > 0.0 {
                correction += num[m] / den[m];
            }
            theta[m] += correction;
        }
        extrapolate_ends(&mut theta, &times);
        if let AngleFilter::Fit(f) = &mut filter {
            f.prepare(&theta);
            f.clean_angle(&mut theta, &times, &mut tmp);
        }
        // Largest change of the angle relative to its start (a constant
        // shift is no change).
        let (d0, mut max_step) = (theta[0] - before[0], 0.0f64);
        for (a, b) in theta.iter().zip(&before) {
            max_step = max_step.max((a - b - d0).abs());
        }
        if it >= MIN_ITERATIONS.max(max_h) && max_step < ANGLE_TOLERANCE_REV {
            break;
        }
        if it >= max_h && max_step < LINEAR_STEP_REV {
            substitute = true;
        }
    }

    // Speed on the decimated grid (central differences). On the coarsest
    // grid (0.39 s) these read a 0.36 Hz wobble 13 % low (`sin w / w`);
    // the angle spline's derivative (0.3 % low) was tried and not kept:
    // it passes the estimate's noise above the tracked band, which the
    // difference attenuates, so constant-speed recordings read as varying
    // (tests/suite/tracking_estimate.rs `constant_speed_is_not_varying`).
    let curve_rpm: Vec<f64> = (0..m_used)
        .map(|m| {
            let (a, b) = (m.saturating_sub(1), (m + 1).min(m_used - 1));
            (theta[b] - theta[a]) / (times[b] - times[a]) * SECONDS_PER_MINUTE
        })
        .collect();
    // Angle at every sample: the detrended decimated angle through the
    // spline (the spline's mirror ends would bend a straight line), plus
    // the trend.
    let rate = (theta[m_used - 1] - theta[0]) / times[m_used - 1];
    let detrended: Vec<f64> = theta
        .iter()
        .zip(&times)
        .map(|(a, t)| a - rate * t)
        .collect();
    let spline = CubicSpline::new(&detrended);
    let last_u = (m_used - 1) as f64;
    let angle_rev: Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 / fs;
            let u = (t / dt).min(last_u + 1.0);
            let v = if u <= last_u {
                spline.eval(u)
            } else {
                // Beyond the last decimated point (under one step): hold
                // the detrended value.
                detrended[m_used - 1]
            };
            v + rate * t
        })
        .collect();
    Some(Refined {
        angle_rev,
        curve_time_s: times,
        curve_rpm,
        harmonics_used: tracked.len(),
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A slightly uneven angle grid over `span_rev` (a speed wobble).
    fn grid(m: usize, span_rev: f64) -> Vec<f64> {
        (0..m)
            .map(|j| {
                let u = j as f64 / (m - 1) as f64;
                span_rev * (u + 0.003 * (TAU * 2.7 * u).sin())
            })
            .collect()
    }

    /// The bench's shafts: input, intermediate (60/25) and output
    /// (60/25 * 60/45), in input revolutions.
    const BENCH_SHAFT_REVS: [f64; 3] = [1.0, 2.4, 3.2];

    /// The bench's filter prepared on [`grid`]: 600 points over 29 rev.
    fn prepared() -> (NonSyncFilter, Vec<f64>) {
        let (m, span) = (600, 29.0);
        let theta = grid(m, span);
        let mut f = NonSyncFilter::new(&BENCH_SHAFT_REVS, span, span / m as f64, m);
        f.prepare(&theta);
        (f, theta)
    }

    #[test]
    fn factored_gram_matches_the_direct_sum() {
        let (f, theta) = prepared();
        let (m, p) = (theta.len(), f.orders.len());
        assert!(f.low_orders() > 0 && p > f.low_start + 2);
        let total: f64 = f.weights.iter().sum();
        let mut worst = 0.0f64;
        for r in 0..p {
            for c in 0..=r {
                // Direct: sum w conj(e_r) e_c, from the basis itself.
                let mut g = Complex::new(0.0, 0.0);
                for j in 0..m {
                    g += f.basis[r * m + j].conj() * f.basis[c * m + j] * f.weights[j];
                }
                if r == c {
                    g += SYNC_FIT_RIDGE * total;
                }
                // Factored: (L L^H)[r][c].
                let mut h = Complex::new(0.0, 0.0);
                for k in 0..=c {
                    h += f.chol[r * p + k] * f.chol[c * p + k].conj();
                }
                worst = worst.max((g - h).norm() / total);
            }
        }
        assert!(
            worst < 1e-10,
            "largest Gram mismatch {worst:.2e} of the total weight"
        );
        // The -q rows are the conjugates of the +q rows.
        for r in (KEPT_TERMS..p).step_by(2) {
            assert!((f.orders[r] + f.orders[r + 1]).abs() < 1e-12);
            let e = f.basis[r * m + m / 3];
            let c = (TAU * f.orders[r] * (theta[m / 3] - theta[0])).sin_cos();
            assert!((e - Complex::new(c.1, c.0)).norm() < 1e-9);
            assert!((f.basis[(r + 1) * m + m / 3] - e.conj()).norm() < 1e-15);
        }
    }

    #[test]
    fn fit_recovers_a_combination_of_its_basis() {
        let (mut f, theta) = prepared();
        let (m, p) = (theta.len(), f.orders.len());
        let truth: Vec<Complex<f64>> = (0..p)
            .map(|r| Complex::new((r as f64 * 0.37).sin(), (r as f64 * 0.91).cos()) * 0.1)
            .collect();
        let z: Vec<Complex<f64>> = (0..m)
            .map(|j| (0..p).map(|r| truth[r] * f.basis[r * m + j]).sum())
            .collect();
        f.fit(&z);
        for (r, (c, t)) in f.coef.iter().zip(&truth).enumerate() {
            assert!(
                (c - t).norm() < 1e-6,
                "slot {r} (order {}): {c} vs {t}",
                f.orders[r]
            );
        }
    }
}
