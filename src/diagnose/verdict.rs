//! The decision rule: pass or fault, and which gears.
//!
//! 1. A sideband line is significant when its p-value (noise-normalised
//!    power, axes combined, Sidak-corrected over the searched bins; see
//!    [`crate::sidebands`]) is below `line_alpha` (default 1e-3) and it is
//!    not shared with another shaft's sideband or another mesh line.
//! 2. Lines are pooled per (stage, shaft) over all mesh harmonics of the
//!    stage, counting only orders `|j| >= ` [`MIN_COUNTED_ORDER`]. Mesh lines
//!    coinciding with another stage's line are left out (their stage would
//!    be ambiguous).
//! 3. A group is flagged when it holds at least [`MIN_SIGNIFICANT_SIDEBANDS`]
//!    significant lines and the probability of that many from noise alone,
//!    `P(Binomial(tested, line_alpha) >= significant)`, times the number of
//!    groups (Bonferroni) is below [`VERDICT_ALPHA`].
//! 4. Fault when any group is flagged. The suspected shaft is the flagged
//!    one with the smallest corrected p-value; the suspected gears are its
//!    gears in the flagged stages, strongest group first (a fault comb at a
//!    shaft's rate reaches the mesh lines of both stages on that shaft, so
//!    both of its gears may be named; the first is the likelier).
//!
//! Why orders from 2 up: a healthy gear with eccentricity or misalignment
//! modulates its mesh sinusoidally at its shaft rate, which gives first-order
//! sidebands only (R. B. Randall, *Vibration-based Condition Monitoring*,
//! Wiley 2011, ch. 2); a localised fault such as a broken tooth gives a wide
//! family of many orders. Counting orders from 2 keeps healthy eccentricity
//! from being called a fault (tested), and pooling over harmonics gains
//! from every harmonic the fault modulates.
//!
//! # Measured rates (synthetic populations)
//! Populations from [`super::synthetic`]: the seed bench at 512 Hz for 50 s,
//! 3 axes, input speeds 25, 35 and 50 r/min, time-domain SNR 0, 10 and 20 dB
//! (noise rms relative to the noise-free gear signal's rms on the x axis),
//! mesh harmonics 1, 0.5, 0.25; healthy with eccentricity depth 0 or 0.05;
//! faulty: once-per-turn Hann pulse on gear 3 (intermediate shaft), AM depth
//! 0.5 and PM 0.5 rad; the speed given. See docs/decision-rule.md for the
//! table and `tests/suite/diagnose_decision_rule.rs`, which asserts a false-alarm
//! rate at most [`TARGET_FALSE_ALARM_RATE`] and a detection rate at least
//! [`TARGET_DETECTION_RATE`] at [`TARGET_DETECTION_SNR_DB`] on fresh seeds.

use crate::sidebands::{binomial_upper_tail, SidebandFamily, SidebandOptions};
use serde::Serialize;

/// Fewest significant sidebands in a group for a fault (see module docs).
pub const MIN_SIGNIFICANT_SIDEBANDS: usize = 3;
/// Lowest sideband order counted by the rule (first orders are eccentricity).
pub const MIN_COUNTED_ORDER: i32 = 2;
/// Family-wise false-alarm level of the whole recording (Bonferroni over groups).
pub const VERDICT_ALPHA: f64 = 0.01;
/// Target false-alarm rate the tests assert on healthy synthetic populations.
pub const TARGET_FALSE_ALARM_RATE: f64 = 0.01;
/// Target detection rate the tests assert at [`TARGET_DETECTION_SNR_DB`].
pub const TARGET_DETECTION_RATE: f64 = 0.95;
/// SNR (dB, time domain) at which [`TARGET_DETECTION_RATE`] is asserted.
pub const TARGET_DETECTION_SNR_DB: f64 = 25.0;

/// Pass or fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// No fault found.
    Pass,
    /// A fault was found.
    Fault,
}

/// One (stage, shaft) group of the rule.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Group {
    /// Stage index.
    pub stage_index: usize,
    /// Shaft spacing the sidebands.
    pub shaft: String,
    /// Gear of the stage on that shaft.
    pub gear: u32,
    /// Unshared lines of order `|j| >= MIN_COUNTED_ORDER` tested.
    pub tested: usize,
    /// Of those, significant.
    pub significant: usize,
    /// Mesh harmonics holding significant counted lines.
    pub harmonics: Vec<usize>,
    /// Bonferroni-corrected p-value of the count.
    pub corrected_p_value: f64,
    /// The group passed the rule.
    pub flagged: bool,
}

