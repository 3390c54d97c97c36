//! Narrowband demodulation of each mesh harmonic band, per shaft and stage
//! (McFadden 1986, 1987), with an exact null from incommensurate averages.
//!
//! For shaft `s` and a stage whose gear on `s` has `Z` teeth, the band of
//! mesh harmonic `h` is the shaft orders `k` with `3 <= |k - hZ| < Z/2`
//! (half the mesh spacing; the carrier and its first- and second-order
//! sidebands, a healthy gear's eccentricity, are left out), nearer `hZ` than any
//! harmonic of the other gears on `s` (their bands would overlap), and free
//! of known lines ([`super::tsa::OrderSpectra::free`]). Shifted to baseband
//! it is the complex modulation `delta(theta) = sum_k X[kR] e^{2 pi i (k - hZ) theta}`
//! of the averaged mesh waveform over one revolution: relative to the
//! carrier, its real part is the amplitude and its imaginary part the phase
//! modulation (small-signal). A localised tooth fault gives a local
//! excursion once per turn, in amplitude, in phase (a transmission-error
//! pulse with no amplitude change), or both.
//!
//! # Statistic and null
//! On each axis `a`, a harmonic is read when its carrier `C_ah` (the
//! average's coefficient at order `hZ`) is present
//! ([`CARRIER_PRESENT_FACTOR`]); `sigma2_ah`, the variance of `delta` at
//! one angle, comes from the surrogate offsets. Two matched combinations
//! are formed at every angle of a grid of `G` points (the power of two at
//! or above `Z`) and every offset `j`:
//! `z_AM = sum_ah conj(C_ah) delta_ah / sigma2_ah` and
//! `z_PM = sum_ah h conj(C_ah) delta_ah / sigma2_ah`. An amplitude
//! modulation `m(theta)` of this stage's mesh gives `delta = C m` on every
//! axis and harmonic, so `z_AM` of the synchronous average (`j = 0`) is
//! real; a transmission-error pulse `phi(theta)` gives `delta = i h C phi`,
//! so `z_PM` is imaginary. The statistics are
//! `u_AM = 2 (Re z_AM,0)^2 / mean_j |z_AM,j|^2` and
//! `u_PM = 2 (Im z_PM,0)^2 / mean_j |z_PM,j|^2`, `j = 1..R-1`.
//!
//! Null: the incommensurate averages ([`super::tsa`] module docs) give
//! `n = R - 1` independent circular complex Gaussian `z_j` with the
//! observed one's variance (Gaussian noise of any spectrum and any
//! correlation between axes); the real and imaginary parts of a circular
//! variable are independent halves of its power, so against the angle's
//! own surrogates `u ~ F(1, 2n)` exactly. With the 9-12 revolutions of the
//! bench's slower shafts that denominator is noisy (F(1, 16) needs 2.4
//! times chi-square(1)'s value for p = 1e-6), so it is pooled: for
//! stationary noise the combination's variance is the same at every angle,
//! `sum_d s_d`, with `s_d` the power of its baseband order `d` (orders are
//! independent bins), and the surrogates' mean of `|z_j|^2` over all angles
//! and offsets estimates it with Satterthwaite's
//! `nu = 2 n (sum_d s_d)^2 / sum_d s_d^2` degrees of freedom (`s_d` from
//! the surrogates; for a band of `D` orders of equal noise `nu = 2 n D`).
//! The statistic divides by the larger of the pooled and the angle's own
//! estimate and is read against `F(1, nu)`: never larger than the pooled
//! statistic, whose null that is, so the p-value is conservative. A knock
//! adds the same magnitude to every offset at its angle, so the angle's
//! own estimate bounds `u` there by about 2. The item's p-value is the
//! smallest over the `G` angles and both modulations, Bonferroni-corrected
//! by `2 G` (valid under any dependence); stored as `-ln p` against
//! `Exp(1)`.
//!
//! Naming the stage: the modulation is real (or imaginary) only against its
//! own mesh's carrier; read in the other stage's bands, the same sidebands
//! project with an unrelated phase and lose half their power on average.
//! The stage whose item has the smallest p-value names the gear.

use super::tsa::{
    item_from_p, order_spectra_from, OrderOptions, OrderSpectra, Upsampled, MIN_REVOLUTIONS,
};
use super::{Backing, Evidence, EvidenceInput, EvidenceKind};
use rustfft::num_complex::Complex;
use statrs::distribution::{ContinuousCDF, FisherSnedecor};

