//! Synthetic bench recordings from the model (`model::recording`): length,
//! timing, metadata, determinism, and the spectral content at the bench
//! point checked against kinematics and a direct (naive) DFT.

use gearfault::gearbox::Gearbox;
use gearfault::model::recording::{BenchRecordingOptions, RecordingPlan};
use gearfault::model::synthesis::{NoiseSpec, SynthesisOptions};
use gearfault::model::{GearModel, ModelParams, Speed, ToothFault};
use gearfault::recording::Recording;
use std::f64::consts::PI;

fn bench_model(rpm: f64, fault_degree: f64) -> GearModel {
    let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
    GearModel::new(
        p,
        Speed::InputRpm(rpm),
        Some(ToothFault::new(3, fault_degree)),
    )
    .unwrap()
}

fn options(noise: NoiseSpec) -> BenchRecordingOptions {
    BenchRecordingOptions {
        synthesis: SynthesisOptions {
            noise,
            ..SynthesisOptions::default()
        },
        ..BenchRecordingOptions::default()
    }
}

fn record(model: &GearModel, o: &BenchRecordingOptions) -> Recording {
    let sensor = Gearbox::seed_bench().sensor.unwrap();
    RecordingPlan::new(&sensor, o)
        .unwrap()
        .run(model, "test")
        .unwrap()
        .recording
}

/// Hann-windowed amplitude at `freq_hz` by a direct DFT sum (a sine of
/// amplitude A at exactly `freq_hz` reads A, whatever the bin grid).
fn line_amplitude(x: &[f64], rate_hz: f64, freq_hz: f64) -> f64 {
    let n = x.len();
    let (mut re, mut im, mut wsum) = (0.0, 0.0, 0.0);
    for (i, v) in x.iter().enumerate() {
        let w = 0.5 - 0.5 * (2.0 * PI * i as f64 / n as f64).cos();
        let (s, c) = (2.0 * PI * freq_hz * i as f64 / rate_hz).sin_cos();
        re += w * v * c;
        im -= w * v * s;
        wsum += w;
    }
    2.0 * re.hypot(im) / wsum
}

/// Expected Hann-spectrum noise amplitude per bin for white noise of rms
/// `sigma` over `n` samples: 2 sigma sqrt(sum w^2) / sum w = sigma sqrt(6 / n).
fn hann_noise_floor(sigma: f64, n: usize) -> f64 {
    sigma * (6.0 / n as f64).sqrt()
}

fn metadata<'a>(r: &'a Recording, key: &str) -> &'a str {
    &r.metadata.iter().find(|(k, _)| k == key).unwrap().1
}

/// Bench-point kinematics from the tooth counts 25/60, 45/60 at 35 r/min:
/// (stage-1 mesh, stage-2 mesh, intermediate shaft), Hz.
fn bench_frequencies_hz() -> (f64, f64, f64) {
    let f_s1 = 35.0 / 60.0;
    let f_s2 = f_s1 * 25.0 / 60.0;
    (25.0 * f_s1, 45.0 * f_s2, f_s2)
}

/// Sampling error allowed on an rms estimated from n Gaussian samples: 5
/// standard errors of the standard deviation, 5 / sqrt(2 n) relative.
fn rms_tolerance(n: usize) -> f64 {
    5.0 / (2.0 * n as f64).sqrt()
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

#[test]
fn length_axes_units_and_run_metadata() {
    let mut o = options(NoiseSpec::Rms(0.01));
    o.duration_s = 3.3;
    o.synthesis.seed = 7;
    let m = bench_model(50.0, 0.2);
    let sensor = Gearbox::seed_bench().sensor.unwrap();
    let plan = RecordingPlan::new(&sensor, &o).unwrap();
    let r = plan.run(&m, "a case").unwrap().recording;
    // round(3.3 s * 512 Hz) = 1690 samples exactly.
    assert_eq!(r.len_samples(), 1690);
    assert_eq!(r.sample_rate_hz, 512.0);
    let names: Vec<&str> = r.channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["x", "y", "z"]);
    assert!(r
        .channels
        .iter()
        .all(|c| c.unit.as_deref() == Some("m/s^2")));
    assert_eq!(r.source, "simulated: a case");
    assert_eq!(metadata(&r, "input_speed_rpm"), "50");
    assert_eq!(metadata(&r, "fault_gear"), "3");
    assert_eq!(metadata(&r, "fault_degree"), "0.2");
    assert_eq!(metadata(&r, "seed"), "7");
    assert_eq!(metadata(&r, "noise_rms_m_per_s2"), "0.01");
    assert_eq!(metadata(&r, "input_torque_n_m"), "1.7");
    assert_eq!(metadata(&r, "input_rate_hz"), "4096");
    assert_eq!(metadata(&r, "edge_averaging"), "true");
    // The force series starts at the transient; the first output sample
    // one lead-in later (model time).
    let start: f64 = metadata(&r, "start_time_s").parse().unwrap();
    assert_eq!(start, plan.synthesiser().lead_in_s());
    // The force grid covers the output plus lead-in and lead-out exactly.
    let g = plan.force_grid();
    assert_eq!(g.len, plan.synthesiser().input_len_for(1690));
    let healthy = plan.run(&bench_model(50.0, 0.0), "h").unwrap().recording;
    assert_eq!(metadata(&healthy, "fault_gear"), "none");
    assert_eq!(metadata(&healthy, "fault_degree"), "0");
}

