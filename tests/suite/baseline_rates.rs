//! False-alarm and detection rates of the verdict against a baseline of
//! the same machine (issue 10, section 2), on the independent generator of
//! `tests/suite/generator/` (not the project's model).
//!
//! A *machine* is one generator parameter seed (gear sound, housing
//! resonances, axis mixing, eccentricity, bearing, fault angle:
//! `GenOptions::machine_seed`). Its baseline is [`BASELINE_RECORDINGS`]
//! healthy recordings, and every recording of it, baseline or tested,
//! draws its own:
//! - load, as the input speed (an induction motor slips more under load):
//!   uniform in [`SPEED_RANGE_RPM`];
//! - SNR (the mesh level over the noise changes with load): uniform in
//!   [`SNR_RANGE_DB`];
//! - per-axis gains (the sensor re-mounted, another sensitivity): uniform
//!   in [`GAIN_RANGE`] on top of the machine's own;
//! - noise, knocks and bearing jitter.
//!
//! Fast checks here; the table in docs/decision-rule.md comes from
//! `GF_BASELINE_MACHINES=50 cargo test --release --test suite -- --ignored baseline_rates::baseline_rates_table --nocapture`.

use crate::generator;

use gearfault::baseline::{diagnose_against, BaselineBuilder};
use gearfault::diagnose::DiagnoseOptions;
use gearfault::gearbox::Gearbox;
use gearfault::recording::Recording;
use generator::{generate, Confounders, Fault, FaultKind, GenOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use statrs::distribution::{Binomial, DiscreteCDF};
use std::path::Path;

/// Healthy recordings per baseline.
const BASELINE_RECORDINGS: u64 = 4;
/// Input speed range of a machine's recordings, r/min (load).
const SPEED_RANGE_RPM: (f64, f64) = (33.0, 37.0);
/// SNR range of a machine's recordings, dB.
const SNR_RANGE_DB: (f64, f64) = (6.0, 12.0);
/// Extra per-axis gain of each recording.
const GAIN_RANGE: (f64, f64) = (0.5, 2.0);
/// Seeds: machine `m` is `MACHINE_SEED + m`; its recording `i` is
/// `RECORDING_SEED + m * RECORDINGS_PER_MACHINE + i`.
const MACHINE_SEED: u64 = 3_000_000_000;
const RECORDING_SEED: u64 = 4_000_000_000;
const RECORDINGS_PER_MACHINE: u64 = 1000;
/// Stream of the recording-side draws (speed, SNR, gains).
const RECORDING_STREAM: u64 = 77;
/// Target recording-level false-alarm rate (the rule's alpha).
const TARGET_FALSE_ALARM: f64 = 0.01;
/// Level of the one-sided binomial check of a rate.
const TARGET_TEST_LEVEL: f64 = 0.05;

fn gearbox() -> Gearbox {
    Gearbox::from_path(&Path::new(env!("CARGO_MANIFEST_DIR")).join("data/bench-gearbox.json"))
        .expect("bench gearbox")
}

/// A recording of machine `machine`, number `index`, with its own load,
/// SNR and gains; returns it with its mean input speed (r/min).
fn recording(
    gb: &Gearbox,
    machine: u64,
    index: u64,
    fault: Option<Fault>,
    confounders: Confounders,
) -> (Recording, f64) {
    let seed = RECORDING_SEED + machine * RECORDINGS_PER_MACHINE + index;
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(RECORDING_STREAM);
    let mut u = |(lo, hi): (f64, f64)| lo + (hi - lo) * r.gen::<f64>();
    let speed = u(SPEED_RANGE_RPM);
    let snr = u(SNR_RANGE_DB);
    let gains: Vec<f64> = (0..3).map(|_| u(GAIN_RANGE)).collect();
    let g = generate(
        gb,
        &GenOptions {
            mean_speed_rpm: Some(speed),
            snr_db: Some(snr),
            fault,
            confounders,
            machine_seed: Some(MACHINE_SEED + machine),
            ..GenOptions::default()
        },
        seed,
    );
    let mut rec = g.recording;
    for (c, k) in rec.channels.iter_mut().zip(&gains) {
        c.samples.iter_mut().for_each(|v| *v *= k);
    }
    (rec, g.truth.mean_speed_rpm)
}

fn given_speed(rpm: f64) -> DiagnoseOptions {
    DiagnoseOptions {
        input_speed_rpm: Some(rpm),
        ..DiagnoseOptions::default()
    }
}

/// Counts of one row.
#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    n: usize,
    fault: usize,
    gear_named: usize,
    errors: usize,
}