/// The rule's parameters, inputs and outcome (in the JSON report).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Decision {
    /// Outcome.
    pub verdict: Verdict,
    /// Suspected gears (on fault).
    pub suspected_gears: Vec<u32>,
    /// Suspected shaft (on fault).
    pub suspected_shaft: Option<String>,
    /// One sentence.
    pub reason: String,
    /// Per-line level used.
    pub line_alpha: f64,
    /// [`MIN_SIGNIFICANT_SIDEBANDS`].
    pub min_significant_sidebands: usize,
    /// [`MIN_COUNTED_ORDER`].
    pub min_counted_order: i32,
    /// [`VERDICT_ALPHA`].
    pub verdict_alpha: f64,
    /// Every group, in stage then shaft order.
    pub groups: Vec<Group>,
}

/// Applies the rule (module docs) to the families.
pub fn decide(families: &[SidebandFamily], opts: &SidebandOptions) -> Decision {
    let mut groups: Vec<Group> = Vec::new();
    for f in families.iter().filter(|f| !f.coincident) {
        let idx = match groups
            .iter()
            .position(|g| g.stage_index == f.stage_index && g.shaft == f.shaft)
        {
            Some(i) => i,
            None => {
                groups.push(Group {
                    stage_index: f.stage_index,
                    shaft: f.shaft.clone(),
                    gear: f.gear,
                    tested: 0,
                    significant: 0,
                    harmonics: Vec::new(),
                    corrected_p_value: 1.0,
                    flagged: false,
                });
                groups.len() - 1
            }
        };
        let g = &mut groups[idx];
        let counted = f
            .lines
            .iter()
            .filter(|l| !l.shared && l.order.abs() >= MIN_COUNTED_ORDER);
        let (mut t, mut k) = (0, 0);
        for l in counted {
            t += 1;
            k += l.significant as usize;
        }
        g.tested += t;
        g.significant += k;
        if k > 0 {
            g.harmonics.push(f.harmonic);
        }
    }
    let n_groups = groups.len().max(1) as f64;
    for g in &mut groups {
        g.corrected_p_value =
            (binomial_upper_tail(g.tested, opts.line_alpha, g.significant) * n_groups).min(1.0);
        g.flagged =
            g.significant >= MIN_SIGNIFICANT_SIDEBANDS && g.corrected_p_value < VERDICT_ALPHA;
    }
    let top = groups
        .iter()
        .filter(|g| g.flagged)
        .min_by(|a, b| {
            a.corrected_p_value
                .total_cmp(&b.corrected_p_value)
                .then(b.significant.cmp(&a.significant))
        })
        .map(|g| g.shaft.clone());
    let (verdict, suspected_gears, reason) = match &top {
        Some(shaft) => {
            // Strongest evidence first: with a comb at one shaft's rate
            // spanning both of its stages, both of its gears are named, the
            // one whose stage carries the smaller p-value first.
            let mut flagged: Vec<&Group> = groups.iter().filter(|g| g.flagged && &g.shaft == shaft).collect();
            flagged.sort_by(|a, b| a.corrected_p_value.total_cmp(&b.corrected_p_value).then(b.significant.cmp(&a.significant)));
            let mut gears: Vec<u32> = Vec::new();
            for g in flagged {
                if !gears.contains(&g.gear) {
                    gears.push(g.gear);
                }
            }
            let lines: usize = groups.iter().filter(|g| g.flagged && &g.shaft == shaft).map(|g| g.significant).sum();
            let reason = format!(
                "{lines} significant sidebands of order {MIN_COUNTED_ORDER} or more spaced at the '{shaft}' shaft rate (gear{} {})",
                if gears.len() == 1 { "" } else { "s" },
                gears.iter().map(u32::to_string).collect::<Vec<_>>().join(", ")
            );
            (Verdict::Fault, gears, reason)
        }
        None => (
            Verdict::Pass,
            Vec::new(),
            format!(
                "no shaft-rate sideband family stands out of the noise ({} stage/shaft groups examined)",
                groups.len()
            ),
        ),
    };
    Decision {
        verdict,
        suspected_gears,
        suspected_shaft: top,
        reason,
        line_alpha: opts.line_alpha,
        min_significant_sidebands: MIN_SIGNIFICANT_SIDEBANDS,
        min_counted_order: MIN_COUNTED_ORDER,
        verdict_alpha: VERDICT_ALPHA,
        groups,
    }
}