#[test]
fn bad_options_are_typed_errors() {
    let sensor = Gearbox::seed_bench().sensor.unwrap();
    for o in [
        BenchRecordingOptions {
            duration_s: 0.0,
            ..BenchRecordingOptions::default()
        },
        BenchRecordingOptions {
            duration_s: f64::NAN,
            ..BenchRecordingOptions::default()
        },
        BenchRecordingOptions {
            transient_s: -1.0,
            ..BenchRecordingOptions::default()
        },
        BenchRecordingOptions {
            internal_rate_factor: 0,
            ..BenchRecordingOptions::default()
        },
        BenchRecordingOptions {
            rtol: 0.0,
            ..BenchRecordingOptions::default()
        },
        BenchRecordingOptions {
            duration_s: 1e-4,
            ..BenchRecordingOptions::default()
        },
    ] {
        let e = RecordingPlan::new(&sensor, &o).unwrap_err();
        assert!(matches!(e, gearfault::Error::Model(_)), "{o:?}: {e}");
    }
    let mut o = BenchRecordingOptions::default();
    o.synthesis.noise = NoiseSpec::Rms(-1.0);
    let e = RecordingPlan::new(&sensor, &o).unwrap_err();
    assert!(matches!(e, gearfault::Error::Synthesis(_)), "{e}");
    let mut no_sensor = Gearbox::seed_bench();
    no_sensor.sensor = None;
    let e = gearfault::model::recording::synthesise_recording(
        &bench_model(35.0, 0.0),
        &no_sensor,
        &BenchRecordingOptions::default(),
        "x",
    )
    .unwrap_err();
    assert!(e.to_string().contains("sensor"), "{e}");
}

#[test]
fn deterministic_and_seeded() {
    let mut o = options(NoiseSpec::SensorDefault);
    o.duration_s = 4.0;
    let m = bench_model(35.0, 0.4);
    let a = record(&m, &o);
    assert_eq!(a, record(&m, &o));
    o.synthesis.seed = 1;
    let b = record(&m, &o);
    assert_ne!(a.channels[0].samples, b.channels[0].samples);
    // Only the noise depends on the seed: the difference is two independent
    // noise draws, rms sqrt(2) sigma.
    let sigma = Gearbox::seed_bench().sensor.unwrap().noise_rms_m_per_s2;
    let d: Vec<f64> = a.channels[1]
        .samples
        .iter()
        .zip(&b.channels[1].samples)
        .map(|(p, q)| p - q)
        .collect();
    let expected = 2f64.sqrt() * sigma;
    assert!((rms(&d) / expected - 1.0).abs() < rms_tolerance(d.len()));
}

#[test]
fn csv_and_gzip_round_trip_exactly() {
    let mut o = options(NoiseSpec::SensorDefault);
    o.duration_s = 2.0;
    let r = record(&bench_model(35.0, 0.4), &o);
    let dir = tempfile::tempdir().unwrap();
    for name in ["r.csv", "r.csv.gz"] {
        let path = dir.path().join(name);
        gearfault::recording::write_path(&path, &r).unwrap();
        let back = gearfault::recording::read_path(&path, &Default::default()).unwrap();
        assert_eq!(back.sample_rate_hz, r.sample_rate_hz);
        assert_eq!(back.channels, r.channels, "{name}");
        // Every metadata entry survives (the rate keys are re-derived).
        for (k, v) in &r.metadata {
            if gearfault::recording::parse_rate_entry(k, v).is_none() {
                assert!(
                    back.metadata.contains(&(k.clone(), v.clone())),
                    "{name}: {k}"
                );
            }
        }
    }
}

