//! Condition indicators of every gear of a recording, one time-synchronous
//! average per (shaft, axis), as a serialisable table for the JSON and HTML
//! reports.
//!
//! Each axis is prepared once ([`PreparedRecord`]: one spline prefilter),
//! averaged once per shaft at the speed the diagnosis used, and every gear on
//! that shaft gets its [`ConditionIndicators`] from that average with the
//! other gears of the shaft counted as regular mesh orders
//! ([`MeshOrders::for_gear`]). An indicator that cannot be computed (too few
//! revolutions, a mesh order above Nyquist) is reported in its cell, not as a
//! failure of the recording.

use super::DiagnoseError;
use crate::gearbox::Gearbox;
use crate::indicators::{
    ConditionIndicators, IndicatorEngine, MeshOrders, PreparedRecord, TsaOptions,
};
use crate::recording::Recording;
use serde::Serialize;

/// Indicators of one gear on one axis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxisIndicators {
    /// Channel name.
    pub channel: String,
    /// The indicators, or `None` with [`AxisIndicators::error`] set.
    pub indicators: Option<ConditionIndicators>,
    /// Where the gear's broken tooth would be: the angle of the largest
    /// |difference signal| in the shaft's average, as a fraction of a turn
    /// (dimensionless, 0-1) after the shaft's position at the first sample.
    pub difference_peak_turns: Option<f64>,
    /// Why the indicators could not be computed.
    pub error: Option<String>,
}

/// Indicators of one gear, per axis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GearIndicators {
    /// Gear number (gearbox file).
    pub gear: u32,
    /// Gear name.
    pub name: String,
    /// Teeth.
    pub teeth: u32,
    /// Shaft carrying the gear.
    pub shaft: String,
    /// Shaft rotation frequency averaged at, Hz.
    pub shaft_freq_hz: f64,
    /// One entry per channel, in channel order.
    pub axes: Vec<AxisIndicators>,
    /// Index into `axes` of the summary axis: the one whose average has the
    /// largest rms (the best-coupled axis), `None` when no axis succeeded.
    pub summary_axis: Option<usize>,
}

impl GearIndicators {
    /// The summary axis's indicators.
    pub fn summary(&self) -> Option<&AxisIndicators> {
        self.summary_axis.and_then(|i| self.axes.get(i))
    }
}

/// Indicators of every gear of a recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IndicatorTable {
    /// Input speed the shaft rates come from, r/min.
    pub input_speed_rpm: f64,
    /// Gears in gearbox-file order.
    pub gears: Vec<GearIndicators>,
}

/// Computes the indicators of every gear of `gearbox` on every channel of
/// `recording`, at input speed `input_speed_rpm` (the diagnosis's speed).
/// `engine` holds FFT plans reused across calls.
///
/// # Errors
/// [`DiagnoseError::Kinematics`] when the gearbox's shaft rates cannot be
/// computed. Per-cell failures are reported in the table.
pub fn gear_indicators(
    recording: &Recording,
    gearbox: &Gearbox,
    input_speed_rpm: f64,
    engine: &mut IndicatorEngine,
) -> Result<IndicatorTable, DiagnoseError> {
    let kin = gearbox
        .kinematics(input_speed_rpm)
        .map_err(DiagnoseError::Kinematics)?;
    let options = TsaOptions::default();
    let mut gears: Vec<GearIndicators> = gearbox
        .gears
        .iter()
        .map(|g| GearIndicators {
            gear: g.number,
            name: g.name.clone(),
            teeth: g.teeth,
            shaft: g.shaft.clone(),
            shaft_freq_hz: kin.shaft_freq_hz(&g.shaft).unwrap_or(f64::NAN),
            axes: Vec::with_capacity(recording.channels.len()),
            summary_axis: None,
        })
        .collect();
    // Axes are independent: the first on the caller's engine, the others
    // in parallel on their own (the averaging dominates the cost).
    let per_axis = |engine: &mut IndicatorEngine, samples: &[f64]| -> Vec<CellResult> {
        axis_cells(
            samples,
            recording.sample_rate_hz,
            gearbox,
            &kin,
            &gears,
            &options,
            engine,
        )
    };
    let channels = &recording.channels;
    let cells: Vec<Vec<CellResult>> = match channels.split_first() {
        None => Vec::new(),
        Some((first, rest)) => {
            let (head, tail) = rayon::join(
                || per_axis(engine, &first.samples),
                || {
                    use rayon::prelude::*;
                    rest.par_iter()
                        .map_init(IndicatorEngine::new, |e, c| per_axis(e, &c.samples))
                        .collect::<Vec<_>>()
                },
            );
            std::iter::once(head).chain(tail).collect()
        }
    };
    for (channel, axis) in channels.iter().zip(cells) {
        for (gi, cell) in gears.iter_mut().zip(axis) {
            gi.axes.push(match cell {
                Ok((ind, peak)) => AxisIndicators {
                    channel: channel.name.clone(),
                    indicators: Some(ind),
                    difference_peak_turns: peak,
                    error: None,
                },
                Err(e) => AxisIndicators {
                    channel: channel.name.clone(),
                    indicators: None,
                    difference_peak_turns: None,
                    error: Some(e),
                },
            });
        }
    }
    for g in &mut gears {
        g.summary_axis = g
            .axes
            .iter()
            .enumerate()
            .filter_map(|(i, a)| a.indicators.as_ref().map(|ind| (i, ind.rms)))
            .fold(None, |best: Option<(usize, f64)>, (i, r)| match best {
                Some((_, br)) if br >= r => best,
                _ => Some((i, r)),
            })
            .map(|(i, _)| i);
    }
    Ok(IndicatorTable {
        input_speed_rpm,
        gears,
    })
}

