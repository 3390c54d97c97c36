//! What the spectrum shows that is not a gear fault, found before the
//! evidence is read so that no test reads it, and said in the report.
//!
//! - **Mains**: lines at the harmonics of 50 or 60 Hz (within
//!   [`MAINS_TOLERANCE_REL`]) are electrical pick-up or electromagnetic
//!   forces of the motor, never a gear's.
//! - **Non-synchronous lines**: strong lines more than
//!   [`SYNC_TOLERANCE_BINS`] from every harmonic of every shaft (a rolling
//!   bearing's tones lie at non-integer shaft orders; a fan or a
//!   neighbouring machine at unrelated frequencies). Near a shaft harmonic
//!   a line cannot be told from a gear line and is left to the evidence
//!   (whose comb caps each line's contribution).
//! - **Eccentricity**: significant first-order sidebands at a shaft's rate
//!   (eccentricity or misalignment modulate sinusoidally; the evidence
//!   never counts first orders).
//!
//! - **Mains smeared by resampling**: when the speed varies and the
//!   recording is resampled to a constant speed, a tone fixed in time
//!   frequency (mains) is no longer a line: at equivalent frequency
//!   `f * w_mean / w(t)` it sweeps a band as wide as the speed's swing,
//!   where it would be read as sidebands of every shaft
//!   ([`smeared_tone_bands`]).
//!
//! The discounted lines are passed to the final noise floor as strong
//! lines, so that their window leakage is part of the floor (as the mesh
//! lines' is), and their bins are skipped by every line test; the bins of
//! a smeared band are skipped by every test and by the floor.

use super::Discounted;
use crate::gearbox::Kinematics;
use crate::sidebands::{CombinedSpectrum, SidebandFamily};

/// Mains frequencies looked for, Hz (50 Hz: Europe, Asia, Africa,
/// Australia; 60 Hz: the Americas, parts of Asia).
pub const MAINS_HZ: [f64; 2] = [50.0, 60.0];
/// Relative tolerance of the mains frequency (dimensionless): EN 50160
/// allows +-1 % on interconnected grids.
pub const MAINS_TOLERANCE_REL: f64 = 0.01;
/// p-value (Sidak-corrected over the bins searched) below which a line is
/// taken to be present, for discounting. Strict, so that chance noise
/// peaks (12,800 bins at the bench point) are not discounted: one in
/// 10^4 recordings has a noise bin this high anywhere.
pub const DISCOUNT_LINE_ALPHA: f64 = 1e-8;
/// A line farther than this from every shaft harmonic (bins) is
/// non-synchronous: beyond the Hann main lobe (2 bins) plus the
/// half-bin grid offset.
pub const SYNC_TOLERANCE_BINS: f64 = 2.5;

/// A line discounted as not a gear line.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscountedLine {
    /// Measured frequency, Hz.
    pub freq_hz: f64,
    /// Power over the floor, dB.
    pub snr_db: f64,
}

/// Lines and findings discounted from a recording (module docs).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Discounts {
    /// Every discounted line's frequency, Hz (mains and non-synchronous).
    pub lines_hz: Vec<f64>,
    /// Bands where a tone fixed in time frequency is smeared by the angular
    /// resampling, `(lo_hz, hi_hz)` of the resampled spectrum, Hann main
    /// lobe included ([`smeared_tone_bands`]).
    pub bands_hz: Vec<(f64, f64)>,
    /// What the report says.
    pub items: Vec<Discounted>,
}

/// True when `f` is within `tol_hz` of a harmonic `k >= 1` of `fr`.
fn near_harmonic(f: f64, fr: f64, tol_hz: f64) -> bool {
    let k = (f / fr).round();
    k >= 1.0 && (f - k * fr).abs() <= tol_hz
}

/// True when `f_hz` lies in one of `bands_hz`.
pub fn in_bands(f_hz: f64, bands_hz: &[(f64, f64)]) -> bool {
    bands_hz.iter().any(|&(lo, hi)| f_hz >= lo && f_hz <= hi)
}

