//! The faulty gearbox's steady state built on the healthy one.
//!
//! Between two passes of the broken tooth the faulty model is the healthy
//! model: its equations differ only while the pulse is on. Where the
//! healthy orbit is periodic and attracting, the perturbation a pulse
//! leaves decays (the slowest mode by e^-1 in ~0.01 s on the seed bench)
//! and the faulty trajectory rejoins the healthy orbit long before the next
//! pulse (a turn of the faulty gear, seconds at bench speeds). The faulty
//! steady state is then the healthy one plus one decaying window per pulse,
//! and pulses at the same phase of the healthy orbit leave the same window.
//! So instead of a transient and a whole forcing period (a turn of the
//! faulty gear or several; 4-7 s at 35 r/min) this integrates each distinct
//! window once (~0.2 s), checks that it has returned to the healthy orbit
//! within [`PERIODICITY_TOLERANCE`], and evaluates it at every sample it
//! covers in the record. Where it does not return before the next pulse
//! (a coexisting attractor, a chaotic regime), [`windowed_fault`] says so
//! and the caller falls back to the full steady-state simulation.

use super::regime::{scaled_distance, stepper, PERIODICITY_TOLERANCE};
use crate::model::dynamics::dead_zone;
use crate::model::recording::{pulse_average_correction_n, pulse_on_fraction};
use crate::model::synthesis::ForceIncrement;
use crate::model::{GearModel, ModelError};

/// Consecutive checks, one faulty-stage mesh period apart, at which the
/// faulty state must lie within [`PERIODICITY_TOLERANCE`] of the healthy
/// orbit for the window to end: two, so that a perturbation passing near
/// zero in every component at one instant is not taken for a decayed one.
pub const SETTLE_CHECKS: usize = 2;

/// Pulses whose phases on the healthy orbit agree to this fraction of its
/// period (dimensionless) share one window. Pulse times are whole multiples
/// of the tooth-mesh unit, so equal phases agree to round-off.
const PHASE_MATCH_REL: f64 = 1e-9;

/// The healthy periodic steady state a faulty record is built on.
#[derive(Debug, Clone, Copy)]
pub struct HealthyOrbit<'a> {
    /// The healthy model.
    pub model: &'a GearModel,
    /// Time of the record's first force sample (the end of the healthy
    /// transient), s.
    pub start_s: f64,
    /// State at `start_s` (SI: m, m/s).
    pub start_state: [f64; 4],
    /// Period of the healthy orbit (its forcing period), s.
    pub period_s: f64,
    /// Force sample spacing, s.
    pub step_s: f64,
    /// Healthy mesh forces [F12, F34] at `start_s + i step_s`, N.
    pub stage_forces_n: [&'a [f64]; 2],
}

/// The faulty record as increments over the healthy one.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowedFault {
    /// Faulty minus healthy mesh forces, one stretch per pulse, N (with the
    /// pulse edges averaged over their sample interval).
    pub increments: Vec<ForceIncrement>,
    /// Length of each pulse's window after its start, s.
    pub window_s: f64,
    /// Distinct pulse phases on the healthy orbit (windows integrated).
    pub phase_classes: usize,
    /// Integrator steps spent.
    pub steps: u64,
}

