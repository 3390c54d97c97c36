//! Coarse speed ridge: the input speed in short frames, from where the mesh
//! harmonics of all stages hit strong lines jointly.
//!
//! Each frame is a Hann spectrum of every axis, normalised by its median
//! power (a robust noise level) and summed over axes. Over a grid of
//! candidate speeds the frame's score is the mean over stages and
//! harmonics `1..=RIDGE_HARMONICS` of `ln(1 + P(f) / n_axes)`, `P` the
//! normalised power linearly interpolated at the predicted frequency `f`
//! (the score of [`crate::diagnose::estimate_speed`], per frame). The best
//! grid speed is refined by a parabola through its neighbours, and a
//! [`RIDGE_MEDIAN_FRAMES`]-frame running median removes isolated outliers.
//! The ridge is good to a fraction of a frame bin at the highest harmonic
//! (about 0.3 % of the speed at the defaults), which is inside the pull-in
//! range of the phase refinement ([`super::phase`]).

use crate::diagnose::SPEED_HARMONICS;
use crate::gearbox::SECONDS_PER_MINUTE;

/// Frame length of the short-time spectra in cycles of the slowest mesh
/// fundamental at the nominal speed: its bin is 1/48 of the line's
/// frequency (2 %), and the 5th harmonic's 0.4 %, while a 30 -> 40 r/min
/// ramp in 50 s moves the line by under one bin in a frame at the bench
/// (48 cycles of 10.9 Hz: 4.4 s, rounded to 4 s at 512 Hz).
pub const RIDGE_FRAME_CYCLES: f64 = 48.0;

/// Shortest frame, samples (a spectrum of fewer bins has no median floor).
pub const MIN_FRAME_LEN: usize = 64;

/// Fewest frames: the frame is shortened until the record holds this many
/// at half-frame hops (a median over five needs them).
pub const MIN_FRAMES: usize = 7;

/// Harmonics per stage scored (the speed estimate's,
/// [`crate::diagnose::SPEED_HARMONICS`]).
pub const RIDGE_HARMONICS: usize = SPEED_HARMONICS;

/// Grid step of the candidate speeds: the highest harmonic moves by this
/// many frame bins between candidates.
const RIDGE_GRID_BINS: f64 = 0.25;

/// Relative half-width of the ridge's search around the nominal speed:
/// the whole-record search's [`crate::diagnose::SPEED_SEARCH_FRACTION`] (30 %) plus room
/// for a ramp's ends (a +-15 % ramp around a mean 14 % off nominal reaches
/// 31 %). Still under the 4/3 ratio of the bench's stage meshes, and the
/// joint score of both stages' harmonics tells that ambiguity apart.
pub const RIDGE_SEARCH_FRACTION: f64 = 0.35;

/// Stride of the first pass over the candidate speeds.
const COARSE_STRIDE: usize = 4;

/// Frames in the running median of the ridge.
pub const RIDGE_MEDIAN_FRAMES: usize = 5;

/// Standard deviation, in frames, of the local linear smoothing of the
/// ridge: makes the starting angle smooth, so that its error lies where the
/// refinement's angle-domain low-pass passes (and is corrected), not at the
/// shaft orders it nulls (and would keep).
pub const RIDGE_SMOOTH_FRAMES: f64 = 1.5;

/// Highest frequency used, as a fraction of Nyquist (keeps harmonics off
/// the anti-alias roll-off of real acquisitions).
const NYQUIST_FRACTION: f64 = 0.9;

/// Half-width, in frame bins, of the local noise floor around a harmonic
/// (a median over 2 * 16 + 1 bins: the line's own Hann main lobe is 4 bins).
const LOCAL_FLOOR_HALF_BINS: usize = 16;

/// How strongly one mesh harmonic stands out on one axis.
#[derive(Debug, Clone, PartialEq)]
pub struct HarmonicStrength {
    /// Channel index.
    pub channel: usize,
    /// Stage index.
    pub stage: usize,
    /// Harmonic number (1 = mesh fundamental).
    pub harmonic: usize,
    /// Order: cycles per input-shaft revolution.
    pub order: f64,
    /// Mean over frames of the line's power at the ridge over the local
    /// median power (dimensionless power ratio).
    pub snr: f64,
}

