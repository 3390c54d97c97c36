//! False-alarm and detection rates of the model-validated verdict on fresh
//! noise seeds (never used by the populations, which draw from
//! `POPULATION_SEED`), at 60 r/min, 512 Hz, 20 s, the bench sensor's noise.
//! The fresh recordings are full simulations (independent of the periodic
//! shortcut) at fault phases the populations do not use, plus fresh noise.
//! `cargo test --test suite validate_rates:: -- --ignored --nocapture` runs the
//! larger population documented in docs/validation.md.

use gearfault::diagnose::population::add_noise;
use gearfault::diagnose::validate::{validate, ModelCache, ValidationOptions};
use gearfault::diagnose::{diagnose_with, DiagnoseOptions, Verdict};
use gearfault::gearbox::Gearbox;
use gearfault::model::synthesis::{NoiseSpec, SynthesisOptions};
use gearfault::model::{Speed, ToothFault};
use gearfault::recording::Recording;
use gearfault::spectrum::SpectrumPlanner;

use crate::common;
use common::{model_recording, Spec, DURATION_S, FS_HZ, SPEED_RPM};

/// Fresh seeds start here (the populations use POPULATION_SEED + small offsets).
const FRESH_SEED: u64 = 5_000_000;

/// A noise-free full simulation at the test operating point (fresh noise is
/// added by the caller).
fn clean(gb: &Gearbox, fault: Option<ToothFault>) -> Recording {
    model_recording(
        gb,
        &Spec {
            fault,
            speed: Speed::InputRpm(SPEED_RPM),
            fs_hz: FS_HZ,
            duration_s: DURATION_S,
            noise: NoiseSpec::Off,
            seed: SynthesisOptions::default().seed,
        },
    )
}

struct Rates {
    healthy: usize,
    false_alarms: usize,
    faulty: usize,
    detected: usize,
    right_gear: usize,
    right_shaft: usize,
    degree_abs_err: Vec<f64>,
    /// Log-likelihood margin of the broken gear over the other gear of its
    /// shaft (negative: the other named) when they rank first and second,
    /// per fault phase index.
    margins: Vec<Margin>,
}

/// Fault phase index and the log-likelihood margin of the true gear over
/// its shaft mate.
type Margin = (usize, f64);

/// The other gear on the intermediate shaft (2 and 3 turn together).
fn shaft_mate(gear: u32) -> u32 {
    if gear == 2 {
        3
    } else {
        2
    }
}

