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
//! `z = a exp(-i 2 pi o theta)` is low-passed by the angle-domain box
//! cascade; the increments `arg(zf[m] conj(zf[m-1])) / (2 pi o)` of all
//! harmonics, weighted by `o^2 |zf[m]| |zf[m-1]| / sigma^2` (inverse
//! variance of the angle increment, `sigma^2` the power of `z - zf`), are
//! averaged and summed into the angle correction. Harmonic `h` joins at
//! iteration `h` (the fundamentals pull in the coarse error, which the
//! higher harmonics' narrower pull-in range could not).

use super::ridge::{HarmonicStrength, Ridge};
use crate::gearbox::SECONDS_PER_MINUTE;
use crate::indicators::CubicSpline;
use realfft::num_complex::Complex;
use realfft::RealFftPlanner;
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
/// the fastest speed: covers the ridge's error with room to spare.
pub const BAND_MARGIN_ORDERS: f64 = 0.75;

/// Within this many input revolutions of either end of the record the
/// angle is extrapolated (the centred windows have no room there).
pub const EDGE_REV: f64 = 0.5;

/// Length of the stretch next to each edge that the extrapolation fits,
/// input revolutions.
pub const EDGE_FIT_REV: f64 = 2.0;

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
    let margin_hz = BAND_MARGIN_ORDERS * f_max;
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
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(n_ext);
    let mut cplanner = rustfft::FftPlanner::<f64>::new();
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
    let mut lengths: Vec<f64> = shaft_revs
        .iter()
        .cloned()
        .filter(|l| l.is_finite() && *l > 0.0 && *l < 0.5 * theta[m_used - 1])
        .collect();
    lengths.sort_by(f64::total_cmp);
    lengths.dedup_by(|a, b| (*a - *b).abs() < 1e-9 * *b);
    let cascade = BoxCascade {
        lengths_rev: lengths,
    };

    let zero = Complex::new(0.0, 0.0);
    let mut z = vec![zero; m_used];
    let mut zf = vec![zero; m_used];
    let mut prefix = vec![zero; m_used];
    let mut tmp = vec![zero; m_used];
    let mut num = vec![0.0; m_used];
    let mut den = vec![0.0; m_used];
    let max_h = tracked.iter().map(|t| t.strength.harmonic).max()?;
    let min_h = tracked.iter().map(|t| t.strength.harmonic).min()?;
    let mut iterations = 0;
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
            cascade.apply(&theta, &z, &mut zf, &mut prefix, &mut tmp);
            let sigma2 = z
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
        let before = theta.clone();
        for m in 1..m_used {
            if den[m] > 0.0 {
                correction += num[m] / den[m];
            }
            theta[m] += correction;
        }
        extrapolate_ends(&mut theta, &times);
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
