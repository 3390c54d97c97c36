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
//! # The one-tooth template (the item's p-value)
//! A broken tooth is in mesh for about one mesh period per turn, so its
//! modulation is a pulse one tooth (`1/Z` revolution) wide, whose sidebands
//! spread over about `|d| < 2Z` orders around every harmonic: McFadden's
//! half-spacing band holds only 54-57 % of their power. The p-value
//! comes from the matched filter of such a pulse instead: every free order
//! within a whole spacing (`|d| < Z`, so an order between two harmonics
//! enters both bands; across the other gears' harmonics too, whose
//! carriers are known lines and not free), weighted by the Hann pulse's spectrum
//! ([`one_tooth_pulse_weight`], 90-91 % of the power), on a grid of
//! `G = next_pow2(2Z + 1)` angles. A shared order correlates the
//! coefficients at `d` and `d - Z`, so the null variance at angle `t` is
//! `V + 2 Re(B e^{2 pi i Z t / G})` rather than a constant: `V` is the
//! pooled mean as above and `B` the Fourier coefficient at `Z` of the
//! surrogates' per-angle powers; the degrees of freedom take the shared
//! orders' covariance at its Cauchy-Schwarz bound (conservative). The
//! half-spacing band still chooses the harmonics read and their noise.
//!
//! # Naming the stage: the joint pulse fit
//! The one-tooth pulse's sidebands reach two spacings either side of every
//! harmonic, so on a shaft with gears in two stages (the bench's
//! intermediate shaft: harmonics every 60 and every 45 orders) one gear's
//! sidebands fill the other stage's bands too, and read there against the
//! other carriers they keep, on average, half their power (all of it when
//! one harmonic pair dominates and the phases happen to align): each
//! stage's own matched reading is no fair namer. The stages are instead
//! fitted together ([`stage_pulse_fit`]): at the peak's angle `theta`, the
//! synchronous bins of every free order are modelled, by weighted least
//! squares (weights the surrogates' per-bin noise), as the sum over the
//! stages of `(alpha_s + i h beta_s) C_ah W_s(d) e^{-i d theta}` over each
//! stage's read harmonics within `|d| < 2Z_s` (an amplitude pulse
//! `alpha_s` and a phase pulse `beta_s`, `W_s` the one-tooth Hann pulse's
//! spectrum). Orders whose nearest carrier is not read by one stage alone
//! (a carrier both stages share, one too weak to demodulate) are left out.
//! One stage's sidebands are then explained by its own pattern and not
//! counted again in the other's. The item's excess (`excess_sd`) is its
//! stage's pair of coefficients in null sd, the Mahalanobis norm
//! `sqrt(c^T Cov^-1 c)` given the other stages (`Cov = A^-1 / 2` for the
//! normal matrix `A`; under no modulation of that stage `c^T Cov^-1 c` is
//! chi-square with 2 degrees of freedom); of the items' peak angles, the
//! one the fit explains most is used. A shaft with one stage gets the same
//! fit with one stage.
//!
//! Impacts ringing the housing (a broken tooth's, as in the independent
//! generator) add a synchronous comb at the same angle that is neither
//! mesh's pattern, and a pulse shorter than a tooth fits the gear with
//! more teeth better. A structural mode rings with one shape, seen by the
//! axes in one real direction whatever struck it; so with three axes or
//! more, the first fit's residual's principal direction across the axes,
//! when it stands out of the noise, is projected out of the data and the
//! patterns, and the stages are fitted again in the complement (the
//! meshes' carriers reach the axes in their own directions).
//!
//! # The ring as a mode's free decay
//! The projection takes most of the faulty mesh's modulation with it where
//! the ring's direction lies near the meshes' (as it does when every path
//! reaches every axis with the same sign). So on a shaft with two stages,
//! where such a direction stood out, the ring is modelled instead
//! ([`modal_ring_fit`]): one lightly damped structural mode struck once
//! per turn, `e^{-s u} (A_a cos(nu u) + B_a sin(nu u))` for `u = theta -
//! theta0 >= 0` on axis `a`, whose Fourier coefficient at order `k` is
//! `(A_a (s + ik) + B_a nu) / ((s + ik)^2 + nu^2) e^{-ik theta0}` (the
//! modal response to an impulse; `nu` the damped frequency and `s` the
//! decay, in shaft orders). Its amplitudes are fitted jointly with the
//! stages' pulses; its frequency, damping and strike are searched on the
//! residual of the stages' part (from the residual's power peaks, over
//! damping ratios and strike angles within a tooth of the pulse's, then a
//! compass search), alternating with the joint fit. The ring is kept only
//! when it is admissible (damping 0.5-15 %, decayed within a turn) and
//! explains at least [`RING_MIN_EXPLAINED_FRACTION`] of what the plain fit
//! leaves over the noise; where one mode falls short, a second struck at
//! the same angle is searched on what is left ([`RING_MAX_MODES`]); else
//! the projection stands. The stages are then
//! read again with the pulses centred on the ring's strike, which locates
//! the tooth better than the template's angle grid. docs/decision-rule.md
//! section 4 gives the naming rule and its measured rates.

