//! Envelope evidence where the impacts are: the squared-envelope spectrum
//! of the most impulsive band, read at each shaft's rate and harmonics.
//!
//! Steps, per recording (axes combined):
//! 1. **Discrete/random separation by kinematics** (after Randall and
//!    Sawalhi 2011, who separate the discrete part before the envelope):
//!    the Hann spectrum of each axis is notched at every known discrete
//!    line that is present (shaft harmonics `1..=3`, mesh harmonics and
//!    their first-order sidebands, the discounted lines), over as many
//!    bins as the line's Hann leakage stays above the noise; and below
//!    [`LOW_CUT_SHAFT_HARMONICS`] times the fastest shaft rate. A recording
//!    resampled to an estimated speed profile is also notched within
//!    [`super::EvidenceInput::tracking_error_band_hz`] of every mesh
//!    harmonic: the estimate's error modulates the phase of every carrier
//!    alike, and those skirts beat in the envelope at the differences of
//!    mesh harmonics, which are shaft harmonics (docs/decision-rule.md
//!    section 3 has the measurement). What is
//!    left is the random part plus the fault's sideband and impact combs,
//!    which are not known lines. Each axis' spectrum is then pre-whitened
//!    (divided by the square root of its smooth floor, [`WHITENING_BLOCK_BINS`]),
//!    so that the band's squared envelope is flat under noise of any colour.
//! 2. **Band**: a kurtogram (Antoni 2007) on a dyadic tree with
//!    half-shifted bands, [`KURTOGRAM_LEVELS`] levels (bands of `fs/4` down
//!    to `fs/64`): the band whose axis-combined squared envelope has the
//!    largest kurtosis.
//! 3. **Squared-envelope spectrum** of that band, axes combined as
//!    `e(t) = sum_a |z_a(t)|^2 / mean |z_a|^2` (a sum of the axes' squared
//!    envelopes: under noise each bin of its spectrum is a linear
//!    combination of many independent terms, so its power is exponential
//!    about the local mean whatever the correlation between axes).
//! 4. **Statistic per shaft**: `T = sum_h min(x_h, c)` over the harmonics
//!    of the shaft's rate up to [`ENVELOPE_HARMONICS`] times the fastest
//!    shaft's rate (one band in hertz for every shaft), `x_h` the
//!    power at the nearest bin over the local floor (median of the bins
//!    within [`FLOOR_HALF_WINDOW_BINS`] over `ln 2`), capped at the level
//!    `c = ln(1 / LINE_CAP_TAIL)` that a noise bin exceeds once in
//!    [`LINE_CAP_TAIL`], so that a bearing line falling on a shaft harmonic
//!    adds at most a few units. Harmonics within [`SHARED_BINS`] of another
//!    shaft's harmonic are skipped, so the item names its own shaft, and
//!    so are those within the main lobe of a harmonic of a discounted
//!    non-synchronous line (below), which is a bearing's comb, not the
//!    shaft's.
//! 5. **Null**: with `x ~ Exp(1)` under noise, `min(x, c)` has mean
//!    `1 - e^-c` and second moment `2 - 2 e^-c (1 + c)`; the floor's
//!    relative error (variance [`FLOOR_VARIANCE_FACTOR`] over the bins in
//!    the median, shared between harmonics in proportion to the overlap of
//!    their windows) adds `mean^2 sum_ik rho_ik var_floor`. The null is the
//!    Gamma with that mean and variance ([`Null::Gamma`], moment-matched).
//!
//! Strong lines of the squared-envelope spectrum away from every shaft
//! harmonic (a rolling bearing's impacts lie at non-integer orders) and an
//! impulsive band with nothing at any shaft rate (knocks) are returned as
//! [`Discounted`] items.

use super::tsa::{known_lines_hz, single_gear};
use super::{Backing, Discounted, Evidence, EvidenceInput, EvidenceKind, Null};
use crate::indicators::DEFAULT_SHAFT_HARMONICS;
use rustfft::num_complex::Complex;

