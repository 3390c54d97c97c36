//! Load-normalised features of one window of a recording: what a baseline
//! of the same machine records window by window, and what a new recording
//! is compared with.
//!
//! Every feature is a ratio (in dB) of powers read from the window's Hann
//! power spectrum, or a moment ratio of its samples, so that a sensor gain,
//! a change of overall level with load, or a sample rate cancels:
//! - **Mesh level** (axis, stage, harmonic): the harmonic's line energy over
//!   the sum of every mesh harmonic's of the axis. A cracked or broken tooth,
//!   wear and a changed transfer path move the harmonic pattern.
//! - **First-order sidebands** (axis, stage, shaft): the energy of the
//!   `h f_mesh +- f_shaft` lines over the carriers', harmonics 1 to
//!   [`SIDEBAND_HARMONICS`] (eccentricity, run-out, a distributed fault).
//! - **Higher-order sidebands** (axis, stage, shaft): orders 2 to
//!   [`HIGHER_ORDER_MAX`] likewise: a local fault (a broken tooth acts once
//!   per turn, so its modulation is short and spreads over many orders).
//! - **Kurtosis** (axis): `m4 / m2^2` of the detrended window (impacts).
//!
//! A line's energy is the sum of the three Hann bins around its expected
//! frequency (within 3 % of its energy wherever the line falls between
//! bins) less three times the local noise floor, floored at the floor's own
//! standard error, so that a line at the noise level reads as "no more than
//! the noise" rather than as minus infinity and a change of SNR between
//! recordings moves the features as little as it can.

use crate::gearbox::{Gearbox, Kinematics};
use realfft::RealFftPlanner;
use serde::{Deserialize, Serialize};

/// Mesh harmonics whose levels are features.
pub const MESH_LEVEL_HARMONICS: u32 = 3;
/// Mesh harmonics whose sidebands are summed.
pub const SIDEBAND_HARMONICS: u32 = 3;
/// Highest sideband order of the higher-order features. A broken tooth's
/// once-per-turn modulation lasts about one tooth period of a gear with
/// `Z` teeth, so its sidebands spread over about `Z` orders; eight keeps the
/// features clear of the next mesh harmonic's family for every gear of 17
/// teeth or more (the fewest of a standard spur pinion without undercut).
pub const HIGHER_ORDER_MAX: u32 = 8;
/// Lines are read only below this fraction of the sample rate (the passband
/// edge of a recorder's anti-alias filter: delta-sigma converters pass to
/// about 0.45 fs).
pub const ANALYSIS_LIMIT_FRACTION: f64 = 0.45;
/// Bins each side of a line over which its local noise floor is read.
pub const FLOOR_HALF_BINS: usize = 64;
/// The floor is this quantile of the neighbourhood's bin powers, scaled to
/// the mean of the exponential distribution noise-only Hann bins follow
/// (`quantile = -ln(1 - q) mean`). A low quantile reads the noise between
/// the lines of a dense sideband family: it holds while at least this
/// fraction of the neighbourhood is noise.
pub const FLOOR_QUANTILE: f64 = 0.2;
/// Variance of a three-bin Hann sum of noise over the floor squared:
/// `3 + 4 (4/9) + 2 (1/36)` (adjacent Hann bins of white noise have power
/// correlation 4/9, bins two apart 1/36).
const THREE_BIN_NOISE_VARIANCE: f64 = 3.0 + 4.0 * 4.0 / 9.0 + 2.0 / 36.0;

/// Half-width, in bins, of the search for a window's strongest mesh line
/// (the window's own speed: a machine's speed drifts between windows by
/// more than a bin of the higher harmonics). The slowest shaft's sidebands
/// are [`super::WINDOW_REVOLUTIONS`] bins from their carrier, so a search
/// of 1.5 bins never reaches their peaks.
pub const SPEED_SEARCH_BINS: f64 = 1.5;