/// Finds mains and non-synchronous lines in `spec` (module docs).
/// `mesh_hz`: every expected mesh harmonic, Hz. `smeared_hz`: bands
/// already discounted as smeared tones ([`smeared_tone_bands`]), whose
/// remains are not looked for again; they are returned in
/// [`Discounts::bands_hz`].
pub fn find_discounts(
    spec: &CombinedSpectrum,
    kin: &Kinematics,
    mesh_hz: &[f64],
    smeared_hz: &[(f64, f64)],
) -> Discounts {
    let df = spec.freq_step_hz;
    let n = spec.len();
    let mut out = Discounts {
        bands_hz: smeared_hz.to_vec(),
        ..Discounts::default()
    };
    if n < 8 || df <= 0.0 {
        return out;
    }
    let nyquist_hz = (n - 1) as f64 * df;
    let tol_hz = SYNC_TOLERANCE_BINS * df;
    let synchronous = |f: f64| {
        kin.shafts
            .iter()
            .any(|s| near_harmonic(f, s.freq_hz, tol_hz))
            || mesh_hz.iter().any(|m| (m - f).abs() <= tol_hz)
    };

    // Mains harmonics.
    for base in MAINS_HZ {
        let mut found = Vec::new();
        let mut k = 1;
        while k as f64 * base * (1.0 + MAINS_TOLERANCE_REL) < nyquist_hz {
            let f = k as f64 * base;
            let half = ((f * MAINS_TOLERANCE_REL) / df).ceil() as usize;
            let c = (f / df).round() as usize;
            if let Some(t) = spec.test_range(c.saturating_sub(half), c + half) {
                if t.p_value < DISCOUNT_LINE_ALPHA
                    && !synchronous(t.freq_hz)
                    && !in_bands(t.freq_hz, smeared_hz)
                {
                    let (fm, _) = spec.interpolate(t.bin);
                    found.push((k, fm, t.snr_db));
                }
            }
            k += 1;
        }
        if let Some(&(_, f1, snr1)) = found.first() {
            out.lines_hz.extend(found.iter().map(|x| x.1));
            let ks: Vec<String> = found.iter().map(|x| x.0.to_string()).collect();
            out.items.push(crate::evidence::Discounted {
                what: "mains".into(),
                freq_hz: f1,
                sentence: format!(
                    "{} line{} at harmonics {} of {base:.0} Hz (strongest {:.1} dB over the floor): mains, not a gear fault",
                    found.len(),
                    if found.len() == 1 { "" } else { "s" },
                    ks.join(", "),
                    found.iter().map(|x| x.2).fold(snr1, f64::max),
                ),
            });
        }
    }

    // Non-synchronous strong lines: local maxima of z.
    let input_hz = kin.shafts.first().map_or(1.0, |s| s.freq_hz);
    let mut nonsync: Vec<(f64, f64)> = Vec::new();
    // Below this z no bin can reach DISCOUNT_LINE_ALPHA (the compound
    // tail is heavier than the Gamma one), so most bins skip the test.
    let z_min = {
        use statrs::distribution::{ContinuousCDF, Gamma};
        Gamma::new(spec.n_axes.max(1) as f64, 1.0)
            .map_or(0.0, |g| g.inverse_cdf(1.0 - DISCOUNT_LINE_ALPHA))
    };
    for b in 3..n - 3 {
        let z = spec.z[b];
        if z < z_min || z <= spec.z[b - 1] || z < spec.z[b + 1] {
            continue;
        }
        let Some(t) = spec.test_range(b, b) else {
            continue;
        };
        if t.p_value >= DISCOUNT_LINE_ALPHA {
            continue;
        }
        let (f, _) = spec.interpolate(b);
        if synchronous(f)
            || out.lines_hz.iter().any(|m| (m - f).abs() <= tol_hz)
            || in_bands(f, smeared_hz)
        {
            continue;
        }
        nonsync.push((f, t.snr_db));
    }
    if !nonsync.is_empty() {
        let &(f_max, snr_max) = nonsync
            .iter()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .expect("non-empty");
        out.lines_hz.extend(nonsync.iter().map(|x| x.0));
        out.items.push(crate::evidence::Discounted {
            what: "non-synchronous lines".into(),
            freq_hz: f_max,
            sentence: format!(
                "{} strong line{} synchronous with no shaft, the strongest at {f_max:.3} Hz = {:.2} x input shaft ({snr_max:.1} dB): not a gear fault (a bearing, or another machine?)",
                nonsync.len(),
                if nonsync.len() == 1 { "" } else { "s" },
                f_max / input_hz,
            ),
        });
    }
    out
}