use super::tsa::{
    item_from_p, order_spectra_from, OrderOptions, OrderSpectra, Upsampled, MIN_REVOLUTIONS,
};
use super::{Backing, Evidence, EvidenceInput, EvidenceKind};
use nalgebra::{DMatrix, DVector};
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
    // Per item: its stage's harmonics and the angle of its peak, for the
    // joint fit that names the stage (below).
    let mut stages: Vec<StageReading> = Vec::new();
    for &(gear, teeth, stage) in &on_shaft {
        let z = teeth as usize;
        // The harmonics read (their carriers present, their half-spacing
        // bands holding enough free orders) and each axis' weight.
        let mut harmonics: Vec<Harmonic> = Vec::new();
        let mut h = 1;
        loop {
            if opts.max_harmonic.is_some_and(|mh| h > mh) {
                break;
            }
            let c = h * z;
            if (c + z / 2) as f64 >= top || c + z / 2 > max_order {
                break;
            }
            let in_band = |k: usize| {
                let d = k.abs_diff(c);
                d < z && d >= MIN_SIDEBAND_ORDER && spec.free[k]
            };
            let narrow: Vec<usize> = (c.saturating_sub(z / 2)..=c + z / 2)
                .filter(|&k| {
                    2 * k.abs_diff(c) < z
                        && in_band(k)
                        && nearest_is(k, c, &on_shaft, teeth, max_order)
                })
                .collect();
            let hf = h as f64;
            h += 1;
            if narrow.len() < MIN_BAND_ORDERS {
                continue;
            }
            let mut weights = vec![None; axes];
            for (a, w) in weights.iter_mut().enumerate() {
                // Per-bin noise power of the band from the surrogate offsets.
                let mut noise = 0.0;
                for &k in &narrow {
                    for j in 1..revs {
                        noise += spec.bin(a, k, j).norm_sqr();
                    }
                }
                noise /= (narrow.len() * (revs - 1)) as f64;
                let carrier = spec.tsa_coefficients[a][c] * gain;
                if noise > 0.0 && carrier.norm_sqr() > CARRIER_PRESENT_FACTOR * noise {
                    *w = Some((carrier.conj(), noise));
                }
            }
            if weights.iter().all(Option::is_none) {
                continue;
            }
            // The one-tooth template reads up to a whole spacing each side
            // (below the record's top order), across the other gears'
            // harmonics too (their carriers are known lines, not free):
            // the pulse's sidebands are there whichever harmonic is nearer.
            let wide: Vec<usize> = (c.saturating_sub(z - 1)..=(c + z - 1).min(max_order))
                .filter(|&k| (k as f64) < top && in_band(k))
                .collect();
            harmonics.push(Harmonic {
                carrier_order: c,
                harmonic: hf,
                wide,
                weights,
            });
        }
        if harmonics.is_empty() {
            continue;
        }
        let first_band = harmonics[0].carrier_order;
        let pulse = read_template(spec, &harmonics, z, planner);
        let g = pulse.grid;
        let best = (pulse.p_min, pulse.modulation, pulse.angle_index);
        let tests = 2 * g;
        let p = (best.0 * tests as f64).min(1.0);
        let theta_rad = 2.0 * std::f64::consts::PI * best.2 as f64 / g as f64;
        let (am, pm) = modulation_at(spec, first_band, z, theta_rad);
        let fr = spec.shaft_freq_hz;
        let backing = vec![
            Backing::Band {
                lo_hz: (first_band as f64 - z as f64) * fr,
                hi_hz: (first_band as f64 + z as f64) * fr,
            },
            Backing::Value {
                name: "mesh harmonics demodulated (count)".into(),
                value: harmonics.len() as f64,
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
        let item = item_from_p(
            EvidenceKind::Demodulation,
            &spec.shaft,
            Some(stage),
            Some(gear),
            "-ln p of the peak mesh-band modulation (matched over axes and harmonics, against incommensurate averages)",
            p,
            backing,
        );
        out.push(item);
        stages.push(StageReading {
            teeth: z,
            harmonics,
            peak_angle_rad: theta_rad,
        });
    }
    // The excess is the stage's pulse in the joint fit of every stage of
    // the shaft, in null sd (module docs), at the item's peak angle that
    // the fit explains best; not the normal quantile of p, which saturates
    // where p underflows (about 37 sd), so that every strong fault tied the
    // two stages of a shared shaft, whose naming compares these excesses
    // (`fuse`).
    // The stages at each item's peak angle. On a shaft with two stages
    // (where the gear is to be told) the ring, a property of the shaft's
    // average, is searched from each peak angle, and the stages read again
    // at the best search's strike (where the pulse is: the template's grid
    // angle is up to half a step off).
    // (The plain fit's figures of a searched fit are the unsearched one's.)
    let search = if stages.len() >= 2 {
        RingSearch::Search
    } else {
        RingSearch::Off
    };
    let mut fits: Vec<StageFit> = stages
        .iter()
        .map(|st| stage_pulse_fit(spec, &stages, st.peak_angle_rad, top, search))
        .collect();
    let strike = fits
        .iter()
        .filter(|f| f.ring_mode.is_some())
        .max_by(|a, b| a.ring_explained.total_cmp(&b.ring_explained))
        .and_then(|f| Some((f.ring_mode?, f.ring_second)));
    if let Some((mode, second)) = strike {
        fits.push(stage_pulse_fit(
            spec,
            &stages,
            mode.strike_rad,
            top,
            RingSearch::From(mode, second),
        ));
    }
    let excess = fits[..stages.len()]
        .iter()
        .max_by(|a, b| a.explained.total_cmp(&b.explained));
    let ringing = fits
        .iter()
        .max_by(|a, b| a.ring_explained.total_cmp(&b.ring_explained));
    if let (Some(fit), Some(ringing)) = (excess, ringing) {
        for (item, chi2) in out.iter_mut().zip(&fit.per_stage_chi2) {
            item.excess_sd = chi2.max(0.0).sqrt();
        }
        let name = if ringing.ring_mode.is_some() {
            RING_MODELLED_EXCESS
        } else {
            RINGING_MODE_EXCESS
        };
        for (item, chi2) in out
            .iter_mut()
            .zip(ringing.ringing_mode_chi2.iter().flatten())
        {
            item.backing.push(Backing::Value {
                name: name.into(),
                value: chi2.max(0.0).sqrt(),
            });
            // The mode itself, for the engineer: a housing resonance rung
            // once per turn of this shaft.
            if let Some(mode) = ringing.ring_mode {
                item.backing.push(Backing::Value {
                    name: "ring modelled: damped frequency, Hz".into(),
                    value: mode.nu * spec.shaft_freq_hz,
                });
                item.backing.push(Backing::Value {
                    name: "ring modelled: damping ratio (dimensionless)".into(),
                    value: mode.s / mode.nu.hypot(mode.s),
                });
            }
            if let Some(mode) = ringing.ring_second {
                item.backing.push(Backing::Value {
                    name: "ring modelled: second mode's damped frequency, Hz".into(),
                    value: mode.nu * spec.shaft_freq_hz,
                });
            }
        }
    }
    out
}

/// Name of the backing value that holds a demodulation item's excess (null
/// sd) with a ringing mode projected out of the joint fit (module docs);
/// the combiner names the gear by it where the envelope shows impacts.
pub const RINGING_MODE_EXCESS: &str =
    "excess with the ringing mode every axis sees projected out (sd)";

/// Name of the backing value that holds a demodulation item's excess (null
/// sd) in the joint fit with the ring modelled as one structural mode's
/// free decay from the strike on (module docs); the combiner names the
/// gear by it where the envelope shows impacts, before the sidebands'
/// direction (which the ring also moves).
pub const RING_MODELLED_EXCESS: &str =
    "excess with the ring modelled as a mode's free decay from the strike (sd)";

/// One stage read on a shaft: the teeth of its gear there, the harmonics
/// read and the shaft angle of its matched template's peak, rad.
struct StageReading {
    teeth: usize,
    harmonics: Vec<Harmonic>,
    peak_angle_rad: f64,
}

/// What [`stage_pulse_fit`] found.
struct StageFit {
    /// Per stage, `c^T Cov^-1 c` of its two pulse coefficients given the
    /// other stages': chi-square with 2 degrees of freedom when the stage
    /// is unmodulated (Gaussian noise).
    per_stage_chi2: Vec<f64>,
    /// The fit's explained chi-square, `b^T A^-1 b` (twice the
    /// log-likelihood gain).
    explained: f64,
    /// `per_stage_chi2` with the ringing mode projected out, when one
    /// stood out (three axes or more).
    ringing_mode_chi2: Option<Vec<f64>>,
    /// Explained chi-square of the reading behind `ringing_mode_chi2`
    /// (with a modelled ring, the joint fit's; else `explained`).
    ring_explained: f64,
    /// The modelled ring's (first) mode, when one was.
    ring_mode: Option<RingMode>,
    /// Its second mode, when it took two.
    ring_second: Option<RingMode>,
}

/// Half-width, in orders, of the neighbourhood whose surrogate power
/// estimates a bin's noise in [`stage_pulse_fit`]: 17 orders of `R - 1`
/// offsets each (136 or more values at the 9 revolutions of the bench's
/// output shaft), a 10 % standard error of the weight.
const FIT_NOISE_HALF_WIDTH_ORDERS: usize = 8;

/// The residual's principal direction across the axes is a nuisance (a
/// ringing mode) when its power is at least this many times the mean of
/// the other directions' (dimensionless): a common component as strong as
/// the noise in every order. On noise alone the ratio is that of a
/// Wishart matrix's largest eigenvalue to the mean of the others, `1 +
/// O(n^-1/2)` for the `n` orders read (under 1.2 for the bench's
/// hundreds), so the test does not fire by chance.
const NUISANCE_DIRECTION_MIN_RATIO: f64 = 2.0;

/// Estimates of the nuisance direction, each from the previous fit's
/// residual (the first from the unprojected fit, whose coefficients hold
/// part of the mode). In the unit test with a ring 40 times the AM's
/// sidebands the other stage reads chi-square 23 after one, 0.2-0.4 (its
/// null) after two or three.
const NUISANCE_REFINEMENTS: usize = 3;

/// Joint weighted least squares, at shaft angle `theta_rad`, of a one-tooth
/// amplitude pulse and a one-tooth phase pulse of every stage of `stages`
/// (module docs, "Naming the stage") to the synchronous bins of the free
/// orders whose nearest carrier is a read harmonic of one stage alone,
/// each axis whitened by its noise. With three axes or more, the
/// residual's principal real direction across the axes, when it stands
/// out ([`NUISANCE_DIRECTION_MIN_RATIO`]), is projected out of the data
/// and the patterns and the fit repeated; there, `ring` asks for the ring
/// to be modelled as a mode's free decay instead ([`modal_ring_fit`]).
fn stage_pulse_fit(
    spec: &OrderSpectra,
    stages: &[StageReading],
    theta_rad: f64,
    top: f64,
    ring: RingSearch,
) -> StageFit {
    let axes = spec.bins.len();
    let revs = spec.revolutions;
    let max_order = spec.max_order();
    let ns = stages.len();
    let np = 2 * ns;
    let none = StageFit {
        per_stage_chi2: vec![0.0; ns],
        explained: 0.0,
        ringing_mode_chi2: None,
        ring_explained: 0.0,
        ring_mode: None,
        ring_second: None,
    };
    // Every carrier order of every stage (read or not), for each order's
    // nearest: sidebands near an unread carrier (a coincident one, whose
    // line is both stages', or one too weak to demodulate) are nobody's,
    // and so are the first two orders beside any carrier.
    let carriers: Vec<(usize, bool)> = stages
        .iter()
        .flat_map(|st| {
            (1..=max_order / st.teeth + 1).map(move |h| {
                let c = h * st.teeth;
                (c, st.harmonics.iter().any(|hm| hm.carrier_order == c))
            })
        })
        .collect();
    let owned = |k: usize| -> bool {
        let dmin = carriers.iter().map(|&(c, _)| c.abs_diff(k)).min();
        // The first and second orders of any carrier are eccentricity's.
        let Some(dmin) = dmin.filter(|&d| d >= MIN_SIDEBAND_ORDER) else {
            return false;
        };
        let mut nearest = carriers.iter().filter(|&&(c, _)| c.abs_diff(k) == dmin);
        let Some(&(first, read)) = nearest.next() else {
            return false;
        };
        // A carrier two stages share is read by neither, so `read` is false.
        read && nearest.all(|&(c, r)| c == first && r)
    };
    // Per axis, cumulative surrogate power and count over the free orders.
    let prefix: Vec<Vec<(f64, usize)>> = (0..axes)
        .map(|a| {
            let mut acc = vec![(0.0, 0usize); max_order + 2];
            for k in 0..=max_order {
                let (mut p, mut n) = acc[k];
                if spec.free[k] {
                    p += (1..revs).map(|j| spec.bin(a, k, j).norm_sqr()).sum::<f64>();
                    n += revs - 1;
                }
                acc[k + 1] = (p, n);
            }
            acc
        })
        .collect();
    // Per stage, the pulse's sideband `W(d) e^{-i d theta}` for
    // `-2Z <= d <= 2Z` (index `d + 2Z`), computed once.
    let sidebands: Vec<Vec<Complex<f64>>> = stages
        .iter()
        .map(|st| {
            let two_z = 2 * st.teeth as isize;
            (-two_z..=two_z)
                .map(|d| {
                    let w = one_tooth_pulse_weight(d as f64, st.teeth as f64);
                    Complex::from_polar(w, -(d as f64) * theta_rad)
                })
                .collect()
        })
        .collect();
    // Whitened rows, one per order read: per axis the bin over its noise's
    // root and each pulse's pattern likewise (zero where an axis is not
    // read).
    let mut rows_x: Vec<Complex<f64>> = Vec::new();
    let mut rows_p: Vec<Complex<f64>> = Vec::new();
    // Per row its order, and per row and axis the whitening scale (0 where
    // the axis is not read), for the ring's columns (`modal_ring_fit`).
    let mut rows_k: Vec<usize> = Vec::new();
    let mut rows_s: Vec<f64> = Vec::new();
    let mut pattern = vec![Complex::<f64>::default(); np];
    for k in MIN_SIDEBAND_ORDER..=max_order {
        if (k as f64) >= top || !spec.free[k] || !owned(k) {
            continue;
        }
        let lo = k.saturating_sub(FIT_NOISE_HALF_WIDTH_ORDERS);
        let hi = (k + FIT_NOISE_HALF_WIDTH_ORDERS).min(max_order);
        let mut row_any = false;
        let base_x = rows_x.len();
        let base_p = rows_p.len();
        rows_x.resize(base_x + axes, Complex::default());
        rows_p.resize(base_p + axes * np, Complex::default());
        rows_s.resize(base_x + axes, 0.0);
        for (a, pre) in prefix.iter().enumerate() {
            let (power, count) = (pre[hi + 1].0 - pre[lo].0, pre[hi + 1].1 - pre[lo].1);
            if count == 0 || power <= 0.0 {
                continue;
            }
            let scale = (count as f64 / power).sqrt();
            // Each stage's amplitude and phase pulses at order k: the
            // carrier of every read harmonic within two spacings times the
            // pulse's sideband `W(d) e^{-i d theta}` (times `i h` for the
            // phase).
            pattern.iter_mut().for_each(|v| *v = Complex::default());
            let mut any = false;
            for (s, st) in stages.iter().enumerate() {
                for hm in &st.harmonics {
                    let d = k as isize - hm.carrier_order as isize;
                    let ad = d.unsigned_abs();
                    if ad < MIN_SIDEBAND_ORDER || ad >= 2 * st.teeth {
                        continue;
                    }
                    let Some((carrier_conj, _)) = hm.weights[a] else {
                        continue;
                    };
                    let sideband = sidebands[s][(d + 2 * st.teeth as isize) as usize];
                    let term = carrier_conj.conj() * sideband;
                    pattern[2 * s] += term;
                    pattern[2 * s + 1] += term * Complex::new(0.0, hm.harmonic);
                    any = true;
                }
            }
            if !any {
                continue;
            }
            row_any = true;
            rows_s[base_x + a] = scale;
            rows_x[base_x + a] = spec.bin(a, k, 0) * scale;
            for i in 0..np {
                rows_p[base_p + a * np + i] = pattern[i] * scale;
            }
        }
        if !row_any {
            rows_x.truncate(base_x);
            rows_p.truncate(base_p);
            rows_s.truncate(base_x);
        } else {
            rows_k.push(k);
        }
    }
    let n_rows = rows_x.len() / axes.max(1);
    let normal = |proj: Option<&[f64]>| {
        let mut a_mat = DMatrix::<f64>::zeros(np, np);
        let mut b_vec = DVector::<f64>::zeros(np);
        let mut x = vec![Complex::<f64>::default(); axes];
        let mut p = vec![Complex::<f64>::default(); axes * np];
        for r in 0..n_rows {
            x.copy_from_slice(&rows_x[r * axes..(r + 1) * axes]);
            p.copy_from_slice(&rows_p[r * axes * np..(r + 1) * axes * np]);
            if let Some(u) = proj {
                // Remove the component along the unit direction u.
                let ux: Complex<f64> = (0..axes).map(|a| x[a] * u[a]).sum();
                (0..axes).for_each(|a| x[a] -= ux * u[a]);
                for i in 0..np {
                    let up: Complex<f64> = (0..axes).map(|a| p[a * np + i] * u[a]).sum();
                    (0..axes).for_each(|a| p[a * np + i] -= up * u[a]);
                }
            }
            for a in 0..axes {
                for i in 0..np {
                    let pi = p[a * np + i].conj();
                    b_vec[i] += (pi * x[a]).re;
                    for j in i..np {
                        a_mat[(i, j)] += (pi * p[a * np + j]).re;
                    }
                }
            }
        }
        for i in 0..np {
            for j in 0..i {
                a_mat[(i, j)] = a_mat[(j, i)];
            }
        }
        (a_mat, b_vec)
    };
    let (a_mat, b_vec) = normal(None);
    let mut projected: Option<(DMatrix<f64>, DVector<f64>)> = None;
    if axes >= 3 {
        // What neither mesh's pulse explains, seen by the axes in one real
        // direction: a structural mode rung by impacts, which belongs to no
        // mesh (module docs). Projected out of data and patterns; the
        // direction is re-estimated from each projected fit's residual
        // (the first fit's coefficients hold part of the mode).
        let mut m = DMatrix::<f64>::zeros(axes, axes);
        let mut res = vec![Complex::<f64>::default(); axes];
        for _ in 0..NUISANCE_REFINEMENTS {
            let (a_cur, b_cur) = projected.as_ref().map_or((&a_mat, &b_vec), |(a, b)| (a, b));
            let Some(chol) = a_cur.clone().cholesky() else {
                break;
            };
            let coef = chol.solve(b_cur);
            m.fill(0.0);
            for r in 0..n_rows {
                for (a, v) in res.iter_mut().enumerate() {
                    let p = &rows_p[(r * axes + a) * np..(r * axes + a + 1) * np];
                    let fit: Complex<f64> = p.iter().zip(coef.iter()).map(|(p, c)| p * c).sum();
                    *v = rows_x[r * axes + a] - fit;
                }
                for a in 0..axes {
                    for b2 in 0..axes {
                        m[(a, b2)] += (res[a] * res[b2].conj()).re;
                    }
                }
            }
            let eig = m.clone().symmetric_eigen();
            let (imax, lmax) =
                eig.eigenvalues
                    .iter()
                    .enumerate()
                    .fold(
                        (0, f64::MIN),
                        |acc, (i, &v)| if v > acc.1 { (i, v) } else { acc },
                    );
            let trace: f64 = eig.eigenvalues.iter().sum();
            if lmax <= NUISANCE_DIRECTION_MIN_RATIO * (trace - lmax) / (axes as f64 - 1.0) {
                break;
            }
            let u: Vec<f64> = eig.eigenvectors.column(imax).iter().copied().collect();
            projected = Some(normal(Some(&u)));
        }
    }
    let Some((per_stage_chi2, explained)) = solve_stages(&a_mat, &b_vec, ns) else {
        return none;
    };
    let rows = RingRows {
        axes,
        np,
        x: &rows_x,
        p: &rows_p,
        k: &rows_k,
        s: &rows_s,
    };
    // A ring is modelled where a direction stood out (a ring's sign) and
    // the caller asks for it.
    let modal = match (&projected, ring) {
        (None, _) | (_, RingSearch::Off) => None,
        (Some(_), start) => {
            let reach =
                std::f64::consts::TAU / stages.iter().map(|s| s.teeth).min().unwrap_or(1) as f64;
            modal_ring_fit(&rows, &a_mat, &b_vec, ns, theta_rad, reach, start)
        }
    };
    let (ringing_mode_chi2, ring_explained, ring_modes) = match (modal, projected) {
        (Some((m, e, modes)), _) => (Some(m), e, modes),
        (None, Some((a2, b2))) => (
            solve_stages(&a2, &b2, ns).map(|(chi2, _)| chi2),
            explained,
            Vec::new(),
        ),
        (None, None) => (None, explained, Vec::new()),
    };
    StageFit {
        per_stage_chi2,
        explained,
        ringing_mode_chi2,
        ring_explained,
        ring_mode: ring_modes.first().copied(),
        ring_second: ring_modes.get(1).copied(),
    }
}

/// The joint fit's whitened rows ([`stage_pulse_fit`]): per row (one
/// order `k[r]`) and axis `a`, the bin `x[r axes + a]`, the `np` patterns
/// `p[(r axes + a) np..]` and the whitening scale `s[r axes + a]` (0 where
/// the axis is not read at that order).
struct RingRows<'a> {
    axes: usize,
    np: usize,
    x: &'a [Complex<f64>],
    p: &'a [Complex<f64>],
    k: &'a [usize],
    s: &'a [f64],
}

