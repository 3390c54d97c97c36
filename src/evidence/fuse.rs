//! The combiner: one verdict from every piece of evidence, with a stated
//! recording-level false-alarm rate.
//!
//! # Rule
//! Every evidence item `i` of `m` carries a p-value `p_i` valid under its
//! own null. The recording is a FAULT when
//! `min_i p_i * m < alpha` ([`RECORDING_FALSE_ALARM_RATE`] = 0.5 %), i.e.
//! Bonferroni's correction; each item's corrected p-value is
//! `min(1, p_i m)`, as statsmodels' `multipletests(method="bonferroni")`.
//!
//! Why Bonferroni: the kinds read overlapping parts of the same signal (the
//! comb and the demodulation see the same sidebands, the TSA statistics
//! the same average), so their p-values are strongly and unknowably
//! dependent. Fisher's and Stouffer's combinations assume independence (or
//! need the dependence modelled) and would over-state the evidence;
//! Bonferroni holds under any dependence, `P(any p_i < alpha/m) <= alpha`,
//! and costs little here because a real fault makes at least one kind very
//! significant. Its false-alarm rate is measured in docs/decision-rule.md.
//!
//! # Naming
//! - The shaft: the one of the most significant item (ties of p-values that
//!   underflow are broken by the excess over the null in sd).
//! - The gear on that shaft: a shaft with one gear names it. A shaft with a
//!   gear in two stages names the gear whose mesh's path the sidebands came
//!   through, when the fit of their excess across axes to one stage's
//!   carrier directions is better than the other's by [`STAGE_DECISIVE_SD`]
//!   (each fit's chi-square in sd of its null; `comb` module docs, "Which
//!   mesh: the axes' direction"). Otherwise it names the gear whose mesh
//!   carries the evidence: per gear the excess (in null sd) of the
//!   demodulation of its mesh bands, or, when a gear has no demodulation
//!   item, the largest excess of its stage-specific items (the
//!   carrier-weighted comb of its stage as well). The combs are left out
//!   when the demodulation is there because they sum an excess common to
//!   both stages' lines (an impact ringing the housing) over their lines,
//!   so the stage with more lines wins whichever gear is broken
//!   (docs/decision-rule.md section 4). When the two gears differ by less
//!   than [`STAGE_DECISIVE_SD`], both are named, the likelier first; so
//!   they are when the weaker stage's demodulation, given the other's in
//!   their joint fit, is itself significant ([`both_stages_modulated_sd`]):
//!   both meshes carry the modulation. Where the shaft's envelope item
//!   is significant (impacts), the demodulation's excess is the joint fit's
//!   with the ring modelled as a structural mode's free decay
//!   ([`super::demod::RING_MODELLED_EXCESS`]), and then the sidebands'
//!   direction is not read first (the ring moves it too: on the
//!   independent generator's impacts it named the wrong gear of the two
//!   in 3 of 16 recordings at 20 dB); where no ring could be modelled, the
//!   joint fit's with the ringing mode every axis sees projected out
//!   ([`super::demod::RINGING_MODE_EXCESS`]), after the direction.

use super::comb::StageModulation;
use super::{Evidence, EvidenceKind};
use crate::gearbox::Kinematics;
use serde::Serialize;

/// Recording-level false-alarm rate of the verdict (dimensionless): a
/// healthy recording is called FAULT with at most this probability under
/// the items' nulls (Bonferroni).
///
/// Half of the 1 % the verdict must keep on every kind of healthy
/// recording: the items' nulls are exact or conservative one by one, but
/// at 1 % the eleven healthy rows of the independent generator read 0-2.5 %
/// at N = 200 (pooled 1.1 %; the comb's tail is 1.8 times nominal at 1e-3,
/// docs/decision-rule.md section 3), so half of them read above 1 %. At
/// 0.5 % they read 0-1 % but one (every confounder with a wobble, whose
/// false alarms have p far below either rate), and detection moves by at
/// most 2.5 points (section 6 gives both columns).
pub const RECORDING_FALSE_ALARM_RATE: f64 = 0.005;

