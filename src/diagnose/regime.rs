//! Steady-state simulation of the gear model for validation: the periodic
//! shortcut (simulate one forcing period, verify it repeats, evaluate the
//! orbit at every sample's phase), the full-simulation fallback, and a
//! short orbit check ([`crate::model::orbit::analyse_orbit`] at T2 strobes:
//! period, 0-1 test, Lyapunov exponent) for the regime and the speed scan.

use crate::model::dynamics::dead_zone;
use crate::model::integrator::{Dopri5, StepperOptions};
use crate::model::orbit::{analyse_orbit, OrbitClass, OrbitError, OrbitOptions, Strobe};
use crate::model::recording::{pulse_average_correction_n, pulse_on_fraction};
use crate::model::Span;
use crate::model::{GearModel, ModelError, SYNTHESIS_RTOL};
use serde::Serialize;

/// Initial transient before the first periodicity check, in stage-1 mesh
/// periods T1 (dimensionless). The slowest linear mode (0.437 w_h, damping
/// ratio ~0.05 with the defaults) decays by e^-1 in ~0.01 s; 20 T1 is
/// 1.4 s at 35 r/min and 0.04 s at 1179 r/min. Periodicity is verified
/// afterwards, and the transient extended period by period if needed.
pub const INITIAL_TRANSIENT_MESH_PERIODS: f64 = 20.0;

/// Largest distance (scaled state: displacements over b1, velocities over
/// b1 w_h; dimensionless) between the state at `t0` and `t0 + P` for the
/// orbit to count as periodic with the forcing period P. 1e-5 b1 is a
/// mesh-force error of k b1 1e-5 = 7e-4 N on the seed bench, below the
/// integrator's own 2.4e-3 N at [`SYNTHESIS_RTOL`] and far below the bench
/// noise's 0.4 N force equivalent.
pub const PERIODICITY_TOLERANCE: f64 = 1e-5;

/// Absolute tolerance of the validation runs in b1 (dimensionless), with
/// relative tolerance [`SYNTHESIS_RTOL`]: the same as the bench recordings
/// ([`crate::model::recording::BenchRecordingOptions`] uses `rtol` for
/// both), so simulations and recordings carry the same integration error
/// (2.4e-3 N on the mesh forces at the bench point). 1e-8 doubled the steps
/// and bought nothing the sensor noise (0.025 N force-equivalent) shows.
const ATOL_B1: f64 = SYNTHESIS_RTOL;

fn scale(model: &GearModel) -> [f64; 4] {
    let b = model.params().half_backlash_scale_m();
    let v = b * model.time_scale_rad_per_s();
    [1.0 / b, 1.0 / v, 1.0 / b, 1.0 / v]
}

pub(crate) fn scaled_distance(model: &GearModel, a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let s = scale(model);
    (0..4)
        .map(|i| ((a[i] - b[i]) * s[i]).powi(2))
        .sum::<f64>()
        .sqrt()
}

pub(crate) fn stepper(
    model: &GearModel,
    t0: f64,
    y0: [f64; 4],
) -> Result<Dopri5<&GearModel, 4>, ModelError> {
    let mut options = StepperOptions::new(model.tolerances(SYNTHESIS_RTOL, ATOL_B1));
    options.max_steps = u64::MAX;
    Ok(Dopri5::new(model, t0, y0, options)?)
}

/// How a force series was obtained.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SteadyState {
    /// Whether the response repeated with the forcing period and the series
    /// was evaluated from one period (else: a full simulation).
    pub periodic: bool,
    /// Forcing period P, s.
    pub forcing_period_s: f64,
    /// Start of the steady state (end of the transient), s.
    pub transient_s: f64,
    /// Scaled state distance between `t0` and `t0 + P` at the last check
    /// (dimensionless).
    pub return_distance: f64,
    /// Distinct Poincare points per forcing period at a T2 strobe, when periodic.
    pub strobe_points: Option<usize>,
    /// Integrator steps spent.
    pub steps: u64,
    /// State at `transient_s` (SI: m, m/s).
    #[serde(skip)]
    pub start_state: [f64; 4],
    /// Length of the window each fault pulse perturbs, s, when the faulty
    /// steady state was built on the healthy orbit
    /// ([`super::windowed::windowed_fault`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fault_window_s: Option<f64>,
}