/// Extent of the squared-envelope band read, in harmonics of the fastest
/// shaft's rate (default): every shaft's harmonics are summed up to 20
/// times the fastest rate (11.7 Hz on the bench at 35 r/min; 20 harmonics
/// of the input shaft, 48 of the intermediate, 64 of the output, less
/// those shared with another shaft).
///
/// An impact train once per turn puts its squared envelope's power in
/// many harmonics, as far as the ring's own spectrum reaches: the squared
/// envelope of a mode's free decay `exp(-2 zeta w_r t)` has its half-power
/// frequency at `2 zeta f_r`, 6-20 Hz for a housing mode of damping ratio
/// 0.05 at 60-200 Hz, whatever shaft struck. So the band is one band in
/// hertz for every shaft, not a count of each shaft's harmonics: with 20
/// harmonics per shaft the output shaft was read to 3.6 Hz only, and an
/// impact once per output turn (9 turns in 50 s) was detected in 94.5 %
/// of the independent generator's recordings at 3 dB, against 98.5 % read
/// over the same band as the input (docs/decision-rule.md section 6).
pub const ENVELOPE_HARMONICS: usize = 20;

/// Name of the envelope item's backing value: how many shaft harmonics the
/// statistic summed (those shared with another shaft are skipped).
pub const ENVELOPE_HARMONICS_READ: &str = "shaft harmonics read";

/// Name of the envelope item's backing value: the highest harmonic read,
/// Hz (at most [`ENVELOPE_HARMONICS`] times the fastest shaft's rate).
pub const ENVELOPE_HIGHEST_READ_HZ: &str = "highest harmonic read, Hz";

/// Dyadic levels of the kurtogram: bands of `fs / 2^(l+1)`, `l = 1..=5`
/// (128 Hz down to 8 Hz at 512 Hz): the narrowest still holds the shaft
/// harmonics the statistic reads and a resonance of damping ratio 0.05 at
/// 80 Hz (half-power width 8 Hz).
pub const KURTOGRAM_LEVELS: usize = 5;

/// Upper-tail probability of a noise bin at which a line's normalised
/// power is capped (`c = ln 1000 = 6.9`).
pub const LINE_CAP_TAIL: f64 = 1e-3;

/// Half-width of the floor window, bins (2 Hz over 50 s: about ten
/// harmonics of the slowest shaft, so a fault's own lines move the median
/// little).
pub const FLOOR_HALF_WINDOW_BINS: usize = 100;

/// Variance of the floor's relative error times the bins in its median:
/// the sample median of `n` unit exponentials has variance `1 / n` about
/// `ln 2`, i.e. `1 / (n ln^2 2) = 2.08 / n` relative; doubled for the
/// correlation of neighbouring bins of a windowed spectrum.
pub const FLOOR_VARIANCE_FACTOR: f64 = 4.2;

/// A harmonic within this many bins of another shaft's harmonic is shared
/// and skipped (the main lobe of the squared Hann window).
pub const SHARED_BINS: f64 = 2.0;

/// Spectrum below this many times the fastest shaft rate is notched
/// (unbalance, misalignment and drift; the default shaft harmonics plus one).
pub const LOW_CUT_SHAFT_HARMONICS: f64 = (DEFAULT_SHAFT_HARMONICS + 1) as f64;

/// A known line is notched when its Hann bin power exceeds this many times
/// the local floor (a noise bin does so with probability `e^-10 = 5e-5`).
pub const NOTCH_PRESENT_FACTOR: f64 = 10.0;

/// Family-wise p-value over the bins searched below which a line of the
/// squared-envelope spectrum away from every shaft harmonic is reported as
/// discounted impacts.
pub const DISCOUNT_ALPHA: f64 = 1e-6;

/// An impulsive band with nothing at any shaft rate is reported as knocks
/// when its envelope kurtosis is at least this many times the median over
/// the kurtogram's bands (noise reads about 2.8 under the record's Hann
/// window, whatever the band).
pub const KNOCK_KURTOSIS_RATIO: f64 = 2.0;