/// What a feature measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureKind {
    /// A mesh harmonic's share of the axis' mesh energy, dB.
    MeshLevel,
    /// First-order sideband energy over the carriers', dB.
    FirstOrderSidebands,
    /// Higher-order sideband energy over the carriers', dB.
    HigherOrderSidebands,
    /// Kurtosis of the detrended window, dB (`10 log10(m4 / m2^2)`).
    Kurtosis,
}

impl FeatureKind {
    /// Words for reports.
    pub fn label(self) -> &'static str {
        match self {
            FeatureKind::MeshLevel => "mesh level",
            FeatureKind::FirstOrderSidebands => "first-order sidebands",
            FeatureKind::HigherOrderSidebands => "higher-order sidebands",
            FeatureKind::Kurtosis => "kurtosis",
        }
    }
}

/// Which feature: kind, axis and the stage, shaft or harmonic it is of.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct FeatureKey {
    /// Kind.
    pub kind: FeatureKind,
    /// Channel name.
    pub axis: String,
    /// Stage (0-based), for mesh levels and sidebands.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage_index: Option<usize>,
    /// Shaft whose rate spaces the sidebands.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shaft: Option<String>,
    /// Mesh harmonic, for mesh levels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub harmonic: Option<u32>,
}

impl FeatureKey {
    /// "x: higher-order sidebands, intermediate shaft, stage 2".
    pub fn describe(&self, gearbox: Option<&Gearbox>) -> String {
        let stage = self.stage_index.map(|i| {
            gearbox
                .and_then(|g| g.stages.get(i))
                .map_or_else(|| format!("stage {}", i + 1), |s| s.name.clone())
        });
        let mut s = format!("{}: {}", self.axis, self.kind.label());
        if let Some(h) = self.harmonic {
            s.push_str(&format!(" of mesh harmonic {h}"));
        }
        if let Some(shaft) = &self.shaft {
            s.push_str(&format!(", {shaft} shaft"));
        }
        if let Some(st) = stage {
            s.push_str(&format!(", {st}"));
        }
        s
    }
}

/// The (stage, shaft) pairs whose sidebands are features: each shaft that
/// carries a gear of the stage.
pub fn stage_shafts(kin: &Kinematics) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for m in &kin.meshes {
        for shaft in [&m.driving_shaft, &m.driven_shaft] {
            if !out.contains(&(m.stage_index, shaft.clone())) {
                out.push((m.stage_index, shaft.clone()));
            }
        }
    }
    out
}

/// Every feature a window of `axes` gives at the speed of `kin` and rate
/// `sample_rate_hz`, in a fixed order (axis, then kind, stage, shaft,
/// harmonic as listed here).
pub fn feature_keys(axes: &[String], kin: &Kinematics, sample_rate_hz: f64) -> Vec<FeatureKey> {
    let limit_hz = ANALYSIS_LIMIT_FRACTION * sample_rate_hz;
    let pairs = stage_shafts(kin);
    let mut keys = Vec::new();
    for axis in axes {
        for m in &kin.meshes {
            for h in 1..=MESH_LEVEL_HARMONICS {
                if f64::from(h) * m.freq_hz < limit_hz {
                    keys.push(FeatureKey {
                        kind: FeatureKind::MeshLevel,
                        axis: axis.clone(),
                        stage_index: Some(m.stage_index),
                        shaft: None,
                        harmonic: Some(h),
                    });
                }
            }
        }
        for kind in [
            FeatureKind::FirstOrderSidebands,
            FeatureKind::HigherOrderSidebands,
        ] {
            for (stage, shaft) in &pairs {
                keys.push(FeatureKey {
                    kind,
                    axis: axis.clone(),
                    stage_index: Some(*stage),
                    shaft: Some(shaft.clone()),
                    harmonic: None,
                });
            }
        }
        keys.push(FeatureKey {
            kind: FeatureKind::Kurtosis,
            axis: axis.clone(),
            stage_index: None,
            shaft: None,
            harmonic: None,
        });
    }
    keys
}

