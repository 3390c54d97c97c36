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

/// Most harmonics tracked at once (the strongest).
pub const MAX_TRACKED: usize = 6;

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
    Fit(NonSyncFilter),
    Boxes(BoxCascade),
}

/// The angle-domain filter of a demodulated harmonic `z(theta)` (module
/// docs of [`super`]): least-squares fit, over the whole record, of the
/// mean and of `exp(i 2 pi q theta)` at every order `q` (both signs)
/// synchronous with a shaft from [`MIN_FITTED_SHAFT_ORDER`] and
/// [`MIN_FITTED_INPUT_ORDER`] up to [`NonSyncFilter::max_order`]; the fitted
/// synchronous terms are subtracted (the mean is kept), and what is left
/// is low-passed by four passes of a box of `SINC4_HALF_POWER /
/// TRACK_HALF_POWER_ORDERS` revolutions (response `sinc^4`, sidelobes at
/// most 0.217^4 = 0.22 %). The fit reaches the box's first null, so a
/// fitted synchronous component passes neither (it is fitted below the null and
/// under the sidelobes above it).
///
/// The fit is a small complex Cholesky solve written here: the crate has no
/// linear-algebra dependency, and the system is at most a few dozen
/// unknowns, rebuilt once per iteration and shared by every harmonic.
#[derive(Debug, Clone)]
struct NonSyncFilter {
    /// Fitted orders, cycles per input revolution: the first
    /// [`KEPT_TERMS`] slots are the kept polynomial terms, then each
    /// synchronous order with both signs.
    orders: Vec<f64>,
    lowpass: BoxCascade,
    /// `exp(i 2 pi q_p (theta_m - theta_0))`, row `p`, `orders.len() * m`.
    basis: Vec<Complex<f64>>,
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
        for &l in shaft_revs {
            if !(l.is_finite() && l > 0.0 && l < 0.5 * span_rev) {
                continue;
            }
            let mut k = MIN_FITTED_SHAFT_ORDER;
            while k / l <= q_max {
                if k / l >= MIN_FITTED_INPUT_ORDER {
                    sync.push(k / l);
                }
                k += 1.0;
            }
        }
        sync.sort_by(f64::total_cmp);
        sync.dedup_by(|a, b| (*a - *b).abs() < 1e-9 * *b);
        // The kept terms' slots (their "orders" are unused).
        let mut orders = vec![0.0; KEPT_TERMS];
        for q in sync {
            orders.push(q);
            orders.push(-q);
        }
        let p = orders.len();
        Self {
            orders,
            lowpass: BoxCascade {
                lengths_rev: vec![box_rev, box_rev],
            },
            basis: vec![Complex::new(0.0, 0.0); p * m],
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
            let out = &mut self.basis[row * m..(row + 1) * m];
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
        let total: f64 = self.weights.iter().sum();
        // Gram G[r][c] = sum w conj(e_r) e_c into the lower triangle, then
        // its Cholesky factor in place.
        for r in 0..p {
            for c in 0..=r {
                let (er, ec) = (
                    &self.basis[r * m..(r + 1) * m],
                    &self.basis[c * m..(c + 1) * m],
                );
                let mut g = Complex::new(0.0, 0.0);
                for ((a, b), &w) in er.iter().zip(ec).zip(&self.weights) {
                    g += a.conj() * b * w;
                }
                if r == c {
                    g += SYNC_FIT_RIDGE * total;
                }
                self.chol[r * p + c] = g;
            }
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

    /// `z` without its synchronous part, low-passed, into `out`
    /// (`sync_free`, `prefix`, `tmp` scratch of `z`'s length).
    fn apply(
        &mut self,
        theta: &[f64],
        z: &[Complex<f64>],
        out: &mut [Complex<f64>],
        sync_free: &mut [Complex<f64>],
        prefix: &mut [Complex<f64>],
        tmp: &mut [Complex<f64>],
    ) {
        let m = theta.len();
        let p = self.orders.len();
        self.fit(z);
        sync_free.copy_from_slice(z);
        for r in KEPT_TERMS..p {
            let c = self.coef[r];
            for (s, e) in sync_free.iter_mut().zip(&self.basis[r * m..(r + 1) * m]) {
                *s -= c * e;
            }
        }
        self.lowpass.apply(theta, sync_free, out, prefix, tmp);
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
        for r in KEPT_TERMS..p {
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
            let er = &self.basis[r * m..(r + 1) * m];
            let mut b = Complex::new(0.0, 0.0);
            for ((e, v), &w) in er.iter().zip(z).zip(&self.weights) {
                b += e.conj() * v * w;
            }
            self.coef[r] = b;
        }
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
}

/// Refines the ridge into the angle at every sample (module docs).
/// `shaft_revs` are the shafts' revolution lengths in input revolutions.
/// Returns `None` when no harmonic is strong enough.
pub fn refine<S: AsRef<[f64]>>(
    channels: &[S],
    sample_rate_hz: f64,
    shaft_revs: &[f64],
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
    chosen.truncate(MAX_TRACKED);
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
    for ((s, b), k) in chosen.into_iter().zip(bands).zip(keep) {
        if k {
            kept.push(s);
            kept_bands.push(b);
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
    for (s, &(k_lo, k_hi)) in kept.iter().zip(&kept_bands) {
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
        AngleFilter::Fit(NonSyncFilter::new(
            shaft_revs,
            theta[m_used - 1],
            max_step_rev,
            m_used,
        ))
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
    let mut z = vec![zero; m_used];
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
        for t in tracked.iter().filter(|t| t.strength.harmonic <= admit) {
            let o = t.strength.order;
            for m in 0..m_used {
                // Phase of the shift exp(i 2 pi k0 m / M), exact in integers.
                let shift =
                    ((t.shift_bins as u128 * m as u128) % m_len as u128) as f64 / m_len as f64;
                let ph = o * theta[m];
                let cyc = (shift - (ph - ph.floor())) * TAU;
                let (sn, cs) = cyc.sin_cos();
                z[m] = t.band[m] * Complex::new(cs, sn);
            }
            match &mut filter {
                AngleFilter::Fit(f) => {
                    f.apply(&theta, &z, &mut zf, &mut sync_free, &mut prefix, &mut tmp)
                }
                AngleFilter::Boxes(b) => {
                    b.apply(&theta, &z, &mut zf, &mut prefix, &mut tmp);
                    sync_free.copy_from_slice(&z);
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
    }

    // Speed on the decimated grid (central differences).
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