/// Half-width, bins, of the Hann main lobe around a tone's peak bin: the
/// window puts all of a stationary tone's power within +-2 bins.
pub const TONE_LOBE_HALF_BINS: usize = 2;

/// A mains candidate of a recording whose speed varied is taken to be a
/// tone fixed in time frequency when at least this fraction of the excess
/// power within [`TONE_CONTEXT_HALF_WIDTH_HZ`] of its peak (inside the
/// mains tolerance) lies in its peak's main lobe
/// (dimensionless). A stationary tone puts all of it there; a gear line,
/// smeared in time frequency by the speed change (a 1 % wobble spreads a
/// 50 Hz line over 50 bins of 50 s), puts a few lobe widths' share of it,
/// under a quarter; one half sits between.
pub const TONE_LOBE_FRACTION: f64 = 0.5;

/// Half-width, Hz, of the neighbourhood of a mains candidate's peak that
/// [`TONE_LOBE_FRACTION`] compares its lobe with (inside the mains
/// tolerance). Wider than the spacing of the sidebands a speed wobble
/// puts on a gear line (the tracker follows wobbles of 0.05-0.5 Hz), so a
/// smeared gear line's strongest sideband is one of several in it (at
/// most 0.27 of the line for a 1 % wobble of index 2.5); narrower than
/// the tolerance window at the higher mains harmonics (+-1.8 Hz at
/// 180 Hz), which also holds the smeared gear lines *next* to the tone:
/// with the whole window, a stationary 180 Hz line next to the bench's
/// 12th stage-1 harmonic (179.4 Hz) held 45 % of it, went undiscounted,
/// and its resampled sidebands were read as a comb (the generator's
/// healthy recordings with every confounder and a wobble,
/// tests/suite/detection_rates.rs).
pub const TONE_CONTEXT_HALF_WIDTH_HZ: f64 = 0.5;

/// A bin of the resampled spectrum is discounted when a smeared tone's
/// predicted excess there exceeds this fraction of the noise mean
/// (dimensionless; the noise mean of a bin's normalised power is the
/// number of axes). A tenth of the floor moves a bin's expected power by
/// a tenth of one noise line's, a few hundredths of the comb's null
/// standard deviation per line; above it, a smeared tone's bins are as
/// strong as the weak sidebands the comb adds up.
pub const SMEAR_FLOOR_FRACTION: f64 = 0.1;

/// Largest decimation of the baseband tone in [`smeared_tone_bands`]: 64
/// keeps 400 points of the bench's 25,600, an 8 Hz band at 512 Hz.
const MAX_BASEBAND_DECIMATION: usize = 64;

/// Fewest points of the decimated baseband tone (a short record is not
/// decimated below eight points, where its edge test has no outer half to
/// speak of).
const MIN_BASEBAND_POINTS: usize = 8;

/// The baseband spectrum is accepted when its outer half (beyond half the
/// decimated Nyquist frequency) holds at most this fraction of its power
/// (dimensionless): a tone 10^7 times the floor (70 dB) then aliases at
/// most one floor's worth, below [`SMEAR_FLOOR_FRACTION`] per bin spread
/// over the band; otherwise the decimation is halved.
const BASEBAND_EDGE_FRACTION: f64 = 1e-8;