/// Options of [`envelope_evidence`] (defaults: the constants above).
#[derive(Debug, Clone, PartialEq)]
pub struct EnvelopeOptions {
    /// Extent of the band read, in harmonics of the fastest shaft's rate:
    /// see [`ENVELOPE_HARMONICS`].
    pub harmonics: usize,
    /// See [`KURTOGRAM_LEVELS`].
    pub levels: usize,
    /// See [`LINE_CAP_TAIL`].
    pub line_cap_tail: f64,
    /// See [`FLOOR_HALF_WINDOW_BINS`].
    pub floor_half_window_bins: usize,
}

impl Default for EnvelopeOptions {
    fn default() -> Self {
        Self {
            harmonics: ENVELOPE_HARMONICS,
            levels: KURTOGRAM_LEVELS,
            line_cap_tail: LINE_CAP_TAIL,
            floor_half_window_bins: FLOOR_HALF_WINDOW_BINS,
        }
    }
}

/// Envelope evidence (one item per shaft) and what was discounted (module
/// docs). Empty when the channels are empty, of unequal or too short
/// length, or not finite.
pub fn envelope_evidence(
    input: &EvidenceInput,
    opts: &EnvelopeOptions,
) -> (Vec<Evidence>, Vec<Discounted>) {
    let mut evidence = Vec::new();
    let mut discounted = Vec::new();
    let fs = input.sample_rate_hz;
    let Some(n) = input.channels.iter().map(|c| c.len()).min() else {
        return (evidence, discounted);
    };
    if n < 256
        || !(fs.is_finite() && fs > 0.0)
        || input
            .channels
            .iter()
            .any(|c| c.iter().any(|v| !v.is_finite()))
    {
        return (evidence, discounted);
    }
    let df = fs / n as f64;
    let nb = n / 2 + 1;
    // 1. Hann spectra, notched.
    let mut planner = crate::dsp::plans::RealPlans;
    let fwd = planner.plan_fft_forward(n);
    let hann: Vec<f64> = (0..n)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos())
        .collect();
    let mut buf = vec![0.0; n];
    let mut spectra: Vec<Vec<Complex<f64>>> = Vec::with_capacity(input.channels.len());
    for ch in input.channels {
        for ((b, x), w) in buf.iter_mut().zip(&ch[..n]).zip(&hann) {
            *b = x * w;
        }
        let mut out = fwd.make_output_vec();
        fwd.process(&mut buf, &mut out)
            .expect("buffer lengths come from the plan");
        spectra.push(out);
    }
    let fastest = input
        .kinematics
        .shafts
        .iter()
        .map(|s| s.freq_hz)
        .fold(0.0, f64::max);
    let low_bin = ((LOW_CUT_SHAFT_HARMONICS * fastest / df).ceil() as usize).min(nb);
    let mut keep = vec![true; nb];
    keep[..low_bin].iter_mut().for_each(|k| *k = false);
    keep[nb - 1] = false;
    if input.faithful_band_hz < fs / 2.0 {
        let top = ((input.faithful_band_hz / df).floor().max(0.0) as usize).min(nb);
        keep[top..].iter_mut().for_each(|k| *k = false);
    }
    for f in known_lines_hz(input) {
        let b = (f / df).round() as isize;
        if b < 0 || b as usize >= nb {
            continue;
        }
        let b = b as usize;
        let mut ratio: f64 = 0.0;
        for s in &spectra {
            let floor = block_floor(s, b, 64);
            let peak = (b.saturating_sub(1)..=(b + 1).min(nb - 1))
                .map(|i| s[i].norm_sqr())
                .fold(0.0, f64::max);
            if floor > 0.0 {
                ratio = ratio.max(peak / floor);
            }
        }
        if ratio > NOTCH_PRESENT_FACTOR {
            // Hann leakage power d bins away is at most 1/(pi d (d^2-1))^2.
            let d = ((ratio.sqrt() / std::f64::consts::PI).cbrt().ceil() as usize + 1).max(3);
            for k in &mut keep[b.saturating_sub(d)..=(b + d).min(nb - 1)] {
                *k = false;
            }
        }
    }
    // Resampled to an estimated profile: the estimate's error is phase
    // modulation common to every carrier within the tracked band, whose
    // skirts beat in the envelope at the differences of mesh harmonics
    // (shaft harmonics); notched with the carriers.
    if input.tracking_error_band_hz > 0.0 {
        let half = (input.tracking_error_band_hz / df).ceil() as usize;
        for m in &input.kinematics.meshes {
            if m.freq_hz.is_nan() || m.freq_hz <= 0.0 {
                continue;
            }
            let mut h = 1.0;
            while h * m.freq_hz < fs / 2.0 {
                let b = (h * m.freq_hz / df).round() as usize;
                for k in &mut keep[b.saturating_sub(half)..=(b + half).min(nb - 1)] {
                    *k = false;
                }
                h += 1.0;
            }
        }
    }

    // Pre-whitening of the random part: each axis' spectrum divided by the
    // square root of its smooth floor, so that the band's squared envelope
    // has a flat spectrum whatever the noise's colour (with a 1/f floor,
    // a band's squared-envelope spectrum rises towards zero frequency and
    // a local median under-reads it at the lowest shaft harmonics:
    // measured on the independent generator's pink noise, two of five
    // false alarms were envelope items led by lines at 0.66-1.32 Hz).
    whiten(&mut spectra, WHITENING_BLOCK_BINS);

    // 2. Kurtogram.
    let mut cplan = crate::dsp::plans::ComplexPlans;
    let mut best: Option<(f64, usize, usize)> = None; // (kurtosis, lo bin, hi bin)
    let mut all_kurtosis = Vec::new();
    for level in 1..=opts.levels.max(1) {
        let width = (nb - 1) >> level;
        if width < 16 {
            break;
        }
        let mut lo = 0;
        while lo + width < nb {
            let hi = lo + width;
            let usable = keep[lo..hi].iter().filter(|k| **k).count();
            if usable * 2 >= width {
                let k = band_kurtosis(&spectra, &keep, lo, hi, &mut cplan);
                all_kurtosis.push(k);
                if best.is_none_or(|(bk, _, _)| k > bk) {
                    best = Some((k, lo, hi));
                }
            }
            lo += width / 2;
        }
    }
    let Some((kurt, lo, hi)) = best else {
        return (evidence, discounted);
    };
    // The typical band's kurtosis: the reference for "impulsive".
    let typical_kurtosis = crate::dsp::upper_median(&mut all_kurtosis);
    // 3. Squared-envelope spectrum of the chosen band (zero-padded to twice
    // the band so the square does not alias).
    let width = hi - lo;
    let len = 2 * width;
    let ifft = cplan.plan_fft_inverse(len);
    let mut env = vec![0.0; len];
    let mut z = vec![Complex::default(); len];
    for s in &spectra {
        z.iter_mut().for_each(|v| *v = Complex::default());
        for (i, b) in (lo..hi).enumerate() {
            if keep[b] {
                z[i] = s[b];
            }
        }
        ifft.process(&mut z);
        let total: f64 = z.iter().map(|c| c.norm_sqr()).sum();
        if total <= 0.0 {
            continue;
        }
        let inv = len as f64 / total;
        for (e, c) in env.iter_mut().zip(&z) {
            *e += c.norm_sqr() * inv;
        }
    }
    let mean_e = env.iter().sum::<f64>() / len as f64;
    env.iter_mut().for_each(|e| *e -= mean_e);
    // Hann window: a strong envelope line that is not a shaft harmonic (a
    // speed fluctuation's amplitude modulation, a bearing's impacts) leaks
    // d bins away with power ~ 1 / (pi d)^2 under the rectangular window,
    // enough to light shaft harmonics several bins off; Hann's leakage
    // falls as 1 / d^6 (and its scalloping loss is 1.4 dB, not 3.9).
    for (i, e) in env.iter_mut().enumerate() {
        *e *= 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / len as f64).cos();
    }
    let efwd = planner.plan_fft_forward(len);
    let mut ses_c = efwd.make_output_vec();
    efwd.process(&mut env, &mut ses_c)
        .expect("buffer lengths come from the plan");
    // SES bins are at k / (n / fs) Hz, like the record's spectrum.
    let ses: Vec<f64> = ses_c.iter().map(|c| c.norm_sqr()).collect();
    let ses_len = ses.len();
    let band = Backing::Band {
        lo_hz: lo as f64 * df,
        hi_hz: hi as f64 * df,
    };

    // Discounted first: strong envelope lines away from every shaft
    // harmonic (a rolling bearing's impacts at a non-integer order), whose
    // harmonics the shafts' statistics then skip.
    let shafts = &input.kinematics.shafts;
    let first_bin = 3usize;
    let input_hz = input
        .kinematics
        .shaft_freq_hz(&input.gearbox.input_shaft)
        .unwrap_or(fastest);
    let top_bin = (ses_len - 1).min(((opts.harmonics as f64 + 0.5) * fastest / df) as usize);
    let near_sync = |b: usize| {
        shafts.iter().any(|s| {
            nearest_harmonic(b as f64 * df, s.freq_hz, df)
                .is_some_and(|(_, off)| off <= SHARED_BINS + 0.5)
        })
    };
    let floors: Vec<f64> = (0..ses_len)
        .map(|b| block_floor_real(&ses, b, 64))
        .collect();
    let searched = top_bin.saturating_sub(first_bin).max(1) as f64;
    let threshold = (searched / DISCOUNT_ALPHA).ln();
    let mut taken: Vec<f64> = Vec::new();
    for _ in 0..3 {
        let mut best_line: Option<(usize, f64)> = None;
        for b in first_bin + 3..=top_bin {
            if near_sync(b) || floors[b] <= 0.0 {
                continue;
            }
            let f = b as f64 * df;
            if taken.iter().any(|&t| {
                let m = (f / t).round();
                m >= 1.0 && (m * t - f).abs() <= 3.0 * df
            }) {
                continue;
            }
            let v = ses[b] / floors[b];
            if v > threshold && best_line.is_none_or(|(_, bv)| v > bv) {
                best_line = Some((b, v));
            }
        }
        let Some((b, _)) = best_line else { break };
        let f = b as f64 * df;
        taken.push(f);
        discounted.push(Discounted {
            what: "non-synchronous impacts".into(),
            freq_hz: f,
            sentence: format!(
                "impacts at {:.2} x input shaft ({f:.3} Hz), synchronous with no gear: not a gear fault (a bearing?)",
                f / input_hz
            ),
        });
    }

    // 4-5. Per shaft.
    let cap = (1.0 / opts.line_cap_tail).ln();
    let mean_c = 1.0 - (-cap).exp();
    let second_c = 2.0 - 2.0 * (-cap).exp() * (1.0 + cap);
    let var_c = second_c - mean_c * mean_c;
    let w = opts.floor_half_window_bins;
    let mut any_significant = false;
    // Every shaft over the same band: up to `harmonics` times the fastest
    // shaft's rate (`ENVELOPE_HARMONICS`).
    let band_top_hz = opts.harmonics as f64 * fastest;
    for s in shafts {
        let mut bins = Vec::new();
        let mut values = Vec::new();
        let mut floor_n = Vec::new();
        // The epsilon keeps the fastest shaft's last harmonic, whose
        // ratio may round just below the whole number.
        let shaft_harmonics = (band_top_hz / s.freq_hz * (1.0 + f64::EPSILON)).floor() as usize;
        for h in 1..=shaft_harmonics {
            let f = h as f64 * s.freq_hz;
            let x = f / df;
            let b = x.round() as usize;
            if b < first_bin + 3 || b + 3 >= ses_len {
                break;
            }
            let shared = shafts.iter().any(|o| {
                o.shaft != s.shaft
                    && nearest_harmonic(f, o.freq_hz, df).is_some_and(|(_, off)| off <= SHARED_BINS)
            });
            // A discounted comb's harmonic (a bearing's) leaks into a shaft
            // harmonic within the squared Hann window's main lobe; its
            // fundamental is known to half a bin, its m-th harmonic to m
            // halves.
            let non_synchronous = taken.iter().any(|&t| {
                nearest_harmonic(f, t, df).is_some_and(|(m, off)| off <= SHARED_BINS + 0.5 * m)
            });
            if shared || non_synchronous {
                continue;
            }
            let lo_w = b.saturating_sub(w).max(first_bin);
            let hi_w = (b + w).min(ses_len - 1);
            let mut pool: Vec<f64> = (lo_w..=hi_w)
                .filter(|i| i.abs_diff(b) > 2)
                .map(|i| ses[i])
                .collect();
            if pool.len() < 16 {
                continue;
            }
            let mid = pool.len() / 2;
            let (_, med, _) = pool.select_nth_unstable_by(mid, f64::total_cmp);
            let floor = *med / std::f64::consts::LN_2;
            if floor <= 0.0 {
                continue;
            }
            bins.push(b);
            values.push(ses[b] / floor);
            floor_n.push(pool.len());
        }
        let k = values.len();
        if k == 0 {
            continue;
        }
        let t: f64 = values.iter().map(|v| v.min(cap)).sum();
        let mean = k as f64 * mean_c;
        let mut var = k as f64 * var_c;
        let mut shared_floor = 0.0;
        for i in 0..k {
            for j in 0..k {
                let d = bins[i].abs_diff(bins[j]) as f64;
                let rho = (1.0 - d / (2.0 * w as f64)).max(0.0);
                let vi = FLOOR_VARIANCE_FACTOR / floor_n[i] as f64;
                let vj = FLOOR_VARIANCE_FACTOR / floor_n[j] as f64;
                shared_floor += rho * (vi * vj).sqrt();
            }
        }
        var += mean_c * mean_c * shared_floor;
        let null = Null::Gamma {
            shape: mean * mean / var,
            scale: var / mean,
        };
        let mut backing = vec![band.clone()];
        backing.push(Backing::Value {
            name: "envelope kurtosis of the band (noise: about 2.8 under the record window)".into(),
            value: kurt,
        });
        backing.push(Backing::Value {
            name: ENVELOPE_HARMONICS_READ.into(),
            value: k as f64,
        });
        backing.push(Backing::Value {
            name: ENVELOPE_HIGHEST_READ_HZ.into(),
            value: bins.last().map_or(0.0, |&b| b as f64 * df),
        });
        let mut lines: Vec<(usize, f64)> = values.iter().copied().enumerate().collect();
        lines.sort_by(|a, b| b.1.total_cmp(&a.1));
        for &(i, v) in lines.iter().take(6) {
            backing.push(Backing::Line {
                freq_hz: bins[i] as f64 * df,
                order: 0,
                snr_db: 10.0 * v.max(1e-12).log10(),
            });
        }
        let (stage, gear) = single_gear(input, &s.shaft);
        let e = Evidence::new(
            EvidenceKind::Envelope,
            &s.shaft,
            stage,
            gear,
            "capped summed normalised squared-envelope power at the shaft harmonics",
            t,
            null,
            (t - mean) / var.sqrt(),
            backing,
        );
        if e.p_value < DISCOUNT_ALPHA {
            any_significant = true;
        }
        evidence.push(e);
    }

    if !any_significant && kurt >= KNOCK_KURTOSIS_RATIO * typical_kurtosis {
        discounted.push(Discounted {
            what: "knocks".into(),
            freq_hz: 0.0,
            sentence: format!(
                "impulsive band {:.0}-{:.0} Hz (envelope kurtosis {kurt:.1}) with nothing at any shaft rate: knocks not synchronous with any shaft",
                lo as f64 * df,
                hi as f64 * df
            ),
        });
    }
    (evidence, discounted)
}