/// The healthy bench recording with the bench file's gains and noise: mesh
/// lines at the kinematic frequencies, at least 20 dB above the analytic
/// Hann noise floor on the in-plane axes; the noise has the file's rms.
#[test]
fn healthy_mesh_lines_stand_above_the_bench_noise() {
    const MIN_LINE_SNR: f64 = 10.0; // 20 dB, amplitude ratio
    let sensor = Gearbox::seed_bench().sensor.unwrap();
    let m = bench_model(35.0, 0.0);
    let noisy = record(&m, &options(NoiseSpec::SensorDefault));
    let clean = record(&m, &options(NoiseSpec::Off));
    assert_eq!(noisy.len_samples(), 25_600);
    let (f_m1, f_m2, _) = bench_frequencies_hz();
    for (c, q) in noisy.channels.iter().zip(&clean.channels).take(2) {
        let noise: Vec<f64> = c
            .samples
            .iter()
            .zip(&q.samples)
            .map(|(a, b)| a - b)
            .collect();
        let sigma = sensor.noise_rms_m_per_s2;
        assert!((rms(&noise) / sigma - 1.0).abs() < rms_tolerance(noise.len()));
        let floor = hann_noise_floor(sigma, c.samples.len());
        for f in [f_m1, f_m2] {
            let a = line_amplitude(&q.samples, 512.0, f);
            assert!(
                a > MIN_LINE_SNR * floor,
                "{} {f} Hz: {a:e} vs floor {floor:e}",
                c.name
            );
            // The line is a line: it stands out of its neighbourhood
            // (half a sideband spacing away) by far more than the noise.
            let off = line_amplitude(&q.samples, 512.0, f + 0.12);
            assert!(
                a > 100.0 * off,
                "{} {f} Hz: {a:e} vs {off:e} off the line",
                c.name
            );
        }
    }
}

/// A broken tooth on gear 3 adds sidebands at f_m2 +- j f_s2 (the
/// intermediate shaft's rate) that the healthy recording lacks, and raises
/// the dominant (y, f_m2) line.
#[test]
fn broken_tooth_adds_intermediate_shaft_sidebands() {
    const SIDEBAND_RISE: f64 = 100.0; // faulty over healthy, 40 dB
    const COMB_CONTRAST: f64 = 10.0; // sideband over the midpoint between two
    let (_, f_m2, f_s2) = bench_frequencies_hz();
    let healthy = record(&bench_model(35.0, 0.0), &options(NoiseSpec::Off));
    let faulty = record(&bench_model(35.0, 0.4), &options(NoiseSpec::Off));
    let y_h = &healthy.channels[1].samples;
    let y_f = &faulty.channels[1].samples;
    for j in [-3.0, -2.0, -1.0, 1.0, 2.0, 3.0] {
        let f = f_m2 + j * f_s2;
        let (h, a) = (line_amplitude(y_h, 512.0, f), line_amplitude(y_f, 512.0, f));
        assert!(
            a > SIDEBAND_RISE * h,
            "sideband {j}: faulty {a:e} healthy {h:e}"
        );
        let mid = line_amplitude(y_f, 512.0, f + 0.5 * f_s2);
        assert!(
            a > COMB_CONTRAST * mid,
            "sideband {j}: {a:e} vs midpoint {mid:e}"
        );
    }
    assert!(line_amplitude(y_f, 512.0, f_m2) > line_amplitude(y_h, 512.0, f_m2));
}

/// Convergence in the internal rate: the default 4096 Hz force series and
/// a 16384 Hz one give the same mesh lines and fault sidebands (measured
/// 1e-4 healthy, 7e-3 faulty against 32768 Hz; tolerances 3x that).
#[test]
fn internal_rate_converged_for_lines_and_sidebands() {
    const HEALTHY_REL_TOL: f64 = 3e-4;
    const FAULTY_REL_TOL: f64 = 2e-3;
    let (f_m1, f_m2, f_s2) = bench_frequencies_hz();
    for (degree, tol, freqs) in [
        (0.0, HEALTHY_REL_TOL, vec![f_m1, f_m2]),
        (
            0.4,
            FAULTY_REL_TOL,
            vec![f_m1, f_m2, f_m2 - f_s2, f_m2 + f_s2],
        ),
    ] {
        let m = bench_model(35.0, degree);
        let mut o = options(NoiseSpec::Off);
        let a = record(&m, &o);
        o.internal_rate_factor = 32;
        let b = record(&m, &o);
        for axis in 0..2 {
            for &f in &freqs {
                let (p, q) = (
                    line_amplitude(&a.channels[axis].samples, 512.0, f),
                    line_amplitude(&b.channels[axis].samples, 512.0, f),
                );
                assert!(
                    (p - q).abs() < tol * q,
                    "alpha {degree} axis {axis} {f} Hz: {p:e} vs {q:e}"
                );
            }
        }
    }
}