/// Rates over `n` healthy and `n` faulty recordings, the fault on `gear`
/// (2 or 3, the intermediate shaft's gears) at `degree`.
fn measure(n: usize, gear: u32, degree: f64) -> Rates {
    let gb = Gearbox::seed_bench();
    let cache = ModelCache::new();
    let opts = ValidationOptions::default();
    let healthy = clean(&gb, None);
    // Fault phases (in mesh periods of the faulty stage) the populations do not use.
    let faulty: Vec<Recording> = [5.0, 17.0, 31.0]
        .iter()
        .map(|&p| {
            clean(
                &gb,
                Some(ToothFault {
                    gear,
                    degree,
                    start_mesh_periods: p,
                }),
            )
        })
        .collect();
    let dopts = DiagnoseOptions {
        input_speed_rpm: Some(SPEED_RPM),
        ..Default::default()
    };
    // Every (gear, degree) cell draws its own seeds, healthy ones included,
    // so the cells' healthy runs are distinct recordings.
    let cell = u64::from(gear) * 1_000 + (degree * 100.0).round() as u64;
    let base = FRESH_SEED + cell * 10_000;
    let mut planner = SpectrumPlanner::new();
    let mut r = Rates {
        healthy: 0,
        false_alarms: 0,
        faulty: 0,
        detected: 0,
        right_gear: 0,
        right_shaft: 0,
        degree_abs_err: Vec::new(),
        margins: Vec::new(),
    };
    for i in 0..n {
        let noise = [gb.sensor.as_ref().unwrap().noise_rms_m_per_s2; 3];
        let h = add_noise(&healthy, &noise, base + 2 * i as u64);
        let d = diagnose_with(&h, &gb, &dopts, None, &mut planner).unwrap();
        let v = validate(&h, &gb, &d, &cache, &opts).unwrap();
        r.healthy += 1;
        r.false_alarms += (v.verdict.verdict == Verdict::Fault) as usize;
        let f = add_noise(&faulty[i % faulty.len()], &noise, base + 2 * i as u64 + 1);
        let d = diagnose_with(&f, &gb, &dopts, None, &mut planner).unwrap();
        let v = validate(&f, &gb, &d, &cache, &opts).unwrap();
        r.faulty += 1;
        if v.verdict.verdict == Verdict::Fault {
            r.detected += 1;
            // Gears 2 and 3 share the intermediate shaft (validate_model.rs).
            if matches!(v.verdict.suspected_gears.first(), Some(2 | 3)) {
                r.right_shaft += 1;
            }
            let rank = &v.signature.as_ref().unwrap().gear_ranking;
            if let [(a, la), (b, lb), ..] = rank[..] {
                let mate = shaft_mate(gear);
                if (a, b) == (gear, mate) {
                    r.margins.push((i % faulty.len(), la - lb));
                } else if (a, b) == (mate, gear) {
                    r.margins.push((i % faulty.len(), lb - la));
                }
            }
            if v.verdict.suspected_gears.first() == Some(&gear) {
                r.right_gear += 1;
                r.degree_abs_err
                    .push((v.verdict.severity.unwrap_or(0.0) - degree).abs());
            }
        }
    }
    r
}

fn report(r: &Rates, gear: u32, degree: f64) {
    let worst = r.degree_abs_err.iter().cloned().fold(0.0, f64::max);
    let mean = r.degree_abs_err.iter().sum::<f64>() / r.degree_abs_err.len().max(1) as f64;
    eprintln!(
        "gear {gear}, degree {degree}: false alarms {}/{}, detected {}/{}, intermediate shaft named {}, gear {gear} named {}, degree error mean {mean:.3} max {worst:.3}",
        r.false_alarms, r.healthy, r.detected, r.faulty, r.right_shaft, r.right_gear
    );
    let right: Vec<&Margin> = r.margins.iter().filter(|m| m.1 > 0.0).collect();
    let wrong: Vec<&Margin> = r.margins.iter().filter(|m| m.1 <= 0.0).collect();
    let range = |v: &[&Margin]| {
        if v.is_empty() {
            return "none".to_string();
        }
        let lo = v.iter().map(|m| m.1.abs()).fold(f64::INFINITY, f64::min);
        let hi = v.iter().map(|m| m.1.abs()).fold(0.0, f64::max);
        format!("{} runs, |margin| {lo:.1}-{hi:.1}", v.len())
    };
    let mut wrong_phases: Vec<usize> = wrong.iter().map(|m| m.0).collect();
    wrong_phases.sort_unstable();
    wrong_phases.dedup();
    eprintln!(
        "  gear {gear} over gear {}: right {}; wrong {} (phase indices {wrong_phases:?})",
        shaft_mate(gear),
        range(&right),
        range(&wrong)
    );
}

#[test]
fn fresh_seeds_small_population() {
    let r = measure(6, 3, 0.4);
    report(&r, 3, 0.4);
    assert_eq!(r.false_alarms, 0);
    assert_eq!(r.detected, r.faulty);
    // The shaft; between its two gears the model is not decisive over 20 s
    // (the rate is reported, docs/validation.md).
    assert_eq!(r.right_shaft, r.faulty);
}

#[test]
#[ignore = "population run for docs/validation.md (seconds in release, minutes in debug)"]
fn fresh_seeds_rates() {
    for degree in [0.1, 0.2, 0.3, 0.4] {
        report(&measure(30, 3, degree), 3, degree);
    }
    for degree in [0.2, 0.4] {
        report(&measure(30, 2, degree), 2, degree);
    }
}