/// Kurtosis of the axis-combined squared envelope of the kept bins
/// `lo..hi` (critically sampled: the moments need no anti-alias margin).
fn band_kurtosis(
    spectra: &[Vec<Complex<f64>>],
    keep: &[bool],
    lo: usize,
    hi: usize,
    planner: &mut crate::dsp::plans::ComplexPlans,
) -> f64 {
    let len = hi - lo;
    let ifft = planner.plan_fft_inverse(len);
    let mut z = vec![Complex::default(); len];
    let mut e = vec![0.0; len];
    for s in spectra {
        for (i, b) in (lo..hi).enumerate() {
            z[i] = if keep[b] { s[b] } else { Complex::default() };
        }
        ifft.process(&mut z);
        let total: f64 = z.iter().map(|c| c.norm_sqr()).sum();
        if total <= 0.0 {
            continue;
        }
        let inv = len as f64 / total;
        for (v, c) in e.iter_mut().zip(&z) {
            *v += c.norm_sqr() * inv;
        }
    }
    let s1: f64 = e.iter().sum();
    let s2: f64 = e.iter().map(|v| v * v).sum();
    if s1 <= 0.0 {
        0.0
    } else {
        len as f64 * s2 / (s1 * s1)
    }
}

/// Mean noise power at bin `b` of a complex spectrum: the median power of
/// its block of `block` bins over `ln 2`.
/// Bins per block of the whitening floor: 64 bins (1.3 Hz on the bench's
/// record) hold a median good to about 15 % and follow a resonance whose
/// half-power width (2 zeta f, 6 Hz for zeta = 0.02 at 150 Hz) spans
/// several blocks.
pub const WHITENING_BLOCK_BINS: usize = 64;