/// One structural mode's ring on a shaft's synchronous average: its damped
/// frequency `nu` and decay rate `s`, both in shaft orders (per radian of
/// the shaft), and the shaft angle of the strike, rad.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RingMode {
    nu: f64,
    s: f64,
    strike_rad: f64,
}

/// Whether and how [`stage_pulse_fit`] models a ring.
#[derive(Debug, Clone, Copy, PartialEq)]
enum RingSearch {
    /// Not at all (the ringing mode's direction is projected out).
    Off,
    /// Searched from the residual.
    Search,
    /// Refined from the modes found before (the second, when there was
    /// one, struck at the first's angle).
    From(RingMode, Option<RingMode>),
}

/// The free decay's two basis coefficients at shaft order `k` for every
/// row of `rows` ([`RingRows::k`], increasing), into `out`: the Fourier
/// coefficients of `e^{-s u} cos(nu u)` and `e^{-s u} sin(nu u)` for
/// `u = theta - theta0 >= 0` (zero before), `(s + ik) / ((s + ik)^2 + nu^2)`
/// and `nu / ((s + ik)^2 + nu^2)`, times `e^{-ik theta0}`. The shift is
/// carried from row to row by products of powers of `e^{-i theta0}` (one
/// `sin_cos` per call instead of one per row).
fn ring_basis(k: &[usize], mode: RingMode, out: &mut Vec<[Complex<f64>; 2]>) {
    out.clear();
    let Some(&k0) = k.first() else { return };
    let step = Complex::from_polar(1.0, -mode.strike_rad);
    let mut shift = Complex::from_polar(1.0, -(k0 as f64) * mode.strike_rad);
    let mut prev = k0;
    // Powers of `step` for the gaps between rows, grown on demand.
    let mut powers = vec![Complex::new(1.0, 0.0), step];
    for &kr in k {
        let gap = kr - prev;
        while powers.len() <= gap {
            let last = powers[powers.len() - 1];
            powers.push(last * step);
        }
        shift *= powers[gap];
        prev = kr;
        let q = Complex::new(mode.s, kr as f64);
        let inv = shift / (q * q + mode.nu * mode.nu);
        out.push([q * inv, inv * mode.nu]);
    }
}

