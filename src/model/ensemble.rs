//! Lockstep ensembles for bifurcation sweeps: [`LANES`] sweep points
//! integrated at once, in a structure-of-arrays state (`[f64; LANES]` per
//! component) that LLVM vectorises, each lane with its own step size,
//! controller and accept/reject (masked: a rejected lane retries while the
//! others go on), and a lane that finishes its point takes the next one.
//!
//! Per lane this is exactly [`sweep_point`]'s algorithm: the same
//! Dormand-Prince tableau, error norm, PI controller, initial-step
//! heuristic, landing on the fault-pulse edges, dense-output strobes and
//! periodic shortcut, in the same order of operations, with one
//! difference: `sin_cos` of the mesh angles is [`PolyMath`], a
//! polynomial that vectorises, accurate to ~1 ulp but not glibc's bits, so
//! trajectories differ from the scalar path in their last bits and the
//! marginal points of a sweep (at bifurcations, in the weakly
//! quasi-periodic band) can change class as they do under any 1-ulp
//! perturbation (docs/model.md, "Speed"). The same goes for the PI
//! controller's powers (vectorised `ln` / `exp` polynomials, [`poly_ln`],
//! [`poly_exp`]) and the `sin_cos` of the points' 0-1 tests. With
//! [`StdMath`] the ensemble reproduces [`sweep_point`] bit for bit (a unit
//! test checks it).
//!
//! Written here because no crate integrates an ensemble of ODEs with
//! per-lane adaptive steps and this model's discontinuity handling;
//! `ode_solvers` and the crate's own [`super::integrator::Dopri5`] step one
//! system at a time.
//!
//! The pulse state is taken once per step (at its start, right-continuous):
//! a step never crosses a pulse edge (it lands on it), so every stage sees
//! the state the scalar right-hand side computes per stage.

use super::analysis::Trig;
use super::bifurcation::{finish_point, sweep_point, BifurcationOptions, BifurcationPoint};
use super::bifurcation::{ReturnDetector, SHORTCUT_PROBE_TOLERANCE_B1};
use super::dynamics::{dead_zone, LaneCoefficients, PulseTrain};
use super::integrator::dopri5::{
    A21, A31, A32, A41, A42, A43, A51, A52, A53, A54, A61, A62, A63, A64, A65, A71, A73, A74, A75,
    A76, BETA, C2, C3, C4, C5, D1, D3, D4, D5, D6, D7, E1, E3, E4, E5, E6, E7, EXPO1, FACOLD_MIN,
    FAC_MAX, FAC_MIN, ORDER, SAFETY, SNAP_ULPS, STRETCH,
};
use super::integrator::{IntegratorError, StepperOptions, Tolerances};
use super::orbit::{dimensionless_scale, OrbitError};
use super::simulate::DEFAULT_ATOL_B1;
use super::GearModel;
use rayon::prelude::*;
use std::f64::consts::FRAC_2_PI;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Points integrated in lockstep per thread: two AVX2 registers of f64 per
/// state component. Measured (docs/model.md, "Speed", one-core sweep): 4
/// lanes 1.22-1.29 s CPU, 8 lanes 0.86-0.99 s, 16 lanes 0.86-0.92 s with
/// a longer idle tail (98.4 % of lane trials busy against 99.6 %).
pub const LANES: usize = 8;

type V = [f64; LANES];

/// The transcendental functions of the ensemble: `sin_cos` of the mesh
/// angles and the PI controller's powers.
pub(crate) trait LaneMath {
    /// `(sin x, cos x)` per element.
    fn sin_cos<const M: usize>(x: &[f64; M]) -> ([f64; M], [f64; M]);
    /// The controller's remembered error term at a start (`FACOLD_MIN`, in
    /// the form `controller` keeps it).
    fn initial_facold() -> f64;
    /// `(err^EXPO1 / facold^BETA, the next facold)` of an accepted step
    /// (`Dopri5::step`), `facold` in the form this function keeps it.
    fn controller(err: f64, facold: f64) -> (f64, f64);
    /// `err^EXPO1` of a rejected step.
    fn reject_power(err: f64) -> f64;
    /// The `sin_cos` of the points' 0-1 tests.
    const ZERO_ONE_TRIG: Trig;
    /// Whether the trial's stage sums use fused multiply-adds (one
    /// rounding: not `Dopri5`'s bits, so only where those are not needed).
    const FUSED: bool;
    /// [`Self::controller`] and [`Self::reject_power`] of every lane:
    /// `(ratio, next facold, reject power)`, computed in the trial (which
    /// is compiled for AVX2) so an implementation can vectorise them; a
    /// lane's values are used only where its error is finite.
    #[inline(always)]
    fn controller_lanes(err: &V, facold: &V) -> (V, V, V) {
        let mut out = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
        for l in 0..LANES {
            (out.0[l], out.1[l]) = Self::controller(err[l], facold[l]);
            out.2[l] = Self::reject_power(err[l]);
        }
        out
    }
}

/// The standard library's (glibc's) `sin_cos`, element by element, and
/// `powf` in the controller: the scalar path's bits, for tests.
pub(crate) struct StdMath;

impl LaneMath for StdMath {
    const ZERO_ONE_TRIG: Trig = Trig::Std;
    const FUSED: bool = false;

    fn initial_facold() -> f64 {
        FACOLD_MIN
    }

    #[inline]
    fn controller(err: f64, facold: f64) -> (f64, f64) {
        (err.powf(EXPO1) / facold.powf(BETA), err.max(FACOLD_MIN))
    }

    #[inline]
    fn reject_power(err: f64) -> f64 {
        err.powf(EXPO1)
    }

    #[inline(always)]
    fn sin_cos<const M: usize>(x: &[f64; M]) -> ([f64; M], [f64; M]) {
        let mut s = [0.0; M];
        let mut c = [0.0; M];
        for i in 0..M {
            (s[i], c[i]) = x[i].sin_cos();
        }
        (s, c)
    }
}

/// A branch-free `sin_cos` that LLVM vectorises: Cody-Waite reduction by
/// pi/2 with musl's three-part pi/2 (`src/math/__rem_pio2.c`) and musl's
/// minimax kernels on [-pi/4, pi/4] (`src/math/__sin.c`, `__cos.c`, from
/// FreeBSD msun / Sun fdlibm), without their tail term. Error ~1 ulp
/// (unit test: within 2 ulp of 1 of the standard library's). Written here
/// because libm crates are scalar and branchy (Payne-Hanek reduction for
/// huge arguments), so they do not vectorise, and SIMD crates pick their
/// instruction set at compile time (SSE2 in a default build) or need
/// nightly; this one gives the same bits with and without AVX2. Arguments
/// beyond [`POLY_SIN_COS_MAX_ARG`] fall back to the standard library.
pub(crate) struct PolyMath;