/// Share of a unit tone's power at every bin of the resampled spectrum,
/// for a tone at `f_hz` in time frequency and resampled at the
/// fractional sample positions `positions` (Hann window, as the spectra):
/// the squared DFT of `hann(j) exp(2 pi i f t_j)`, computed at baseband
/// (`exp(2 pi i f (t_j - tau_j))`, narrow, decimated). Adds `scale` times
/// it into `out` (bins of `df_hz`).
fn add_resampled_tone_spectrum(
    positions: &[f64],
    sample_rate_hz: f64,
    f_hz: f64,
    df_hz: f64,
    scale: f64,
    planner: &mut crate::dsp::plans::ComplexPlans,
    out: &mut [f64],
) {
    use rustfft::num_complex::Complex;
    let n = positions.len();
    // At least MIN_BASEBAND_POINTS points are transformed.
    let mut decimation = MAX_BASEBAND_DECIMATION.min(n / MIN_BASEBAND_POINTS).max(1);
    loop {
        let m = n.div_ceil(decimation);
        let mut buf: Vec<Complex<f64>> = (0..m)
            .map(|k| {
                let j = k * decimation;
                let hann = (std::f64::consts::PI * j as f64 / (n - 1) as f64)
                    .sin()
                    .powi(2);
                let phase =
                    std::f64::consts::TAU * f_hz * (positions[j] - j as f64) / sample_rate_hz;
                Complex::from_polar(hann, phase)
            })
            .collect();
        planner.plan_fft_forward(m).process(&mut buf);
        let power: Vec<f64> = buf.iter().map(|c| c.norm_sqr()).collect();
        let total: f64 = power.iter().sum();
        if total.is_nan() || total <= 0.0 {
            return;
        }
        // Bin k is the offset k (or k - m) times the baseband resolution.
        let outer: f64 = power
            .iter()
            .enumerate()
            .filter(|&(k, _)| k > m / 4 && k < m - m / 4)
            .map(|(_, p)| p)
            .sum();
        if outer > BASEBAND_EDGE_FRACTION * total && decimation > 1 {
            decimation /= 2;
            continue;
        }
        let step_hz = sample_rate_hz / (decimation * m) as f64;
        for (k, p) in power.iter().enumerate() {
            let offset = if k <= m / 2 {
                k as f64
            } else {
                k as f64 - m as f64
            };
            let bin = ((f_hz + offset * step_hz) / df_hz).round();
            if bin >= 0.0 && (bin as usize) < out.len() {
                out[bin as usize] += scale * p / total;
            }
        }
        return;
    }
}