/// Explained chi-square of one mode's free decay (per axis its own real
/// cosine and sine amplitudes) fitted to the whitened residual `res`;
/// `basis` is scratch.
fn ring_gain(
    rows: &RingRows<'_>,
    res: &[Complex<f64>],
    mode: RingMode,
    basis: &mut Vec<[Complex<f64>; 2]>,
) -> f64 {
    const MAX_AXES: usize = RING_SEARCH_MAX_AXES;
    let axes = rows.axes.min(MAX_AXES);
    ring_basis(rows.k, mode, basis);
    let mut g = [[0.0f64; 3]; MAX_AXES];
    let mut c = [[0.0f64; 2]; MAX_AXES];
    for (r, u) in basis.iter().enumerate() {
        for a in 0..axes {
            let sc = rows.s[r * rows.axes + a];
            let (u0, u1) = (u[0] * sc, u[1] * sc);
            let x = res[r * rows.axes + a];
            g[a][0] += u0.norm_sqr();
            g[a][1] += (u0.conj() * u1).re;
            g[a][2] += u1.norm_sqr();
            c[a][0] += (u0.conj() * x).re;
            c[a][1] += (u1.conj() * x).re;
        }
    }
    (0..axes).map(|a| explained_2x2(g[a], c[a])).sum()
}

/// `c^T G^-1 c` for the symmetric 2 x 2 Gram matrix `G = [[g0, g1], [g1,
/// g2]]`: the chi-square two real amplitudes explain; 0 when `G` is
/// singular (an axis the rows never read).
fn explained_2x2([g00, g01, g11]: [f64; 3], [c0, c1]: [f64; 2]) -> f64 {
    let det = g00 * g11 - g01 * g01;
    if det > 0.0 {
        (g11 * c0 * c0 - 2.0 * g01 * c0 * c1 + g00 * c1 * c1) / det
    } else {
        0.0
    }
}

/// Axes the ring search reads (its per-axis sums live on the stack); the
/// joint fit that the search feeds reads every axis.
const RING_SEARCH_MAX_AXES: usize = 8;

/// [`ring_gain`] at the strike angles `first + j step`, `j < n`, for one
/// mode `(nu, s)`: the largest gain and its angle. The Gram matrices do not
/// depend on the strike, and each projection is the real part of a sum of
/// fixed terms times `e^{ik theta}`, carried from angle to angle by one
/// complex product per row (about a quarter of [`ring_gain`]'s work per
/// angle).
fn ring_gain_scan(
    rows: &RingRows<'_>,
    res: &[Complex<f64>],
    (nu, s): (f64, f64),
    (first, step, n): (f64, f64, usize),
    basis: &mut Vec<[Complex<f64>; 2]>,
) -> (f64, f64) {
    const MAX_AXES: usize = RING_SEARCH_MAX_AXES;
    let axes = rows.axes.min(MAX_AXES);
    // The unshifted basis (strike at 0).
    ring_basis(
        rows.k,
        RingMode {
            nu,
            s,
            strike_rad: 0.0,
        },
        basis,
    );
    let mut g = [[0.0f64; 3]; MAX_AXES];
    // Per row and axis, conj(u_j) x for j = 0, 1 (the shift enters as e^{ik theta}).
    let mut w: Vec<[Complex<f64>; 2 * MAX_AXES]> = Vec::with_capacity(basis.len());
    for (r, u) in basis.iter().enumerate() {
        let mut wr = [Complex::default(); 2 * MAX_AXES];
        for a in 0..axes {
            let sc = rows.s[r * rows.axes + a];
            let (u0, u1) = (u[0] * sc, u[1] * sc);
            let x = res[r * rows.axes + a];
            g[a][0] += u0.norm_sqr();
            g[a][1] += (u0.conj() * u1).re;
            g[a][2] += u1.norm_sqr();
            wr[2 * a] = u0.conj() * x;
            wr[2 * a + 1] = u1.conj() * x;
        }
        w.push(wr);
    }
    // Per row, e^{ik first} and e^{ik step}, carried along the rows' orders.
    let mut phasor: Vec<Complex<f64>> = Vec::with_capacity(rows.k.len());
    let mut rot: Vec<Complex<f64>> = Vec::with_capacity(rows.k.len());
    let (e_first, e_step) = (
        Complex::from_polar(1.0, first),
        Complex::from_polar(1.0, step),
    );
    let (mut p, mut q) = (Complex::new(1.0, 0.0), Complex::new(1.0, 0.0));
    let mut prev = 0usize;
    for &k in rows.k {
        for _ in prev..k {
            p *= e_first;
            q *= e_step;
        }
        prev = k;
        phasor.push(p);
        rot.push(q);
    }
    let mut best = (f64::MIN, first);
    for j in 0..n {
        let mut c = [[0.0f64; 2]; MAX_AXES];
        for ((wr, ph), ro) in w.iter().zip(phasor.iter_mut()).zip(&rot) {
            for a in 0..axes {
                c[a][0] += (wr[2 * a] * *ph).re;
                c[a][1] += (wr[2 * a + 1] * *ph).re;
            }
            *ph *= ro;
        }
        let gain: f64 = (0..axes).map(|a| explained_2x2(g[a], c[a])).sum();
        if gain > best.0 {
            best = (gain, first + j as f64 * step);
        }
    }
    best
}

/// Compass search of the ring's gain over `(nu, ln s, strike)` from `mode`
/// with initial steps `steps`, halved when no move improves, until the
/// step in `ln s` is below [`RING_SEARCH_TOLERANCE`]; moves outside
/// [`ring_admissible`] are refused. Written here: a 3-parameter box-bounded
/// search whose every evaluation is one pass over the rows; a general
/// optimiser crate would add a dependency for these twenty lines.
fn compass(
    rows: &RingRows<'_>,
    res: &[Complex<f64>],
    mut mode: RingMode,
    mut steps: [f64; 3],
    (kmin, kmax): (f64, f64),
    basis: &mut Vec<[Complex<f64>; 2]>,
) -> (RingMode, f64) {
    let mut best = ring_gain(rows, res, mode, basis);
    while steps[1] >= RING_SEARCH_TOLERANCE {
        let mut improved = false;
        for dim in (0..3).filter(|&d| steps[d] > 0.0) {
            for sign in [-1.0, 1.0] {
                let mut m = mode;
                match dim {
                    0 => m.nu += sign * steps[0],
                    1 => m.s *= (sign * steps[1]).exp(),
                    _ => m.strike_rad += sign * steps[2],
                }
                if !ring_admissible(m.nu, m.s, kmin, kmax) {
                    continue;
                }
                let g = ring_gain(rows, res, m, basis);
                if g > best {
                    (best, mode) = (g, m);
                    improved = true;
                }
            }
        }
        if !improved {
            steps.iter_mut().for_each(|v| *v *= 0.5);
        }
    }
    (mode, best)
}

/// Smallest step in the log of the decay rate at which [`compass`] stops
/// (dimensionless): 1 % of the decay, well inside its uncertainty at the
/// bench's hundreds of orders read.
const RING_SEARCH_TOLERANCE: f64 = 0.01;

/// Share of the plain fit's residual excess that the coarse ring search
/// must explain for the search to go on (dimensionless): the final fit
/// must explain [`RING_MIN_EXPLAINED_FRACTION`]; on the independent
/// generator's impacts the coarse grid alone explains 70-90 %.
const RING_COARSE_MIN_FRACTION: f64 = 0.5;

/// Damping ratios of the coarse ring search (dimensionless), spanning
/// [`RING_DAMPING_RANGE`] in factors of about 2.5.
const RING_COARSE_DAMPING: [f64; 3] = [0.02, 0.05, 0.12];