/// Difference, in null standard deviations, between the two stages'
/// stage-specific evidence on a two-stage shaft below which the gear is
/// not decided (both named, likelier first). Each excess is a unit-variance
/// statistic under its null, so their difference has sd sqrt(2) when
/// neither stage carries anything: 3 sd is 2.1 of those, exceeded by
/// chance about once in 60.
pub const STAGE_DECISIVE_SD: f64 = 3.0;

/// Excess, in null sd, of the weaker stage's demodulation in the joint
/// pulse fit (`demod` module docs) above which that stage is itself
/// modulated: the fit's stage chi-square (2 degrees of freedom when the
/// stage is unmodulated) beyond its `1 - RECORDING_FALSE_ALARM_RATE`
/// quantile, `sqrt(-2 ln 0.005)` = 3.26 sd. Both meshes then carry the
/// modulation given each other (the shaft's torsional motion carries one
/// mesh's fault into the other's force, as the project's model does), so
/// the sidebands alone do not tell the source: both gears are named, the
/// stronger first, and the model validation orders them.
pub fn both_stages_modulated_sd() -> f64 {
    (-2.0 * RECORDING_FALSE_ALARM_RATE.ln()).sqrt()
}

/// One item's place in the fusion.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FusedItem {
    /// Index into the report's evidence list.
    pub evidence_index: usize,
    /// Bonferroni-corrected p-value, `min(1, p m)`.
    pub corrected_p_value: f64,
    /// `corrected_p_value < alpha`.
    pub significant: bool,
}

/// The combiner's inputs and outcome (in the JSON report).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fusion {
    /// "bonferroni".
    pub method: &'static str,
    /// Recording-level false-alarm rate, [`RECORDING_FALSE_ALARM_RATE`].
    pub alpha: f64,
    /// Number of evidence items combined (`m`).
    pub tests: usize,
    /// Smallest corrected p-value (1 when there is no evidence).
    pub min_corrected_p_value: f64,
    /// Every item, in evidence order.
    pub items: Vec<FusedItem>,
    /// Fault found.
    pub fault: bool,
    /// Shaft of the most significant item (on fault).
    pub suspected_shaft: Option<String>,
    /// Gears named on that shaft, likelier first (on fault).
    pub suspected_gears: Vec<u32>,
    /// How the gear was told ("single gear on the shaft", "demodulation",
    /// "stage modulation", "undecided between stages").
    pub gear_basis: Option<String>,
    /// One sentence.
    pub reason: String,
}

/// Combines `evidence` (module docs). `modulation`: per (shaft, stage)
/// near-order modulation, from the comb.
pub fn fuse(
    evidence: &[Evidence],
    modulation: &[StageModulation],
    kin: &Kinematics,
    alpha: f64,
) -> Fusion {
    let m = evidence.len();
    let items: Vec<FusedItem> = evidence
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let c = (e.p_value * m as f64).min(1.0);
            FusedItem {
                evidence_index: i,
                corrected_p_value: c,
                significant: c < alpha,
            }
        })
        .collect();
    let best = items.iter().filter(|it| it.significant).min_by(|a, b| {
        a.corrected_p_value.total_cmp(&b.corrected_p_value).then(
            evidence[b.evidence_index]
                .excess_sd
                .total_cmp(&evidence[a.evidence_index].excess_sd),
        )
    });
    let min_corrected = items
        .iter()
        .map(|it| it.corrected_p_value)
        .fold(1.0, f64::min);
    let Some(best) = best else {
        return Fusion {
            method: "bonferroni",
            alpha,
            tests: m,
            min_corrected_p_value: min_corrected,
            items,
            fault: false,
            suspected_shaft: None,
            suspected_gears: Vec::new(),
            gear_basis: None,
            reason: format!(
                "no evidence against a healthy gearbox: the smallest of {m} corrected p-values is {min_corrected:.3} (fault below {alpha})"
            ),
        };
    };
    let top = &evidence[best.evidence_index];
    let shaft = top.shaft.clone();
    // Impacts at this shaft's rate: its envelope item is significant.
    let impacts = items.iter().any(|it| {
        let e = &evidence[it.evidence_index];
        it.significant && e.kind == EvidenceKind::Envelope && e.shaft == shaft
    });
    let (gears, basis) = name_gears(evidence, modulation, kin, &shaft, impacts);
    let kinds: Vec<&str> = {
        let mut k: Vec<EvidenceKind> = items
            .iter()
            .filter(|it| it.significant && evidence[it.evidence_index].shaft == shaft)
            .map(|it| evidence[it.evidence_index].kind)
            .collect();
        k.sort();
        k.dedup();
        k.into_iter().map(EvidenceKind::label).collect()
    };
    let reason = format!(
        "{} at the '{shaft}' shaft rate (corrected p = {:.2e}, {} of {m} items significant){}",
        kinds.join(", "),
        best.corrected_p_value,
        items.iter().filter(|it| it.significant).count(),
        match gears.len() {
            0 => String::new(),
            1 => format!(": gear {}", gears[0]),
            _ => format!(
                ": gear {} or {} (the shaft's stages are not told apart; inspect both)",
                gears[0], gears[1]
            ),
        }
    );
    Fusion {
        method: "bonferroni",
        alpha,
        tests: m,
        min_corrected_p_value: min_corrected,
        items,
        fault: true,
        suspected_shaft: Some(shaft),
        suspected_gears: gears,
        gear_basis: Some(basis),
        reason,
    }
}