/// Largest |x| the reduction is exact for, rad: the first two parts of
/// pi/2 have 33 significant bits, so q * part is exact for |q| < 2^20
/// (musl `__rem_pio2`'s medium-size bound, |x| < 2^20 pi/2).
pub(crate) const POLY_SIN_COS_MAX_ARG: f64 = 1_048_576.0 * std::f64::consts::FRAC_PI_2;
/// 1.5 * 2^52: adding and subtracting it rounds to the nearest integer
/// (|x| < 2^51), and the sum's low mantissa bits are that integer.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;
/// musl's coefficients as its sources print them (21 significant digits,
/// which round to the intended doubles).
#[allow(clippy::excessive_precision)]
mod musl {
    // pi/2 in three parts (musl __rem_pio2.c pio2_1, pio2_2, pio2_2t).
    pub const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
    pub const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
    pub const PIO2_2T: f64 = 2.022_266_248_795_950_631_54e-21;
    // musl __sin.c.
    pub const S1: f64 = -1.666_666_666_666_663_243_48e-01;
    pub const S2: f64 = 8.333_333_333_322_489_461_24e-03;
    pub const S3: f64 = -1.984_126_982_985_794_931_34e-04;
    pub const S4: f64 = 2.755_731_370_707_006_767_89e-06;
    pub const S5: f64 = -2.505_076_025_340_686_341_95e-08;
    pub const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    // musl __cos.c.
    pub const COS1: f64 = 4.166_666_666_666_660_190_37e-02;
    pub const COS2: f64 = -1.388_888_888_887_410_957_49e-03;
    pub const COS3: f64 = 2.480_158_728_947_672_941_78e-05;
    pub const COS4: f64 = -2.755_731_435_139_066_330_35e-07;
    pub const COS5: f64 = 2.087_572_321_298_174_827_90e-09;
    pub const COS6: f64 = -1.135_964_755_778_819_482_65e-11;
}
use musl::*;

/// The controller keeps ln(facold): one `ln` and one `exp` per accepted
/// step, err^EXPO1 / facold^BETA = exp(EXPO1 ln err - BETA ln facold),
/// instead of two `powf` (glibc's `pow` was ~8 % of the ensemble's time,
/// docs/model.md "Speed"); the step sizes differ from `powf`'s in the
/// last bits only.
impl LaneMath for PolyMath {
    const ZERO_ONE_TRIG: Trig = Trig::Poly;
    const FUSED: bool = true;

    fn initial_facold() -> f64 {
        FACOLD_MIN.ln()
    }

    #[inline]
    fn controller(err: f64, ln_facold: f64) -> (f64, f64) {
        let ln_err = err.ln();
        (
            (EXPO1 * ln_err - BETA * ln_facold).exp(),
            // ln max(err, FACOLD_MIN), the logarithm of the bound only
            // when it applies.
            if err > FACOLD_MIN {
                ln_err
            } else {
                Self::initial_facold()
            },
        )
    }

    #[inline]
    fn reject_power(err: f64) -> f64 {
        (EXPO1 * err.ln()).exp()
    }

    /// Branch-free `ln` and `exp` polynomials ([`poly_ln`], [`poly_exp`])
    /// that LLVM vectorises, instead of glibc's scalar calls (~10 % of a
    /// one-core sweep's profile). Errors below `CONTROLLER_ERR_MIN` and
    /// above `CONTROLLER_ERR_MAX` are clamped first: the controller's
    /// clamps (`FAC_MIN`, `FAC_MAX`) give the same step factor at either
    /// bound as beyond it.
    #[inline(always)]
    fn controller_lanes(err: &V, ln_facold: &V) -> (V, V, V) {
        let mut ratio = [0.0; LANES];
        let mut next = [0.0; LANES];
        let mut reject = [0.0; LANES];
        let ln_facold_min = FACOLD_MIN.ln();
        for l in 0..LANES {
            let e = err[l].clamp(CONTROLLER_ERR_MIN, CONTROLLER_ERR_MAX);
            let ln_err = poly_ln(e);
            ratio[l] = poly_exp(EXPO1 * ln_err - BETA * ln_facold[l]);
            next[l] = if err[l] > FACOLD_MIN {
                ln_err
            } else {
                ln_facold_min
            };
            reject[l] = poly_exp(EXPO1 * ln_err);
        }
        (ratio, next, reject)
    }

    #[inline(always)]
    fn sin_cos<const M: usize>(x: &[f64; M]) -> ([f64; M], [f64; M]) {
        if !x.iter().all(|v| v.abs() <= POLY_SIN_COS_MAX_ARG) {
            return StdMath::sin_cos(x);
        }
        let mut s = [0.0; M];
        let mut c = [0.0; M];
        for i in 0..M {
            let xi = x[i];
            let shifted = xi * FRAC_2_PI + ROUND_MAGIC;
            let quadrant = shifted.to_bits();
            let q = shifted - ROUND_MAGIC;
            let r = ((xi - q * PIO2_1) - q * PIO2_2) - q * PIO2_2T;
            let z = r * r;
            let w = z * z;
            let rs = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
            let sin_r = r + z * r * (S1 + z * rs);
            let rc = z * (COS1 + z * (COS2 + z * COS3)) + w * w * (COS4 + z * (COS5 + z * COS6));
            let hz = 0.5 * z;
            let one_hz = 1.0 - hz;
            let cos_r = one_hz + (((1.0 - one_hz) - hz) + z * rc);
            // x = q pi/2 + r: odd q swaps sin and cos; q mod 4 in {2, 3}
            // negates the sine, {1, 2} the cosine.
            let (a, b) = if quadrant & 1 == 0 {
                (sin_r, cos_r)
            } else {
                (cos_r, sin_r)
            };
            s[i] = f64::from_bits(a.to_bits() ^ ((quadrant & 2) << 62));
            c[i] = f64::from_bits(b.to_bits() ^ ((quadrant.wrapping_add(1) & 2) << 62));
        }
        (s, c)
    }
}

/// Smallest error the vectorised controller takes: below it the step
/// factor is `FAC_MAX` already (err^EXPO1 / facold^BETA / SAFETY < 1 /
/// FAC_MAX for err < 8e-8 at any facold <= 1).
const CONTROLLER_ERR_MIN: f64 = 1e-30;
/// Largest: above ~7e3 a rejected step's factor is `FAC_MIN` already.
const CONTROLLER_ERR_MAX: f64 = 1e10;
/// ln 2 in two parts (fdlibm `e_log.c` / `e_exp.c` ln2_hi, ln2_lo): the
/// high part has 32 significant bits, so n ln2_hi is exact for |n| < 2^20.
#[allow(clippy::excessive_precision)]
const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-01;
#[allow(clippy::excessive_precision)]
const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;

/// ln x for a positive normal x, branch-free: x = 2^e m with m in
/// [sqrt(1/2), sqrt(2)), ln m = 2 atanh s, s = (m - 1) / (m + 1),
/// |s| <= 0.1716, by its series to s^23 (truncation below 1e-18 relative).
/// Relative error ~1e-16 (unit test against the standard library).
#[inline(always)]
pub(crate) fn poly_ln(x: f64) -> f64 {
    const MANTISSA: u64 = (1 << 52) - 1;
    const ONE: u64 = 0x3ff0_0000_0000_0000;
    // 2^52 as a double: from_bits(TWO52 | n) = 2^52 + n for n < 2^52.
    const TWO52: u64 = 0x4330_0000_0000_0000;
    let bits = x.to_bits();
    let m = f64::from_bits((bits & MANTISSA) | ONE);
    let e = f64::from_bits(TWO52 | (bits >> 52)) - (4_503_599_627_370_496.0 + 1023.0);
    let big = m > std::f64::consts::SQRT_2;
    let m = if big { 0.5 * m } else { m };
    let e = if big { e + 1.0 } else { e };
    let s = (m - 1.0) / (m + 1.0);
    let z = s * s;
    // 1 + z/3 + z^2/5 + ... + z^11/23 by Horner, written out so the
    // lane loop vectorises.
    let p = 1.0 / 21.0 + z * (1.0 / 23.0);
    let p = 1.0 / 19.0 + z * p;
    let p = 1.0 / 17.0 + z * p;
    let p = 1.0 / 15.0 + z * p;
    let p = 1.0 / 13.0 + z * p;
    let p = 1.0 / 11.0 + z * p;
    let p = 1.0 / 9.0 + z * p;
    let p = 1.0 / 7.0 + z * p;
    let p = 1.0 / 5.0 + z * p;
    let p = 1.0 / 3.0 + z * p;
    let p = 1.0 + z * p;
    e * LN2_HI + (2.0 * s * p + e * LN2_LO)
}