type CellResult = Result<(ConditionIndicators, Option<f64>), String>;

/// Every gear's cell on one axis, in `gears` order: one average per shaft,
/// shared by the gears on it.
fn axis_cells(
    samples: &[f64],
    sample_rate_hz: f64,
    gearbox: &Gearbox,
    kin: &crate::gearbox::Kinematics,
    gears: &[GearIndicators],
    options: &TsaOptions,
    engine: &mut IndicatorEngine,
) -> Vec<CellResult> {
    let prep = PreparedRecord::new(samples, sample_rate_hz).map_err(|e| e.to_string());
    let mut out: Vec<CellResult> =
        vec![Err("the gear's shaft is not driven from the input shaft".into()); gears.len()];
    for shaft in &kin.shafts {
        let tsa = prep
            .as_ref()
            .map_err(Clone::clone)
            .and_then(|p| p.tsa(shaft.freq_hz, options).map_err(|e| e.to_string()));
        for (gi, cell) in gears.iter().zip(out.iter_mut()) {
            if gi.shaft != shaft.shaft {
                continue;
            }
            *cell = match (&tsa, MeshOrders::for_gear(gearbox, gi.gear)) {
                (Err(e), _) => Err(e.clone()),
                (_, None) => Err(format!("gear {} is not in the gearbox", gi.gear)),
                (Ok(t), Some(orders)) => engine
                    .indicators_and_parts(t, &orders)
                    .map(|(ind, parts)| (ind, peak_turns(&parts.difference)))
                    .map_err(|e| e.to_string()),
            };
        }
    }
    out
}

/// Position of the largest |x| as a fraction of the signal's length.
fn peak_turns(x: &[f64]) -> Option<f64> {
    let (i, _) =
        x.iter()
            .enumerate()
            .fold(None, |best: Option<(usize, f64)>, (i, v)| match best {
                Some((_, b)) if b >= v.abs() => best,
                _ => Some((i, v.abs())),
            })?;
    Some(i as f64 / x.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnose::synthetic::{synthetic_recording, SyntheticOptions};

    #[test]
    fn every_gear_gets_one_cell_per_axis() {
        let gb = Gearbox::seed_bench();
        let rec = synthetic_recording(&gb, &SyntheticOptions::default()).unwrap();
        let table = gear_indicators(&rec, &gb, 35.0, &mut IndicatorEngine::new()).unwrap();
        assert_eq!(table.gears.len(), gb.gears.len());
        for g in &table.gears {
            assert_eq!(g.axes.len(), 3);
            assert!(
                g.summary().is_some(),
                "gear {}: {:?}",
                g.gear,
                g.axes[0].error
            );
        }
        // Axis x has the largest gain (1 against 0.7 and 0.3).
        assert_eq!(table.gears[0].summary_axis, Some(0));
    }

    #[test]
    fn peak_position_is_a_fraction_of_a_turn() {
        let mut x = vec![0.0; 8];
        x[6] = -2.0;
        assert_eq!(peak_turns(&x), Some(0.75));
        assert_eq!(peak_turns(&[]), None);
    }
}
