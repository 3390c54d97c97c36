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

/// The healthy periodic steady state kept for the faulty runs: its force
/// series and its states on the tooth-mesh grid.
#[derive(Debug, Clone, PartialEq)]
pub struct HealthyBase {
    /// Healthy mesh forces [F12, F34] at the force samples, N.
    pub stage_forces_n: [Vec<f64>; 2],
    /// States (SI) at `start + m grid_step_s`, `m = 0..=L`, over one period.
    pub grid_states: Vec<[f64; 4]>,
    /// Grid step: the tooth-mesh unit `u = T1 / Z3`, s. Every mesh period,
    /// pulse start and the orbit's period are whole multiples of it.
    pub grid_step_s: f64,
}

impl HealthyBase {
    /// Integrates the healthy orbit of `model` from `(start_s, start_state)`
    /// over one `period_s`, keeping the state every `T1 / Z3`.
    ///
    /// # Errors
    /// [`ModelError`] for a failed integration.
    pub fn new(
        model: &GearModel,
        start_s: f64,
        start_state: [f64; 4],
        period_s: f64,
        stage_forces_n: [Vec<f64>; 2],
    ) -> Result<Self, ModelError> {
        let grid_step_s = model.mesh_period_s(0) / f64::from(model.params().teeth[2]);
        let points = (period_s / grid_step_s).round() as usize;
        let mut grid_states = Vec::with_capacity(points + 1);
        let mut st = stepper(model, start_s, start_state)?;
        st.advance_sampled(
            start_s + points as f64 * grid_step_s,
            (0..=points).map(|m| start_s + m as f64 * grid_step_s),
            |_, y| grid_states.push(*y),
        )?;
        Ok(Self {
            stage_forces_n,
            grid_states,
            grid_step_s,
        })
    }
}

/// The healthy periodic steady state a faulty record is built on.
#[derive(Debug, Clone, Copy)]
pub struct HealthyOrbit<'a> {
    /// The healthy model.
    pub model: &'a GearModel,
    /// Time of the record's first force sample (the end of the healthy
    /// transient), s.
    pub start_s: f64,
    /// Period of the healthy orbit (its forcing period), s.
    pub period_s: f64,
    /// Force sample spacing, s.
    pub step_s: f64,
    /// Forces and grid states.
    pub base: &'a HealthyBase,
}

impl HealthyOrbit<'_> {
    /// Healthy state at `t`, which must lie on the grid (a whole number of
    /// grid steps from the start), by the orbit's periodicity.
    fn state_on_grid(&self, t: f64) -> [f64; 4] {
        let points = self.base.grid_states.len().saturating_sub(1).max(1);
        let m = ((t - self.start_s) / self.base.grid_step_s).round() as i64;
        self.base.grid_states[m.rem_euclid(points as i64) as usize]
    }
}

/// The faulty record as increments over the healthy one.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowedFault {
    /// Faulty minus healthy mesh forces, one stretch per pulse, N (with the
    /// pulse edges averaged over their sample interval).
    pub increments: Vec<ForceIncrement>,
    /// Longest window after a pulse's start, s.
    pub window_s: f64,
    /// Distinct pulse phases on the healthy orbit (windows integrated).
    pub phase_classes: usize,
    /// Integrator steps spent.
    pub steps: u64,
}

/// One pulse of a class: its record, time and the stretch of samples it
/// perturbs.
struct PulseStretch {
    /// Index of the record (the faulty model) the pulse belongs to.
    record: usize,
    t_k: f64,
    /// First sample at or after the pulse (0 for a pulse before the record).
    first: usize,
    /// First sample index at or after the pulse counted from the record
    /// start, negative for a pulse before it: offsets `t0 + i dt - t_k` of
    /// the samples from `virtual_first` on start in `[0, dt)`.
    virtual_first: i64,
    /// Start of the stretch (the sample before the pulse, for its edge).
    start: usize,
    values: [Vec<f64>; 2],
    deflections_m: Vec<f64>,
    /// `(sin, cos)` of the mesh angles at the next sample to evaluate,
    /// advanced by rotation (set at the first).
    angles: Option<[(f64, f64); 2]>,
}