/// e^y for |y| < 700, branch-free: y = n ln 2 + r, |r| <= ln2 / 2, e^r by
/// its Taylor series to r^14 (truncation below 1e-18 relative), times 2^n
/// built from the exponent bits. Relative error ~1e-16 (unit test).
#[inline(always)]
pub(crate) fn poly_exp(y: f64) -> f64 {
    let shifted = y * std::f64::consts::LOG2_E + ROUND_MAGIC;
    let n = shifted - ROUND_MAGIC;
    let r = (y - n * LN2_HI) - n * LN2_LO;
    // 1 + r (1 + r/2 (1 + r/3 (... (1 + r/14)))), written out so the
    // lane loop vectorises.
    let p = 1.0 + r * (1.0 / 14.0);
    let p = 1.0 + (p * r) * (1.0 / 13.0);
    let p = 1.0 + (p * r) * (1.0 / 12.0);
    let p = 1.0 + (p * r) * (1.0 / 11.0);
    let p = 1.0 + (p * r) * (1.0 / 10.0);
    let p = 1.0 + (p * r) * (1.0 / 9.0);
    let p = 1.0 + (p * r) * (1.0 / 8.0);
    let p = 1.0 + (p * r) * (1.0 / 7.0);
    let p = 1.0 + (p * r) * (1.0 / 6.0);
    let p = 1.0 + (p * r) * (1.0 / 5.0);
    let p = 1.0 + (p * r) * (1.0 / 4.0);
    let p = 1.0 + (p * r) * (1.0 / 3.0);
    let p = 1.0 + (p * r) * 0.5;
    let p = 1.0 + p * r;
    // The low bits of `shifted` hold n + 2^51; shifting by 52 keeps
    // (n + 1023) mod 2^12, the biased exponent of 2^n.
    let scale = f64::from_bits(shifted.to_bits().wrapping_add(1023) << 52);
    p * scale
}

/// The right-hand side's coefficients, one lane per point
/// ([`LaneCoefficients`] in structure-of-arrays form).
#[derive(Debug, Clone, Copy)]
struct LaneParams {
    wm: [V; 2],
    mean: [V; 2],
    eps: [V; 2],
    /// sin, cos of the stiffness phases.
    ks: [V; 2],
    kc: [V; 2],
    /// sin, cos of the mesh-error phases.
    es: [V; 2],
    ec: [V; 2],
    error_accel: [V; 2],
    backlash: [V; 2],
    damping: [V; 2],
    inv_mass: [V; 3],
    load: [V; 2],
    drop: [V; 2],
}

impl LaneParams {
    fn zero() -> Self {
        let z = [0.0; LANES];
        Self {
            wm: [z; 2],
            mean: [z; 2],
            eps: [z; 2],
            ks: [z; 2],
            kc: [z; 2],
            es: [z; 2],
            ec: [z; 2],
            error_accel: [z; 2],
            backlash: [z; 2],
            damping: [z; 2],
            inv_mass: [z; 3],
            load: [z; 2],
            drop: [z; 2],
        }
    }

    fn set(&mut self, l: usize, c: &LaneCoefficients) {
        for s in 0..2 {
            self.wm[s][l] = c.mesh_rad_per_s[s];
            self.mean[s][l] = c.mean_stiffness[s];
            self.eps[s][l] = c.stiffness_variation[s];
            self.ks[s][l] = c.stiffness_phase_sc[s][0];
            self.kc[s][l] = c.stiffness_phase_sc[s][1];
            self.es[s][l] = c.error_phase_sc[s][0];
            self.ec[s][l] = c.error_phase_sc[s][1];
            self.error_accel[s][l] = c.error_accel[s];
            self.backlash[s][l] = c.half_backlash[s];
            self.damping[s][l] = c.damping[s];
            self.load[s][l] = c.load[s];
            self.drop[s][l] = c.fault_drop[s];
        }
        for m in 0..3 {
            self.inv_mass[m][l] = c.inv_mass[m];
        }
    }
}

/// The model's right-hand side ([`GearModel`]'s `OdeSystem::rhs`, same
/// operations in the same order) for every lane; `on` is 1 where the
/// fault pulse is on, else 0 (`k - drop * 0` is `k` exactly).
#[inline(always)]
fn rhs<S: LaneMath>(p: &LaneParams, t: &V, y: &[V; 4], on: &V) -> [V; 4] {
    rhs_at::<S>(p, &mesh_angles::<S>(p, t), y, on)
}

/// `(sin, cos)` of both stages' mesh angles `wm t` per lane (stage 1 in
/// the first `LANES` entries): the part of [`rhs`] that depends on the
/// time only, so stages at one time share it.
type MeshAngles = ([f64; 2 * LANES], [f64; 2 * LANES]);

/// The mesh angles of every lane at its time `t` (dimensionless).
#[inline(always)]
fn mesh_angles<S: LaneMath>(p: &LaneParams, t: &V) -> MeshAngles {
    let mut arg = [0.0; 2 * LANES];
    for l in 0..LANES {
        arg[l] = p.wm[0][l] * t[l];
        arg[LANES + l] = p.wm[1][l] * t[l];
    }
    S::sin_cos(&arg)
}

/// [`rhs`] with the mesh angles of its time given.
#[inline(always)]
fn rhs_at<S: LaneMath>(p: &LaneParams, angles: &MeshAngles, y: &[V; 4], on: &V) -> [V; 4] {
    let (sn, cs) = angles;
    let mut out = [[0.0; LANES]; 4];
    for l in 0..LANES {
        let mut k = [0.0; 2];
        let mut e = [0.0; 2];
        let mut f = [0.0; 2];
        for s in 0..2 {
            let (a, b) = (sn[s * LANES + l], cs[s * LANES + l]);
            let first = a * p.kc[s][l] + b * p.ks[s][l];
            k[s] = p.mean[s][l] * (1.0 + p.eps[s][l] * first) - p.drop[s][l] * on[l];
            e[s] = -p.error_accel[s][l] * (a * p.ec[s][l] + b * p.es[s][l]);
            f[s] =
                k[s] * dead_zone(y[2 * s][l], p.backlash[s][l]) + p.damping[s][l] * y[2 * s + 1][l];
        }
        let [i1, i2, i3] = [p.inv_mass[0][l], p.inv_mass[1][l], p.inv_mass[2][l]];
        out[0][l] = y[1][l];
        out[1][l] = p.load[0][l] - f[0] * i1 + f[1] * i2 - e[0];
        out[2][l] = y[3][l];
        out[3][l] = p.load[1][l] + f[0] * i2 - f[1] * i3 - e[1];
    }
    out
}

/// Inputs of one lockstep trial step.
#[derive(Debug, Clone, Copy)]
struct TrialIn {
    t: V,
    h: V,
    /// Stage times are capped here (just before a pulse edge the step lands on).
    t_cap: V,
    on: V,
    y: [V; 4],
    k1: [V; 4],
    atol: [V; 4],
    rtol: V,
    /// The controller's remembered error per lane (`Lane::facold`).
    facold: V,
}

/// Results of one lockstep trial step: new state, stages, error norm.
#[derive(Debug, Clone, Copy)]
struct TrialOut {
    y_new: [V; 4],
    k: [[V; 4]; 7],
    err: V,
    /// `LaneMath::controller_lanes` of `err`: accepted-step ratio, next
    /// facold, rejected-step power.
    ratio: V,
    next_facold: V,
    reject_power: V,
}