/// Per stage, the chi-square of its pulse coefficients given the other
/// stages' and one structural mode's free decay from the strike on, fitted
/// jointly (per axis the mode's own cosine and sine amplitudes; its
/// frequency, damping and strike angle searched on the residual of the
/// stages' part, which the ring dominates, alternating with the joint
/// fit), with the joint explained chi-square and the mode. The strike is
/// searched within `reach_rad` of `theta_rad`. `None` when no admissible
/// mode explains [`RING_MIN_EXPLAINED_FRACTION`] of what the plain fit
/// leaves over the noise.
fn modal_ring_fit(
    rows: &RingRows<'_>,
    a_mat: &DMatrix<f64>,
    b_vec: &DVector<f64>,
    ns: usize,
    theta_rad: f64,
    reach_rad: f64,
    start: RingSearch,
) -> Option<(Vec<f64>, f64, Vec<RingMode>)> {
    let (axes, np) = (rows.axes, rows.np);
    let n_rows = rows.k.len();
    if n_rows == 0 || start == RingSearch::Off {
        return None;
    }
    let bounds = (*rows.k.first()? as f64, *rows.k.last()? as f64);
    let total: f64 = rows.x.iter().map(|v| v.norm_sqr()).sum();
    let live = rows.s.iter().filter(|&&v| v > 0.0).count() as f64;
    let plain_explained = solve_stages(a_mat, b_vec, ns)?.1;
    let excess = total - plain_explained - live;
    if excess <= 0.0 {
        return None;
    }
    let stage_coef: Vec<f64> = a_mat
        .clone()
        .cholesky()?
        .solve(b_vec)
        .iter()
        .copied()
        .collect();
    let mut res = vec![Complex::<f64>::default(); n_rows * axes];
    let mut basis = Vec::with_capacity(n_rows);
    residual_without(rows, &stage_coef, &[], None, &mut res, &mut basis);
    let (first, second) = match start {
        RingSearch::From(mode, second) => (mode, second),
        _ => {
            let (g, mode) = coarse_ring_search(
                rows,
                &res,
                bounds,
                |nu, s, basis| {
                    // Strike angles a quarter of the decay's phase apart
                    // across the band (`0.5 / s` rad).
                    let step = 0.5 / s;
                    let n = (2.0 * reach_rad / step).ceil() as usize + 1;
                    ring_gain_scan(rows, &res, (nu, s), (theta_rad - reach_rad, step, n), basis)
                },
                &mut basis,
            )?;
            if g < RING_COARSE_MIN_FRACTION * excess {
                return None;
            }
            (mode, None)
        }
    };
    let mut modes = vec![first];
    modes.extend(second);
    // Coefficients of the stages and of every mode's amplitudes.
    let mut coef: Vec<f64> = stage_coef.clone();
    coef.resize(np + 2 * axes * modes.len(), 0.0);
    let mut fresh = start == RingSearch::Search;
    loop {
        let mut joint = None;
        for _ in 0..RING_ALTERNATIONS {
            for i in 0..modes.len() {
                // The residual of everything but mode i.
                residual_without(rows, &coef, &modes, Some(i), &mut res, &mut basis);
                let m = modes[i];
                // A first search moves in wide steps; a refinement in fine
                // ones. Every mode is struck at the first's angle.
                let steps = if fresh && i + 1 == modes.len() {
                    [m.s / 4.0, 0.25, 0.25 / m.s]
                } else {
                    [m.s / 16.0, 0.03, 0.03 / m.s]
                };
                let steps = if i == 0 {
                    steps
                } else {
                    [steps[0], steps[1], 0.0]
                };
                modes[i] = compass(rows, &res, m, steps, bounds, &mut basis).0;
                if i == 0 {
                    let strike = modes[0].strike_rad;
                    modes.iter_mut().for_each(|m| m.strike_rad = strike);
                }
            }
            fresh = false;
            if modes.len() > 1 {
                // The modes share the strike, which moves each mode's
                // phases: refined on the joint fit's explained chi-square.
                let explained_at = |strike: f64, basis: &mut Vec<[Complex<f64>; 2]>| {
                    let moved: Vec<RingMode> = modes
                        .iter()
                        .map(|m| RingMode {
                            strike_rad: strike,
                            ..*m
                        })
                        .collect();
                    let (m, b) = ring_joint_normal(rows, a_mat, b_vec, &moved, basis);
                    m.cholesky().map_or(f64::MIN, |c| b.dot(&c.solve(&b)))
                };
                let mut strike = modes[0].strike_rad;
                let mut best = explained_at(strike, &mut basis);
                let mut step = 0.25 / modes.iter().map(|m| m.s).fold(0.0, f64::max);
                while step * modes[0].nu > RING_SEARCH_TOLERANCE {
                    let mut moved = false;
                    for sign in [-1.0, 1.0] {
                        let e = explained_at(strike + sign * step, &mut basis);
                        if e > best {
                            (best, strike, moved) = (e, strike + sign * step, true);
                        }
                    }
                    if !moved {
                        step *= 0.5;
                    }
                }
                modes.iter_mut().for_each(|m| m.strike_rad = strike);
            }
            let (m, b) = ring_joint_normal(rows, a_mat, b_vec, &modes, &mut basis);
            let Some(chol) = m.clone().cholesky() else {
                break;
            };
            coef = chol.solve(&b).iter().copied().collect();
            joint = Some((m, b));
        }
        let (m, b) = joint?;
        let (chi2, joint_explained) = solve_stages(&m, &b, ns)?;
        // The ring is modelled only when its modes' free decays explain
        // what the plain fit leaves over the noise.
        if joint_explained - plain_explained >= RING_MIN_EXPLAINED_FRACTION * excess {
            return Some((chi2, joint_explained, modes));
        }
        if modes.len() >= RING_MAX_MODES {
            return None;
        }
        // Another mode, struck at the same angle, on what is left.
        residual_without(rows, &coef, &modes, None, &mut res, &mut basis);
        let strike_rad = modes[0].strike_rad;
        let (_, mode) = coarse_ring_search(
            rows,
            &res,
            bounds,
            |nu, s, basis| {
                let m = RingMode { nu, s, strike_rad };
                (ring_gain(rows, &res, m, basis), strike_rad)
            },
            &mut basis,
        )?;
        modes.push(mode);
        coef.resize(np + 2 * axes * modes.len(), 0.0);
        fresh = true;
    }
}

/// Most modes a ring is modelled with ([`modal_ring_fit`]): an impact rings
/// every mode of the housing it reaches; two cover the strongest pair, and
/// each costs `2 axes` amplitudes more to the stages' fit.
const RING_MAX_MODES: usize = 2;

/// Coarse search of a mode: from the two highest peaks of the residual's
/// power (smoothed over a few orders), at the damping ratios
/// [`RING_COARSE_DAMPING`], `gain_at(nu, s, basis)` giving the gain and the
/// strike angle there. The best gain and mode; `None` without an admissible
/// start.
fn coarse_ring_search(
    rows: &RingRows<'_>,
    res: &[Complex<f64>],
    bounds: (f64, f64),
    gain_at: impl Fn(f64, f64, &mut Vec<[Complex<f64>; 2]>) -> (f64, f64),
    basis: &mut Vec<[Complex<f64>; 2]>,
) -> Option<(f64, RingMode)> {
    let axes = rows.axes;
    let n_rows = rows.k.len();
    let power: Vec<f64> = (0..n_rows)
        .map(|r| (0..axes).map(|a| res[r * axes + a].norm_sqr()).sum())
        .collect();
    let mut smooth: Vec<(usize, f64)> = Vec::with_capacity(n_rows);
    let (mut lo, mut hi, mut acc) = (0usize, 0usize, 0.0);
    for r in 0..n_rows {
        let k = rows.k[r];
        while hi < n_rows && rows.k[hi] <= k + RING_PEAK_HALF_WIDTH_ORDERS {
            acc += power[hi];
            hi += 1;
        }
        while rows.k[lo] + RING_PEAK_HALF_WIDTH_ORDERS < k {
            acc -= power[lo];
            lo += 1;
        }
        smooth.push((k, acc));
    }
    smooth.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut peaks: Vec<usize> = Vec::new();
    for &(k, _) in &smooth {
        if peaks
            .iter()
            .all(|&q| q.abs_diff(k) > 6 * RING_PEAK_HALF_WIDTH_ORDERS)
        {
            peaks.push(k);
        }
        if peaks.len() == RING_PEAK_STARTS {
            break;
        }
    }
    let mut best: Option<(f64, RingMode)> = None;
    for &k0 in &peaks {
        let nu = k0 as f64;
        for zeta in RING_COARSE_DAMPING {
            let s = zeta * nu;
            if !ring_admissible(nu, s, bounds.0, bounds.1) {
                continue;
            }
            let (g, strike_rad) = gain_at(nu, s, basis);
            if best.is_none_or(|b| g > b.0) {
                best = Some((g, RingMode { nu, s, strike_rad }));
            }
        }
    }
    best
}