/// Mesh forces [F12, F34] (N) at `t0 + i dt` for `i in 0..n`, with `t0`
/// the end of a transient that this function chooses, written to `f12`
/// and `f34`. Returns how they were obtained.
///
/// Periodic shortcut (exact up to integrator error): after the transient,
/// integrate one forcing period P evaluating the dense output at every
/// sample's phase `(i dt) mod P`, visited in increasing phase order (laps
/// of the record sorted by their offset); accept when the state returns
/// within [`PERIODICITY_TOLERANCE`]. Otherwise the transient is extended by
/// P and the pass repeated, while that is cheaper than the full run; then
/// falls back to a full simulation of `n` samples.
///
/// # Errors
/// [`ModelError`] for a failed integration.
pub fn steady_forces(
    model: &GearModel,
    dt: f64,
    n: usize,
    f12: &mut [f64],
    f34: &mut [f64],
    allow_periodic: bool,
) -> Result<SteadyState, ModelError> {
    let p = model.forcing_period_s();
    let t_init = INITIAL_TRANSIENT_MESH_PERIODS * model.mesh_period_s(0);
    let duration = n as f64 * dt;
    let mut st = stepper(model, 0.0, model.static_equilibrium())?;
    st.advance_to(t_init)?;
    let mut t0 = t_init;
    let mut last = f64::INFINITY;
    // Sample one period and verify that it returns; on failure extend the
    // transient by that period and retry, while the simulated time stays
    // below half the full run (then the full run is cheaper).
    let budget = t_init + 0.5 * duration;
    let t2 = model.mesh_period_s(1);
    let strobes = (p / t2).round() as usize;
    // Faulty models take the full run: the periodic pass evaluates each
    // sample at its phase, a time off the sample's own by round-off, which
    // puts a sample that coincides with a pulse edge on either side of it
    // (the fault's steady state is built on the healthy orbit instead,
    // [`super::windowed`]).
    let allow_periodic = allow_periodic && model.fault_pulse().is_none();
    let order = if allow_periodic {
        phase_order(dt, n, p)
    } else {
        Vec::new()
    };
    // Merge strobe times (tag usize::MAX - k) into the sample phases.
    let mut times: Vec<(f64, usize)> = Vec::with_capacity(order.len() + strobes + 1);
    if allow_periodic {
        let mut k = 0;
        for &(ph, i) in &order {
            while k <= strobes && (k as f64 * t2).min(p) <= ph {
                times.push(((k as f64 * t2).min(p), usize::MAX - k));
                k += 1;
            }
            times.push((ph, i));
        }
        while k <= strobes {
            times.push(((k as f64 * t2).min(p), usize::MAX - k));
            k += 1;
        }
    }
    let mut strobe_states = vec![[0.0; 4]; strobes + 1];
    while allow_periodic && t0 + p <= budget.max(t_init + 2.0 * p) {
        let mut cursor = 0;
        let y_start = *st.state();
        st.advance_sampled(t0 + p, times.iter().map(|(ph, _)| t0 + ph), |t, y| {
            let tag = times[cursor].1;
            cursor += 1;
            if tag > usize::MAX - strobes - 1 {
                strobe_states[usize::MAX - tag] = *y;
            } else {
                let [a, b] = model.mesh_forces_n(t, y);
                f12[tag] = a;
                f34[tag] = b;
            }
        })?;
        last = scaled_distance(model, &y_start, st.state());
        if last <= PERIODICITY_TOLERANCE {
            let s = scale(model);
            let pts: Vec<[f64; 4]> = strobe_states
                .iter()
                .map(|y| [y[0] * s[0], y[1] * s[1], y[2] * s[2], y[3] * s[3]])
                .collect();
            let count = (1..=strobes)
                .filter(|&d| strobes.is_multiple_of(d))
                .find(|&d| {
                    (0..=strobes - d).all(|i| {
                        pts[i]
                            .iter()
                            .zip(&pts[i + d])
                            .map(|(a, b)| (a - b).powi(2))
                            .sum::<f64>()
                            .sqrt()
                            <= 10.0 * PERIODICITY_TOLERANCE
                    })
                })
                .unwrap_or(strobes);
            return Ok(SteadyState {
                periodic: true,
                forcing_period_s: p,
                transient_s: t0,
                return_distance: last,
                strobe_points: Some(count),
                steps: st.stats().accepted_steps,
                start_state: y_start,
                fault_window_s: None,
            });
        }
        t0 += p;
    }
    // Full simulation from t0; the sample nearest each pulse edge takes
    // the interval average, as in the bench recordings.
    let start_state = *st.state();
    let pulse = model.fault_pulse();
    let fault_stage = model.fault_stage().unwrap_or(0);
    let stage = &model.params().stages[fault_stage];
    let drop_n_per_m = model.fault().map_or(0.0, |f| f.degree) * stage.mean_stiffness_n_per_m;
    let mut next_edge = pulse.map(|p| p.next_edge(t0 - dt / 2.0));
    let mut i = 0;
    st.advance_sampled(
        t0 + (n.saturating_sub(1)) as f64 * dt,
        (0..n).map(|j| t0 + j as f64 * dt),
        |t, y| {
            let mut forces = model.mesh_forces_n(t, y);
            if let (Some(p), Some(edge)) = (pulse.as_ref(), next_edge) {
                if edge < t + dt / 2.0 {
                    forces[fault_stage] += pulse_average_correction_n(
                        drop_n_per_m,
                        dead_zone(y[2 * fault_stage], stage.half_backlash_m),
                        p.is_on(t),
                        pulse_on_fraction(p, t, dt),
                    );
                    next_edge = Some(p.next_edge(edge));
                }
            }
            f12[i] = forces[0];
            f34[i] = forces[1];
            i += 1;
        },
    )?;
    Ok(SteadyState {
        periodic: false,
        forcing_period_s: p,
        transient_s: t0,
        return_distance: last,
        strobe_points: None,
        steps: st.stats().accepted_steps,
        start_state,
        fault_window_s: None,
    })
}