/// The gear of `shaft` whose stage's carrier directions fit the shaft's
/// sideband excess across axes, and decisively better than the other
/// stage's (module docs): each fit's chi-square in sd of its null,
/// `q = (chi2 - dof) / sqrt(2 dof)`; the better must itself fit (`q` below
/// [`STAGE_DECISIVE_SD`]: when neither does, the sidebands did not come
/// through one mesh's path alone, as when the torsional dynamics carry a
/// fault's modulation into both meshes or impacts ring the housing, and
/// the less bad fit says nothing) and beat the other by at least
/// [`STAGE_DECISIVE_SD`]. `None` when undecided or not measured.
fn named_by_direction(modulation: &[StageModulation], shaft: &str) -> Option<(Vec<u32>, String)> {
    let mut fits: Vec<(u32, f64)> = modulation
        .iter()
        .filter(|m| m.shaft == shaft)
        .filter_map(|m| {
            let d = m.direction?;
            (d.dof > 0).then(|| {
                let dof = d.dof as f64;
                (m.gear, (d.chi2 - dof) / (2.0 * dof).sqrt())
            })
        })
        .collect();
    if fits.len() < 2 {
        return None;
    }
    fits.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (best, next) = (fits[0], fits[1]);
    (best.1 < STAGE_DECISIVE_SD && next.1 - best.1 >= STAGE_DECISIVE_SD).then(|| {
        (
            vec![best.0],
            format!(
                "sidebands' direction across axes fits the gear's mesh ({:.1} sd against {:.1})",
                best.1, next.1
            ),
        )
    })
}

/// The backing value named `name` of an item: a demodulation item's excess
/// with the ringing mode projected out ([`super::demod::RINGING_MODE_EXCESS`])
/// or with the ring modelled ([`super::demod::RING_MODELLED_EXCESS`]), when
/// its joint fit read one.
fn backing_value(e: &Evidence, name: &str) -> Option<f64> {
    e.backing.iter().find_map(|b| match b {
        super::Backing::Value { name: n, value } if n == name => Some(*value),
        _ => None,
    })
}

