//! The decision rule on synthetic populations: false alarms on healthy
//! signals, detection of a broken tooth, the suspected gear named.
//!
//! The seeds here are disjoint from the ones the rule was designed on
//! (calibration used seeds 0..; these start at FRESH_SEED_BASE), so the
//! asserted rates are out-of-sample.

use gearfault::diagnose::synthetic::{
    healthy_power_per_unit_gain, synthetic_recording, SyntheticFault, SyntheticOptions,
};
use gearfault::diagnose::verdict::{
    TARGET_DETECTION_RATE, TARGET_DETECTION_SNR_DB, TARGET_FALSE_ALARM_RATE,
};
use gearfault::diagnose::{diagnose_with, DiagnoseOptions, Verdict};
use gearfault::gearbox::Gearbox;
use gearfault::spectrum::SpectrumPlanner;

const FRESH_SEED_BASE: u64 = 1_000_000;
const SPEEDS_RPM: [f64; 3] = [25.0, 35.0, 50.0];

/// The broken tooth of the synthetic populations: gear 3 (middle-speed pinion).
const FAULT: SyntheticFault = SyntheticFault {
    gear: 3,
    am_depth: 0.5,
    pm_rad: 0.5,
};

fn noise_rms_for_snr(gearbox: &Gearbox, snr_db: f64) -> f64 {
    let p = healthy_power_per_unit_gain(gearbox, &SyntheticOptions::default());
    (p / 10f64.powf(snr_db / 10.0)).sqrt()
}

struct Outcome {
    runs: usize,
    faults: usize,
    right_gear: usize,
}

fn population(
    fault: Option<SyntheticFault>,
    ecc: f64,
    snr_db: f64,
    seeds: std::ops::Range<u64>,
    estimate_speed: bool,
) -> Outcome {
    let gearbox = Gearbox::seed_bench();
    let mut planner = SpectrumPlanner::new();
    let mut out = Outcome {
        runs: 0,
        faults: 0,
        right_gear: 0,
    };
    for seed in seeds {
        let speed = SPEEDS_RPM[(seed % 3) as usize];
        let opts = SyntheticOptions {
            input_speed_rpm: speed,
            noise_rms: noise_rms_for_snr(&gearbox, snr_db),
            eccentricity_depth: ecc,
            fault,
            seed,
            ..Default::default()
        };
        let rec = synthetic_recording(&gearbox, &opts).unwrap();
        let d = diagnose_with(
            &rec,
            &gearbox,
            &DiagnoseOptions {
                input_speed_rpm: (!estimate_speed).then_some(speed),
                // The population spans 25-50 r/min, beyond the default
                // +-30 % around the file's 35 r/min.
                speed_search_rpm: estimate_speed.then_some((20.0, 60.0)),
                ..Default::default()
            },
            None,
            &mut planner,
        )
        .unwrap();
        out.runs += 1;
        if estimate_speed {
            let rel = d.speed.input_speed_rpm / speed - 1.0;
            assert!(
                rel.abs() < 1e-3,
                "seed {seed}: estimated {} for {speed}",
                d.speed.input_speed_rpm
            );
        }
        if d.verdict == Verdict::Fault {
            out.faults += 1;
            if d.suspected_gears.contains(&3)
                && d.suspected_shaft.as_deref() == Some("intermediate")
            {
                out.right_gear += 1;
            }
        }
    }
    out
}

#[test]
fn false_alarm_rate_on_healthy_signals_is_below_target() {
    let mut runs = 0;
    let mut alarms = 0;
    for (i, snr) in [0.0, 10.0, 20.0, 40.0].iter().enumerate() {
        for ecc in [0.0, 0.05] {
            let base = FRESH_SEED_BASE + 1000 * i as u64 + if ecc > 0.0 { 500 } else { 0 };
            let o = population(None, ecc, *snr, base..base + 25, false);
            runs += o.runs;
            alarms += o.faults;
        }
    }
    eprintln!("fresh healthy population: {alarms} false alarms in {runs}");
    // Consistent with a rate of at most the target: the count is below the
    // smallest k with P(Binomial(runs, target) >= k) < 5 %.
    use statrs::distribution::{Binomial, DiscreteCDF};
    let b = Binomial::new(TARGET_FALSE_ALARM_RATE, runs as u64).unwrap();
    let limit = (1..=runs as u64)
        .find(|&k| b.sf(k - 1) < 0.05)
        .unwrap_or(runs as u64);
    assert!(
        (alarms as u64) < limit,
        "false alarms {alarms}/{runs}: more than a {TARGET_FALSE_ALARM_RATE} rate gives at the 5 % level (limit {limit})"
    );
}

#[test]
fn detection_rate_at_target_snr_meets_target_and_names_gear_3() {
    let o = population(
        Some(FAULT),
        0.0,
        TARGET_DETECTION_SNR_DB,
        FRESH_SEED_BASE + 10_000..FRESH_SEED_BASE + 10_060,
        false,
    );
    let rate = o.faults as f64 / o.runs as f64;
    eprintln!(
        "fresh faulty population at {TARGET_DETECTION_SNR_DB} dB: {}/{} detected, {} name gear 3",
        o.faults, o.runs, o.right_gear
    );
    assert!(
        rate >= TARGET_DETECTION_RATE,
        "detected {}/{}",
        o.faults,
        o.runs
    );
    assert_eq!(
        o.right_gear, o.faults,
        "every detection must name gear 3 on the intermediate shaft"
    );
}

#[test]
fn estimated_speed_gives_the_same_verdicts() {
    let healthy = population(
        None,
        0.05,
        10.0,
        FRESH_SEED_BASE + 20_000..FRESH_SEED_BASE + 20_012,
        true,
    );
    assert_eq!(healthy.faults, 0);
    let faulty = population(
        Some(FAULT),
        0.0,
        TARGET_DETECTION_SNR_DB,
        FRESH_SEED_BASE + 21_000..FRESH_SEED_BASE + 21_012,
        true,
    );
    assert!(faulty.faults as f64 / faulty.runs as f64 >= TARGET_DETECTION_RATE);
    assert!(faulty.right_gear as f64 >= 0.9 * faulty.faults as f64);
}

/// Prints the calibration table of docs/decision-rule.md (seeds 0..): run with
/// `cargo test --test suite diagnose_decision_rule:: -- --ignored --nocapture`.
#[test]
#[ignore = "calibration table, slow"]
fn calibration_table() {
    println!("| population | SNR dB | runs | verdict fault | right gear |");
    println!("|---|---|---|---|---|");
    for snr in [0.0, 10.0, 15.0, 20.0, 25.0, 40.0] {
        for (name, fault, ecc) in [
            ("healthy", None, 0.0),
            ("healthy, eccentricity 0.05", None, 0.05),
            ("broken tooth gear 3", Some(FAULT), 0.0),
        ] {
            let o = population(fault, ecc, snr, 0..60, false);
            println!(
                "| {name} | {snr} | {} | {} | {} |",
                o.runs, o.faults, o.right_gear
            );
        }
    }
}