/// `y + h * sum_j a_j k_j` per component and lane.
#[inline(always)]
fn combine<S: LaneMath, const J: usize>(y: &[V; 4], h: &V, k: &[[V; 4]; 7], a: [f64; J]) -> [V; 4] {
    let mut out = [[0.0; LANES]; 4];
    for i in 0..4 {
        for l in 0..LANES {
            let mut acc = a[0] * k[0][i][l];
            for j in 1..J {
                acc = madd::<S>(a[j], k[j][i][l], acc);
            }
            out[i][l] = madd::<S>(h[l], acc, y[i][l]);
        }
    }
    out
}

/// `a b + c`, fused (one rounding) when `S::FUSED`: the AVX2 build's
/// `vfmadd`, and the correctly rounded `fma` of the C library in the
/// portable build, so both give the same bits.
#[inline(always)]
fn madd<S: LaneMath>(a: f64, b: f64, c: f64) -> f64 {
    if S::FUSED {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// One Dormand-Prince trial for all lanes (`Dopri5::trial`'s arithmetic).
#[inline(always)]
fn trial_impl<S: LaneMath>(p: &LaneParams, inp: &TrialIn, out: &mut TrialOut) {
    let (t, h) = (&inp.t, &inp.h);
    let tc = |c: f64| -> V { std::array::from_fn(|l| (t[l] + c * h[l]).min(inp.t_cap[l])) };
    let k = &mut out.k;
    k[0] = inp.k1;
    let mut ys = [[0.0; LANES]; 4];
    for i in 0..4 {
        for l in 0..LANES {
            ys[i][l] = madd::<S>(h[l] * A21, k[0][i][l], inp.y[i][l]);
        }
    }
    k[1] = rhs::<S>(p, &tc(C2), &ys, &inp.on);
    let ys = combine::<S, 2>(&inp.y, h, k, [A31, A32]);
    k[2] = rhs::<S>(p, &tc(C3), &ys, &inp.on);
    let ys = combine::<S, 3>(&inp.y, h, k, [A41, A42, A43]);
    k[3] = rhs::<S>(p, &tc(C4), &ys, &inp.on);
    let ys = combine::<S, 4>(&inp.y, h, k, [A51, A52, A53, A54]);
    k[4] = rhs::<S>(p, &tc(C5), &ys, &inp.on);
    let ys = combine::<S, 5>(&inp.y, h, k, [A61, A62, A63, A64, A65]);
    // Stages 6 and 7 are both at t + h: one evaluation of the mesh angles
    // (the same arguments, so the same bits as two), a sixth of the
    // trial's `sin_cos` work.
    let end_angles = mesh_angles::<S>(p, &tc(1.0));
    k[5] = rhs_at::<S>(p, &end_angles, &ys, &inp.on);
    // b_2 = 0: the fifth-order weights skip k2 (index 1).
    let mut y_new = [[0.0; LANES]; 4];
    for i in 0..4 {
        for l in 0..LANES {
            let acc = A71 * k[0][i][l];
            let acc = madd::<S>(A73, k[2][i][l], acc);
            let acc = madd::<S>(A74, k[3][i][l], acc);
            let acc = madd::<S>(A75, k[4][i][l], acc);
            let acc = madd::<S>(A76, k[5][i][l], acc);
            y_new[i][l] = madd::<S>(h[l], acc, inp.y[i][l]);
        }
    }
    k[6] = rhs_at::<S>(p, &end_angles, &y_new, &inp.on);
    let mut sum = [0.0; LANES];
    for i in 0..4 {
        for l in 0..LANES {
            let acc = E1 * k[0][i][l];
            let acc = madd::<S>(E3, k[2][i][l], acc);
            let acc = madd::<S>(E4, k[3][i][l], acc);
            let acc = madd::<S>(E5, k[4][i][l], acc);
            let acc = madd::<S>(E6, k[5][i][l], acc);
            let acc = madd::<S>(E7, k[6][i][l], acc);
            let e = h[l] * acc;
            let sk = inp.atol[i][l] + inp.rtol[l] * inp.y[i][l].abs().max(y_new[i][l].abs());
            sum[l] += (e / sk) * (e / sk);
        }
    }
    out.y_new = y_new;
    out.err = std::array::from_fn(|l| (sum[l] / 4.0).sqrt());
    (out.ratio, out.next_facold, out.reject_power) = S::controller_lanes(&out.err, &inp.facold);
}

/// The trial compiled for AVX2 and FMA (same operations: Rust never
/// contracts `a * b + c` itself, and the explicit fused multiply-adds of
/// `S::FUSED` round once in both builds, so the bits equal the portable
/// build's).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn trial_avx2<S: LaneMath>(p: &LaneParams, inp: &TrialIn, out: &mut TrialOut) {
    trial_impl::<S>(p, inp, out)
}

fn trial_portable<S: LaneMath>(p: &LaneParams, inp: &TrialIn, out: &mut TrialOut) {
    trial_impl::<S>(p, inp, out)
}

/// Which build of the trial runs, chosen once per ensemble.
type TrialFn = fn(&LaneParams, &TrialIn, &mut TrialOut);

fn pick_trial<S: LaneMath>() -> TrialFn {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has AVX2 and FMA (checked just above).
            return |p, inp, out| unsafe { trial_avx2::<S>(p, inp, out) };
        }
    }
    trial_portable::<S>
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Transient,
    Record,
}

/// One point's constants and progress in a lane.
struct Lane<'a> {
    index: usize,
    model: &'a GearModel,
    point: BifurcationPoint,
    pulse: Option<PulseTrain>,
    phase: Phase,
    // Integrator (the fields of `Dopri5`).
    t: f64,
    h: f64,
    /// The controller's remembered error, as `LaneMath::controller` keeps it.
    facold: f64,
    reject_last: bool,
    next_disc: Option<f64>,
    t_stop: f64,
    tol: Tolerances<4>,
    t_old: f64,
    h_old: f64,
    attempts: u64,
    /// The derivative at (t, y) must be evaluated (start, pulse edge).
    need_k1: bool,
    /// The initial step must be chosen (start of a phase).
    need_h0: bool,
    // The trial prepared for this round.
    ready: bool,
    lands: bool,
    on_edge: bool,
    target: f64,
    h_try: f64,
    // The point.
    strobe_s: f64,
    k0: f64,
    k0_index: usize,
    strobes: usize,
    t_record: f64,
    t_last: f64,
    scale: [f64; 4],
    record_tol: Tolerances<4>,
    detector: Option<ReturnDetector>,
    det: Option<ReturnDetector>,
    /// The transient's tightening probe (`sweep_point`'s `probe`).
    probe: Option<ReturnDetector>,
    /// The strobe at which the transient tightens (`sweep_point`'s `tighten_at`).
    tighten_at: Option<usize>,
    /// Next transient strobe index and the shortcut's target index.
    k: usize,
    target_k: Option<usize>,
    section: Vec<[f64; 4]>,
    lag: Option<usize>,
    accepted: u64,
    rejected: u64,
    rhs_evaluations: u64,
}

/// Where a lane's point stands after an event.
enum Event {
    Running,
    Done,
}

/// `LANES` points in lockstep.
struct Ensemble<'a> {
    options: &'a BifurcationOptions,
    max_steps: u64,
    params: LaneParams,
    lanes: Vec<Option<Lane<'a>>>,
    y: [V; 4],
    k1: [V; 4],
    y_old: [V; 4],
    on: V,
    out: TrialOut,
    trial: TrialFn,
}

fn lane_of(a: &[V; 4], l: usize) -> [f64; 4] {
    std::array::from_fn(|i| a[i][l])
}

fn set_lane(a: &mut [V; 4], l: usize, v: &[f64; 4]) {
    for i in 0..4 {
        a[i][l] = v[i];
    }
}

fn all_finite(y: &[f64; 4]) -> bool {
    y.iter().all(|v| v.is_finite())
}

