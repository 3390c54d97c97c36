//! Baselines on the real NREL/SpectraQuest pair shipped in data/examples
//! (issue 10): with the healthy h30hz0 as the baseline the broken-tooth
//! b30hz0 is a FAULT; with the first half of h30hz0 as the baseline its
//! second half passes (and the other way round).

use gearfault::baseline::{build, diagnose_against};
use gearfault::diagnose::DiagnoseOptions;
use gearfault::gearbox::Gearbox;
use gearfault::recording::{read_path, ImportOptions, Recording};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn gearbox() -> Gearbox {
    Gearbox::from_path(&root().join("data/nrel-gfd-gearbox.json")).unwrap()
}

/// The sidecars' sampling-rate hypothesis and nominal speed
/// (data/examples/*.gearfault.json).
const SAMPLE_RATE_HZ: f64 = 12905.0;
const NOMINAL_RPM: f64 = 1800.0;

fn read(name: &str) -> Recording {
    read_path(
        &root().join("data/examples").join(name),
        &ImportOptions {
            sample_rate_hz: Some(SAMPLE_RATE_HZ),
            ..Default::default()
        },
    )
    .unwrap()
}

fn options() -> DiagnoseOptions {
    DiagnoseOptions {
        input_speed_rpm: Some(NOMINAL_RPM),
        ..Default::default()
    }
}

fn halves(r: &Recording) -> (Recording, Recording) {
    let n = r.len_samples() / 2;
    let cut = |lo: usize, hi: usize, tag: &str| Recording {
        channels: r
            .channels
            .iter()
            .map(|c| gearfault::recording::Channel {
                samples: c.samples[lo..hi].to_vec(),
                ..c.clone()
            })
            .collect(),
        source: format!("{} ({tag} half)", r.source),
        ..r.clone()
    };
    (cut(0, n, "first"), cut(n, 2 * n, "second"))
}

#[test]
fn broken_tooth_is_a_fault_against_the_healthy_baseline() {
    let gb = gearbox();
    let baseline = build(&[read("h30hz0.csv.gz")], &gb, &options()).unwrap();
    assert_eq!(baseline.recordings.len(), 1);
    assert!(baseline.window_count() >= 10, "{}", baseline.window_count());
    let (_, c) = diagnose_against(&read("b30hz0.csv.gz"), &gb, &options(), &baseline).unwrap();
    assert!(c.fault, "{}", c.reason);
    assert!(c.features[c.most_significant].corrected_p_value < 0.01);
}

#[test]
fn second_half_of_the_healthy_recording_passes_against_the_first() {
    let gb = gearbox();
    let (first, second) = halves(&read("h30hz0.csv.gz"));
    for (base, test) in [(&first, &second), (&second, &first)] {
        let baseline = build(std::slice::from_ref(base), &gb, &options()).unwrap();
        let (_, c) = diagnose_against(test, &gb, &options(), &baseline).unwrap();
        assert!(!c.fault, "{}: {}", test.source, c.reason);
    }
}

#[test]
fn a_half_of_the_broken_recording_is_a_fault_against_half_the_healthy_one() {
    // The same window counts on both sides as the halves test: the
    // comparison that passes the healthy halves still sees the fault.
    let gb = gearbox();
    let (first, _) = halves(&read("h30hz0.csv.gz"));
    let (_, broken) = halves(&read("b30hz0.csv.gz"));
    let baseline = build(&[first], &gb, &options()).unwrap();
    let (_, c) = diagnose_against(&broken, &gb, &options(), &baseline).unwrap();
    assert!(c.fault, "{}", c.reason);
}

#[test]
fn a_baseline_of_another_gearbox_is_refused() {
    let gb = gearbox();
    let baseline = build(&[read("h30hz0.csv.gz")], &gb, &options()).unwrap();
    let bench = Gearbox::from_path(Path::new(&root().join("data/bench-gearbox.json"))).unwrap();
    let rec = read("b30hz0.csv.gz");
    let err = diagnose_against(
        &rec,
        &Gearbox {
            name: bench.name.clone(),
            ..gb.clone()
        },
        &options(),
        &baseline,
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("built for the gearbox"), "{err}");
}