/// Divides every bin of each spectrum by the square root of its floor: the
/// median power of non-overlapping blocks of `block` bins (over `ln 2`,
/// the exponential's median), interpolated linearly between the blocks'
/// centres.
fn whiten(spectra: &mut [Vec<Complex<f64>>], block: usize) {
    for s in spectra.iter_mut() {
        let n = s.len();
        if n < 2 * block {
            continue;
        }
        let blocks = n / block;
        let mut scratch = Vec::with_capacity(block);
        let floors: Vec<f64> = (0..blocks)
            .map(|k| {
                scratch.clear();
                scratch.extend(s[k * block..(k + 1) * block].iter().map(|c| c.norm_sqr()));
                crate::dsp::upper_median(&mut scratch) / std::f64::consts::LN_2
            })
            .collect();
        let centre = |k: usize| k as f64 * block as f64 + 0.5 * block as f64;
        for (b, v) in s.iter_mut().enumerate() {
            let x = (b as f64 - 0.5 * block as f64) / block as f64;
            let k = (x.floor().max(0.0) as usize).min(blocks - 1);
            let k1 = (k + 1).min(blocks - 1);
            let f = if k1 == k {
                floors[k]
            } else {
                let t = ((b as f64 - centre(k)) / block as f64).clamp(0.0, 1.0);
                floors[k] * (1.0 - t) + floors[k1] * t
            };
            if f > 0.0 && f.is_finite() {
                *v /= f.sqrt();
            }
        }
    }
}

fn block_floor(s: &[Complex<f64>], b: usize, block: usize) -> f64 {
    let lo = b.saturating_sub(block / 2);
    let hi = (lo + block).min(s.len());
    let mut p: Vec<f64> = s[lo..hi].iter().map(|c| c.norm_sqr()).collect();
    crate::dsp::upper_median(&mut p) / std::f64::consts::LN_2
}

/// As [`block_floor`] for a power spectrum.
/// The harmonic number `m >= 1` of `rate_hz` nearest to `freq_hz` and its
/// distance from `freq_hz` in bins of `bin_hz`; `None` below half the rate.
fn nearest_harmonic(freq_hz: f64, rate_hz: f64, bin_hz: f64) -> Option<(f64, f64)> {
    let m = (freq_hz / rate_hz).round();
    (m >= 1.0).then(|| (m, (m * rate_hz / bin_hz - freq_hz / bin_hz).abs()))
}

fn block_floor_real(s: &[f64], b: usize, block: usize) -> f64 {
    let lo = b.saturating_sub(block / 2);
    let hi = (lo + block).min(s.len());
    let mut p: Vec<f64> = s[lo..hi].to_vec();
    crate::dsp::upper_median(&mut p) / std::f64::consts::LN_2
}