/// `res = x - (the stages' pulses and every mode but `keep`)` at the
/// coefficients `coef` (the stages' first, then each mode's `2 axes`).
fn residual_without(
    rows: &RingRows<'_>,
    coef: &[f64],
    modes: &[RingMode],
    keep: Option<usize>,
    res: &mut [Complex<f64>],
    basis: &mut Vec<[Complex<f64>; 2]>,
) {
    let (axes, np) = (rows.axes, rows.np);
    for (r, out) in res.chunks_mut(axes).enumerate() {
        for (a, v) in out.iter_mut().enumerate() {
            let p = &rows.p[(r * axes + a) * np..(r * axes + a + 1) * np];
            let fit: Complex<f64> = p.iter().zip(coef).map(|(p, c)| p * c).sum();
            *v = rows.x[r * axes + a] - fit;
        }
    }
    for (i, &mode) in modes.iter().enumerate() {
        if Some(i) == keep {
            continue;
        }
        ring_basis(rows.k, mode, basis);
        let c = &coef[np + 2 * axes * i..np + 2 * axes * (i + 1)];
        for (r, u) in basis.iter().enumerate() {
            for a in 0..axes {
                let sc = rows.s[r * axes + a];
                res[r * axes + a] -= (u[0] * c[2 * a] + u[1] * c[2 * a + 1]) * sc;
            }
        }
    }
}

/// Half-width, in orders, over which the residual's power is smoothed to
/// find the ring's peak (a ring's band is `2 s`, tens of orders on the
/// bench).
const RING_PEAK_HALF_WIDTH_ORDERS: usize = 5;

/// Peaks of the residual's power the ring search starts from.
const RING_PEAK_STARTS: usize = 3;

/// Damping ratios a housing's ring may have (dimensionless): lightly
/// damped structural modes, 0.5-15 % of critical (bolted steel and cast
/// housings are typically 1-10 %); beyond, a decay within a few cycles is
/// no ring but a pulse, which the stages' patterns or a misfit of them
/// explain (the misfit of the tests' strong synthetic fault, 1 rad of
/// phase and full amplitude modulation, fits best at the bound when it is
/// 0.25).
const RING_DAMPING_RANGE: (f64, f64) = (0.005, 0.15);

/// Whether a mode of order `nu` and decay `s` (per radian of the shaft) is a
/// ring the fit may model: damping in [`RING_DAMPING_RANGE`], its frequency
/// within the orders read, and decayed within one revolution (to 1 % by
/// `2 pi`, `s >= ln(100) / 2 pi`) so that one strike's ring does not reach
/// the next.
fn ring_admissible(nu: f64, s: f64, kmin: f64, kmax: f64) -> bool {
    let zeta = s / (nu * nu + s * s).sqrt();
    (kmin..=kmax).contains(&nu)
        && (RING_DAMPING_RANGE.0..=RING_DAMPING_RANGE.1).contains(&zeta)
        && s * std::f64::consts::TAU >= 100f64.ln()
}

/// Share of the plain fit's residual power over the noise (whitened, so
/// the noise is one per read cell) that one mode's free decay must explain
/// for the ring to be modelled (dimensionless). Measured: 0.993-1.018 on
/// the independent generator's impact recordings (gear 2 at 20 dB, N = 16;
/// the share exceeds 1 by the noise the fit also takes), 0.01-0.92 where
/// the residual is something else: the misfit of a 1 rad phase and full
/// amplitude pulse (the tests' strong synthetic fault), noise. Between
/// them, 0.95 keeps a ring the model describes and leaves the rest to the
/// projection.
const RING_MIN_EXPLAINED_FRACTION: f64 = 0.95;

/// Ring searches alternated with the joint fit in [`modal_ring_fit`].
const RING_ALTERNATIONS: usize = 3;

/// Normal equations of the stages' pulses (`a_mat`, `b_vec`) and each
/// mode's free decay per axis ([`ring_basis`]), each mode's `2 axes`
/// columns after the stages'; `basis` is scratch.
fn ring_joint_normal(
    rows: &RingRows<'_>,
    a_mat: &DMatrix<f64>,
    b_vec: &DVector<f64>,
    modes: &[RingMode],
    basis: &mut Vec<[Complex<f64>; 2]>,
) -> (DMatrix<f64>, DVector<f64>) {
    let (axes, np) = (rows.axes, rows.np);
    let nm = np + 2 * axes * modes.len();
    let mut m = DMatrix::<f64>::zeros(nm, nm);
    let mut b = DVector::<f64>::zeros(nm);
    m.view_mut((0, 0), (np, np)).copy_from(a_mat);
    b.rows_mut(0, np).copy_from(b_vec);
    let bases: Vec<Vec<[Complex<f64>; 2]>> = modes
        .iter()
        .map(|&mode| {
            ring_basis(rows.k, mode, basis);
            basis.clone()
        })
        .collect();
    for r in 0..rows.k.len() {
        for a in 0..axes {
            let sc = rows.s[r * axes + a];
            if sc == 0.0 {
                continue;
            }
            let x = rows.x[r * axes + a];
            let p = &rows.p[(r * axes + a) * np..(r * axes + a + 1) * np];
            for (mi, bi) in bases.iter().enumerate() {
                for (j, &u) in bi[r].iter().enumerate() {
                    let uj = u * sc;
                    let col = np + 2 * axes * mi + 2 * a + j;
                    b[col] += (uj.conj() * x).re;
                    for (i, pi) in p.iter().enumerate() {
                        m[(i, col)] += (pi.conj() * uj).re;
                    }
                    // Against this and later modes' columns of the same axis.
                    for (mk, bk) in bases.iter().enumerate().skip(mi) {
                        for (j2, &u2) in bk[r].iter().enumerate() {
                            let col2 = np + 2 * axes * mk + 2 * a + j2;
                            if col2 >= col {
                                m[(col, col2)] += (uj.conj() * u2 * sc).re;
                            }
                        }
                    }
                }
            }
        }
    }
    for i in 0..nm {
        for j in 0..i {
            m[(i, j)] = m[(j, i)];
        }
        // An axis read nowhere: its amplitudes are zero, not undefined.
        if i >= np && m[(i, i)] == 0.0 {
            m[(i, i)] = 1.0;
        }
    }
    (m, b)
}

/// The normal equations' solution: per stage the chi-square of its two
/// coefficients given the others', and the explained chi-square. Stages
/// with no pattern left (every band masked) drop out (chi-square 0).
fn solve_stages(a_mat: &DMatrix<f64>, b_vec: &DVector<f64>, ns: usize) -> Option<(Vec<f64>, f64)> {
    let live: Vec<usize> = (0..ns)
        .filter(|&s| a_mat[(2 * s, 2 * s)] > 0.0 && a_mat[(2 * s + 1, 2 * s + 1)] > 0.0)
        .collect();
    if live.is_empty() {
        return None;
    }
    // Parameters beyond the stages' (a ring's) are nuisances, always kept.
    let idx: Vec<usize> = live
        .iter()
        .flat_map(|&s| [2 * s, 2 * s + 1])
        .chain(2 * ns..a_mat.nrows())
        .collect();
    let a_live = a_mat.select_rows(&idx).select_columns(&idx);
    let b_live = b_vec.select_rows(&idx);
    let chol = a_live.cholesky()?;
    let coef = chol.solve(&b_live);
    let explained = b_live.dot(&coef);
    // Var(b) = A / 2 (the real part of a circular variable holds half its
    // power), so Cov(coef) = A^-1 / 2 and a stage's chi-square is
    // `c^T (A^-1_ss / 2)^-1 c`.
    let inv = chol.inverse();
    let mut per_stage_chi2 = vec![0.0; ns];
    for (i, &s) in live.iter().enumerate() {
        let cov = inv.view((2 * i, 2 * i), (2, 2)).into_owned() * 0.5;
        let c = coef.rows(2 * i, 2).into_owned();
        if let Some(prec) = cov.try_inverse() {
            per_stage_chi2[s] = (c.transpose() * prec * &c)[(0, 0)];
        }
    }
    Some((per_stage_chi2, explained))
}

/// One mesh harmonic read on a shaft: its carrier order `hZ`, the free
/// orders of its whole-spacing band, and per axis the
/// conjugate carrier (scaled as the band's bins) and the per-bin noise
/// power, or `None` where the carrier is too weak to demodulate.
struct Harmonic {
    carrier_order: usize,
    harmonic: f64,
    wide: Vec<usize>,
    weights: Vec<Option<(Complex<f64>, f64)>>,
}

/// Fourier coefficient at baseband order `d` of a Hann pulse one tooth
/// (`1/Z` revolution) wide, relative to its value at `d = 0`:
/// `sinc(d/Z) / (1 - (d/Z)^2)` with `sinc(x) = sin(pi x) / (pi x)`; it
/// falls to 0.5 at `d = Z` and to zero at `2Z`. For the bench's 25-60
/// teeth the pulse has 90-91 % of its sideband power (orders 3 and beyond)
/// within `|d| < Z`, against 54-57 % within McFadden's `Z/2`.
pub fn one_tooth_pulse_weight(d: f64, z: f64) -> f64 {
    let x = d / z;
    if x == 0.0 {
        return 1.0;
    }
    if (x.abs() - 1.0).abs() < 1e-12 {
        return 0.5;
    }
    let px = std::f64::consts::PI * x;
    px.sin() / px / (1.0 - x * x)
}

/// What the template read: the smallest per-angle p-value (before the
/// Bonferroni correction) and where, the largest statistic, the grid.
struct TemplateReading {
    grid: usize,
    p_min: f64,
    /// 0: amplitude-matched, 1: phase-matched.
    modulation: usize,
    angle_index: usize,
    u_max: f64,
}