/// Reusable buffers of [`WindowAnalyser::features`] (no allocation per
/// window once the first has run).
pub struct WindowAnalyser {
    planner: RealFftPlanner<f64>,
    time: Vec<f64>,
    freq: Vec<realfft::num_complex::Complex<f64>>,
    scratch: Vec<realfft::num_complex::Complex<f64>>,
    power: Vec<f64>,
    axis_power: Vec<Vec<f64>>,
    combined: Vec<f64>,
    hann: Vec<f64>,
    sort_buf: Vec<f64>,
}

impl Default for WindowAnalyser {
    fn default() -> Self {
        Self::new()
    }
}

/// One line's energy and its noise standard error (signal units squared).
#[derive(Debug, Clone, Copy, Default)]
struct LineEnergy {
    excess: f64,
    noise_se: f64,
}

impl WindowAnalyser {
    /// An analyser with empty buffers.
    pub fn new() -> Self {
        Self {
            planner: RealFftPlanner::new(),
            time: Vec::new(),
            freq: Vec::new(),
            scratch: Vec::new(),
            power: Vec::new(),
            axis_power: Vec::new(),
            combined: Vec::new(),
            hann: Vec::new(),
            sort_buf: Vec::new(),
        }
    }

    /// The Hann power spectrum of `x` (mean removed) into `self.power`.
    fn power_spectrum(&mut self, x: &[f64]) {
        let n = x.len();
        if self.hann.len() != n {
            self.hann = crate::spectrum::Window::Hann.coefficients(n);
        }
        let mean = x.iter().sum::<f64>() / n as f64;
        self.time.clear();
        self.time
            .extend(x.iter().zip(&self.hann).map(|(v, w)| (v - mean) * w));
        let plan = self.planner.plan_fft_forward(n);
        self.freq.resize(n / 2 + 1, Default::default());
        self.scratch
            .resize(plan.get_scratch_len(), Default::default());
        plan.process_with_scratch(&mut self.time, &mut self.freq, &mut self.scratch)
            .expect("buffer lengths match the plan");
        self.power.clear();
        self.power.extend(self.freq.iter().map(|c| c.norm_sqr()));
    }

    /// Energy of the line nearest `freq_hz` (three bins less the floor).
    fn line(&mut self, freq_hz: f64, df_hz: f64) -> LineEnergy {
        let len = self.power.len();
        let k = (freq_hz / df_hz).round() as usize;
        if k < 1 || k + 1 >= len {
            return LineEnergy::default();
        }
        let lo = k.saturating_sub(FLOOR_HALF_BINS).max(1);
        let hi = (k + FLOOR_HALF_BINS + 1).min(len);
        self.sort_buf.clear();
        self.sort_buf.extend_from_slice(&self.power[lo..hi]);
        let q = ((self.sort_buf.len() as f64 - 1.0) * FLOOR_QUANTILE).round() as usize;
        let (_, quantile, _) = self
            .sort_buf
            .select_nth_unstable_by(q, |a, b| a.total_cmp(b));
        let floor = *quantile / -(1.0 - FLOOR_QUANTILE).ln();
        let sum3 = self.power[k - 1] + self.power[k] + self.power[k + 1];
        LineEnergy {
            excess: sum3 - 3.0 * floor,
            noise_se: floor * THREE_BIN_NOISE_VARIANCE.sqrt(),
        }
    }