/// Gears of `shaft`, likelier first, and how they were told (module docs).
/// `impacts`: the shaft's envelope item is significant.
fn name_gears(
    evidence: &[Evidence],
    modulation: &[StageModulation],
    kin: &Kinematics,
    shaft: &str,
    impacts: bool,
) -> (Vec<u32>, String) {
    let gears: Vec<u32> = kin
        .shafts
        .iter()
        .find(|s| s.shaft == shaft)
        .map(|s| s.gears.clone())
        .unwrap_or_default();
    // Gears of the shaft that mesh (a gear of a stage whose mesh this shaft takes part in).
    let meshing: Vec<(u32, usize)> = kin
        .meshes
        .iter()
        .filter_map(|m| {
            if m.driving_shaft == shaft && gears.contains(&m.driving_gear) {
                Some((m.driving_gear, m.stage_index))
            } else if m.driven_shaft == shaft && gears.contains(&m.driven_gear) {
                Some((m.driven_gear, m.stage_index))
            } else {
                None
            }
        })
        .collect();
    if meshing.len() <= 1 {
        return (
            meshing.iter().map(|g| g.0).collect(),
            "single gear on the shaft".into(),
        );
    }
    // A modelled ring: the demodulation read around it decides (the ring
    // moves the sidebands' direction across the axes too).
    let ring_modelled = impacts
        && evidence.iter().any(|e| {
            e.shaft == shaft && backing_value(e, super::demod::RING_MODELLED_EXCESS).is_some()
        });
    if !ring_modelled {
        if let Some(named) = named_by_direction(modulation, shaft) {
            return named;
        }
    }
    // Stage-specific items: per gear, the largest excess over its null.
    // The demodulation of each mesh when every meshing gear has one: its
    // matched combination projects the sidebands on the stage's own
    // carriers, so an excess common to both stages' lines (an impact
    // ringing the housing) does not favour either; the carrier-weighted
    // combs sum it over their lines, and the stage with more lines (the
    // bench's stage 2 on the intermediate shaft: harmonics every 45
    // orders against 60) wins whichever gear is broken. Otherwise every
    // stage-specific item (the combs as well).
    let demodulated = meshing.iter().all(|&(g, _)| {
        evidence
            .iter()
            .any(|e| e.shaft == shaft && e.gear == Some(g) && e.kind == EvidenceKind::Demodulation)
    });
    let mut per_gear: Vec<(u32, f64, EvidenceKind)> = Vec::new();
    for e in evidence.iter().filter(|e| {
        e.shaft == shaft
            && e.stage_index.is_some()
            && (!demodulated || e.kind == EvidenceKind::Demodulation)
    }) {
        let Some(g) = e.gear else { continue };
        // Where the envelope shows impacts, the demodulation's joint fit
        // with the ringing mode projected out (`demod` module docs).
        let excess = if impacts && e.kind == EvidenceKind::Demodulation {
            backing_value(e, super::demod::RING_MODELLED_EXCESS)
                .or_else(|| backing_value(e, super::demod::RINGING_MODE_EXCESS))
                .unwrap_or(e.excess_sd)
        } else {
            e.excess_sd
        };
        match per_gear.iter_mut().find(|x| x.0 == g) {
            Some(x) if x.1 >= excess => {}
            Some(x) => *x = (g, excess, e.kind),
            None => per_gear.push((g, excess, e.kind)),
        }
    }
    per_gear.sort_by(|a, b| b.1.total_cmp(&a.1));
    match per_gear.as_slice() {
        [a, b, ..]
            if a.2 == EvidenceKind::Demodulation
                && b.2 == EvidenceKind::Demodulation
                && b.1 > both_stages_modulated_sd() =>
        {
            (
                vec![a.0, b.0],
                format!(
                    "both meshes modulated given each other (mesh demodulation {:.1} and {:.1} sd): the source is not told by the sidebands alone",
                    a.1, b.1
                ),
            )
        }
        [a, b, ..] if a.1 - b.1 >= STAGE_DECISIVE_SD => (
            vec![a.0],
            format!(
                "{} of the gear's mesh ({:.1} sd above the other stage)",
                a.2.label(),
                a.1 - b.1
            ),
        ),
        [a, b, ..] => (
            vec![a.0, b.0],
            format!(
                "undecided between stages ({} excess {:.1} sd against {:.1})",
                a.2.label(),
                a.1,
                b.1
            ),
        ),
        [a] => (vec![a.0], format!("{} of the gear's mesh", a.2.label())),
        [] => {
            let mut by_stage: Vec<&StageModulation> =
                modulation.iter().filter(|s| s.shaft == shaft).collect();
            by_stage.sort_by(|a, b| b.excess_sd.total_cmp(&a.excess_sd));
            let mut gears: Vec<u32> = by_stage.iter().map(|s| s.gear).collect();
            for g in meshing.iter().map(|g| g.0) {
                if !gears.contains(&g) {
                    gears.push(g);
                }
            }
            (gears, "undecided between stages".into())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evidence::comb::DirectionFit;

    fn stage(gear: u32, stage_index: usize, chi2: f64, dof: usize) -> StageModulation {
        StageModulation {
            shaft: "intermediate".into(),
            stage_index,
            gear,
            lines: 10,
            modulation_power_ratio: 0.0,
            excess_sd: 0.0,
            direction: Some(DirectionFit {
                chi2,
                dof,
                lines: 100,
            }),
        }
    }

    /// `q` of a chi-square `sd` null sds above its mean for `dof` degrees.
    fn chi2_at(sd: f64, dof: usize) -> f64 {
        dof as f64 + sd * (2.0 * dof as f64).sqrt()
    }

    #[test]
    fn direction_names_the_gear_whose_fit_holds_and_beats_the_other() {
        let m = [
            stage(2, 0, chi2_at(0.5, 12), 12),
            stage(3, 1, chi2_at(9.0, 18), 18),
        ];
        let (gears, basis) = named_by_direction(&m, "intermediate").expect("decisive");
        assert_eq!(gears, vec![2], "{basis}");
        let m = [
            stage(2, 0, chi2_at(9.0, 12), 12),
            stage(3, 1, chi2_at(-0.3, 18), 18),
        ];
        assert_eq!(named_by_direction(&m, "intermediate").unwrap().0, vec![3]);
    }

    /// An item on the intermediate shaft with `excess_sd` and a p-value
    /// small enough to be significant.
    fn item(kind: EvidenceKind, gear: u32, stage_index: usize, excess_sd: f64) -> Evidence {
        let mut e = Evidence::new(
            kind,
            "intermediate",
            Some(stage_index),
            Some(gear),
            "test statistic",
            excess_sd,
            super::super::Null::Normal { mean: 0.0, sd: 1.0 },
            excess_sd,
            Vec::new(),
        );
        e.p_value = 1e-12;
        e
    }

    #[test]
    fn the_demodulation_names_the_gear_when_both_gears_have_one() {
        let kin = crate::gearbox::Gearbox::seed_bench()
            .kinematics(35.0)
            .expect("bench kinematics");
        // The stage-2 comb is far ahead (an impact's excess summed over
        // more lines), the demodulation says gear 2.
        let evidence = vec![
            item(EvidenceKind::SidebandComb, 2, 0, 20.0),
            item(EvidenceKind::SidebandComb, 3, 1, 35.0),
            item(EvidenceKind::Demodulation, 2, 0, 15.0),
            item(EvidenceKind::Demodulation, 3, 1, 2.0),
        ];
        let f = fuse(&evidence, &[], &kin, RECORDING_FALSE_ALARM_RATE);
        assert_eq!(f.suspected_gears, vec![2], "{:?}", f.gear_basis);
        // Gear 3's mesh modulated too, given gear 2's: both named, gear 2
        // first; at its null (just under 3.26 sd) it is not.
        for (ex3, named) in [(9.0, vec![2, 3]), (3.2, vec![2])] {
            let mut both = evidence.clone();
            both[3].excess_sd = ex3;
            let f = fuse(&both, &[], &kin, RECORDING_FALSE_ALARM_RATE);
            assert_eq!(f.suspected_gears, named, "{ex3}: {:?}", f.gear_basis);
        }
        // Without gear 3's demodulation the combs count again.
        let f = fuse(&evidence[..3], &[], &kin, RECORDING_FALSE_ALARM_RATE);
        assert_eq!(f.suspected_gears, vec![3], "{:?}", f.gear_basis);
    }

    /// Where the envelope shows impacts and the demodulation modelled the
    /// ring, its excess names the gear before the sidebands' direction
    /// (which the ring moves too); without impacts the direction decides.
    #[test]
    fn a_modelled_ring_names_before_the_direction() {
        let kin = crate::gearbox::Gearbox::seed_bench()
            .kinematics(35.0)
            .expect("bench kinematics");
        // The direction fits gear 2's mesh decisively.
        let m = [
            stage(2, 0, chi2_at(0.5, 12), 12),
            stage(3, 1, chi2_at(9.0, 18), 18),
        ];
        let mut evidence = vec![
            item(EvidenceKind::Demodulation, 2, 0, 15.0),
            item(EvidenceKind::Demodulation, 3, 1, 2.0),
        ];
        // With the ring modelled, gear 3's mesh carries the modulation.
        for (e, modelled) in evidence.iter_mut().zip([1.0, 12.0]) {
            e.backing.push(super::super::Backing::Value {
                name: super::super::demod::RING_MODELLED_EXCESS.into(),
                value: modelled,
            });
        }
        let f = fuse(&evidence, &m, &kin, RECORDING_FALSE_ALARM_RATE);
        assert_eq!(f.suspected_gears, vec![2], "{:?}", f.gear_basis);
        let mut envelope = item(EvidenceKind::Envelope, 0, 0, 20.0);
        envelope.stage_index = None;
        envelope.gear = None;
        evidence.push(envelope);
        let f = fuse(&evidence, &m, &kin, RECORDING_FALSE_ALARM_RATE);
        assert_eq!(f.suspected_gears, vec![3], "{:?}", f.gear_basis);
        // A projected ring (no model) leaves the direction first.
        for e in evidence.iter_mut() {
            for b in e.backing.iter_mut() {
                if let super::super::Backing::Value { name, .. } = b {
                    *name = super::super::demod::RINGING_MODE_EXCESS.into();
                }
            }
        }
        let f = fuse(&evidence, &m, &kin, RECORDING_FALSE_ALARM_RATE);
        assert_eq!(f.suspected_gears, vec![2], "{:?}", f.gear_basis);
    }

    /// Where the shaft's envelope shows impacts, the demodulation's excess
    /// with the ringing mode projected out names the gear; elsewhere the
    /// plain joint fit's.
    #[test]
    fn impacts_name_by_the_fit_without_the_ringing_mode() {
        let kin = crate::gearbox::Gearbox::seed_bench()
            .kinematics(35.0)
            .expect("bench kinematics");
        let mut evidence = vec![
            item(EvidenceKind::Demodulation, 2, 0, 15.0),
            item(EvidenceKind::Demodulation, 3, 1, 2.0),
        ];
        // Projected: gear 3 stands out instead.
        for (e, projected) in evidence.iter_mut().zip([1.0, 12.0]) {
            e.backing.push(super::super::Backing::Value {
                name: super::super::demod::RINGING_MODE_EXCESS.into(),
                value: projected,
            });
        }
        let f = fuse(&evidence, &[], &kin, RECORDING_FALSE_ALARM_RATE);
        assert_eq!(f.suspected_gears, vec![2], "{:?}", f.gear_basis);
        let mut envelope = item(EvidenceKind::Envelope, 0, 0, 20.0);
        envelope.stage_index = None;
        envelope.gear = None;
        evidence.push(envelope.clone());
        let f = fuse(&evidence, &[], &kin, RECORDING_FALSE_ALARM_RATE);
        assert_eq!(f.suspected_gears, vec![3], "{:?}", f.gear_basis);
        // Another shaft's impacts do not count.
        // (significant, but not the most significant item).
        envelope.shaft = "output".into();
        envelope.p_value = 1e-6;
        *evidence.last_mut().unwrap() = envelope;
        let f = fuse(&evidence, &[], &kin, RECORDING_FALSE_ALARM_RATE);
        assert_eq!(f.suspected_gears, vec![2], "{:?}", f.gear_basis);
    }

    #[test]
    fn direction_is_silent_when_neither_fit_holds_or_they_are_close() {
        // Both far off their nulls (the shipped model-made recording:
        // 82 and 105 sd): the less bad fit says nothing.
        let m = [
            stage(2, 0, chi2_at(82.0, 12), 12),
            stage(3, 1, chi2_at(105.0, 18), 18),
        ];
        assert!(named_by_direction(&m, "intermediate").is_none());
        // Both fit: undecided.
        let m = [
            stage(2, 0, chi2_at(0.2, 12), 12),
            stage(3, 1, chi2_at(2.0, 18), 18),
        ];
        assert!(named_by_direction(&m, "intermediate").is_none());
        // Another shaft's fits do not count.
        assert!(named_by_direction(&m, "output").is_none());
    }
}