/// Builds the steady state of `faulty` over the record of `healthy` from
/// windows; `Ok(None)` when `faulty` has no fault pulse, or a window does
/// not return to the healthy orbit before the next pulse (then the
/// superposition does not hold and the full simulation is needed).
///
/// `faulty` must be the healthy model with a fault: same parameters and
/// speed (checked through the mesh periods).
///
/// # Errors
/// [`ModelError`] for a failed integration.
pub fn windowed_fault(
    faulty: &GearModel,
    healthy: &HealthyOrbit,
) -> Result<Option<WindowedFault>, ModelError> {
    let (Some(pulse), Some(stage), Some(fault)) =
        (faulty.fault_pulse(), faulty.fault_stage(), faulty.fault())
    else {
        return Ok(None);
    };
    let same_speed = (0..2).all(|s| {
        let (a, b) = (faulty.mesh_period_s(s), healthy.model.mesh_period_s(s));
        (a - b).abs() <= 1e-12 * b
    });
    let n = healthy.stage_forces_n[0].len();
    if !same_speed || n == 0 || healthy.stage_forces_n[1].len() != n {
        return Ok(None);
    }
    let (t0, dt, p_h) = (healthy.start_s, healthy.step_s, healthy.period_s);
    let t_end = t0 + n as f64 * dt;
    let chunk_s = faulty.mesh_period_s(stage);

    // Pulses whose window can reach the record (a window ends before the
    // next pulse), grouped by their phase on the healthy orbit.
    let k_first = ((t0 - 2.0 * pulse.period - pulse.start) / pulse.period).floor() as i64;
    let mut classes: Vec<(f64, Vec<f64>)> = Vec::new();
    for k in k_first.. {
        let t_k = pulse.start + k as f64 * pulse.period;
        if t_k >= t_end {
            break;
        }
        if t_k + pulse.period <= t0 {
            continue;
        }
        let phase = (t_k - t0).rem_euclid(p_h);
        let same = |c: &(f64, Vec<f64>)| {
            let d = (c.0 - phase).abs();
            d.min(p_h - d) <= PHASE_MATCH_REL * p_h
        };
        match classes.iter_mut().find(|c| same(c)) {
            Some(c) => c.1.push(t_k),
            None => classes.push((phase, vec![t_k])),
        }
    }

    let backlash_m = faulty.params().stages[stage].half_backlash_m;
    let drop_n_per_m = fault.degree * faulty.params().stages[stage].mean_stiffness_n_per_m;
    let mut steps = 0;
    let mut window_s: f64 = 0.0;
    let mut increments = Vec::new();
    for (_, times) in &classes {
        // Healthy state at the representative pulse, from the orbit's
        // periodicity: start at the last whole period before it.
        let t_r = times[0];
        let mut m = ((t_r - t0) / p_h).floor();
        if t0 + m * p_h > t_r {
            // Round-off where t_r is a whole number of periods from t0.
            m -= 1.0;
        }
        let mut h = stepper(healthy.model, t0 + m * p_h, healthy.start_state)?;
        h.advance_to(t_r)?;
        let y_r = *h.state();
        // Integrate faulty and healthy side by side until they agree.
        let mut f = stepper(faulty, t_r, y_r)?;
        f.advance_to(t_r + pulse.width)?;
        h.advance_to(t_r + pulse.width)?;
        let deflection_on_m = dead_zone(y_r[2 * stage], backlash_m);
        let deflection_off_m = dead_zone(f.state()[2 * stage], backlash_m);
        let mut below = 0;
        let mut window = None;
        for j in 1.. {
            let t = t_r + pulse.width + j as f64 * chunk_s;
            if t >= t_r + pulse.period {
                break;
            }
            f.advance_to(t)?;
            h.advance_to(t)?;
            if scaled_distance(faulty, f.state(), h.state()) <= PERIODICITY_TOLERANCE {
                below += 1;
                if below >= SETTLE_CHECKS {
                    window = Some(t - t_r);
                    break;
                }
            } else {
                below = 0;
            }
        }
        steps += f.stats().accepted_steps + h.stats().accepted_steps;
        let Some(w) = window else { return Ok(None) };
        window_s = window_s.max(w);

        // One stretch per pulse of the class, from the sample before the
        // pulse (its edge correction) to the end of the window.
        let first_inc = increments.len();
        let mut pulse_of_increment = Vec::new();
        // Mesh deflection at each evaluated sample (the edge averaging uses
        // it at the edge's sample, as the bench recordings do), m.
        let mut deflections: Vec<Vec<f64>> = Vec::new();
        let mut samples: Vec<(f64, usize, usize)> = Vec::new();
        for &t_k in times {
            let a = (((t_k - t0) / dt).ceil() as i64 - 1).max(0);
            let b = (((t_k + w - t0) / dt).ceil() as i64).min(n as i64);
            if b <= a {
                continue;
            }
            let (a, b) = (a as usize, b as usize);
            let inc = increments.len() - first_inc;
            for i in a..b {
                let offset = t0 + i as f64 * dt - t_k;
                if offset >= 0.0 && offset < w {
                    samples.push((offset, inc, i - a));
                }
            }
            pulse_of_increment.push(t_k);
            deflections.push(vec![f64::NAN; b - a]);
            increments.push(ForceIncrement {
                start_sample: a,
                stage_forces_n: vec![vec![0.0; b - a]; 2],
            });
        }
        samples.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut f = stepper(faulty, t_r, y_r)?;
        let mut cursor = 0;
        f.advance_sampled(t_r + w, samples.iter().map(|s| t_r + s.0), |t, y| {
            let (_, inc, j) = samples[cursor];
            cursor += 1;
            let forces = faulty.mesh_forces_n(t, y);
            let increment = &mut increments[first_inc + inc];
            deflections[inc][j] = dead_zone(y[2 * stage], backlash_m);
            let i = increment.start_sample + j;
            for (s, force) in forces.iter().enumerate() {
                increment.stage_forces_n[s][j] = force - healthy.stage_forces_n[s][i];
            }
        })?;
        steps += f.stats().accepted_steps;

        // Band-limit the pulse edges as the bench recordings do: the
        // sample nearest each edge takes the interval average.
        for ((inc, &t_k), defl) in increments[first_inc..]
            .iter_mut()
            .zip(&pulse_of_increment)
            .zip(&deflections)
        {
            for (edge_s, deflection_at_edge_m) in [
                (t_k, deflection_on_m),
                (t_k + pulse.width, deflection_off_m),
            ] {
                let sample = ((edge_s - t0) / dt).round();
                if sample < inc.start_sample as f64 {
                    continue;
                }
                let j = sample as usize - inc.start_sample;
                if j >= inc.stage_forces_n[stage].len() {
                    continue;
                }
                // At the sample, else (the unevaluated sample before the
                // pulse, on the healthy orbit) at the edge.
                let deflection_m = if defl[j].is_nan() {
                    deflection_at_edge_m
                } else {
                    defl[j]
                };
                let t_i = t0 + sample * dt;
                let offset = t_i - t_k;
                // Evaluated (above) at t_r + offset; before the pulse: not at all.
                let counted_on = offset >= 0.0 && pulse.is_on(t_r + offset);
                inc.stage_forces_n[stage][j] += pulse_average_correction_n(
                    drop_n_per_m,
                    deflection_m,
                    counted_on,
                    pulse_on_fraction(&pulse, t_i, dt),
                );
            }
        }
    }
    Ok(Some(WindowedFault {
        increments,
        window_s,
        phase_classes: classes.len(),
        steps,
    }))
}