/// Without the edge averaging the pulse edges' force steps alias at the
/// default rate: the faulty sidebands move by far more than with it (the
/// check that the averaging does something).
#[test]
fn edge_averaging_is_what_makes_the_default_rate_adequate() {
    let (_, f_m2, f_s2) = bench_frequencies_hz();
    let m = bench_model(35.0, 0.4);
    let mut o = options(NoiseSpec::Off);
    o.internal_rate_factor = 32;
    let reference = record(&m, &o);
    o.internal_rate_factor = 8;
    let averaged = record(&m, &o);
    o.edge_averaging = false;
    let point = record(&m, &o);
    let err = |r: &Recording| {
        let a = line_amplitude(&r.channels[1].samples, 512.0, f_m2 + f_s2);
        let q = line_amplitude(&reference.channels[1].samples, 512.0, f_m2 + f_s2);
        (a - q).abs() / q
    };
    assert!(
        err(&point) > 10.0 * err(&averaged),
        "{} vs {}",
        err(&point),
        err(&averaged)
    );
}

/// Diagnostic for the notes: line and sideband amplitudes at the bench point.
#[test]
#[ignore]
fn bench_point_line_amplitudes() {
    let sensor = Gearbox::seed_bench().sensor.unwrap();
    let f_s2 = 35.0 / 60.0 * 25.0 / 60.0;
    let f_m1 = 35.0 / 60.0 * 25.0;
    let f_m2 = 45.0 * f_s2;
    for degree in [0.0, 0.1, 0.2, 0.4] {
        let r = record(&bench_model(35.0, degree), &options(NoiseSpec::Off));
        for c in &r.channels {
            let a = |f| line_amplitude(&c.samples, r.sample_rate_hz, f);
            let sb: Vec<String> = (-3..=3)
                .map(|j| format!("{:.2e}", a(f_m2 + j as f64 * f_s2)))
                .collect();
            eprintln!(
                "alpha {degree} {}: fm1 {:.3e} 2fm1 {:.3e} fm2 {:.3e} 2fm2 {:.3e}; fm2+j fs2 (j=-3..3) {}",
                c.name,
                a(f_m1),
                a(2.0 * f_m1),
                a(f_m2),
                a(2.0 * f_m2),
                sb.join(" ")
            );
        }
    }
    eprintln!(
        "noise floor per bin for sensor noise {} m/s^2: {:.3e}",
        sensor.noise_rms_m_per_s2,
        hann_noise_floor(sensor.noise_rms_m_per_s2, 25600)
    );
}

/// Diagnostic for the notes: effect of the internal rate and the tolerance
/// on the noise-free bench recording (max difference over rms, and the
/// mesh-line and first-sideband amplitudes).
#[test]
#[ignore]
fn bench_point_rate_and_tolerance_effect() {
    let f_s2 = 35.0 / 60.0 * 25.0 / 60.0;
    let f_m1 = 35.0 / 60.0 * 25.0;
    let f_m2 = 45.0 * f_s2;
    for degree in [0.0, 0.4] {
        let m = bench_model(35.0, degree);
        let run = |factor: usize, rtol: f64| {
            let mut o = options(NoiseSpec::Off);
            o.internal_rate_factor = factor;
            o.rtol = rtol;
            o.edge_averaging = std::env::var("NO_EDGE_AVERAGING").is_err();
            let sensor = Gearbox::seed_bench().sensor.unwrap();
            let t = std::time::Instant::now();
            let s = RecordingPlan::new(&sensor, &o)
                .unwrap()
                .run(&m, "x")
                .unwrap();
            (s.recording, s.stats, t.elapsed().as_secs_f64())
        };
        let (reference, _, _) = run(64, 1e-10);
        let y_ref = &reference.channels[1].samples;
        let rms = (y_ref.iter().map(|v| v * v).sum::<f64>() / y_ref.len() as f64).sqrt();
        let lines =
            |y: &[f64]| [f_m1, f_m2, f_m2 + f_s2, f_m2 - f_s2].map(|f| line_amplitude(y, 512.0, f));
        let l_ref = lines(y_ref);
        for (factor, rtol) in [
            (32, 1e-10),
            (16, 1e-10),
            (8, 1e-10),
            (4, 1e-10),
            (16, 1e-8),
            (16, 1e-6),
            (16, 1e-5),
            (16, 1e-4),
            (8, 1e-5),
        ] {
            let (r, st, secs) = run(factor, rtol);
            let y = &r.channels[1].samples;
            let err = y
                .iter()
                .zip(y_ref)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let l = lines(y);
            let rel: Vec<String> = l
                .iter()
                .zip(&l_ref)
                .map(|(a, b)| format!("{:.1e}", (a - b).abs() / b))
                .collect();
            eprintln!(
                "alpha {degree} factor {factor} rtol {rtol:e}: max |dy| / rms {:.2e}; line rel err (fm1 fm2 fm2+fs2 fm2-fs2) {}; {} steps; {secs:.3} s",
                err / rms,
                rel.join(" "),
                st.accepted_steps
            );
        }
    }
}

