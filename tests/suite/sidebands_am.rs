//! Sideband family metrics against an AM tone with known sidebands:
//! carrier at the stage-1 mesh, depth m at the input-shaft rate, so the
//! first-order sidebands are m A / 2 (all lines on bins, Hann reads exactly).

use gearfault::diagnose::{diagnose, DiagnoseOptions};
use gearfault::gearbox::Gearbox;
use gearfault::recording::{Channel, Recording};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::PI;

/// Metrics are ratios of bin amplitudes; the 1e-6 noise leaves ~1e-5 relative error.
const METRIC_REL_TOL: f64 = 1e-3;

#[test]
fn am_tone_gives_exact_sideband_index_level_factor_and_energy_ratio() {
    let (fs, n, a, m) = (512.0, 25_600, 2.0, 0.3);
    // 36 r/min: input 0.6 Hz (30 bins), stage-1 mesh 15 Hz (750 bins).
    let (f_in, f_mesh) = (0.6, 15.0);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let noise = Normal::new(0.0, 1e-6).unwrap();
    let x: Vec<f64> = (0..n)
        .map(|j| {
            let t = j as f64 / fs;
            a * (1.0 + m * (2.0 * PI * f_in * t).cos()) * (2.0 * PI * f_mesh * t).cos()
                + noise.sample(&mut rng)
        })
        .collect();
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    let rec = Recording {
        sample_rate_hz: fs,
        channels: vec![Channel {
            name: "x".into(),
            unit: None,
            samples: x,
        }],
        source: "AM tone".into(),
        metadata: Vec::new(),
    };
    let d = diagnose(
        &rec,
        &Gearbox::seed_bench(),
        &DiagnoseOptions {
            input_speed_rpm: Some(36.0),
            ..Default::default()
        },
    )
    .unwrap();
    let fam = d
        .families
        .iter()
        .find(|f| f.stage_index == 0 && f.harmonic == 1 && f.shaft == "input")
        .unwrap();
    assert!((fam.spacing_hz - f_in).abs() < 1e-9);
    let rel = |got: f64, want: f64| (got / want - 1.0).abs();
    let si = fam.metrics.sideband_index;
    assert!(rel(si, m * a / 2.0) < METRIC_REL_TOL, "SI {si}");
    let slf = fam.metrics.sideband_level_factor;
    assert!(rel(slf, m * a / rms) < METRIC_REL_TOL, "SLF {slf}");
    // Orders beyond 1 are noise (1e-6): SER = (2 x m A / 2) / A = m.
    let ser = fam.metrics.sideband_energy_ratio;
    assert!(rel(ser, m) < METRIC_REL_TOL, "SER {ser}");
    // Both first-order lines significant, higher orders not.
    for l in &fam.lines {
        assert_eq!(l.significant, l.order.abs() == 1, "{l:?}");
    }
    // The mesh line is measured at 15 Hz with amplitude A.
    let mesh = &d.stages[0].mesh_lines[0];
    assert!(
        (mesh.measured_hz - f_mesh).abs() < 1e-6 && rel(mesh.amplitude, a) < 1e-6,
        "{mesh:?}"
    );
}