/// `(phase, index)` of samples `i dt`, `i in 0..n`, in increasing phase
/// `(i dt) mod p`: the record is cut into laps of one period; lap `m`
/// starts at sample `a_m = ceil(m p / dt)` with offset `s_m = a_m dt - m p`
/// in `[0, dt)`, so its phases are `s_m + j dt`. Visiting `j` outer and the
/// laps in increasing `s_m` inner gives increasing phases in O(n) after
/// sorting the laps.
pub fn phase_order(dt: f64, n: usize, p: f64) -> Vec<(f64, usize)> {
    let mut starts: Vec<usize> = Vec::new();
    let mut m = 0usize;
    loop {
        let a = ((m as f64 * p) / dt).ceil() as usize;
        // Guard against round-off: a is the first index with a dt >= m p.
        let a = if a > 0 && (a - 1) as f64 * dt >= m as f64 * p {
            a - 1
        } else {
            a
        };
        if a >= n {
            break;
        }
        starts.push(a);
        m += 1;
    }
    starts.push(n);
    let mut laps: Vec<(f64, usize, usize, usize)> = (0..starts.len() - 1)
        .map(|m| {
            let s = (starts[m] as f64 * dt - m as f64 * p).max(0.0);
            (s, m, starts[m], starts[m + 1])
        })
        .collect();
    laps.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let longest = laps.iter().map(|l| l.3 - l.2).max().unwrap_or(0);
    let mut out = Vec::with_capacity(n);
    for j in 0..longest {
        for &(s, _, a, b) in &laps {
            if a + j < b {
                out.push(((s + j as f64 * dt).min(p), a + j));
            }
        }
    }
    // Round-off can leave neighbours out of order by an ulp: enforce order.
    for k in 1..out.len() {
        if out[k].0 < out[k - 1].0 {
            out[k].0 = out[k - 1].0;
        }
    }
    out
}

/// Regime of the model at one operating point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RegimeKind {
    /// Periodic (repeats after a whole number of strobe periods).
    Periodic,
    /// Not periodic, 0-1 test K below the chaos threshold.
    QuasiPeriodic,
    /// Not periodic, 0-1 test K at or above the chaos threshold.
    Chaotic,
}

/// Result of a short orbit check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OrbitCheck {
    /// Input speed, r/min.
    pub speed_rpm: f64,
    /// Omega1 (dimensionless).
    pub omega1: f64,
    /// Regime.
    pub regime: RegimeKind,
    /// Distinct points at a T2 strobe when periodic.
    pub strobe_points: Option<usize>,
    /// 0-1 test K on the strobed x2 (dimensionless).
    pub zero_one_k: Option<f64>,
    /// Largest Lyapunov exponent, 1/s (Benettin, renormalised every T2).
    pub lyapunov_per_s: Option<f64>,
}