/// The default recording (periodic shortcut) against the full integration
/// (`periodic_shortcut: false`, what the committed fixtures are made with)
/// at the bench point, noise off, 12 s (the faulty forcing period is 4.1 s,
/// so the shortcut tiles from ~4.4 s): within 1e-4 m/s^2 (measured 50 s:
/// 3.8e-6 healthy, 1.4e-5 faulty; the bench noise is 0.005 m/s^2), and
/// only the shortcut's files say so in their metadata.
#[test]
fn periodic_shortcut_recording_matches_the_full_integration() {
    for degree in [0.0, 0.4] {
        let m = bench_model(35.0, degree);
        let mut o = options(NoiseSpec::Off);
        o.duration_s = 12.0;
        assert!(o.periodic_shortcut, "on by default");
        let fast = record(&m, &o);
        o.periodic_shortcut = false;
        let full = record(&m, &o);
        let diff = fast
            .channels
            .iter()
            .zip(&full.channels)
            .flat_map(|(a, b)| a.samples.iter().zip(&b.samples).map(|(p, q)| (p - q).abs()))
            .fold(0.0, f64::max);
        eprintln!("degree {degree}: shortcut vs full max {diff:.2e} m/s^2");
        assert!(diff < 1e-4, "degree {degree}: {diff} m/s^2");
        assert_eq!(metadata(&fast, "periodic_shortcut"), "true");
        assert!(full.metadata.iter().all(|(k, _)| k != "periodic_shortcut"));
    }
}

/// Diagnostic for the notes: CPU time (not wall time: the machine is
/// shared) of one 50 s bench-point recording, from /proc/thread-self/stat
/// (utime + stime, clock ticks of 10 ms) over 20 runs.
#[test]
#[ignore]
fn bench_point_cpu_time() {
    fn cpu_ticks() -> u64 {
        let s = std::fs::read_to_string("/proc/thread-self/stat").unwrap();
        let rest = &s[s.rfind(')').unwrap() + 2..];
        let f: Vec<&str> = rest.split_whitespace().collect();
        f[11].parse::<u64>().unwrap() + f[12].parse::<u64>().unwrap()
    }
    let sensor = Gearbox::seed_bench().sensor.unwrap();
    for (degree, factor, rtol) in [
        (0.0, 8, 1e-6),
        (0.4, 8, 1e-6),
        (0.0, 8, 1e-5),
        (0.4, 8, 1e-5),
        (0.0, 16, 1e-6),
        (0.4, 16, 1e-6),
    ] {
        let m = bench_model(35.0, degree);
        let o = BenchRecordingOptions {
            internal_rate_factor: factor,
            rtol,
            ..BenchRecordingOptions::default()
        };
        let plan = RecordingPlan::new(&sensor, &o).unwrap();
        let t0 = cpu_ticks();
        let runs = 20;
        for _ in 0..runs {
            std::hint::black_box(plan.run(&m, "x").unwrap());
        }
        let ms = (cpu_ticks() - t0) as f64 * 10.0 / runs as f64;
        eprintln!(
            "alpha {degree} factor {factor} rtol {rtol:e}: {ms:.1} ms CPU per 50 s recording"
        );
    }
}