/// Machine `m`'s baseline, then `tests` recordings of it with `fault`
/// (recording indices after the baseline's).
fn machine_tally(
    gb: &Gearbox,
    m: u64,
    tests: u64,
    fault: impl Fn(u64) -> Option<Fault> + Sync,
    confounders: Confounders,
) -> Tally {
    let mut builder = BaselineBuilder::new();
    for i in 0..BASELINE_RECORDINGS {
        let (rec, rpm) = recording(gb, m, i, None, confounders);
        builder
            .add(&rec, gb, &given_speed(rpm))
            .expect("baseline recording");
    }
    let baseline = builder.finish(gb).expect("baseline");
    let mut t = Tally::default();
    for i in 0..tests {
        let f = fault(i);
        let (rec, rpm) = recording(gb, m, BASELINE_RECORDINGS + i, f, confounders);
        t.n += 1;
        match diagnose_against(&rec, gb, &given_speed(rpm), &baseline) {
            Ok((_, c)) => {
                if c.fault {
                    t.fault += 1;
                    if let Some(f) = f {
                        if c.suspected_gears.first() == Some(&f.gear) {
                            t.gear_named += 1;
                        }
                    }
                }
            }
            Err(_) => t.errors += 1,
        }
    }
    t
}

fn row(
    machines: std::ops::Range<u64>,
    tests: u64,
    fault: impl Fn(u64) -> Option<Fault> + Sync,
    confounders: Confounders,
) -> Tally {
    let gb = gearbox();
    machines
        .into_par_iter()
        .map(|m| machine_tally(&gb, m, tests, &fault, confounders))
        .reduce(Tally::default, |a, b| Tally {
            n: a.n + b.n,
            fault: a.fault + b.fault,
            gear_named: a.gear_named + b.gear_named,
            errors: a.errors + b.errors,
        })
}

/// Most events of `n` consistent (one-sided, [`TARGET_TEST_LEVEL`]) with
/// a rate of at most `rate`.
fn max_consistent(n: usize, rate: f64) -> usize {
    let b = Binomial::new(rate, n as u64).expect("binomial");
    (0..=n as u64)
        .find(|&k| k > 0 && b.sf(k - 1) < TARGET_TEST_LEVEL)
        .map_or(n, |k| k as usize - 1)
}

fn fault_of(kind: FaultKind, i: u64) -> Option<Fault> {
    Some(Fault::moderate(kind, 1 + (i % 4) as u32))
}

/// 5 healthy recordings of each of `machines` against its baseline: no
/// errors, and false alarms consistent with [`TARGET_FALSE_ALARM`].
fn check_false_alarms(machines: std::ops::Range<u64>, confounders: Confounders) {
    let t = row(machines, 5, |_| None, confounders);
    assert_eq!(t.errors, 0, "{t:?}");
    let allowed = max_consistent(t.n, TARGET_FALSE_ALARM);
    assert!(
        t.fault <= allowed,
        "{} false alarms of {} (at most {allowed}): {t:?}",
        t.fault,
        t.n
    );
}

#[test]
fn healthy_recordings_of_the_machine_pass_against_its_baseline() {
    check_false_alarms(0..6, Confounders::NONE);
}

#[test]
fn healthy_recordings_with_every_confounder_pass_against_its_baseline() {
    check_false_alarms(10..16, Confounders::ALL);
}

/// The table: `GF_BASELINE_MACHINES` machines (default 50) per row, 10
/// recordings tested per machine.
#[test]
#[ignore = "long: the baseline rates table"]
fn baseline_rates_table() {
    let machines: u64 = std::env::var("GF_BASELINE_MACHINES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(50);
    let tests = 10;
    println!("| row | recordings | called FAULT | gear named first |");
    println!("|---|---|---|---|");
    let print = |name: &str, t: Tally| {
        println!(
            "| {name} | {} | {} ({:.1} %) | {} |{}",
            t.n,
            t.fault,
            100.0 * t.fault as f64 / t.n.max(1) as f64,
            t.gear_named,
            if t.errors > 0 {
                format!(" {} errors", t.errors)
            } else {
                String::new()
            }
        );
    };
    print(
        "healthy",
        row(100..100 + machines, tests, |_| None, Confounders::NONE),
    );
    print(
        "healthy, all confounders",
        row(200..200 + machines, tests, |_| None, Confounders::ALL),
    );
    for (k, kind) in [FaultKind::AmImpact, FaultKind::Phase, FaultKind::Impact]
        .into_iter()
        .enumerate()
    {
        let base = 300 + 100 * k as u64;
        print(
            &format!("{} moderate, gears 1-4", kind.label()),
            row(
                base..base + machines,
                tests,
                |i| fault_of(kind, i),
                Confounders::NONE,
            ),
        );
    }
}
