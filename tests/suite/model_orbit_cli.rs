//! `gearfault orbit` and `gearfault bifurcate` run as the real binary in a
//! temporary folder; the sweep's independence of the thread count.

use gearfault::gearbox::Gearbox;
use gearfault::model::bifurcation::{bifurcation_sweep, BifurcationOptions};
use gearfault::model::orbit::OrbitClass;
use gearfault::model::{ModelParams, Span, ToothFault};

use crate::common;
use common::{assert_exit, gearfault, output_ok, text};

fn bifurcate(dir: &std::path::Path, threads: &str) -> (Vec<u8>, Vec<u8>, String) {
    let out = dir.join(format!("b{threads}.csv"));
    let run = output_ok(
        gearfault()
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "bifurcate",
                "--from",
                "0.25",
                "--to",
                "0.7",
                "--points",
                "5",
            ])
            .args(["--fault-degree", "0.4", "--transient-periods", "300"])
            .args(["--record-periods", "200", "-o"])
            .arg(&out),
    );
    (
        std::fs::read(&out).unwrap(),
        std::fs::read(dir.join(format!("b{threads}-regimes.csv"))).unwrap(),
        text(&run.stderr),
    )
}

#[test]
fn bifurcate_is_byte_identical_with_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let (p1, r1, e1) = bifurcate(dir.path(), "1");
    let (p2, r2, e2) = bifurcate(dir.path(), "2");
    assert_eq!(p1, p2);
    assert_eq!(r1, r2);
    // stderr is a pipe here: the progress bar must hide itself.
    assert!(e1.is_empty() && e2.is_empty(), "{e1:?} {e2:?}");
    let text = String::from_utf8(p1).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "omega1,input_rpm,state,strobe_index,x1_over_b1,x2_over_b2"
    );
    // 5 values x 2 states x 150 strobes (200 T1 / T2 = 150).
    assert_eq!(lines.clone().count(), 5 * 2 * 150);
    let first: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!((first[0], first[2], first[3]), ("0.25", "healthy", "0"));
    let regimes = String::from_utf8(r1).unwrap();
    assert_eq!(regimes.lines().count(), 1 + 10);
    assert!(regimes.lines().nth(1).unwrap().contains(",healthy,"));
    assert!(regimes.lines().nth(2).unwrap().contains(",faulty,"));
}

/// `--no-lockstep --no-periodic-shortcut` writes the reference sweep: one
/// point at a time, whole integrations, the strobes of
/// `bifurcation_sweep` with those options, bit for bit.
#[test]
fn bifurcate_reference_flags_give_the_scalar_full_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ref.csv");
    output_ok(
        gearfault()
            .args([
                "bifurcate",
                "--from",
                "0.31",
                "--to",
                "0.64",
                "--points",
                "2",
            ])
            .args(["--fault-degree", "0.4", "--transient-periods", "300"])
            .args([
                "--record-periods",
                "200",
                "--no-lockstep",
                "--no-periodic-shortcut",
            ])
            .arg("-o")
            .arg(&out),
    );
    let params = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let options = BifurcationOptions {
        from: 0.31,
        to: 0.64,
        points: 2,
        transient: Span::MeshPeriods(300.0),
        record: Span::MeshPeriods(200.0),
        fault: Some(ToothFault::new(3, 0.4)),
        periodic_shortcut: false,
        lockstep: false,
        ..BifurcationOptions::default()
    };
    let expected: Vec<f64> = bifurcation_sweep(&params, &options, || {})
        .unwrap()
        .iter()
        .flat_map(|p| p.x1_over_b1.clone())
        .collect();
    let written: Vec<f64> = std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(4).unwrap().parse().unwrap())
        .collect();
    assert_eq!(written, expected);
}

#[test]
fn sweep_is_independent_of_the_pool_size() {
    let params = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    let options = BifurcationOptions {
        from: 0.3,
        to: 0.66,
        points: 3,
        transient: Span::MeshPeriods(300.0),
        record: Span::MeshPeriods(200.0),
        fault: Some(ToothFault::new(3, 0.4)),
        ..BifurcationOptions::default()
    };
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| bifurcation_sweep(&params, &options, || {}).unwrap())
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a, b);
    // Order: healthy then faulty at each value, values increasing.
    assert!(!a[0].faulty && a[1].faulty && a[0].omega1 == a[1].omega1);
    assert!(a[2].omega1 > a[0].omega1);
    // At 0.3 healthy the T2 section is period 3, faulty a multiple of 45.
    assert_eq!(a[0].class, Some(OrbitClass::Periodic { period: 3 }));
    assert!(matches!(a[1].class, Some(OrbitClass::Periodic { period }) if period % 45 == 0));
}

#[test]
fn orbit_json_reports_the_period_3_orbit() {
    let run = output_ok(
        gearfault()
            .args(["orbit", "--omega1", "0.31", "--transient-periods", "600"])
            .args(["--record-periods", "300", "--json", "-"]),
    );
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(v["schema"], "gearfault-orbit/1");
    assert_eq!(v["classification"], "period-3");
    assert_eq!(v["class"]["kind"], "periodic");
    assert_eq!(v["class"]["period"], 3);
    assert_eq!(v["distinct_points"], 3);
    assert_eq!(v["strobe"], "T2");
    assert!(v["lyapunov_per_s"].as_f64().unwrap() < 0.0);
    assert!(v["integrator"]["steps"].as_u64().unwrap() > 0);
    assert!((v["rms_x1_over_b1"].as_f64().unwrap() - 0.731).abs() < 0.002);
}

#[test]
fn orbit_plots_are_written_as_svg_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let run = output_ok(
        gearfault()
            .args(["orbit", "--omega1", "0.31", "--fault-degree", "0.4"])
            .args([
                "--transient-periods",
                "300",
                "--record-periods",
                "240",
                "--no-lyapunov",
                "--plot",
            ])
            .arg(dir.path()),
    );
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        stdout.contains("faulty") && stdout.contains("classification"),
        "{stdout}"
    );
    for stem in ["phase", "poincare", "time", "spectrum"] {
        for stage in [1, 2] {
            let svg =
                std::fs::read_to_string(dir.path().join(format!("{stem}_x{stage}.svg"))).unwrap();
            assert!(svg.starts_with("<svg"), "{stem}_x{stage}");
            let png = std::fs::read(dir.path().join(format!("{stem}_x{stage}.png"))).unwrap();
            assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        }
    }
    // Fault pulses are marked on the time series (3 turns shown).
    let ts = std::fs::read_to_string(dir.path().join("time_x2.svg")).unwrap();
    assert!(ts.matches("fault pulse at").count() >= 2);
}

#[test]
fn bad_flags_exit_2_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b.csv");
    for args in [
        vec!["orbit"],
        vec!["orbit", "--omega1", "0.31", "--strobe", "t3"],
        vec!["orbit", "--omega1", "-1"],
        vec!["orbit", "--omega1", "0.31", "--strobe-phase", "1.5"],
    ] {
        let run = gearfault().args(&args).output().unwrap();
        assert_exit(&run, 2, &format!("{args:?}"));
        assert!(text(&run.stderr).contains("error"), "{args:?}");
    }
    for extra in [
        ["--points", "0"],
        ["--variable", "speed"],
        ["--rtol", "0"],
        ["--record-periods", "1"],
    ] {
        let run = gearfault()
            .args(["bifurcate", "-o"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert_exit(&run, 2, &format!("{extra:?}"));
        assert!(!out.exists());
    }
}