/// Bands of the resampled spectrum where mains, a tone fixed in time
/// frequency, is smeared by the angular resampling of a recording whose
/// speed varied (module docs), with what the report says.
///
/// `original`: the combined Hann spectrum of the recording before it was
/// resampled, where mains is still a line; `angle_rev`: the input shaft's
/// angle at every sample (the profile the recording was resampled to);
/// `sample_rate_hz`: the rate of both. The resampled recording has as
/// many samples at the same rate, so its bins are `original`'s.
///
/// Each mains harmonic found as a significant line
/// ([`DISCOUNT_LINE_ALPHA`]) whose power is a stationary tone's
/// ([`TONE_LOBE_FRACTION`]) is resampled as the recording was: the
/// spectrum of the unit tone at the resampling instants (its frequency
/// sweep and the sidebands of the sweep's rate), times the tone's excess
/// power over the floor, is its predicted excess at every bin; the bins
/// where it is over [`SMEAR_FLOOR_FRACTION`] of the floor form the bands,
/// widened by [`SYNC_TOLERANCE_BINS`] for the main lobe.
pub fn smeared_tone_bands(
    original: &CombinedSpectrum,
    angle_rev: &[f64],
    sample_rate_hz: f64,
) -> (Vec<(f64, f64)>, Vec<crate::evidence::Discounted>) {
    let df = original.freq_step_hz;
    let n_bins = original.len();
    let n = angle_rev.len();
    let mut bands: Vec<(f64, f64)> = Vec::new();
    let mut items = Vec::new();
    if n_bins < 8 || df <= 0.0 || n < 16 || sample_rate_hz <= 0.0 {
        return (bands, items);
    }
    if angle_rev[n - 1].is_nan() || angle_rev[n - 1] <= angle_rev[0] {
        return (bands, items);
    }
    let positions = crate::tracking::resample::grid_positions(angle_rev);
    let mut planner = crate::dsp::plans::ComplexPlans;
    let n_axes = original.n_axes.max(1) as f64;
    let excess = |lo: usize, hi: usize| -> f64 {
        original.z[lo..=hi.min(n_bins - 1)]
            .iter()
            .map(|z| z - n_axes)
            .sum()
    };
    let nyquist_hz = (n_bins - 1) as f64 * df;
    let clearance_hz = SYNC_TOLERANCE_BINS * df;
    let mut predicted = vec![0.0; n_bins];
    for base in MAINS_HZ {
        let mut found: Vec<usize> = Vec::new();
        let mut k = 1;
        while k as f64 * base * (1.0 + MAINS_TOLERANCE_REL) < nyquist_hz {
            let f = k as f64 * base;
            let half = ((f * MAINS_TOLERANCE_REL) / df).ceil() as usize;
            let c = (f / df).round() as usize;
            let (lo, hi) = (c.saturating_sub(half), (c + half).min(n_bins - 1));
            k += 1;
            let Some(t) = original.test_range(lo, hi) else {
                continue;
            };
            if t.p_value >= DISCOUNT_LINE_ALPHA {
                continue;
            }
            let lobe = excess(
                t.bin.saturating_sub(TONE_LOBE_HALF_BINS),
                t.bin + TONE_LOBE_HALF_BINS,
            );
            let context_bins = (TONE_CONTEXT_HALF_WIDTH_HZ / df).ceil() as usize;
            let context = excess(
                t.bin.saturating_sub(context_bins).max(lo),
                (t.bin + context_bins).min(hi),
            );
            if lobe.is_nan() || lobe <= 0.0 || lobe < TONE_LOBE_FRACTION * context {
                continue;
            }
            let (f_tone, _) = original.interpolate(t.bin);
            predicted.iter_mut().for_each(|p| *p = 0.0);
            add_resampled_tone_spectrum(
                &positions,
                sample_rate_hz,
                f_tone,
                df,
                lobe,
                &mut planner,
                &mut predicted,
            );
            let mut run: Option<usize> = None;
            for (b, &p) in predicted.iter().enumerate() {
                let over = p > SMEAR_FLOOR_FRACTION * n_axes;
                match (over, run) {
                    (true, None) => run = Some(b),
                    (false, Some(start)) => {
                        bands.push((
                            start as f64 * df - clearance_hz,
                            (b - 1) as f64 * df + clearance_hz,
                        ));
                        run = None;
                    }
                    _ => {}
                }
            }
            if let Some(start) = run {
                bands.push((start as f64 * df - clearance_hz, nyquist_hz));
            }
            found.push(k - 1);
        }
        if !found.is_empty() {
            let ks: Vec<String> = found.iter().map(|k| k.to_string()).collect();
            items.push(crate::evidence::Discounted {
                what: "mains smeared by resampling".into(),
                freq_hz: found[0] as f64 * base,
                sentence: format!(
                    "mains at harmonic{} {} of {base:.0} Hz is fixed in frequency while the speed varied: smeared by the resampling, its bands are read by no test",
                    if found.len() == 1 { "" } else { "s" },
                    ks.join(", "),
                ),
            });
        }
    }
    // Merge overlapping bands (a tone's sidebands, or harmonics of 50 and
    // 60 Hz close together).
    bands.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut merged: Vec<(f64, f64)> = Vec::with_capacity(bands.len());
    for (lo, hi) in bands {
        match merged.last_mut() {
            Some(last) if lo <= last.1 => last.1 = last.1.max(hi),
            _ => merged.push((lo.max(0.0), hi)),
        }
    }
    let width_hz: f64 = merged.iter().map(|(lo, hi)| hi - lo).sum();
    for item in &mut items {
        item.sentence = format!("{} ({width_hz:.2} Hz in all)", item.sentence);
    }
    (merged, items)
}

