//! The model issue's committed bench recordings (fixtures/sim, made by
//! `gearfault simulate -o`: a different code path from the populations)
//! through diagnose + validate at 35 r/min, 512 Hz, 50 s.

use gearfault::diagnose::validate::{validate, ModelCache, ValidationOptions};
use gearfault::diagnose::{diagnose, DiagnoseOptions, Verdict};
use gearfault::gearbox::Gearbox;
use gearfault::recording::{read_path, ImportOptions};
use std::path::Path;

#[test]
fn bench_fixtures_are_diagnosed_with_the_faulty_gear_named() {
    let gb = Gearbox::seed_bench();
    let cache = ModelCache::new();
    let opts = ValidationOptions::default();
    for (file, fault) in [
        ("bench-35rpm-a0.4.csv.gz", true),
        ("bench-35rpm-healthy.csv.gz", false),
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("fixtures/sim")
            .join(file);
        let rec = read_path(&path, &ImportOptions::default()).unwrap();
        let d = diagnose(
            &rec,
            &gb,
            &DiagnoseOptions {
                input_speed_rpm: Some(35.0),
                ..Default::default()
            },
        )
        .unwrap();
        let v = validate(&rec, &gb, &d, &cache, &opts).unwrap();
        eprintln!("{file}: {:?}", v.verdict);
        if fault {
            assert_eq!(v.verdict.verdict, Verdict::Fault, "{file}");
            assert_eq!(v.verdict.suspected_gears.first(), Some(&3), "{file}");
            let deg = v.verdict.severity.unwrap();
            // Simulated degree 0.4: the estimate within the 0.2-0.4 segment's upper half.
            assert!((0.3..=0.4).contains(&deg), "{deg}");
        } else {
            assert_eq!(v.verdict.verdict, Verdict::Pass, "{file}");
        }
    }
}