impl<'a> Ensemble<'a> {
    fn new<S: LaneMath>(options: &'a BifurcationOptions) -> Self {
        let z = [[0.0; LANES]; 4];
        Self {
            options,
            max_steps: StepperOptions::<4>::new(Tolerances::uniform(1.0, 1.0)).max_steps,
            params: LaneParams::zero(),
            lanes: (0..LANES).map(|_| None).collect(),
            y: z,
            k1: z,
            y_old: z,
            on: [0.0; LANES],
            out: TrialOut {
                y_new: z,
                k: [z; 7],
                err: [0.0; LANES],
                ratio: [0.0; LANES],
                next_facold: [0.0; LANES],
                reject_power: [0.0; LANES],
            },
            trial: pick_trial::<S>(),
        }
    }

    /// Puts point `index` (a model the ensemble can run) into lane `l`.
    fn load<S: LaneMath>(
        &mut self,
        l: usize,
        index: usize,
        model: &'a GearModel,
        c: &LaneCoefficients,
    ) {
        let options = self.options;
        self.params.set(l, c);
        let strobe_s = options.strobe.period_s(model);
        let transient_s = options.transient.seconds(model);
        let strobes = (options.record.seconds(model) / strobe_s).round() as usize;
        let k0 = (transient_s / strobe_s).ceil();
        let transient_rtol = options.transient_rtol.max(options.rtol);
        let detector = options
            .periodic_shortcut
            .then(|| ReturnDetector::new(model, strobe_s, options.max_period))
            .flatten();
        set_lane(&mut self.y, l, &model.static_equilibrium());
        let t_record = k0 * strobe_s;
        self.lanes[l] = Some(Lane {
            index,
            model,
            point: empty_point(model),
            pulse: c.pulse,
            phase: Phase::Transient,
            t: 0.0,
            h: 0.0,
            facold: S::initial_facold(),
            reject_last: false,
            next_disc: None,
            t_stop: t_record,
            tol: model.tolerances(transient_rtol, DEFAULT_ATOL_B1),
            t_old: 0.0,
            h_old: 0.0,
            attempts: 0,
            need_k1: true,
            need_h0: true,
            ready: false,
            lands: false,
            on_edge: false,
            target: 0.0,
            h_try: 0.0,
            strobe_s,
            k0,
            k0_index: k0 as usize,
            strobes,
            t_record,
            t_last: (k0 + (strobes - 1) as f64) * strobe_s,
            scale: dimensionless_scale(model),
            record_tol: model.tolerances(options.rtol, DEFAULT_ATOL_B1),
            probe: (transient_rtol > options.rtol)
                .then(|| {
                    detector
                        .as_ref()
                        .map(|d| d.with_tolerance(SHORTCUT_PROBE_TOLERANCE_B1))
                })
                .flatten(),
            tighten_at: None,
            det: detector.clone(),
            detector,
            k: 1,
            target_k: None,
            section: Vec::with_capacity(strobes),
            lag: None,
            accepted: 0,
            rejected: 0,
            // `Dopri5::new`: the derivative and the initial-step probe.
            rhs_evaluations: 2,
        });
    }

    /// Evaluates the right-hand side of lane `l` alone at (t, y).
    fn rhs_one<S: LaneMath>(&self, l: usize, t: f64, y: &[f64; 4], on: bool) -> [f64; 4] {
        let mut tv = [0.0; LANES];
        let mut yv = self.y;
        let mut onv = self.on;
        tv[l] = t;
        set_lane(&mut yv, l, y);
        onv[l] = f64::from(u8::from(on));
        lane_of(&rhs::<S>(&self.params, &tv, &yv, &onv), l)
    }