    /// The features of `keys` for one window (`axes[i]` the samples of the
    /// channel named `names[i]`), at the speed of `kin`, appended to `out`
    /// in the order of `keys`. A key whose axis is not among `names` gets NaN.
    pub fn features(
        &mut self,
        axes: &[&[f64]],
        names: &[String],
        sample_rate_hz: f64,
        kin: &Kinematics,
        keys: &[FeatureKey],
        out: &mut Vec<f64>,
    ) {
        let n = axes.first().map_or(0, |a| a.len());
        let df = sample_rate_hz / n as f64;
        let limit_hz = ANALYSIS_LIMIT_FRACTION * sample_rate_hz;
        // Every axis' spectrum, and their sum for the window's own speed.
        self.axis_power.resize_with(axes.len(), Vec::new);
        for (a, x) in axes.iter().enumerate() {
            self.power_spectrum(x);
            std::mem::swap(&mut self.power, &mut self.axis_power[a]);
        }
        self.combined.clear();
        self.combined.resize(n / 2 + 1, 0.0);
        for p in &self.axis_power {
            for (c, v) in self.combined.iter_mut().zip(p) {
                *c += v;
            }
        }
        let factor = self.window_speed_factor(kin, df, limit_hz);
        let mesh_hz: Vec<f64> = kin.meshes.iter().map(|m| m.freq_hz * factor).collect();
        let mut current_axis: Option<usize> = None;
        // Per axis: (stage, harmonic) carrier energies and their total.
        let mut carriers: Vec<(usize, u32, f64)> = Vec::new();
        let mut total = 0.0;
        for key in keys {
            let Some(a) = names.iter().position(|c| *c == key.axis) else {
                out.push(f64::NAN);
                continue;
            };
            if current_axis != Some(a) {
                if let Some(prev) = current_axis {
                    std::mem::swap(&mut self.power, &mut self.axis_power[prev]);
                }
                current_axis = Some(a);
                std::mem::swap(&mut self.power, &mut self.axis_power[a]);
                carriers.clear();
                total = 0.0;
                for (m, &f_mesh) in kin.meshes.iter().zip(&mesh_hz) {
                    for h in 1..=MESH_LEVEL_HARMONICS.max(SIDEBAND_HARMONICS) {
                        let f = f64::from(h) * f_mesh;
                        if f < limit_hz {
                            let e = self.line(f, df);
                            let energy = e.excess.max(e.noise_se);
                            carriers.push((m.stage_index, h, energy));
                            if h <= MESH_LEVEL_HARMONICS {
                                total += energy;
                            }
                        }
                    }
                }
            }
            let value = match key.kind {
                FeatureKind::MeshLevel => carriers
                    .iter()
                    .find(|c| Some(c.0) == key.stage_index && Some(c.1) == key.harmonic)
                    .map_or(f64::NAN, |c| db(c.2 / total)),
                FeatureKind::FirstOrderSidebands | FeatureKind::HigherOrderSidebands => {
                    let orders = if key.kind == FeatureKind::FirstOrderSidebands {
                        1..=1
                    } else {
                        2..=HIGHER_ORDER_MAX
                    };
                    let shaft_hz = key
                        .shaft
                        .as_deref()
                        .and_then(|s| kin.shaft_freq_hz(s))
                        .map_or(f64::NAN, |f| f * factor);
                    let mesh = kin
                        .meshes
                        .iter()
                        .zip(&mesh_hz)
                        .find(|(m, _)| Some(m.stage_index) == key.stage_index);
                    match mesh {
                        Some((m, &f_mesh)) if shaft_hz.is_finite() => self.sideband_ratio(
                            f_mesh,
                            m.stage_index,
                            shaft_hz,
                            orders,
                            df,
                            limit_hz,
                            &carriers,
                        ),
                        _ => f64::NAN,
                    }
                }
                FeatureKind::Kurtosis => db(kurtosis_detrended(axes[a])),
            };
            out.push(value);
        }
        if let Some(prev) = current_axis {
            std::mem::swap(&mut self.power, &mut self.axis_power[prev]);
        }
    }

