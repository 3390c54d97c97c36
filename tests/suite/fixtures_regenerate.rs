//! The committed fixtures in fixtures/sim/ are exactly what the commands in
//! fixtures/sim/generate.sh produce with this build, and every one reads
//! back with the metadata its command asked for.

use std::path::Path;

use crate::common;
use common::{assert_exit, gearfault, gunzip, repo_path, simulate_commands};

const SCRIPT: &str = "fixtures/sim/generate.sh";

fn flag<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    args.iter()
        .position(|a| a == name)
        .map(|i| args[i + 1].as_str())
}

/// Regenerates the bench-point fixture with a broken tooth and the chaotic
/// healthy one and compares the CSV bytes (decompressed: the gzip framing
/// depends on the deflate library's version, the data must not).
#[test]
fn regenerated_fixtures_are_byte_identical() {
    let dir = tempfile::tempdir().unwrap();
    let all = simulate_commands(SCRIPT, dir.path());
    for wanted in [
        "bench-35rpm-a0.4.csv.gz",
        "chaotic-omega0.64-healthy-2048hz.csv.gz",
    ] {
        let (name, args) = all.iter().find(|(n, _)| n == wanted).unwrap();
        assert_exit(&gearfault().args(args).output().unwrap(), 0, name);
        let fresh = gunzip(&dir.path().join(name));
        let committed = gunzip(&repo_path("fixtures/sim").join(name));
        assert!(
            fresh == committed,
            "{name} differs from the committed fixture"
        );
    }
}

/// Every fixture of the script is committed, imports, and carries the
/// speed, fault degree, seed and rate its command asked for.
#[test]
fn every_fixture_imports_with_its_commands_metadata() {
    let all = simulate_commands(SCRIPT, Path::new("unused"));
    assert!(all.len() >= 8, "{} fixtures", all.len());
    for (name, args) in &all {
        let path = repo_path("fixtures/sim").join(name);
        let r = gearfault::recording::read_path(&path, &Default::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let meta = |k: &str| {
            r.metadata
                .iter()
                .find(|(key, _)| key == k)
                .map(|(_, v)| v.as_str())
                .unwrap_or_else(|| panic!("{name}: no {k}"))
        };
        let rate: f64 = flag(args, "--rate").map_or(512.0, |v| v.parse().unwrap());
        let duration: f64 = flag(args, "--duration").map_or(50.0, |v| v.parse().unwrap());
        assert_eq!(r.sample_rate_hz, rate, "{name}");
        assert_eq!(r.len_samples() as f64, (rate * duration).round(), "{name}");
        assert_eq!(r.channels.len(), 3, "{name}");
        assert_eq!(meta("seed"), flag(args, "--seed").unwrap(), "{name}");
        let degree: f64 = flag(args, "--fault-degree").unwrap().parse().unwrap();
        assert_eq!(
            meta("fault_degree").parse::<f64>().unwrap(),
            degree,
            "{name}"
        );
        if let Some(rpm) = flag(args, "--input-rpm") {
            assert_eq!(meta("input_speed_rpm"), rpm, "{name}");
        }
        if let Some(w) = flag(args, "--omega1") {
            let omega1: f64 = meta("omega1").parse().unwrap();
            assert!((omega1 - w.parse::<f64>().unwrap()).abs() < 1e-12, "{name}");
        }
        if let Some(noise) = flag(args, "--noise-rms") {
            assert_eq!(meta("noise_rms_m_per_s2"), noise, "{name}");
        }
    }
}