/// Builds the steady state of `faulty` over the record of `healthy` from
/// windows; `Ok(None)` when `faulty` has no fault pulse, or a window does
/// not return to the healthy orbit before the next pulse (then the
/// superposition does not hold and the full simulation is needed).
///
/// `faulty` must be the healthy model with a fault: same parameters and
/// speed (checked through the mesh periods). [`windowed_faults`] does
/// several records of one fault at once.
///
/// # Errors
/// [`ModelError`] for a failed integration.
pub fn windowed_fault(
    faulty: &GearModel,
    healthy: &HealthyOrbit,
) -> Result<Option<WindowedFault>, ModelError> {
    Ok(windowed_faults(&[faulty], healthy)?.and_then(|mut v| v.pop()))
}

/// [`windowed_fault`] for several records of one fault that differ only in
/// where the broken tooth meshes (the models' pulse starts): each distinct
/// window is integrated once for all of them, from the healthy state at
/// the pulse, while the dense output is evaluated at every sample it covers
/// in every record (the pulses of a class merged by offset) and compared
/// with the healthy grid state every mesh period. The records' steps are
/// the shared total.
///
/// `Ok(None)` as [`windowed_fault`], also when the models differ in more
/// than the pulse start.
///
/// # Errors
/// [`ModelError`] for a failed integration.
pub fn windowed_faults(
    faulty: &[&GearModel],
    healthy: &HealthyOrbit,
) -> Result<Option<Vec<WindowedFault>>, ModelError> {
    let Some(reference) = faulty.first() else {
        return Ok(Some(Vec::new()));
    };
    let (Some(pulse), Some(stage), Some(fault)) = (
        reference.fault_pulse(),
        reference.fault_stage(),
        reference.fault(),
    ) else {
        return Ok(None);
    };
    let same_fault = faulty.iter().all(|m| {
        m.fault()
            .is_some_and(|f| f.gear == fault.gear && f.degree == fault.degree)
            && m.fault_stage() == Some(stage)
            && m.fault_pulse().is_some_and(|p| {
                (p.period - pulse.period).abs() <= 1e-12 * pulse.period
                    && (p.width - pulse.width).abs() <= 1e-12 * pulse.width
            })
    });
    let same_speed = faulty.iter().all(|m| {
        (0..2).all(|s| {
            let (a, b) = (m.mesh_period_s(s), healthy.model.mesh_period_s(s));
            (a - b).abs() <= 1e-12 * b
        })
    });
    let forces = &healthy.base.stage_forces_n;
    let n = forces[0].len();
    if !same_fault
        || !same_speed
        || n == 0
        || forces[1].len() != n
        || healthy.base.grid_states.len() < 2
    {
        return Ok(None);
    }
    let pulses: Vec<_> = faulty.iter().filter_map(|m| m.fault_pulse()).collect();
    let (t0, dt, p_h) = (healthy.start_s, healthy.step_s, healthy.period_s);
    let t_end = t0 + n as f64 * dt;
    let chunk_s = reference.mesh_period_s(stage);
    let rotation = reference.mesh_angle_sin_cos(dt);

    // Pulses whose window can reach the record (a window ends before the
    // next pulse), grouped by their phase on the healthy orbit.
    let mut classes: Vec<(f64, Vec<(usize, f64)>)> = Vec::new();
    for (record, p) in pulses.iter().enumerate() {
        let k_first = ((t0 - 2.0 * p.period - p.start) / p.period).floor() as i64;
        for k in k_first.. {
            let t_k = p.start + k as f64 * p.period;
            if t_k >= t_end {
                break;
            }
            if t_k + p.period <= t0 {
                continue;
            }
            let phase = (t_k - t0).rem_euclid(p_h);
            let same = |c: &(f64, Vec<(usize, f64)>)| {
                let d = (c.0 - phase).abs();
                d.min(p_h - d) <= PHASE_MATCH_REL * p_h
            };
            match classes.iter_mut().find(|c| same(c)) {
                Some(c) => c.1.push((record, t_k)),
                None => classes.push((phase, vec![(record, t_k)])),
            }
        }
    }

    let backlash_m = reference.params().stages[stage].half_backlash_m;
    let drop_n_per_m = fault.degree * reference.params().stages[stage].mean_stiffness_n_per_m;
    let mut steps = 0;
    let mut window_s: f64 = 0.0;
    let mut increments: Vec<Vec<ForceIncrement>> = vec![Vec::new(); faulty.len()];
    let mut phase_classes = vec![0; faulty.len()];
    let mut y = [0.0; 4];
    for (_, times) in &classes {
        // The class's window is integrated with the model of its first pulse.
        let (r_ref, t_r) = times[0];
        let model = faulty[r_ref];
        let y_r = healthy.state_on_grid(t_r);
        let mut in_class = vec![false; faulty.len()];
        let mut stretches: Vec<PulseStretch> = times
            .iter()
            .map(|&(record, t_k)| {
                in_class[record] = true;
                let mut virtual_first = ((t_k - t0) / dt).ceil() as i64;
                // Round-off: the first sample with t_i >= t_k.
                if t0 + (virtual_first - 1) as f64 * dt >= t_k {
                    virtual_first -= 1;
                }
                let first = virtual_first.max(0) as usize;
                let start = first.saturating_sub(1);
                let lead = first - start;
                PulseStretch {
                    record,
                    t_k,
                    first,
                    virtual_first,
                    start,
                    values: [vec![0.0; lead], vec![0.0; lead]],
                    deflections_m: vec![f64::NAN; lead],
                    angles: None,
                }
            })
            .collect();
        for (count, member) in phase_classes.iter_mut().zip(&in_class) {
            *count += usize::from(*member);
        }
        let mut order: Vec<usize> = (0..stretches.len()).collect();
        order.sort_by(|&a, &b| {
            let off = |p: &PulseStretch| t0 + p.virtual_first as f64 * dt - p.t_k;
            off(&stretches[a]).total_cmp(&off(&stretches[b]))
        });
        let (mut lap, mut cursor) = (0i64, 0usize);
        // Integrate the window, evaluating samples in increasing offset
        // (a merge over the class's pulses) and checking the return to the
        // healthy orbit every mesh period after the pulse.
        let mut f = stepper(model, t_r, y_r)?;
        let limit = t_r + pulse.period;
        let mut check = t_r + pulse.width + chunk_s;
        let mut below = 0;
        let mut window = None;
        let deflection_on_m = dead_zone(y_r[2 * stage], backlash_m);
        let mut deflection_off_m = deflection_on_m;
        let mut off_pending = true;
        while window.is_none() {
            if f.t() >= limit {
                break;
            }
            f.step(limit)?;
            let t_b = f.t();
            if off_pending && t_b >= t_r + pulse.width {
                if f.dense_into(t_r + pulse.width, &mut y) {
                    deflection_off_m = dead_zone(y[2 * stage], backlash_m);
                }
                off_pending = false;
            }
            // Samples up to t_b in increasing offset: sample `virtual_first
            // + lap` of every pulse, pulses in order of their first offset
            // (all in [0, dt)), lap after lap.
            'samples: loop {
                while cursor < order.len() {
                    let p = &mut stretches[order[cursor]];
                    let i = p.virtual_first + lap;
                    let offset = t0 + i as f64 * dt - p.t_k;
                    let t_eval = t_r + offset;
                    if t_eval > t_b {
                        break 'samples;
                    }
                    cursor += 1;
                    if i < 0 || i as usize >= n {
                        continue;
                    }
                    if !f.dense_into(t_eval, &mut y) {
                        // Cannot happen (t_eval lies in the last step); a
                        // missing sample would misalign the stretch.
                        return Ok(None);
                    }
                    let i = i as usize;
                    let angles = *p
                        .angles
                        .get_or_insert_with(|| model.mesh_angle_sin_cos(t_eval));
                    let fm = model.mesh_forces_from_angles_n(t_eval, &angles, &y);
                    p.angles = Some(rotate(&angles, &rotation));
                    p.values[0].push(fm[0] - forces[0][i]);
                    p.values[1].push(fm[1] - forces[1][i]);
                    p.deflections_m.push(dead_zone(y[2 * stage], backlash_m));
                }
                cursor = 0;
                lap += 1;
            }
            while check <= t_b && window.is_none() {
                if f.dense_into(check, &mut y) {
                    if scaled_distance(model, &y, &healthy.state_on_grid(check))
                        <= PERIODICITY_TOLERANCE
                    {
                        below += 1;
                        if below >= SETTLE_CHECKS {
                            window = Some(check - t_r);
                        }
                    } else {
                        below = 0;
                    }
                }
                check += chunk_s;
            }
        }
        steps += f.stats().accepted_steps;
        let Some(w) = window else { return Ok(None) };
        window_s = window_s.max(w);

        for p in stretches {
            // Keep the samples inside the window.
            let keep_to = (((p.t_k + w - t0) / dt).ceil().max(0.0) as usize).min(n);
            let len = keep_to.saturating_sub(p.start).min(p.values[0].len());
            if len == 0 {
                continue;
            }
            let PulseStretch {
                record,
                t_k,
                first,
                start,
                mut values,
                mut deflections_m,
                ..
            } = p;
            values[0].truncate(len);
            values[1].truncate(len);
            deflections_m.truncate(len);
            // Band-limit the pulse edges as the bench recordings do: the
            // sample nearest each edge takes the interval average.
            for (edge_s, deflection_at_edge_m) in [
                (t_k, deflection_on_m),
                (t_k + pulse.width, deflection_off_m),
            ] {
                let sample = ((edge_s - t0) / dt).round();
                if sample < start as f64 || sample >= (start + len) as f64 {
                    continue;
                }
                let j = sample as usize - start;
                // At the sample, else (the unevaluated sample before the
                // pulse, on the healthy orbit) at the edge.
                let deflection_m = if deflections_m[j].is_nan() {
                    deflection_at_edge_m
                } else {
                    deflections_m[j]
                };
                let t_i = t0 + sample * dt;
                let offset = t_i - t_k;
                // Evaluated at t_r + offset; before the pulse: not at all.
                let counted_on = sample as usize >= first && pulses[r_ref].is_on(t_r + offset);
                values[stage][j] += pulse_average_correction_n(
                    drop_n_per_m,
                    deflection_m,
                    counted_on,
                    pulse_on_fraction(&pulses[record], t_i, dt),
                );
            }
            increments[record].push(ForceIncrement {
                start_sample: start,
                stage_forces_n: values.to_vec(),
            });
        }
    }
    Ok(Some(
        increments
            .into_iter()
            .zip(phase_classes)
            .map(|(mut increments, phase_classes)| {
                increments.sort_by_key(|inc| inc.start_sample);
                WindowedFault {
                    increments,
                    window_s,
                    phase_classes,
                    steps,
                }
            })
            .collect(),
    ))
}

/// `(sin, cos)` of each angle advanced by the rotation's angle.
#[inline]
fn rotate(angles: &[(f64, f64); 2], rotation: &[(f64, f64); 2]) -> [(f64, f64); 2] {
    [0, 1].map(|s| {
        let ((sn, cs), (sr, cr)) = (angles[s], rotation[s]);
        (sn * cr + cs * sr, cs * cr - sn * sr)
    })
}