/// The one-tooth template's matched combination at every angle of its grid
/// and offset, its pooled null and the smallest p-value (module docs).
fn read_template(
    spec: &OrderSpectra,
    harmonics: &[Harmonic],
    z: usize,
    planner: &mut crate::dsp::plans::ComplexPlans,
) -> TemplateReading {
    let revs = spec.revolutions;
    let n = revs - 1;
    // Angles of the grid: a power of two that holds every baseband order of
    // the whole spacing without aliasing (`2Z + 1` distinct orders, so
    // that `Z` and `-Z` stay apart).
    let g = (2 * z + 1).next_power_of_two();
    let ifft = planner.plan_fft_inverse(g);
    let mut scratch = vec![Complex::default(); ifft.get_inplace_scratch_len()];
    // Per (modulation, offset): the matched combination's coefficient at
    // each baseband order d (index d mod G), summed over axes and
    // harmonics; its inverse transform is the combination at G angles.
    let mut matched = vec![vec![Complex::<f64>::default(); g]; 2 * revs];
    let mut shape = Vec::new();
    for hm in harmonics {
        let c = hm.carrier_order as isize;
        let orders = &hm.wide;
        // The pulse's spectrum at each order's baseband offset (the same
        // on every axis).
        shape.clear();
        shape.extend(
            orders
                .iter()
                .map(|&k| one_tooth_pulse_weight((k as isize - c) as f64, z as f64)),
        );
        for (a, w) in hm.weights.iter().enumerate() {
            let Some((carrier_conj, noise)) = *w else {
                continue;
            };
            for (i, &k) in orders.iter().enumerate() {
                let d = k as isize - c;
                // The per-bin matched weight: the carrier and the pulse's
                // spectrum over the bin's noise.
                let w_am = carrier_conj * (shape[i] / noise);
                let w_pm = w_am * hm.harmonic;
                let idx = d.rem_euclid(g as isize) as usize;
                for j in 0..revs {
                    let x = spec.bin(a, k, j);
                    matched[2 * j][idx] += w_am * x;
                    matched[2 * j + 1][idx] += w_pm * x;
                }
            }
        }
    }
    // The pooled null variance of each combination (its mean over the
    // angles) and its Satterthwaite degrees of freedom, from the surrogate
    // offsets' per-order powers. With the whole-spacing template the
    // orders d and d - Z of neighbouring harmonics share bins, so their
    // coefficients correlate; the Cauchy-Schwarz bound of that covariance
    // (`|cov| <= sqrt(s_d s_{d-Z})`) enters the variance of the estimate,
    // which keeps the degrees of freedom on the conservative side.
    let pooled: [(f64, f64); 2] = std::array::from_fn(|m| {
        let mut per_order = vec![0.0; g];
        for j in 1..revs {
            for (acc, v) in per_order.iter_mut().zip(&matched[2 * j + m]) {
                *acc += v.norm_sqr() / n as f64;
            }
        }
        let total: f64 = per_order.iter().sum();
        let mut squares: f64 = per_order.iter().map(|s| s * s).sum();
        for d in 1..z {
            squares += 2.0 * per_order[d] * per_order[(d + g - z) % g];
        }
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
    let mut reading = TemplateReading {
        grid: g,
        p_min: 1.0,
        modulation: 0,
        angle_index: 0,
        u_max: 0.0,
    };
    let mut local = vec![0.0; g];
    // e^{2 pi i Z t / G} at every angle: where the whole-spacing null
    // variance's cross term turns (below).
    let turns: Vec<Complex<f64>> = (0..g)
        .map(|t| Complex::from_polar(1.0, 2.0 * std::f64::consts::PI * (z * t) as f64 / g as f64))
        .collect();
    for (m, &(pooled_var, dof)) in pooled.iter().enumerate() {
        for (t, l) in local.iter_mut().enumerate() {
            *l = (1..revs)
                .map(|j| matched[2 * j + m][t].norm_sqr())
                .sum::<f64>()
                / n as f64;
        }
        // The null variance at angle t: a bin shared by orders d and d - Z
        // adds a cross term that turns with e^{2 pi i Z t / G}, so the
        // variance is V + 2 Re(B e^{2 pi i Z t / G}); V is the pooled mean
        // and B the locals' Fourier coefficient at Z.
        let cross = local
            .iter()
            .zip(&turns)
            .map(|(l, turn)| l * turn.conj())
            .sum::<Complex<f64>>()
            / g as f64;
        // Largest statistic of this modulation over the angles: its
        // p-value is monotone in u (one F distribution per modulation).
        let mut best: Option<(f64, usize)> = None;
        for ((t, &l), turn) in local.iter().enumerate().zip(&turns) {
            let pooled_t = pooled_var + 2.0 * (cross * turn).re;
            // The larger of the angle's own surrogate power and the pooled
            // one (conservative: module docs).
            let den = l.max(pooled_t);
            if den <= 0.0 {
                continue;
            }
            let v = matched[m][t];
            let part = if m == 0 { v.re } else { v.im };
            let u = 2.0 * part * part / den;
            if best.is_none_or(|(b, _)| u > b) {
                best = Some((u, t));
            }
        }
        let Some((u, t)) = best else {
            continue;
        };
        let Ok(dist) = FisherSnedecor::new(1.0, dof.max(2.0 * n as f64)) else {
            continue;
        };
        let p = dist.sf(u);
        if p < reading.p_min || (p == reading.p_min && u > reading.u_max) {
            reading.p_min = p;
            reading.modulation = m;
            reading.angle_index = t;
        }
        reading.u_max = reading.u_max.max(u);
    }
    reading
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_distr::{Distribution, StandardNormal};

    /// A shaft with two stages (60 and 45 teeth, as the bench's
    /// intermediate shaft): order spectra whose synchronous bins hold a
    /// one-tooth pulse on `pulsed`'s carriers (amplitude or phase) at
    /// `theta_rad`, plus unit complex Gaussian noise at every offset, and
    /// at the same angle an impact ringing a mode at order 400 (damping
    /// 0.05) that the axes see in one direction, `ring` times the first
    /// carrier's magnitude at its peak (0: none).
    fn two_stage_spectra(
        pulsed: usize,
        phase: bool,
        depth: f64,
        theta_rad: f64,
        (axes, decay): (usize, f64),
        seed: u64,
        ring: f64,
    ) -> (OrderSpectra, Vec<StageReading>) {
        let (revs, m) = (10usize, 2048usize);
        let max_order = m / 2 - 1;
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let gauss = |r: &mut rand_chacha::ChaCha8Rng| {
            let re: f64 = StandardNormal.sample(r);
            let im: f64 = StandardNormal.sample(r);
            Complex::new(re, im) * std::f64::consts::FRAC_1_SQRT_2
        };
        let teeth = [60usize, 45];
        let mut free = vec![true; m / 2 + 1];
        let mut stages = Vec::new();
        for &z in &teeth {
            let mut harmonics = Vec::new();
            let mut h = 1;
            while h * z + 2 * z < max_order {
                let c = h * z;
                free[c] = false;
                // Carriers both stages share (orders 180, 360, ...) are not read.
                if c % 180 != 0 {
                    let weights = (0..axes)
                        .map(|_| {
                            let mag = 30.0 * decay.powi(h as i32 - 1) * r.gen_range(0.5..1.5);
                            let carrier =
                                Complex::from_polar(mag, r.gen_range(0.0..std::f64::consts::TAU));
                            Some((carrier.conj(), 1.0))
                        })
                        .collect();
                    harmonics.push(Harmonic {
                        carrier_order: c,
                        harmonic: h as f64,
                        wide: Vec::new(),
                        weights,
                    });
                }
                h += 1;
            }
            stages.push(StageReading {
                teeth: z,
                harmonics,
                peak_angle_rad: theta_rad,
            });
        }
        let mut bins = vec![vec![Complex::default(); revs * m / 2 + 1]; axes];
        for (a, axis) in bins.iter_mut().enumerate() {
            for k in 0..=max_order {
                for j in 0..revs {
                    axis[k * revs + j] = gauss(&mut r);
                }
                // The ring: a mode of order k_r, H(k) = 2 i zeta k_r k /
                // (k_r^2 - k^2 + 2 i zeta k_r k) (1 at its peak; causal:
                // the free decay from the strike on, `s = i k`).
                let (k_r, zeta) = (400.0, 0.05);
                let kf = k as f64;
                let h_mode = Complex::new(0.0, 2.0 * zeta * k_r * kf)
                    / Complex::new(k_r * k_r - kf * kf, 2.0 * zeta * k_r * kf);
                let direction = [0.8, 0.5, 0.33][a % 3];
                axis[k * revs] +=
                    h_mode * Complex::from_polar(ring * 30.0 * direction, -kf * theta_rad);
                let st = &stages[pulsed];
                for hm in &st.harmonics {
                    let d = k as f64 - hm.carrier_order as f64;
                    if d.abs() >= 2.0 * st.teeth as f64 {
                        continue;
                    }
                    let c = hm.weights[a].unwrap().0.conj();
                    let kind = if phase {
                        Complex::new(0.0, hm.harmonic)
                    } else {
                        Complex::new(1.0, 0.0)
                    };
                    let w = one_tooth_pulse_weight(d, st.teeth as f64);
                    axis[k * revs] += c * kind * depth * Complex::from_polar(w, -d * theta_rad);
                }
            }
        }
        let spec = OrderSpectra {
            shaft: "intermediate".into(),
            shaft_freq_hz: 0.25,
            revolutions: revs,
            points_per_revolution: m,
            nyquist_order: m as f64 / 2.0,
            free,
            regular: vec![false; m / 2 + 1],
            bins,
            tsa_coefficients: vec![vec![Complex::default(); m / 2 + 1]; axes],
        };
        (spec, stages)
    }

    /// An impact ringing a mode that three axes see in one direction, at
    /// the pulse's angle and 40 times the AM's sideband amplitude: the
    /// pulsed stage keeps its excess and the other stays at its null (the
    /// ring, with a pulse shorter than any tooth, otherwise reads as
    /// modulation of the stage with more teeth).
    #[test]
    fn joint_fit_discounts_a_ringing_mode_every_axis_sees() {
        for (pulsed, ring) in [0, 1]
            .into_iter()
            .flat_map(|p| [(p, RingSearch::Off), (p, RingSearch::Search)])
        {
            let (spec, stages) = two_stage_spectra(pulsed, false, 0.05, 1.0, (3, 0.8), 21, 2.0);
            let fit = stage_pulse_fit(&spec, &stages, 1.0, spec.max_order() as f64, ring);
            let read = fit.ringing_mode_chi2.clone().expect("the mode stands out");
            let case = format!(
                "pulsed {pulsed} {ring:?}: {:?} -> {read:?}",
                fit.per_stage_chi2
            );
            assert!(read[pulsed] > 100.0, "{case}");
            assert!(read[1 - pulsed] < 13.8, "{case}");
            // Plain, the ring reads as the other stage's modulation.
            assert!(fit.per_stage_chi2[1 - pulsed] > 100.0, "{case}");
            // Searched, the ring is modelled: order 400, damping 0.05.
            if ring == RingSearch::Search {
                let mode = fit.ring_mode.expect("a ring is modelled");
                let zeta = mode.s / mode.nu;
                assert!(
                    (mode.nu - 400.0).abs() < 2.0 && (zeta - 0.05).abs() < 0.005,
                    "{mode:?}"
                );
            }
        }
    }

    /// With the ring modelled as a mode's free decay, the pulsed stage reads
    /// what it reads without any ring (the AM's own chi-square, within its
    /// noise), where projecting the ring's direction out takes part of it
    /// with it; the other stage stays at its null.
    #[test]
    fn modelled_ring_leaves_the_pulse_as_without_a_ring() {
        for pulsed in [0, 1] {
            let run = |ring: f64, search: RingSearch| {
                let (spec, stages) =
                    two_stage_spectra(pulsed, false, 0.05, 1.0, (3, 0.8), 21, ring);
                stage_pulse_fit(&spec, &stages, 1.0, spec.max_order() as f64, search)
            };
            let clean = run(0.0, RingSearch::Off).per_stage_chi2;
            let rung = run(2.0, RingSearch::Search);
            let modelled = rung.ringing_mode_chi2.clone().expect("modelled");
            let projected = run(2.0, RingSearch::Off)
                .ringing_mode_chi2
                .expect("projected");
            let case = format!(
                "pulsed {pulsed}: clean {clean:?}, modelled {modelled:?}, projected {projected:?}"
            );
            assert!(rung.ring_mode.is_some(), "{case}");
            // Measured 0.97 and 0.90 of the clean chi-square (projected:
            // 0.82 and 0.60).
            assert!(modelled[pulsed] > 0.85 * clean[pulsed], "{case}");
            assert!(projected[pulsed] < modelled[pulsed], "{case}");
            assert!(modelled[1 - pulsed] < 13.8, "{case}");
        }
    }

    /// An impact that rings two modes (orders 400 and 650, struck at the
    /// same angle, seen by the axes in different directions): one mode does
    /// not explain the residual, two do, and the pulsed stage keeps its
    /// chi-square while the other stays at its null.
    #[test]
    fn a_ring_of_two_modes_is_modelled_with_two() {
        for pulsed in [0, 1] {
            let (clean_spec, stages) =
                two_stage_spectra(pulsed, false, 0.05, 1.0, (3, 0.8), 21, 0.0);
            let top = clean_spec.max_order() as f64;
            let clean =
                stage_pulse_fit(&clean_spec, &stages, 1.0, top, RingSearch::Off).per_stage_chi2;
            let (mut spec, _) = two_stage_spectra(pulsed, false, 0.05, 1.0, (3, 0.8), 21, 2.0);
            let (k_r, zeta) = (650.0, 0.04);
            let revs = spec.revolutions;
            for (a, axis) in spec.bins.iter_mut().enumerate() {
                let direction = [0.2, 0.9, -0.6][a % 3];
                for k in 1..=spec.points_per_revolution / 2 - 1 {
                    let kf = k as f64;
                    let h_mode = Complex::new(0.0, 2.0 * zeta * k_r * kf)
                        / Complex::new(k_r * k_r - kf * kf, 2.0 * zeta * k_r * kf);
                    axis[k * revs] += h_mode * Complex::from_polar(2.0 * 30.0 * direction, -kf);
                }
            }
            let fit = stage_pulse_fit(&spec, &stages, 1.0, top, RingSearch::Search);
            let read = fit.ringing_mode_chi2.clone().expect("read");
            let case = format!(
                "pulsed {pulsed}: clean {clean:?}, read {read:?}, modes {:?} {:?}",
                fit.ring_mode, fit.ring_second
            );
            let (first, second) = (
                fit.ring_mode.expect("modelled"),
                fit.ring_second.expect("two modes"),
            );
            let mut orders = [first.nu, second.nu];
            orders.sort_by(f64::total_cmp);
            assert!(
                (orders[0] - 400.0).abs() < 2.0 && (orders[1] - 650.0).abs() < 3.0,
                "{case}"
            );
            assert!(read[pulsed] > 0.85 * clean[pulsed], "{case}");
            assert!(read[1 - pulsed] < 13.8, "{case}");
        }
    }

    /// The joint fit gives the pulsed stage's excess and leaves the other
    /// stage at its null (chi-square 2: below 13.8 but for 1 in 1000), on
    /// two axes with gently decaying harmonics (many harmonics share the
    /// pulse) and on one axis with steeply decaying ones, where the first
    /// harmonics dominate and the other stage, fitted alone, reads the
    /// pulsed stage's sidebands in its bands as its own.
    #[test]
    fn joint_fit_credits_the_stage_whose_carriers_carry_the_pulse() {
        for (shape, seed) in [((2, 0.8), 7), ((1, 0.3), 11)] {
            let mut leaked = 0.0f64;
            for (pulsed, phase) in [(0, false), (1, false), (0, true), (1, true)] {
                // Steep decay: few harmonics carry the pulse, so a deeper one.
                let depth = match (shape.0, phase) {
                    (1, _) => 0.2,
                    (_, true) => 0.01,
                    _ => 0.05,
                };
                let (spec, stages) = two_stage_spectra(pulsed, phase, depth, 1.0, shape, seed, 0.0);
                let top = spec.max_order() as f64;
                let fit = stage_pulse_fit(&spec, &stages, 1.0, top, RingSearch::Off);
                let other = 1 - pulsed;
                let case = format!(
                    "{shape:?} pulsed {pulsed}, phase {phase}: {:?}",
                    fit.per_stage_chi2
                );
                assert!(fit.per_stage_chi2[pulsed] > 100.0, "{case}");
                assert!(fit.per_stage_chi2[other] < 13.8, "{case}");
                let alone =
                    stage_pulse_fit(&spec, &stages[other..=other], 1.0, top, RingSearch::Off);
                leaked = leaked.max(alone.per_stage_chi2[0]);
            }
            if shape.0 == 1 {
                assert!(
                    leaked > 50.0,
                    "{shape:?}: the other stage alone reads {leaked}"
                );
            }
        }
    }

    /// The weight against the pulse's Fourier coefficient by quadrature:
    /// `P(d) = int 0.5 (1 + cos 2 pi Z t) cos(2 pi d t) dt` over the tooth
    /// `|t| < 1 / (2Z)`, relative to `P(0) = 1 / (2Z)`.
    #[test]
    fn one_tooth_pulse_weight_is_the_hann_pulse_spectrum() {
        let z = 45.0;
        let steps = 20_000;
        let h = 1.0 / z / steps as f64;
        for d in [
            0.0, 1.0, 3.0, 10.0, 22.0, 44.0, 45.0, 60.0, 89.0, 90.0, 120.0,
        ] {
            // Simpson's rule over [-1/(2Z), 1/(2Z)].
            let f = |i: usize| {
                let t = -0.5 / z + i as f64 * h;
                let tau = std::f64::consts::TAU;
                0.5 * (1.0 + (tau * z * t).cos()) * (tau * d * t).cos()
            };
            let mut sum = f(0) + f(steps);
            for i in 1..steps {
                sum += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i);
            }
            let p = sum * h / 3.0 * 2.0 * z;
            let w = one_tooth_pulse_weight(d, z);
            assert!((w - p).abs() < 1e-9, "d = {d}: {w} vs {p}");
        }
    }
}