/// The coarse ridge.
#[derive(Debug, Clone, PartialEq)]
pub struct Ridge {
    /// Frame length, samples.
    pub frame_len: usize,
    /// Frame centres, s from the first sample.
    pub frame_time_s: Vec<f64>,
    /// Input speed per frame, r/min (after the running median).
    pub speed_rpm: Vec<f64>,
    /// Strength of every harmonic below Nyquist on every axis.
    pub strengths: Vec<HarmonicStrength>,
}

impl Ridge {
    /// Speed at `t_s`, r/min: linear between frame centres, and beyond the
    /// first and last centre along the nearest segment (a ramp goes on).
    pub fn speed_at(&self, t_s: f64) -> f64 {
        let t = &self.frame_time_s;
        let v = &self.speed_rpm;
        let k = t.partition_point(|&c| c <= t_s).clamp(1, t.len() - 1);
        let w = (t_s - t[k - 1]) / (t[k] - t[k - 1]);
        v[k - 1] + w * (v[k] - v[k - 1])
    }
}

/// Local linear regression of `v` (equally spaced) with Gaussian weights
/// of standard deviation `sigma` points, truncated at 3 sigma: smooths the
/// frame-to-frame scatter without biasing a ramp, ends included.
fn local_linear(v: &[f64], sigma: f64) -> Vec<f64> {
    let n = v.len();
    let reach = (3.0 * sigma).ceil() as usize;
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(reach), (i + reach + 1).min(n));
            let (mut s0, mut s1, mut s2, mut r0, mut r1) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for (j, &y) in v.iter().enumerate().take(b).skip(a) {
                let u = j as f64 - i as f64;
                let w = (-0.5 * (u / sigma).powi(2)).exp();
                s0 += w;
                s1 += w * u;
                s2 += w * u * u;
                r0 += w * y;
                r1 += w * u * y;
            }
            let det = s0 * s2 - s1 * s1;
            if det.abs() > 1e-12 * s0 * s2 {
                (r0 * s2 - r1 * s1) / det
            } else {
                r0 / s0
            }
        })
        .collect()
}

/// Median of a small slice (copied, sorted).
fn median(values: &mut [f64]) -> f64 {
    let n = values.len();
    let (_, &mut hi, _) = values.select_nth_unstable_by(n / 2, f64::total_cmp);
    if n % 2 == 1 {
        hi
    } else {
        let lo = values[..n / 2]
            .iter()
            .cloned()
            .fold(f64::NEG_INFINITY, f64::max);
        0.5 * (lo + hi)
    }
}