    /// The derivative (and, at a phase start, the initial step) of lane
    /// `l`: `Dopri5::reset` / `after_landing`.
    fn refresh<S: LaneMath>(&mut self, l: usize) -> Result<(), IntegratorError> {
        let lane = self.lanes[l].as_ref().expect("active lane");
        let (t, pulse, tol, need_h0) = (lane.t, lane.pulse, lane.tol, lane.need_h0);
        let y = lane_of(&self.y, l);
        let on = pulse.is_some_and(|p| p.is_on(t));
        let k1 = self.rhs_one::<S>(l, t, &y, on);
        if !all_finite(&y) || !all_finite(&k1) {
            return Err(IntegratorError::NonFinite {
                t,
                state: y.to_vec(),
            });
        }
        set_lane(&mut self.k1, l, &k1);
        self.on[l] = f64::from(u8::from(on));
        let h0 = need_h0.then(|| {
            // dopri5.f HINIT, as `Dopri5::initial_step` (max_step unlimited).
            let h_max = f64::INFINITY;
            let (mut dnf, mut dny) = (0.0, 0.0);
            for i in 0..4 {
                let sk = tol.atol[i] + tol.rtol * y[i].abs();
                dnf += (k1[i] / sk).powi(2);
                dny += (y[i] / sk).powi(2);
            }
            let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
                1e-6
            } else {
                (dny / dnf).sqrt() * 0.01
            };
            h = h.min(h_max);
            let y1: [f64; 4] = std::array::from_fn(|i| y[i] + h * k1[i]);
            let on1 = pulse.is_some_and(|p| p.is_on(t + h));
            let f1 = self.rhs_one::<S>(l, t + h, &y1, on1);
            let der2: f64 = (0..4)
                .map(|i| {
                    let sk = tol.atol[i] + tol.rtol * y[i].abs();
                    ((f1[i] - k1[i]) / sk).powi(2)
                })
                .sum();
            let der2 = der2.sqrt() / h;
            let der12 = der2.abs().max(dnf.sqrt());
            let h1 = if der12 <= 1e-15 || !der12.is_finite() {
                (h * 1e-3).max(1e-6)
            } else {
                (0.01 / der12).powf(1.0 / ORDER as f64)
            };
            (100.0 * h).min(h1).min(h_max)
        });
        let lane = self.lanes[l].as_mut().expect("active lane");
        lane.next_disc = pulse.map(|p| p.next_edge(t));
        if let Some(h) = h0 {
            lane.h = h;
        }
        lane.need_k1 = false;
        lane.need_h0 = false;
        lane.ready = false;
        Ok(())
    }

    /// State of lane `l` at strobe time `ts` as `Dopri5::dense_into` gives
    /// it after the last accepted step (the current state when `ts` is now
    /// or the dense output is unavailable, as `sweep_point` falls back).
    fn strobe_state(&self, l: usize, ts: f64) -> [f64; 4] {
        let lane = self.lanes[l].as_ref().expect("active lane");
        let y = lane_of(&self.y, l);
        if ts == lane.t || !(ts >= lane.t_old && ts <= lane.t) || lane.h_old == 0.0 {
            return y;
        }
        let h = lane.h_old;
        let k = &self.out.k;
        let theta = (ts - lane.t_old) / h;
        let theta1 = 1.0 - theta;
        std::array::from_fn(|i| {
            let y_old = self.y_old[i][l];
            let ydiff = y[i] - y_old;
            let bspl = h * k[0][i][l] - ydiff;
            let r3 = ydiff - h * k[6][i][l] - bspl;
            let r4 = h
                * (D1 * k[0][i][l]
                    + D3 * k[2][i][l]
                    + D4 * k[3][i][l]
                    + D5 * k[4][i][l]
                    + D6 * k[5][i][l]
                    + D7 * k[6][i][l]);
            y_old + theta * (ydiff + theta1 * (bspl + theta * (r3 + theta1 * r4)))
        })
    }

    /// After lane `l`'s time moved (or a phase began): strobes, the
    /// shortcut, the end of the transient or of the record.
    fn events<S: LaneMath>(&mut self, l: usize) -> Event {
        loop {
            let lane = self.lanes[l].as_ref().expect("active lane");
            match lane.phase {
                Phase::Transient => {
                    let mut y_record = None;
                    if lane.det.is_some() {
                        let (mut k, mut target_k) = (lane.k, lane.target_k);
                        let (k0_index, strobe_s, t, scale) =
                            (lane.k0_index, lane.strobe_s, lane.t, lane.scale);
                        let mut tighten = None;
                        while k < k0_index && (k as f64) * strobe_s <= t {
                            let ts = k as f64 * strobe_s;
                            let y = self.strobe_state(l, ts);
                            if target_k == Some(k) {
                                y_record = Some(y);
                                break;
                            }
                            if target_k.is_none() {
                                let p = std::array::from_fn(|i| y[i] * scale[i]);
                                let lane = self.lanes[l].as_mut().expect("active lane");
                                let det = lane.det.as_mut().expect("detector");
                                if let Some(q) = det.push(p) {
                                    target_k = Some(k + (k0_index - k) % q);
                                    if target_k == Some(k) {
                                        y_record = Some(y);
                                        break;
                                    }
                                } else if lane.tighten_at == Some(k) {
                                    lane.tighten_at = None;
                                    tighten = Some((ts, y));
                                    k += 1;
                                    break;
                                } else if let Some(q) = lane.probe.as_mut().and_then(|d| d.push(p))
                                {
                                    lane.tighten_at = Some(
                                        k + lane.probe.as_ref().map_or(0, |d| d.run_needed(q)),
                                    );
                                    lane.probe = None;
                                }
                            }
                            k += 1;
                        }
                        let lane = self.lanes[l].as_mut().expect("active lane");
                        lane.k = k;
                        lane.target_k = target_k;
                        if let Some((ts, y)) = tighten {
                            // `sweep_point`: a new `Dopri5` at this strobe
                            // with the record's tolerances.
                            lane.t = ts;
                            lane.t_old = ts;
                            lane.h_old = 0.0;
                            lane.tol = lane.record_tol;
                            lane.facold = S::initial_facold();
                            lane.reject_last = false;
                            lane.attempts = 0;
                            lane.need_k1 = true;
                            lane.need_h0 = true;
                            lane.rhs_evaluations += 2;
                            set_lane(&mut self.y, l, &y);
                            return Event::Running;
                        }
                    }
                    let lane = self.lanes[l].as_ref().expect("active lane");
                    if y_record.is_none() && lane.t >= lane.t_record {
                        y_record = Some(lane_of(&self.y, l));
                    }
                    let Some(y) = y_record else {
                        return Event::Running;
                    };
                    // `Dopri5::new` at the record's start.
                    set_lane(&mut self.y, l, &y);
                    let lane = self.lanes[l].as_mut().expect("active lane");
                    lane.phase = Phase::Record;
                    lane.t = lane.t_record;
                    lane.t_old = lane.t;
                    lane.h_old = 0.0;
                    lane.t_stop = lane.t_last;
                    lane.tol = lane.record_tol;
                    lane.facold = S::initial_facold();
                    lane.reject_last = false;
                    lane.attempts = 0;
                    lane.need_k1 = true;
                    lane.need_h0 = true;
                    lane.rhs_evaluations += 2;
                    lane.det = lane.detector.take();
                }
                Phase::Record => {
                    let (k0, strobe_s, t, scale) = (lane.k0, lane.strobe_s, lane.t, lane.scale);
                    loop {
                        let lane = self.lanes[l].as_ref().expect("active lane");
                        if lane.section.len() >= lane.strobes || lane.lag.is_some() {
                            return Event::Done;
                        }
                        let ts = (k0 + lane.section.len() as f64) * strobe_s;
                        if ts > t {
                            return Event::Running;
                        }
                        let y = self.strobe_state(l, ts);
                        let p: [f64; 4] = std::array::from_fn(|i| y[i] * scale[i]);
                        let lane = self.lanes[l].as_mut().expect("active lane");
                        lane.section.push(p);
                        lane.lag = lane.det.as_mut().and_then(|d| d.push(p));
                    }
                }
            }
        }
    }

    /// Makes lane `l` ready for a trial (`Dopri5::step` up to the trial),
    /// landing without a step when already on the target.
    fn prepare<S: LaneMath>(&mut self, l: usize) -> Result<Event, IntegratorError> {
        let lane = self.lanes[l].as_mut().expect("active lane");
        lane.ready = false;
        if lane.attempts >= self.max_steps {
            return Err(IntegratorError::MaxSteps {
                t: lane.t,
                t_end: lane.t_stop,
                max_steps: self.max_steps,
                state: lane_of(&self.y, l).to_vec(),
            });
        }
        let (target, on_edge) = match lane.next_disc {
            Some(d) if d <= lane.t_stop => (d, true),
            _ => (lane.t_stop, false),
        };
        let remaining = target - lane.t;
        if remaining <= SNAP_ULPS * f64::EPSILON * lane.t.abs().max(1.0) {
            lane.t = target;
            lane.t_old = target;
            lane.h_old = 0.0;
            if on_edge {
                lane.need_k1 = true;
                lane.rhs_evaluations += 1;
            }
            return Ok(self.events::<S>(l));
        }
        // `StepperOptions` defaults: min_step_rel 1e-13, min_step_abs
        // 1e-300, max_step unlimited.
        let defaults = StepperOptions::new(lane.tol);
        let min_step = (defaults.min_step_rel * lane.t.abs()).max(defaults.min_step_abs);
        let mut h = lane.h.min(defaults.max_step);
        let lands = h * (1.0 + STRETCH) >= remaining;
        if lands {
            h = remaining;
        }
        if h < min_step {
            return Err(IntegratorError::StepTooSmall {
                t: lane.t,
                step: h,
                min_step,
                state: lane_of(&self.y, l).to_vec(),
            });
        }
        lane.ready = true;
        lane.lands = lands;
        lane.on_edge = on_edge;
        lane.target = target;
        lane.h_try = h;
        Ok(Event::Running)
    }

    /// Accepts or rejects lane `l`'s trial (`Dopri5::step` after the trial).
    fn conclude<S: LaneMath>(&mut self, l: usize) -> Result<Event, IntegratorError> {
        let err = self.out.err[l];
        let y_new = lane_of(&self.out.y_new, l);
        let k7 = lane_of(&self.out.k[6], l);
        let lane = self.lanes[l].as_mut().expect("active lane");
        lane.ready = false;
        lane.attempts += 1;
        lane.rhs_evaluations += 6;
        let h = lane.h_try;
        let finite = err.is_finite() && all_finite(&y_new) && all_finite(&k7);
        if finite && err <= 1.0 {
            let (ratio, facold) = (self.out.ratio[l], self.out.next_facold[l]);
            let fac = (ratio / SAFETY).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
            let mut h_new = h / fac;
            lane.facold = facold;
            if lane.reject_last {
                h_new = h_new.min(h);
            }
            lane.reject_last = false;
            lane.accepted += 1;
            lane.t_old = lane.t;
            lane.h_old = h;
            lane.t = if lane.lands { lane.target } else { lane.t + h };
            lane.h = if lane.lands { h_new.max(lane.h) } else { h_new };
            if lane.lands && lane.on_edge {
                lane.need_k1 = true;
                lane.rhs_evaluations += 1;
            }
            for i in 0..4 {
                self.y_old[i][l] = self.y[i][l];
                self.y[i][l] = y_new[i];
                self.k1[i][l] = k7[i];
            }
            return Ok(self.events::<S>(l));
        }
        lane.rejected += 1;
        lane.reject_last = true;
        let shrink = if finite {
            (self.out.reject_power[l] / SAFETY).min(1.0 / FAC_MIN)
        } else {
            1.0 / FAC_MIN
        };
        lane.h = h / shrink;
        let defaults = StepperOptions::new(lane.tol);
        let min_step = (defaults.min_step_rel * lane.t.abs()).max(defaults.min_step_abs);
        if !finite && lane.h < min_step {
            return Err(IntegratorError::NonFinite {
                t: lane.t,
                state: lane_of(&self.y, l).to_vec(),
            });
        }
        Ok(Event::Running)
    }

    /// Ends lane `l`'s point: the finished point, or the failed one.
    fn finish<S: LaneMath>(
        &mut self,
        l: usize,
        failure: Option<IntegratorError>,
    ) -> (usize, BifurcationPoint) {
        let mut lane = self.lanes[l].take().expect("active lane");
        match failure {
            Some(e) => {
                // As `sweep_point`: the error, no strobes, no counts.
                lane.point.error = Some(OrbitError::from(e).to_string());
            }
            None => {
                if let Some(q) = lane.lag {
                    while lane.section.len() < lane.strobes {
                        lane.section.push(lane.section[lane.section.len() - q]);
                    }
                }
                lane.point.steps = lane.accepted;
                lane.point.rejected_steps = lane.rejected;
                lane.point.rhs_evaluations = lane.rhs_evaluations;
                finish_point(
                    lane.model,
                    self.options,
                    &lane.section,
                    &mut lane.point,
                    S::ZERO_ONE_TRIG,
                );
            }
        }
        (lane.index, lane.point)
    }

    /// Runs jobs taken from `next` until none is left, pushing each
    /// finished point with its index.
    fn run<S: LaneMath>(
        &mut self,
        jobs: &'a [(GearModel, Option<LaneCoefficients>)],
        next: &AtomicUsize,
        progress: &(dyn Fn() + Sync),
        results: &mut Vec<(usize, BifurcationPoint)>,
    ) {
        let mut exhausted = false;
        loop {
            let mut active = 0;
            for l in 0..LANES {
                // Fill the lane, settle its pending evaluations and events,
                // prepare its trial; finished points leave the lane.
                loop {
                    if self.lanes[l].is_none() {
                        if exhausted {
                            break;
                        }
                        let index = next.fetch_add(1, Ordering::Relaxed);
                        let Some((model, coefficients)) = jobs.get(index) else {
                            exhausted = true;
                            break;
                        };
                        match coefficients {
                            Some(c) => self.load::<S>(l, index, model, c),
                            None => {
                                results.push((index, sweep_point(model, self.options)));
                                progress();
                                continue;
                            }
                        }
                    }
                    let lane = self.lanes[l].as_ref().expect("active lane");
                    let step = if lane.need_k1 {
                        self.refresh::<S>(l).map(|()| Event::Running)
                    } else {
                        self.prepare::<S>(l)
                    };
                    match step {
                        Ok(Event::Running) => {
                            if self.lanes[l].as_ref().is_some_and(|x| x.ready) {
                                active += 1;
                                break;
                            }
                        }
                        Ok(Event::Done) => {
                            results.push(self.finish::<S>(l, None));
                            progress();
                        }
                        Err(e) => {
                            results.push(self.finish::<S>(l, Some(e)));
                            progress();
                        }
                    }
                }
            }
            if active == 0 {
                return;
            }
            let mut inp = TrialIn {
                t: [0.0; LANES],
                h: [0.0; LANES],
                t_cap: [f64::INFINITY; LANES],
                on: self.on,
                y: self.y,
                k1: self.k1,
                atol: [[1.0; LANES]; 4],
                rtol: [0.0; LANES],
                facold: [1.0; LANES],
            };
            for (l, lane) in self.lanes.iter().enumerate() {
                let Some(lane) = lane.as_ref().filter(|x| x.ready) else {
                    continue;
                };
                inp.t[l] = lane.t;
                inp.h[l] = lane.h_try;
                if lane.lands && lane.on_edge {
                    inp.t_cap[l] = lane.target.next_down();
                }
                for i in 0..4 {
                    inp.atol[i][l] = lane.tol.atol[i];
                }
                inp.rtol[l] = lane.tol.rtol;
                inp.facold[l] = lane.facold;
            }
            (self.trial)(&self.params, &inp, &mut self.out);
            for l in 0..LANES {
                if !self.lanes[l].as_ref().is_some_and(|x| x.ready) {
                    continue;
                }
                match self.conclude::<S>(l) {
                    Ok(Event::Running) => {}
                    Ok(Event::Done) => {
                        results.push(self.finish::<S>(l, None));
                        progress();
                    }
                    Err(e) => {
                        results.push(self.finish::<S>(l, Some(e)));
                        progress();
                    }
                }
            }
        }
    }
}