/// Significant first-order sidebands per shaft (eccentricity or
/// misalignment), said in the report and never counted; not for
/// `faulty_shaft`, where first orders are part of the fault's comb.
pub fn eccentricity_items(
    families: &[SidebandFamily],
    faulty_shaft: Option<&str>,
) -> Vec<Discounted> {
    let mut shafts: Vec<(String, f64, usize)> = Vec::new();
    for f in families
        .iter()
        .filter(|f| !f.coincident && Some(f.shaft.as_str()) != faulty_shaft)
    {
        let k = f
            .lines
            .iter()
            .filter(|l| l.order.abs() == 1 && l.significant)
            .count();
        if k == 0 {
            continue;
        }
        match shafts.iter_mut().find(|s| s.0 == f.shaft) {
            Some(s) => s.2 += k,
            None => shafts.push((f.shaft.clone(), f.spacing_hz, k)),
        }
    }
    shafts
        .into_iter()
        .map(|(shaft, fr, k)| crate::evidence::Discounted {
            what: "first-order sidebands".into(),
            freq_hz: fr,
            sentence: format!(
                "{k} significant first-order sideband{} at the '{shaft}' shaft rate ({fr:.4} Hz): eccentricity or misalignment, not counted as a tooth fault",
                if k == 1 { "" } else { "s" }
            ),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectrum::{AmplitudeOptions, SpectrumPlanner, Window};
    use crate::tracking::{resample_channels, ProfileSource, SpeedProfile};
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    use std::f64::consts::TAU;

    const FS_HZ: f64 = 512.0;
    const N: usize = 25_600;
    const INPUT_HZ: f64 = 35.0 / 60.0;
    /// Relative speed wobble (1 %) and its rate, Hz.
    const WOBBLE_REL: f64 = 0.01;
    const WOBBLE_HZ: f64 = 0.2;

    /// Input angle, rev, of a speed `INPUT_HZ (1 + WOBBLE_REL cos(2 pi WOBBLE_HZ t))`.
    fn wobbling_angle_rev() -> Vec<f64> {
        (0..N)
            .map(|i| {
                let t = i as f64 / FS_HZ;
                INPUT_HZ * (t + WOBBLE_REL * (TAU * WOBBLE_HZ * t).sin() / (TAU * WOBBLE_HZ))
            })
            .collect()
    }

    fn noise(seed: u64, sd: f64) -> Vec<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let g = Normal::new(0.0, sd).unwrap();
        (0..N).map(|_| g.sample(&mut rng)).collect()
    }

    fn combined(channels: &[Vec<f64>]) -> CombinedSpectrum {
        let mut planner = SpectrumPlanner::new();
        let opts = AmplitudeOptions {
            window: Window::Hann,
            fft_len: None,
            remove_mean: true,
        };
        let axes: Vec<Vec<f64>> = channels
            .iter()
            .map(|c| {
                let mut a = Vec::new();
                planner.amplitude_into(c, FS_HZ, &opts, &mut a).unwrap();
                a
            })
            .collect();
        CombinedSpectrum::from_axes(&axes, FS_HZ / N as f64, Window::Hann, None, 256, &[])
    }

    fn profile(angle_rev: Vec<f64>) -> SpeedProfile {
        SpeedProfile {
            source: ProfileSource::Tachometer,
            varies: true,
            mean_rpm: 35.0,
            min_rpm: 35.0 * (1.0 - WOBBLE_REL),
            max_rpm: 35.0 * (1.0 + WOBBLE_REL),
            peak_to_peak_rel: 2.0 * WOBBLE_REL,
            harmonics_used: 0,
            time_s: vec![],
            speed_rpm: vec![],
            angle_rev,
            sample_rate_hz: FS_HZ,
        }
    }

    #[test]
    fn smeared_mains_bands_hold_the_resampled_tone() {
        let angle = wobbling_angle_rev();
        let x: Vec<f64> = noise(1, 0.05)
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let t = i as f64 / FS_HZ;
                e + (TAU * 50.0 * t).cos() + 0.3 * (TAU * 100.0 * t + 1.0).cos()
            })
            .collect();
        let channels = vec![x];
        let (bands, items) = smeared_tone_bands(&combined(&channels), &angle, FS_HZ);
        assert_eq!(items.len(), 1, "{items:?}");
        assert!(
            items[0].sentence.contains("harmonics 1, 2 of 50 Hz"),
            "{}",
            items[0].sentence
        );
        // Resampled, the 50 Hz tone is frequency-modulated at the wobble's
        // rate with index 50 Hz x 1 % / 0.2 Hz = 2.5: lines 0.2 Hz apart,
        // the Bessel terms J_k(2.5), strong up to k = 5 (+-1 Hz, J_5^2 =
        // 3.6e-4 of a tone 10^6 times the floor), gone by k = 8 (J_8^2 =
        // 1e-9). At 100 Hz the index is 5 (J_8(5)^2 = 3.4e-3, J_12(5)^2 = 1e-7).
        let in_any = |f: f64| in_bands(f, &bands);
        for f in [49.0, 49.6, 50.4, 51.0, 98.4, 101.6] {
            assert!(in_any(f), "{f} Hz not in {bands:?}");
        }
        for &(lo, hi) in &bands {
            let near_50 = lo > 50.0 - 8.0 * 0.2 && hi < 50.0 + 8.0 * 0.2;
            let near_100 = lo > 100.0 - 12.0 * 0.2 && hi < 100.0 + 12.0 * 0.2;
            assert!(near_50 || near_100, "band {lo}..{hi} of {bands:?}");
        }
        // After resampling, every strong bin lies in a band.
        let resampled = resample_channels(&channels, &profile(angle), "test").unwrap();
        let spec = combined(&resampled);
        let df = spec.freq_step_hz;
        let strong_outside: Vec<f64> = (1..spec.len())
            .filter(|&b| spec.z[b] > 30.0)
            .map(|b| b as f64 * df)
            .filter(|&f| !in_bands(f, &bands))
            .collect();
        assert!(
            strong_outside.is_empty(),
            "{strong_outside:?} outside {bands:?}"
        );
    }

    #[test]
    fn a_gear_line_smeared_by_the_speed_is_not_mains() {
        // A line locked to the shaft at 86 orders (50.17 Hz at the mean
        // speed): smeared in time frequency by the wobble, so not a tone.
        let angle = wobbling_angle_rev();
        let x: Vec<f64> = noise(2, 0.05)
            .iter()
            .zip(&angle)
            .map(|(e, th)| e + (TAU * 86.0 * th).cos())
            .collect();
        let (bands, items) = smeared_tone_bands(&combined(&[x]), &angle, FS_HZ);
        assert!(bands.is_empty() && items.is_empty(), "{bands:?} {items:?}");
    }

    #[test]
    fn mains_next_to_a_smeared_gear_line_is_still_mains() {
        // 180 Hz mains beside a gear line locked at 307 orders (179.1 Hz at
        // the mean speed), which the wobble smears over +-1.8 Hz, most of
        // the mains tolerance window: the tone is still found and its
        // resampled band discounted.
        let angle = wobbling_angle_rev();
        let x: Vec<f64> = noise(4, 0.05)
            .iter()
            .zip(&angle)
            .enumerate()
            .map(|(i, (e, th))| {
                e + (TAU * 307.0 * th).cos() + 0.7 * (TAU * 180.0 * i as f64 / FS_HZ).cos()
            })
            .collect();
        let (bands, items) = smeared_tone_bands(&combined(&[x]), &angle, FS_HZ);
        assert!(
            bands.iter().any(|(lo, hi)| *lo < 180.0 && *hi > 180.0),
            "{bands:?}"
        );
        assert_eq!(items.len(), 1, "{items:?}");
    }

    #[test]
    fn at_constant_speed_a_tone_keeps_its_main_lobe() {
        let angle: Vec<f64> = (0..N).map(|i| INPUT_HZ * i as f64 / FS_HZ).collect();
        let x: Vec<f64> = noise(3, 0.05)
            .iter()
            .enumerate()
            .map(|(i, e)| e + (TAU * 60.0 * i as f64 / FS_HZ).cos())
            .collect();
        let (bands, _) = smeared_tone_bands(&combined(&[x]), &angle, FS_HZ);
        let df = FS_HZ / N as f64;
        assert_eq!(bands.len(), 1, "{bands:?}");
        let (lo, hi) = bands[0];
        assert!(lo < 60.0 && hi > 60.0, "{bands:?}");
        // The Hann lobe and the sidelobes of a tone 10^5 times the floor
        // that are over a tenth of it (within +-8 bins), plus the clearance.
        assert!(
            hi - lo <= (16.0 + 2.0 * SYNC_TOLERANCE_BINS) * df + 1e-9,
            "{bands:?}"
        );
    }
}