/// The coarse ridge of `channels` (module docs). `mesh_orders` are the
/// stage mesh fundamentals in cycles per input revolution; `nominal_rpm`
/// centres the search (+-[`RIDGE_SEARCH_FRACTION`]) unless `search_rpm` is
/// given. Returns `None` when the record is too short for
/// [`MIN_FRAMES`] frames or no candidate speed has a harmonic below Nyquist.
pub fn coarse_ridge<S: AsRef<[f64]> + Sync>(
    channels: &[S],
    sample_rate_hz: f64,
    mesh_orders: &[f64],
    nominal_rpm: Option<f64>,
    search_rpm: Option<(f64, f64)>,
) -> Option<Ridge> {
    let n = channels.first()?.as_ref().len();
    let fs = sample_rate_hz;
    let (o_min, o_max) = mesh_orders
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &o| (a.min(o), b.max(o)));
    if !(o_min > 0.0 && o_max.is_finite()) {
        return None;
    }
    // Frame length: RIDGE_FRAME_CYCLES of the slowest mesh at the centre
    // speed, a power of two, short enough for MIN_FRAMES frames.
    let centre_rpm = search_rpm.map(|(a, b)| 0.5 * (a + b)).or(nominal_rpm);
    let max_len = (2 * n / (MIN_FRAMES + 1)).max(MIN_FRAME_LEN);
    let mut frame_len = match centre_rpm {
        Some(r) => {
            let f_mesh = o_min * r / SECONDS_PER_MINUTE;
            let want = (RIDGE_FRAME_CYCLES * fs / f_mesh).max(MIN_FRAME_LEN as f64);
            // Nearest power of two in log scale.
            let p = want.log2().round().clamp(6.0, 40.0) as u32;
            1usize << p
        }
        None => max_len.next_power_of_two(),
    };
    while frame_len > max_len && frame_len > MIN_FRAME_LEN {
        frame_len /= 2;
    }
    if n < frame_len || frame_len < MIN_FRAME_LEN {
        return None;
    }
    let hop = frame_len / 2;
    let frames = (n - frame_len) / hop + 1;
    if frames < MIN_FRAMES.min(RIDGE_MEDIAN_FRAMES) {
        return None;
    }
    let df = fs / frame_len as f64;
    let bins = frame_len / 2 + 1;
    let f_top = NYQUIST_FRACTION * 0.5 * fs;
    let (lo, hi) = search_rpm.unwrap_or_else(|| match nominal_rpm {
        Some(r) => (
            r * (1.0 - RIDGE_SEARCH_FRACTION),
            r * (1.0 + RIDGE_SEARCH_FRACTION),
        ),
        None => (
            10.0 * df * SECONDS_PER_MINUTE / o_min,
            0.5 * f_top * SECONDS_PER_MINUTE / o_max,
        ),
    });
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return None;
    }
    let step = RIDGE_GRID_BINS * df * SECONDS_PER_MINUTE / (RIDGE_HARMONICS as f64 * o_max);
    let candidates = (((hi - lo) / step).ceil() as usize + 1).clamp(3, 200_000);
    let step = (hi - lo) / (candidates - 1) as f64;

    let n_axes = channels.len();
    let mut planner = crate::dsp::plans::RealPlans;
    let fft = planner.plan_fft_forward(frame_len);
    let window: Vec<f64> = (0..frame_len)
        .map(|k| {
            let x = std::f64::consts::PI * k as f64 / frame_len as f64;
            x.sin() * x.sin()
        })
        .collect();
    // Per frame and axis the normalised power, kept for the strengths.
    let mut axis_power: Vec<Vec<f64>> = vec![vec![0.0; bins * frames]; n_axes];
    let harmonic_list: Vec<f64> = mesh_orders
        .iter()
        .flat_map(|&o| (1..=RIDGE_HARMONICS).map(move |h| o * h as f64))
        .collect();
    let interp = |p: &[f64], f: f64| -> Option<f64> {
        if f >= f_top {
            return None;
        }
        let u = f / df;
        let k = u as usize;
        (k + 1 < p.len()).then(|| p[k] + (u - k as f64) * (p[k + 1] - p[k]))
    };
    // Frames side by side (each independent; scratch buffers per thread):
    // per frame its speed and each axis' normalised power.
    use rayon::prelude::*;
    let sort_len = bins.max(2 * LOCAL_FLOOR_HALF_BINS + 1);
    let per_frame: Vec<Option<(f64, Vec<Vec<f64>>)>> = (0..frames)
        .into_par_iter()
        .map_init(
            || {
                (
                    fft.make_input_vec(),
                    fft.make_output_vec(),
                    fft.make_scratch_vec(),
                    vec![0.0; bins],
                    vec![0.0; sort_len],
                )
            },
            |(time, freq, scratch, power, sort_buf), frame| {
                let start = frame * hop;
                let mut combined = vec![0.0; bins];
                let mut rows = Vec::with_capacity(n_axes);
                for ch in channels {
                    let x = &ch.as_ref()[start..start + frame_len];
                    let mean = x.iter().sum::<f64>() / frame_len as f64;
                    for ((t, &v), &w) in time.iter_mut().zip(x).zip(&window) {
                        *t = (v - mean) * w;
                    }
                    fft.process_with_scratch(time, freq, scratch)
                        .expect("buffer lengths match the plan");
                    for (p, z) in power.iter_mut().zip(freq.iter()) {
                        *p = z.norm_sqr();
                    }
                    sort_buf[..bins].copy_from_slice(power);
                    let floor = median(&mut sort_buf[1..bins]).max(f64::MIN_POSITIVE);
                    let row: Vec<f64> = power.iter().map(|p| p / floor).collect();
                    for (s, r) in combined.iter_mut().zip(&row) {
                        *s += r;
                    }
                    rows.push(row);
                }
                let score = |r: f64| -> f64 {
                    let (mut total, mut count) = (0.0, 0usize);
                    for &o in &harmonic_list {
                        if let Some(p) = interp(&combined, o * r / SECONDS_PER_MINUTE) {
                            total += (1.0 + p / n_axes as f64).ln();
                            count += 1;
                        }
                    }
                    if count == 0 {
                        f64::NEG_INFINITY
                    } else {
                        total / count as f64
                    }
                };
                // Every COARSE_STRIDE-th candidate, then every one around the best
                // of those (the score's peak is a Hann main lobe of 4 bins at the
                // highest harmonic, 16 fine steps: a stride of 4 cannot step over it).
                let (mut best_i, mut best) = (0usize, f64::NEG_INFINITY);
                for i in (0..candidates).step_by(COARSE_STRIDE) {
                    let s = score(lo + i as f64 * step);
                    if s > best {
                        best = s;
                        best_i = i;
                    }
                }
                let (a, b) = (
                    best_i.saturating_sub(COARSE_STRIDE),
                    (best_i + COARSE_STRIDE).min(candidates - 1),
                );
                for i in a..=b {
                    let s = score(lo + i as f64 * step);
                    if s > best {
                        best = s;
                        best_i = i;
                    }
                }
                if !best.is_finite() {
                    return None;
                }
                let mut r = lo + best_i as f64 * step;
                if best_i > 0 && best_i + 1 < candidates {
                    let (a, b, c) = (score(r - step), best, score(r + step));
                    let den = a - 2.0 * b + c;
                    if den < 0.0 {
                        r += 0.5 * step * (a - c) / den;
                    }
                }
                Some((r, rows))
            },
        )
        .collect();
    let mut sort_buf = vec![0.0; sort_len];
    let mut raw_speed = Vec::with_capacity(frames);
    let mut frame_time_s = Vec::with_capacity(frames);
    for (frame, result) in per_frame.into_iter().enumerate() {
        let (r, rows) = result?;
        for (dst, row) in axis_power.iter_mut().zip(rows) {
            dst[frame * bins..(frame + 1) * bins].copy_from_slice(&row);
        }
        raw_speed.push(r);
        frame_time_s.push(((frame * hop) as f64 + 0.5 * frame_len as f64) / fs);
    }
    let half = RIDGE_MEDIAN_FRAMES / 2;
    let medians: Vec<f64> = (0..frames)
        .map(|i| {
            let a = i.saturating_sub(half);
            let b = (i + half + 1).min(frames);
            let mut w: Vec<f64> = raw_speed[a..b].to_vec();
            median(&mut w)
        })
        .collect();
    let speed_rpm = local_linear(&medians, RIDGE_SMOOTH_FRAMES);

    // Strength of each harmonic on each axis along the ridge.
    let mut strengths = Vec::new();
    for (c, axis) in axis_power.iter().enumerate() {
        for (s, &o) in mesh_orders.iter().enumerate() {
            for h in 1..=RIDGE_HARMONICS {
                let order = o * h as f64;
                let (mut sum, mut count) = (0.0, 0usize);
                for (frame, &r) in speed_rpm.iter().enumerate() {
                    let p = &axis[frame * bins..(frame + 1) * bins];
                    let f = order * r / SECONDS_PER_MINUTE;
                    if f >= f_top {
                        continue;
                    }
                    let k = (f / df).round() as usize;
                    let lo_b = k.saturating_sub(LOCAL_FLOOR_HALF_BINS).max(1);
                    let hi_b = (k + LOCAL_FLOOR_HALF_BINS).min(bins - 1);
                    if hi_b <= lo_b + 4 {
                        continue;
                    }
                    let m = hi_b - lo_b + 1;
                    sort_buf[..m].copy_from_slice(&p[lo_b..=hi_b]);
                    let floor = median(&mut sort_buf[..m]).max(f64::MIN_POSITIVE);
                    let peak = p[k.saturating_sub(1).max(1)..=(k + 1).min(bins - 1)]
                        .iter()
                        .cloned()
                        .fold(0.0, f64::max);
                    sum += peak / floor;
                    count += 1;
                }
                if count == frames {
                    strengths.push(HarmonicStrength {
                        channel: c,
                        stage: s,
                        harmonic: h,
                        order,
                        snr: sum / count as f64,
                    });
                }
            }
        }
    }
    Some(Ridge {
        frame_len,
        frame_time_s,
        speed_rpm,
        strengths,
    })
}