/// Smallest sideband order in a band: first and second orders are
/// eccentricity's ([`super::tsa::ECCENTRICITY_SIDEBAND_ORDERS`]).
pub const MIN_SIDEBAND_ORDER: usize = super::tsa::ECCENTRICITY_SIDEBAND_ORDERS + 1;

/// Fewest free sideband orders for a band to be read.
pub const MIN_BAND_ORDERS: usize = 4;

/// A mesh harmonic is demodulated on an axis when its carrier's power is
/// this many times the band's noise power per bin (a modulation needs a
/// carrier; a noise bin exceeds this with probability `e^-20 = 2e-9`). The
/// carrier bin is not among the band's, so the choice leaves the band's
/// null untouched.
pub const CARRIER_PRESENT_FACTOR: f64 = 20.0;

/// Options of [`demod_evidence`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DemodOptions {
    /// Order-spectrum options (shared with the TSA kind).
    pub orders: OrderOptions,
    /// Highest mesh harmonic demodulated; `None` (default): every harmonic
    /// whose band is below the record's Nyquist order.
    pub max_harmonic: Option<usize>,
}

/// Demodulation evidence: one item per (shaft, stage with a gear on the
/// shaft), for shafts with at least [`MIN_REVOLUTIONS`] (module docs).
pub fn demod_evidence(input: &EvidenceInput, opts: &DemodOptions) -> Vec<Evidence> {
    let mut out = Vec::new();
    let mut planner = crate::dsp::plans::ComplexPlans;
    let Some(up) = Upsampled::new(input) else {
        return out;
    };
    for s in &input.kinematics.shafts {
        let Some(spec) = order_spectra_from(input, &up, &s.shaft, &opts.orders) else {
            continue;
        };
        out.extend(demod_items(input, &spec, opts, &mut planner));
    }
    out
}

