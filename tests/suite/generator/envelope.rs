//! The comparison baseline of issue 9: a 20-line envelope-spectrum detector.
//!
//! Band-pass around a housing resonance (FFT brick wall, +-[`BAND_HALF_WIDTHS`]
//! half-power bandwidths, at least [`MIN_HALF_BAND_HZ`]), Hilbert envelope
//! (the analytic signal of the band), Hann-windowed squared-envelope
//! spectrum of each axis over its median below [`AXIS_SCALE_BINS`]
//! (axis gains differ), summed over axes, and at each shaft's rate and its first [`HARMONICS`] harmonics the
//! largest bin within +-1 bin against a robust local floor: the median of
//! the bins within +-[`FLOOR_HALF_BINS`] (the tested bins and their neighbours excluded). Under
//! Gaussian noise each axis' bin is exponential about its mean, so the sum
//! over `A` axes normalised by its median is `Gamma(A)` scaled by the
//! Gamma median; p-values from `statrs`, Sidak over the 3 bins searched,
//! Bonferroni over every shaft and harmonic; fault when the smallest
//! corrected p-value is below [`ALPHA`], the shaft named is that line's.
//! It is told the resonance (as an engineer who tap-tested the housing
//! would be): it is a baseline, not a product.

use gearfault::recording::Recording;
use rustfft::{num_complex::Complex64, FftPlanner};
use statrs::distribution::{ContinuousCDF, Gamma};
use statrs::statistics::{Data, OrderStatistics};

/// Band half-width in half-power bandwidths (`2 zeta f_r`) of the resonance.
pub const BAND_HALF_WIDTHS: f64 = 2.0;
/// Smallest half-width of the band, Hz (the envelope must hold shaft-rate
/// harmonics with room for the floor window).
pub const MIN_HALF_BAND_HZ: f64 = 10.0;
/// Shaft-rate harmonics read.
pub const HARMONICS: usize = 3;
/// Half-width of the floor window, bins: +-2 Hz over 50 s; the median of
/// ~190 bins is within about 9 % (1 sd), which the far tail tolerates.
pub const FLOOR_HALF_BINS: usize = 100;
/// Bins (from 1) over whose median each axis' squared-envelope spectrum is
/// scaled before the sum: 4 Hz over 50 s, inside the squared envelope's
/// support (twice the band's half-width, at least 20 Hz).
pub const AXIS_SCALE_BINS: usize = 200;
/// Recording-level false-alarm level.
pub const ALPHA: f64 = 0.01;

/// Verdict of the baseline: `Some(shaft)` when it calls a fault.
pub fn detect(
    rec: &Recording,
    shafts: &[(String, f64)],
    centre_hz: f64,
    half_band_hz: f64,
) -> Option<String> {
    let (n, fs) = (rec.len_samples(), rec.sample_rate_hz);
    let df = fs / n as f64;
    let mut planner = FftPlanner::<f64>::new();
    let (fwd, inv) = (planner.plan_fft_forward(n), planner.plan_fft_inverse(n));
    let mut ses = vec![0.0; n / 2];
    for ch in &rec.channels {
        let mut x: Vec<Complex64> = ch.samples.iter().map(|&v| Complex64::new(v, 0.0)).collect();
        fwd.process(&mut x);
        for (k, c) in x.iter_mut().enumerate() {
            let in_band = k <= n / 2 && (k as f64 * df - centre_hz).abs() <= half_band_hz;
            *c = if in_band {
                *c * 2.0
            } else {
                Complex64::new(0.0, 0.0)
            };
        }
        inv.process(&mut x); // analytic signal of the band (times n)
        let mut e: Vec<Complex64> = x
            .iter()
            .map(|c| Complex64::new(c.norm_sqr(), 0.0))
            .collect();
        let mean = e.iter().map(|c| c.re).sum::<f64>() / n as f64;
        let hann = |i: usize| (std::f64::consts::PI * i as f64 / n as f64).sin().powi(2);
        e.iter_mut()
            .enumerate()
            .for_each(|(i, c)| c.re = (c.re - mean) * hann(i));
        fwd.process(&mut e);
        // Each axis on its own scale (gains differ), so that the sum is Gamma(A).
        let scale = Data::new(
            e[1..=AXIS_SCALE_BINS]
                .iter()
                .map(|c| c.norm_sqr())
                .collect::<Vec<f64>>(),
        )
        .median();
        ses.iter_mut()
            .zip(&e)
            .for_each(|(s, c)| *s += c.norm_sqr() / scale);
    }
    let lines: Vec<(usize, &String)> = shafts
        .iter()
        .flat_map(|(s, f)| {
            (1..=HARMONICS).map(move |h| (((h as f64 * f) / df).round() as usize, s))
        })
        .collect();
    let gamma = Gamma::new(rec.channels.len() as f64, 1.0).expect("shape > 0");
    let gamma_median = gamma.inverse_cdf(0.5);
    // Rank by the normalised statistic (monotone in the p-value, which underflows).
    let best = lines
        .iter()
        .filter(|(b, _)| b + 1 < ses.len())
        .map(|&(b, s)| {
            let floor: Vec<f64> = (b.saturating_sub(FLOOR_HALF_BINS).max(1)
                ..(b + FLOOR_HALF_BINS).min(ses.len()))
                .filter(|i| lines.iter().all(|(l, _)| i.abs_diff(*l) > 2))
                .map(|i| ses[i])
                .collect();
            (
                ses[b - 1].max(ses[b]).max(ses[b + 1]) / Data::new(floor).median() * gamma_median,
                s,
            )
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))?;
    let p_corrected = (1.0 - (1.0 - gamma.sf(best.0)).powi(3)) * lines.len() as f64;
    (p_corrected < ALPHA).then(|| best.1.clone())
}

/// The band the baseline reads around a resonance: centre and half-width, Hz.
pub fn band_for(freq_hz: f64, damping: f64) -> (f64, f64) {
    (
        freq_hz,
        (BAND_HALF_WIDTHS * 2.0 * damping * freq_hz).max(MIN_HALF_BAND_HZ),
    )
}