    /// The window's speed over the kinematics' (dimensionless): the
    /// strongest mesh fundamental of the axes' summed spectrum searched
    /// within [`SPEED_SEARCH_BINS`], then the strongest mesh harmonic within
    /// one bin of where that puts it, each peak interpolated (Gaussian
    /// interpolation of the log power, which is exact for a Gaussian lobe
    /// and within a few hundredths of a bin for Hann).
    fn window_speed_factor(&self, kin: &Kinematics, df: f64, limit_hz: f64) -> f64 {
        let p = &self.combined;
        let peak_near = |f_hz: f64, half_bins: f64| -> Option<(f64, f64)> {
            let lo = ((f_hz / df - half_bins).ceil().max(1.0)) as usize;
            let hi = ((f_hz / df + half_bins).floor() as usize).min(p.len().saturating_sub(2));
            if lo > hi {
                return None;
            }
            let k = (lo..=hi).max_by(|&a, &b| p[a].total_cmp(&p[b]))?;
            let (a, b, c) = (p[k - 1].ln(), p[k].ln(), p[k + 1].ln());
            let denom = a - 2.0 * b + c;
            let delta = if denom < 0.0 && denom.is_finite() {
                (0.5 * (a - c) / denom).clamp(-0.5, 0.5)
            } else {
                0.0
            };
            Some(((k as f64 + delta) * df, p[k]))
        };
        let strongest = |harmonics: std::ops::RangeInclusive<u32>, factor: f64, half_bins: f64| {
            kin.meshes
                .iter()
                .flat_map(|m| harmonics.clone().map(move |h| f64::from(h) * m.freq_hz))
                .filter(|f| *f * factor < limit_hz)
                .filter_map(|f| peak_near(f * factor, half_bins).map(|(at, pow)| (at / f, pow)))
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(fac, _)| fac)
        };
        let Some(coarse) = strongest(1..=1, 1.0, SPEED_SEARCH_BINS) else {
            return 1.0;
        };
        strongest(
            1..=MESH_LEVEL_HARMONICS.max(SIDEBAND_HARMONICS),
            coarse,
            1.0,
        )
        .unwrap_or(coarse)
    }

    /// Sideband energy over carrier energy, dB, harmonics 1 to
    /// [`SIDEBAND_HARMONICS`], the given orders, both sides; orders reaching
    /// half way to the next harmonic are left out (they are that one's).
    #[allow(clippy::too_many_arguments)]
    fn sideband_ratio(
        &mut self,
        mesh_hz: f64,
        stage: usize,
        shaft_hz: f64,
        orders: std::ops::RangeInclusive<u32>,
        df: f64,
        limit_hz: f64,
        carriers: &[(usize, u32, f64)],
    ) -> f64 {
        let (mut excess, mut noise_var, mut carrier) = (0.0, 0.0, 0.0);
        for h in 1..=SIDEBAND_HARMONICS {
            let centre = f64::from(h) * mesh_hz;
            let Some(c) = carriers.iter().find(|c| c.0 == stage && c.1 == h) else {
                continue;
            };
            carrier += c.2;
            for q in orders.clone() {
                let offset = f64::from(q) * shaft_hz;
                if offset >= 0.5 * mesh_hz {
                    break;
                }
                for f in [centre - offset, centre + offset] {
                    if f > 0.0 && f < limit_hz {
                        let e = self.line(f, df);
                        excess += e.excess;
                        noise_var += e.noise_se * e.noise_se;
                    }
                }
            }
        }
        if carrier <= 0.0 {
            return f64::NAN;
        }
        db(excess.max(noise_var.sqrt()) / carrier)
    }
}

fn db(ratio: f64) -> f64 {
    10.0 * ratio.log10()
}