fn empty_point(model: &GearModel) -> BifurcationPoint {
    BifurcationPoint {
        omega1: model.omega1(),
        input_speed_rpm: model.input_speed_rpm(),
        faulty: model.fault_pulse().is_some(),
        x1_over_b1: Vec::new(),
        x2_over_b2: Vec::new(),
        class: None,
        distinct_points: 0,
        zero_one_k: None,
        error: None,
        steps: 0,
        rejected_steps: 0,
        rhs_evaluations: 0,
    }
}

/// Whether the ensemble can run this model's point as `sweep_point` would:
/// the first-harmonic stiffness and the lengths `sweep_point` accepts
/// (otherwise `sweep_point` runs it, and reports the error).
fn lane_coefficients(model: &GearModel, options: &BifurcationOptions) -> Option<LaneCoefficients> {
    let strobe_s = options.strobe.period_s(model);
    let transient_s = options.transient.seconds(model);
    let strobes = (options.record.seconds(model) / strobe_s).round() as usize;
    if strobes < 2 || transient_s.is_nan() || transient_s < 0.0 {
        return None;
    }
    model.lane_coefficients()
}

/// The points of `models`, in their order, by lockstep ensembles of
/// [`LANES`] on every thread of rayon's pool; `progress()` after each.
pub(crate) fn sweep_lockstep<S: LaneMath>(
    models: Vec<GearModel>,
    options: &BifurcationOptions,
    progress: &(dyn Fn() + Sync),
) -> Vec<BifurcationPoint> {
    let jobs: Vec<(GearModel, Option<LaneCoefficients>)> = models
        .into_iter()
        .map(|m| {
            let c = lane_coefficients(&m, options);
            (m, c)
        })
        .collect();
    let next = AtomicUsize::new(0);
    let threads = rayon::current_num_threads()
        .min(jobs.len().div_ceil(LANES))
        .max(1);
    let mut results: Vec<(usize, BifurcationPoint)> = (0..threads)
        .into_par_iter()
        .flat_map_iter(|_| {
            let mut out = Vec::new();
            Ensemble::new::<S>(options).run::<S>(&jobs, &next, progress, &mut out);
            out
        })
        .collect();
    results.sort_by_key(|(i, _)| *i);
    results.into_iter().map(|(_, p)| p).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gearbox::Gearbox;
    use crate::model::bifurcation::{bifurcation_sweep, SHORTCUT_RETURN_TOLERANCE_B1};
    use crate::model::orbit::OrbitClass;
    use crate::model::{ModelParams, Span, Speed, ToothFault, DEFAULT_FAULT_DEGREE};

    #[test]
    fn poly_ln_and_exp_match_std() {
        let mut worst = (0.0f64, 0.0f64);
        let mut x = CONTROLLER_ERR_MIN;
        while x <= CONTROLLER_ERR_MAX {
            for v in [x, x * std::f64::consts::SQRT_2, x.next_up(), x.next_down()] {
                let l = poly_ln(v);
                worst.0 = worst.0.max((l - v.ln()).abs() / v.ln().abs().max(1.0));
            }
            x *= 1.013;
        }
        let mut y = -60.0;
        while y <= 60.0 {
            let e = poly_exp(y);
            worst.1 = worst.1.max((e - y.exp()).abs() / y.exp());
            y += 0.000_37;
        }
        assert!(worst.0 < 1e-15 && worst.1 < 1e-15, "{worst:?}");
    }

    #[test]
    fn poly_sin_cos_is_within_two_ulp_of_std() {
        // Up to 2e4 rad (1600 T1 is 1e4 rad of stage-1 mesh angle), and
        // near multiples of pi/2 where the reduction cancels.
        let mut worst: f64 = 0.0;
        let mut x = [0.0; 8];
        for n in 0..200_000u32 {
            for (j, v) in x.iter_mut().enumerate() {
                let i = f64::from(n * 8 + j as u32);
                *v = if j % 2 == 0 {
                    i * 0.0125 + 1e-3 * (i * 0.7).sin()
                } else {
                    (i * 0.5).round() * std::f64::consts::FRAC_PI_2 + 1e-9 * (i % 7.0 - 3.0)
                };
            }
            let (s, c) = PolyMath::sin_cos(&x);
            let (s0, c0) = StdMath::sin_cos(&x);
            for j in 0..8 {
                worst = worst.max((s[j] - s0[j]).abs()).max((c[j] - c0[j]).abs());
            }
        }
        assert!(worst <= 2.0 * f64::EPSILON, "max |error| {worst:e}");
        // Beyond the exact reduction: the standard library.
        let big = [POLY_SIN_COS_MAX_ARG * 3.0; 2];
        assert_eq!(PolyMath::sin_cos(&big), StdMath::sin_cos(&big));
    }

    fn options(
        omega1: &[f64],
        shortcut: bool,
    ) -> (ModelParams, BifurcationOptions, Vec<GearModel>) {
        let params = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
        let options = BifurcationOptions {
            transient: Span::MeshPeriods(300.0),
            record: Span::MeshPeriods(200.0),
            fault: Some(ToothFault::new(3, DEFAULT_FAULT_DEGREE)),
            periodic_shortcut: shortcut,
            ..BifurcationOptions::default()
        };
        let mut models = Vec::new();
        for &w in omega1 {
            for f in [None, options.fault] {
                models.push(GearModel::new(params.clone(), Speed::Omega1(w), f).unwrap());
            }
        }
        (params, options, models)
    }

    /// With the standard library's sin_cos the ensemble is the scalar
    /// path bit for bit: strobes, classes and work counters, with and
    /// without the shortcut, more points than lanes (lanes are refilled).
    #[test]
    fn ensemble_with_std_sin_cos_is_sweep_point_bit_for_bit() {
        let omega1 = [0.1, 0.31, 0.45, 0.64, 1.0, 1.4];
        for shortcut in [true, false] {
            let (_, options, models) = options(&omega1, shortcut);
            let scalar: Vec<_> = models.iter().map(|m| sweep_point(m, &options)).collect();
            let lanes = sweep_lockstep::<StdMath>(models, &options, &|| {});
            assert_eq!(lanes.len(), scalar.len());
            for (a, b) in lanes.iter().zip(&scalar) {
                assert_eq!(a, b, "Omega1 {} faulty {}", b.omega1, b.faulty);
            }
        }
    }

    /// With the polynomial sin_cos (the sweep's default) the classes of
    /// points away from bifurcations (periodic at 0.1, 0.31, 1.4, chaotic
    /// at 0.64) are the scalar path's, and the strobes and periods of the
    /// periodic ones agree, strobes within the shortcut's return tolerance
    /// (`SHORTCUT_RETURN_TOLERANCE_B1`, 1e-4 b1).
    #[test]
    fn ensemble_classifies_as_the_scalar_path() {
        let omega1 = [0.1, 0.31, 0.64, 1.4];
        let (params, mut options, _) = options(&omega1, true);
        let mut worst: f64 = 0.0;
        for &w in &omega1 {
            options.from = w;
            options.points = 1;
            options.lockstep = true;
            let lanes = bifurcation_sweep(&params, &options, || {}).unwrap();
            options.lockstep = false;
            let scalar = bifurcation_sweep(&params, &options, || {}).unwrap();
            for (a, b) in lanes.iter().zip(&scalar) {
                let label = format!("Omega1 {w} faulty {}", a.faulty);
                assert!(a.error.is_none() && b.error.is_none(), "{label}");
                assert_eq!(a.class, b.class, "{label}");
                // A chaotic orbit's strobes (and their distinct count)
                // diverge from any last-bit change; its class does not.
                if let Some(OrbitClass::Periodic { .. }) = a.class {
                    assert_eq!(a.distinct_points, b.distinct_points, "{label}");
                    for (p, q) in a.x1_over_b1.iter().zip(&b.x1_over_b1) {
                        worst = worst.max((p - q).abs());
                    }
                }
            }
        }
        assert!(
            worst <= SHORTCUT_RETURN_TOLERANCE_B1,
            "strobes moved {worst:e} b1"
        );
    }

    /// The AVX2 build of the trial and the portable one give the same
    /// bits (no FMA contraction, no reassociation), so a sweep does not
    /// depend on the CPU it runs on.
    #[test]
    fn avx2_and_portable_trials_agree_bit_for_bit() {
        let (_, _, models) = options(&[0.31, 0.64, 1.0, 1.4], true);
        assert_eq!(models.len(), LANES);
        let z = [[0.0; LANES]; 4];
        let mut params = LaneParams::zero();
        let mut inp = TrialIn {
            t: [0.0; LANES],
            h: [0.0; LANES],
            t_cap: [f64::INFINITY; LANES],
            on: [0.0; LANES],
            y: z,
            k1: z,
            atol: z,
            rtol: [0.0; LANES],
            facold: [0.0; LANES],
        };
        for (l, m) in models.iter().enumerate() {
            params.set(l, &m.lane_coefficients().unwrap());
            let t1 = m.mesh_period_s(0);
            let mut y = m.static_equilibrium();
            y[1] = 1e-3 * (l as f64 - 3.5);
            y[3] = -2e-3 * (l as f64 - 3.5);
            inp.t[l] = 123.37 * (l + 1) as f64 * t1;
            inp.h[l] = 0.05 * t1;
            inp.on[l] = (l % 2) as f64;
            let tol = m.tolerances(1e-4, DEFAULT_ATOL_B1);
            set_lane(&mut inp.y, l, &y);
            set_lane(&mut inp.atol, l, &tol.atol);
            inp.rtol[l] = tol.rtol;
            inp.facold[l] = (l as f64 - 9.0) * 0.7;
        }
        inp.k1 = rhs::<PolyMath>(&params, &inp.t, &inp.y, &inp.on);
        let zero = || TrialOut {
            y_new: z,
            k: [z; 7],
            err: [0.0; LANES],
            ratio: [0.0; LANES],
            next_facold: [0.0; LANES],
            reject_power: [0.0; LANES],
        };
        let (mut a, mut b) = (zero(), zero());
        trial_portable::<PolyMath>(&params, &inp, &mut a);
        (pick_trial::<PolyMath>())(&params, &inp, &mut b);
        let bits = |o: &TrialOut| {
            let mut v: Vec<u64> = [o.err, o.ratio, o.next_facold, o.reject_power]
                .iter()
                .flatten()
                .map(|x| x.to_bits())
                .collect();
            for c in o.k.iter().chain(std::iter::once(&o.y_new)) {
                v.extend(c.iter().flatten().map(|x| x.to_bits()));
            }
            v
        };
        assert!(
            a.err.iter().all(|e| e.is_finite() && *e > 0.0),
            "{:?}",
            a.err
        );
        assert_eq!(bits(&a), bits(&b));
    }
}