/// The demodulation items of one shaft from its order spectra.
pub fn demod_items(
    input: &EvidenceInput,
    spec: &OrderSpectra,
    opts: &DemodOptions,
    planner: &mut crate::dsp::plans::ComplexPlans,
) -> Vec<Evidence> {
    let mut out = Vec::new();
    let axes = spec.bins.len();
    let n = spec.revolutions - 1;
    if spec.revolutions < MIN_REVOLUTIONS {
        return out;
    }
    // Gears on this shaft and their stages.
    let on_shaft: Vec<(u32, u32, usize)> = input
        .gearbox
        .gears
        .iter()
        .filter(|g| g.shaft == spec.shaft)
        .filter_map(|g| {
            input
                .kinematics
                .meshes
                .iter()
                .find(|m| m.driving_gear == g.number || m.driven_gear == g.number)
                .map(|m| (g.number, g.teeth, m.stage_index))
        })
        .collect();
    let max_order = spec.max_order();
    let top = (spec.nyquist_order - super::tsa::NYQUIST_GUARD_ORDERS).max(0.0);
    let gain = (spec.revolutions * spec.points_per_revolution) as f64
        * (1.0 - 0.5 * super::tsa::TUKEY_FRACTION);
    let revs = spec.revolutions;
    for &(gear, teeth, stage) in &on_shaft {
        let z = teeth as usize;
        let g = z.next_power_of_two();
        let ifft = planner.plan_fft_inverse(g);
        let mut scratch = vec![Complex::default(); ifft.get_inplace_scratch_len()];
        // Per (modulation, offset): the matched combination's coefficient
        // at each baseband order d (index d mod G), summed over axes and
        // harmonics; its inverse transform is the combination at G angles.
        let mut matched = vec![vec![Complex::<f64>::default(); g]; 2 * revs];
        let mut bands = Vec::new();
        let mut h = 1;
        loop {
            if opts.max_harmonic.is_some_and(|mh| h > mh) {
                break;
            }
            let c = h * z;
            if (c + z / 2) as f64 >= top || c + z / 2 > max_order {
                break;
            }
            let orders: Vec<usize> = (c.saturating_sub(z / 2)..=c + z / 2)
                .filter(|&k| {
                    let d = k.abs_diff(c);
                    2 * d < z
                        && d >= MIN_SIDEBAND_ORDER
                        && spec.free[k]
                        && nearest_is(k, c, &on_shaft, teeth, max_order)
                })
                .collect();
            let hf = h as f64;
            h += 1;
            if orders.len() < MIN_BAND_ORDERS {
                continue;
            }
            let mut used = false;
            for a in 0..axes {
                // Per-bin noise power of the band from the surrogate offsets.
                let mut noise = 0.0;
                for &k in &orders {
                    for j in 1..revs {
                        noise += spec.bin(a, k, j).norm_sqr();
                    }
                }
                noise /= (orders.len() * (revs - 1)) as f64;
                let carrier = spec.tsa_coefficients[a][c] * gain;
                if !(noise > 0.0 && carrier.norm_sqr() > CARRIER_PRESENT_FACTOR * noise) {
                    continue;
                }
                used = true;
                // Variance of delta at one angle: the band's bins summed.
                let var = noise * orders.len() as f64;
                let w_am = carrier.conj() / var;
                let w_pm = w_am * hf;
                for j in 0..revs {
                    for &k in &orders {
                        let d = (k as isize - c as isize).rem_euclid(g as isize) as usize;
                        let x = spec.bin(a, k, j);
                        matched[2 * j][d] += w_am * x;
                        matched[2 * j + 1][d] += w_pm * x;
                    }
                }
            }
            if used {
                bands.push(c);
            }
        }
        if bands.is_empty() {
            continue;
        }
        // The pooled null variance of each combination (one angle) and its
        // Satterthwaite degrees of freedom, from the surrogate offsets'
        // per-order powers (module docs).
        let pooled: [(f64, f64); 2] = std::array::from_fn(|m| {
            let mut per_order = vec![0.0; g];
            for j in 1..revs {
                for (acc, v) in per_order.iter_mut().zip(&matched[2 * j + m]) {
                    *acc += v.norm_sqr() / n as f64;
                }
            }
            let total: f64 = per_order.iter().sum();
            let squares: f64 = per_order.iter().map(|s| s * s).sum();
            let dof = if squares > 0.0 {
                2.0 * n as f64 * total * total / squares
            } else {
                0.0
            };
            (total, dof)
        });
        for row in matched.iter_mut() {
            ifft.process_with_scratch(row, &mut scratch);
        }
        // At every angle: the amplitude-matched combination's real part
        // and the phase-matched one's imaginary part, over the larger of
        // the angle's own surrogate power and the pooled one, against
        // F(1, dof) of the pooled estimate (conservative: module docs).
        let mut best = (1.0_f64, 0usize, 0usize);
        let mut best_u = 0.0_f64;
        for (m, &(pooled_var, dof)) in pooled.iter().enumerate() {
            let Ok(dist) = FisherSnedecor::new(1.0, dof.max(2.0 * n as f64)) else {
                continue;
            };
            #[allow(clippy::needless_range_loop)] // t indexes every offset's row
            for t in 0..g {
                let local: f64 = (1..revs)
                    .map(|j| matched[2 * j + m][t].norm_sqr())
                    .sum::<f64>()
                    / n as f64;
                let den = local.max(pooled_var);
                if den <= 0.0 {
                    continue;
                }
                let v = matched[m][t];
                let part = if m == 0 { v.re } else { v.im };
                let u = 2.0 * part * part / den;
                let p = dist.sf(u);
                if p < best.0 || (p == best.0 && u > best_u) {
                    best = (p, m, t);
                    best_u = u;
                }
            }
        }
        let tests = 2 * g;
        let p = (best.0 * tests as f64).min(1.0);
        let theta_rad = 2.0 * std::f64::consts::PI * best.2 as f64 / g as f64;
        let (am, pm) = modulation_at(spec, bands[0], z, theta_rad);
        let fr = spec.shaft_freq_hz;
        let backing = vec![
            Backing::Band {
                lo_hz: (bands[0] as f64 - z as f64 / 2.0) * fr,
                hi_hz: (bands[0] as f64 + z as f64 / 2.0) * fr,
            },
            Backing::Value {
                name: "mesh harmonics demodulated (count)".into(),
                value: bands.len() as f64,
            },
            Backing::Value {
                name: "shaft angle of the largest excursion, rad".into(),
                value: theta_rad,
            },
            Backing::Value {
                name: "largest excursion matched to amplitude (1) or phase (0) modulation".into(),
                value: if best.1 == 0 { 1.0 } else { 0.0 },
            },
            Backing::Value {
                name: "amplitude modulation there, first harmonic (fraction of the carrier)".into(),
                value: am,
            },
            Backing::Value {
                name: "phase modulation there, first harmonic, rad".into(),
                value: pm,
            },
            Backing::Value {
                name: "tests (angles x 2 modulations, Bonferroni count)".into(),
                value: tests as f64,
            },
        ];
        let mut item = item_from_p(
            EvidenceKind::Demodulation,
            &spec.shaft,
            Some(stage),
            Some(gear),
            "-ln p of the peak mesh-band modulation (matched over axes and harmonics, against incommensurate averages)",
            p,
            backing,
        );
        // The excess is the matched modulation's amplitude at its peak in
        // null sd (`sqrt(u)`, u ~ F(1, nu) ~ chi-square(1)), not the normal
        // quantile of p: that saturates where p underflows (about 37 sd),
        // so every strong fault tied the two stages of a shared shaft,
        // whose naming compares these excesses (`fuse`).
        item.excess_sd = best_u.sqrt();
        out.push(item);
    }
    out
}