/// Options of [`orbit_check`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitCheckOptions {
    /// Transient, T1 periods (dimensionless).
    pub transient_mesh_periods: f64,
    /// Strobes at T2 recorded.
    pub strobes: usize,
    /// Longest period searched, strobes.
    pub max_period: usize,
    /// Whether to run the twin trajectory for the Lyapunov exponent.
    pub lyapunov: bool,
}

impl Default for OrbitCheckOptions {
    /// 300 T1 transient (at most [`ORBIT_TRANSIENT_CAP_S`]), 120 strobes
    /// (the 0-1 test needs 100), periods up to 60 strobes (the healthy
    /// model is checked; its periods are a few strobes), with the Lyapunov
    /// exponent.
    fn default() -> Self {
        Self {
            transient_mesh_periods: 300.0,
            strobes: 120,
            max_period: 60,
            lyapunov: true,
        }
    }
}

/// Cap on the orbit check's transient, s: the slowest linear mode decays
/// by e^-1 in ~0.01 s (0.437 w_h, damping ratio ~0.05), so 2 s is ~200
/// decay times; at low speed 300 T1 would be tens of seconds.
pub const ORBIT_TRANSIENT_CAP_S: f64 = 2.0;

/// Chaos threshold on the 0-1 test's K (dimensionless), as
/// [`crate::model::analysis::DEFAULT_CHAOS_THRESHOLD_K`].
pub const CHAOS_THRESHOLD_K: f64 = crate::model::analysis::DEFAULT_CHAOS_THRESHOLD_K;

/// Short orbit check of `model` by [`analyse_orbit`]: strobed at T2 after
/// a transient of [`OrbitCheckOptions::transient_mesh_periods`] (at most
/// [`ORBIT_TRANSIENT_CAP_S`]), [`OrbitCheckOptions::strobes`] strobes;
/// periodic when the section repeats, else the 0-1 test decides; the
/// Lyapunov exponent from the variational equations. At the validation
/// tolerances (the synthesis's), which a regime verdict does not need
/// tighter.
///
/// # Errors
/// [`OrbitError`] for a failed integration.
pub fn orbit_check(
    model: &GearModel,
    options: &OrbitCheckOptions,
) -> Result<OrbitCheck, OrbitError> {
    let t2 = model.mesh_period_s(1);
    let transient_s =
        (options.transient_mesh_periods * model.mesh_period_s(0)).min(ORBIT_TRANSIENT_CAP_S);
    let a = analyse_orbit(
        model,
        &OrbitOptions {
            transient: Some(Span::Seconds(transient_s)),
            record: Span::Seconds(options.strobes as f64 * t2),
            strobe: Strobe::T2,
            max_period: options.max_period,
            lyapunov: options.lyapunov,
            rtol: SYNTHESIS_RTOL,
            atol_b1: ATOL_B1,
            ..OrbitOptions::default()
        },
    )?;
    let (regime, strobe_points) = match a.class {
        OrbitClass::Periodic { period } => (RegimeKind::Periodic, Some(period)),
        OrbitClass::QuasiPeriodic => (RegimeKind::QuasiPeriodic, None),
        OrbitClass::Chaotic => (RegimeKind::Chaotic, None),
    };
    Ok(OrbitCheck {
        speed_rpm: model.input_speed_rpm(),
        omega1: model.omega1(),
        regime,
        strobe_points,
        zero_one_k: a.zero_one_k,
        lyapunov_per_s: a.lyapunov_per_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phase_order_is_sorted_and_complete() {
        let (dt, n, p) = (1.0 / 4096.0, 50_000, 0.2743);
        let o = phase_order(dt, n, p);
        assert_eq!(o.len(), n);
        assert!(o.windows(2).all(|w| w[0].0 <= w[1].0));
        let mut seen = vec![false; n];
        for &(ph, i) in &o {
            let naive = (i as f64 * dt) % p;
            // Naive remainder differs by p at exact lap boundaries only.
            let diff = (ph - naive)
                .abs()
                .min((ph - naive - p).abs())
                .min((ph - naive + p).abs());
            assert!(diff < 1e-9, "{i}: {ph} vs {naive}");
            seen[i] = true;
        }
        assert!(seen.iter().all(|&s| s));
    }
}