/// `m4 / m2^2` of `x` after removing its least-squares line (drift and
/// offset are not the machine's impulsiveness).
pub fn kurtosis_detrended(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    if x.len() < 3 {
        return f64::NAN;
    }
    // Least-squares line through (i, x_i), i centred.
    let mid = (n - 1.0) / 2.0;
    let mean = x.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (i, v) in x.iter().enumerate() {
        let t = i as f64 - mid;
        sxy += t * (v - mean);
        sxx += t * t;
    }
    let slope = sxy / sxx;
    let (mut m2, mut m4) = (0.0, 0.0);
    for (i, v) in x.iter().enumerate() {
        let r = v - mean - slope * (i as f64 - mid);
        let r2 = r * r;
        m2 += r2;
        m4 += r2 * r2;
    }
    m2 /= n;
    m4 /= n;
    m4 / (m2 * m2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    #[test]
    fn kurtosis_of_a_sine_is_three_halves_and_a_line_is_removed() {
        let n = 4096;
        let x: Vec<f64> = (0..n)
            .map(|i| (TAU * 16.0 * i as f64 / n as f64).sin() + 0.01 * i as f64)
            .collect();
        assert!((kurtosis_detrended(&x) - 1.5).abs() < 0.01);
    }

    fn two_stage_kin() -> Kinematics {
        Gearbox::seed_bench().kinematics(35.0).unwrap()
    }

    #[test]
    fn am_sidebands_read_their_known_ratio() {
        // A carrier at the stage-2 mesh with sinusoidal AM of depth m at the
        // output shaft's rate: each first-order sideband has (m/2)^2 of the
        // carrier's power, so first-order sidebands / carrier = m^2 / 2.
        let kin = two_stage_kin();
        let fs = 512.0;
        let n = 25_600;
        let m = 0.2;
        let mesh = &kin.meshes[1];
        let f_out = kin.shaft_freq_hz(&mesh.driven_shaft).unwrap();
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                (1.0 + m * (TAU * f_out * t).cos()) * (TAU * mesh.freq_hz * t).cos()
            })
            .collect();
        let names = vec!["x".to_string()];
        let keys = feature_keys(&names, &kin, fs);
        let mut out = Vec::new();
        WindowAnalyser::new().features(&[&x], &names, fs, &kin, &keys, &mut out);
        let at = |kind, shaft: &str| {
            let i = keys
                .iter()
                .position(|k| {
                    k.kind == kind && k.stage_index == Some(1) && k.shaft.as_deref() == Some(shaft)
                })
                .unwrap();
            out[i]
        };
        let first = at(FeatureKind::FirstOrderSidebands, &mesh.driven_shaft);
        let expected = 10.0 * (m * m / 2.0f64).log10();
        assert!((first - expected).abs() < 0.3, "{first} vs {expected}");
        // No higher orders: the noise-free floor makes the ratio tiny.
        let higher = at(FeatureKind::HigherOrderSidebands, &mesh.driven_shaft);
        assert!(higher < expected - 40.0, "{higher}");
        // The stage-2 fundamental is the only mesh line: 0 dB of the total.
        let level = keys
            .iter()
            .position(|k| {
                k.kind == FeatureKind::MeshLevel
                    && k.stage_index == Some(1)
                    && k.harmonic == Some(1)
            })
            .unwrap();
        assert!(out[level].abs() < 0.01, "{}", out[level]);
    }

    #[test]
    fn features_do_not_depend_on_gain() {
        let kin = two_stage_kin();
        let fs = 512.0;
        let n = 8192;
        let mesh = kin.meshes[0].freq_hz;
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                (TAU * mesh * t).cos()
                    + 0.3 * (TAU * 2.0 * mesh * t).sin()
                    + 0.01 * ((i * 7919) % 101) as f64
            })
            .collect();
        let y: Vec<f64> = x.iter().map(|v| 7.5 * v).collect();
        let names = vec!["x".to_string()];
        let keys = feature_keys(&names, &kin, fs);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let mut an = WindowAnalyser::new();
        an.features(&[&x], &names, fs, &kin, &keys, &mut a);
        an.features(&[&y], &names, fs, &kin, &keys, &mut b);
        // dB values down to the noise floor (about -140 dB here): equal to
        // rounding (relative 1e-10), not to an absolute 1e-9 dB.
        for (u, v) in a.iter().zip(&b) {
            assert!((u - v).abs() < 1e-10 * u.abs().max(1.0), "{u} {v}");
        }
    }
}