/// True when order `k` is strictly nearer the harmonic `c` of the gear with
/// `teeth` than any harmonic of the other gears on the shaft.
fn nearest_is(k: usize, c: usize, on_shaft: &[(u32, u32, usize)], teeth: u32, max: usize) -> bool {
    let d = k.abs_diff(c);
    for &(_, other, _) in on_shaft {
        if other == teeth {
            continue;
        }
        let o = other as usize;
        let mut m = o;
        while m <= max + o {
            if k.abs_diff(m) <= d {
                return false;
            }
            m += o;
        }
    }
    true
}

/// Amplitude and phase modulation (small-signal, fractions of the carrier
/// and rad) at angle `theta_rad` of the band around order `c`, on the axis
/// with the strongest carrier.
fn modulation_at(spec: &OrderSpectra, c: usize, z: usize, theta_rad: f64) -> (f64, f64) {
    let Some((axis, carrier)) = spec
        .tsa_coefficients
        .iter()
        .enumerate()
        .filter_map(|(a, co)| co.get(c).map(|v| (a, *v)))
        .max_by(|x, y| x.1.norm().total_cmp(&y.1.norm()))
    else {
        return (0.0, 0.0);
    };
    if carrier.norm() == 0.0 {
        return (0.0, 0.0);
    }
    // Bins of the tapered transform are the average's coefficients times
    // the window sum R M (1 - fraction/2).
    let gain = (spec.revolutions * spec.points_per_revolution) as f64
        * (1.0 - 0.5 * super::tsa::TUKEY_FRACTION);
    let mut d = Complex::<f64>::default();
    for k in c.saturating_sub(z / 2)..=(c + z / 2).min(spec.max_order()) {
        let off = k as f64 - c as f64;
        if 2 * k.abs_diff(c) >= z || k.abs_diff(c) < MIN_SIDEBAND_ORDER || !spec.free[k] {
            continue;
        }
        d += spec.bin(axis, k, 0) * Complex::from_polar(1.0, off * theta_rad);
    }
    let rel = d / (carrier * gain);
    (rel.re, rel.im)
}

/// TSA and demodulation evidence from one set of order spectra per shaft
/// (half the cost of [`super::tsa::tsa_evidence`] then [`demod_evidence`];
/// the same items). The spectra are made with `tsa.orders`.
pub fn tsa_and_demod_evidence(
    input: &EvidenceInput,
    tsa: &super::tsa::TsaEvidenceOptions,
    demod: &DemodOptions,
) -> (Vec<Evidence>, Vec<Evidence>) {
    use rayon::prelude::*;
    let (mut t, mut d) = (Vec::new(), Vec::new());
    let Some(up) = Upsampled::new(input) else {
        return (t, d);
    };
    // Shafts side by side, collected in shaft order.
    let per_shaft: Vec<_> = input
        .kinematics
        .shafts
        .par_iter()
        .map(|s| {
            let mut planner = crate::dsp::plans::ComplexPlans;
            let spec = order_spectra_from(input, &up, &s.shaft, &tsa.orders)?;
            Some((
                super::tsa::tsa_item(input, &spec, &mut planner),
                demod_items(input, &spec, demod, &mut planner),
            ))
        })
        .collect();
    for (ti, di) in per_shaft.into_iter().flatten() {
        t.extend(ti);
        d.extend(di);
    }
    (t, d)
}
