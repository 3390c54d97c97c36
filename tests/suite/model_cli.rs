//! `gearfault simulate --states` run as the real binary in a temporary folder.

use crate::common;
use common::{assert_exit, gearfault, output_ok};

#[test]
fn states_csv_has_the_documented_columns() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("states.csv");
    let run = output_ok(
        gearfault()
            .args(["simulate", "--states"])
            .arg(&out)
            .args(["--omega1", "0.31", "--duration", "0.02", "--rate", "20000"])
            .args(["--fault-degree", "0.4", "--transient", "0.01"]),
    );
    assert!(String::from_utf8_lossy(&run.stdout).contains("wrote 400 samples"));
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "time_s,x1_m,dx1_m_per_s,x2_m,dx2_m_per_s,f12_n,f34_n,contact1,contact2"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 400);
    let b = [25e-6, 28e-6];
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), 9);
        let v: Vec<f64> = r[..7].iter().map(|s| s.parse().unwrap()).collect();
        assert!((v[0] - (0.01 + k as f64 / 20000.0)).abs() < 1e-12);
        // Contact columns agree with x against the half clearances.
        for (s, &(x, c)) in [(v[1], r[7]), (v[3], r[8])].iter().enumerate() {
            let want = if x > b[s] {
                "contact"
            } else if x < -b[s] {
                "backside"
            } else {
                "separated"
            };
            assert_eq!(c, want, "row {k}");
        }
    }
}

#[test]
fn bad_flags_exit_2_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.csv");
    for args in [
        vec!["--omega1", "0.31", "--fault-degree", "1.5"],
        vec!["--omega1", "-2"],
        vec!["--preset", "nope"],
        vec![
            "--omega1",
            "0.31",
            "--fault-gear",
            "9",
            "--fault-degree",
            "0.2",
        ],
        vec!["--omega1", "0.31", "--input-rpm", "500"],
    ] {
        let run = gearfault()
            .args(["simulate", "--duration", "0.01", "--states"])
            .arg(&out)
            .args(&args)
            .output()
            .unwrap();
        assert_exit(&run, 2, &format!("{args:?}"));
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(!err.is_empty() && run.stdout.is_empty(), "{args:?}: {err}");
        assert!(!out.exists());
    }
    // `-o` is wired now: tests/suite/simulate_cli.rs covers its bad flags.
}
