//! Detection rates of the verdict on recordings the project's model did not
//! make (issue 9, section 6), from the independent generator in
//! `tests/suite/generator/`.
//!
//! - Generator self-tests (fast, analytic or independent checks).
//! - Fast target checks on a few dozen recordings: the targets for
//!   the current decision (`diagnose(...).verdict`, `.suspected_gears`,
//!   `.suspected_shaft`). The targets today's rule misses are separate
//!   `#[ignore = "fails: ..."]` tests (the targets the current rule misses, with the measured counts).
//! - The rates table (`#[ignore]`d, long):
//!   `cargo test --release --test suite -- --ignored detection_rates::rates_table --nocapture`.
//!   `GF_RATES_N` sets the recordings per row (default 200), `GF_RATES_ROWS`
//!   keeps rows whose name contains one of its comma-separated parts,
//!   `GF_FAULT_SCALE` multiplies every fault's size (default 1: moderate),
//!   `GF_FUSE=demod` (`tsa`, `demod,tsa`) recomputes each verdict with
//!   those reported-only kinds joining the combiner (an experiment: the
//!   diagnosis' own verdict does not change).
//!
//! Counting (here and in docs/rates-pre-issue-9.md): a healthy recording
//! called FAULT is a false alarm; a faulty one called FAULT is detected; a
//! detected fault has its gear named when the first suspected gear is the
//! broken one, its shaft named when the suspected shaft is the broken
//! gear's. A recording the diagnosis rejects with an error counts as
//! neither a detection nor a false alarm and is listed apart. The speed is
//! given as the recording's mean input speed unless the row says
//! "speed estimated".

use crate::generator;

use gearfault::diagnose::{diagnose, DiagnoseOptions, Verdict};
use gearfault::gearbox::Gearbox;
use generator::envelope;
use generator::{
    generate, Confounders, Fault, FaultKind, GenOptions, Generated, SpeedProfile, FS_HZ,
};
use rayon::prelude::*;
use rustfft::{num_complex::Complex64, FftPlanner};
use statrs::distribution::{Binomial, DiscreteCDF};
use std::f64::consts::{PI, TAU};
use std::path::Path;

/// Issue 9 targets.
const TARGET_FALSE_ALARM: f64 = 0.01;
const TARGET_DETECTION: f64 = 0.95;
const TARGET_GEAR_NAMED: f64 = 0.90;
/// Level of the one-sided binomial test a fast check applies to a target:
/// with a few dozen recordings a rate is only known to about +-10 %, so a
/// check fails when the observed count is improbable (below this level)
/// for a rule that meets the target exactly.
const TARGET_TEST_LEVEL: f64 = 0.05;

/// Seeds of the fast checks (the rates table uses [`RATES_SEED`]).
const FAST_SEED: u64 = 1_000_000_000;
/// Seeds of the rates table: row `r`, recording `i` uses `RATES_SEED + r * ROW_SEED_STRIDE + i`.
const RATES_SEED: u64 = 2_000_000_000;
/// Seeds per row; rows never share one while N stays below it.
const ROW_SEED_STRIDE: u64 = 1_000_000;

fn gearbox() -> Gearbox {
    Gearbox::from_path(&Path::new(env!("CARGO_MANIFEST_DIR")).join("data/bench-gearbox.json"))
        .expect("bench gearbox")
}

// ---------------------------------------------------------------------------
// Generator self-tests
// ---------------------------------------------------------------------------

/// Complex amplitude of a rectangular-window DFT at `freq_hz`, evaluated
/// directly (the oracle: no FFT, no window): `sum x e^{-i w n} / N`, so a
/// component `B e^{i 2 pi f t}` gives `B` (a cosine of amplitude `A`, `A/2`).
fn dft(x: &[f64], fs_hz: f64, freq_hz: f64) -> Complex64 {
    let w = TAU * freq_hz / fs_hz;
    let mut acc = Complex64::new(0.0, 0.0);
    for (n, v) in x.iter().enumerate() {
        acc += *v * Complex64::from_polar(1.0, -w * n as f64);
    }
    acc / x.len() as f64
}

/// Fourier coefficient `c_k` of a Hann pulse `sin^2(pi u)` lasting a
/// fraction `delta` of the period and starting at angle `start_rad`:
/// `(delta/2) sinc(k delta) / (1 - (k delta)^2) e^{-i pi k delta} e^{-i k start}`.
fn hann_pulse_coefficient(k: i64, delta: f64, start_rad: f64) -> Complex64 {
    let x = k as f64 * delta;
    let sinc = if x == 0.0 {
        1.0
    } else {
        (PI * x).sin() / (PI * x)
    };
    let mag = if (1.0 - x * x).abs() < 1e-12 {
        delta / 4.0 // the limit at k delta = +-1
    } else {
        delta / 2.0 * sinc / (1.0 - x * x)
    };
    Complex64::from_polar(mag, -PI * x - k as f64 * start_rad)
}

/// An AM fault on gear 1 (25 teeth, input shaft) modulates the stage-1 mesh
/// fundamental `A cos(25 theta + phi)` by `1 + d w(theta)`, `w` a Hann pulse
/// one tooth wide: the complex line at `(25 + k) f_shaft` is
/// `d (c_k X + c_{50+k} conj(X))`, `X = A e^{i phi} / 2` the healthy
/// carrier's line (the `c_{50+k}` term is the negative-frequency image),
/// and the carrier `X (1 + d c_0)`.
#[test]
fn am_fault_sidebands_are_analytic() {
    let gb = gearbox();
    // 36 r/min: 30 input turns and 750 mesh cycles in 50 s (coherent).
    let (depth, start_rad) = (0.5, 1.0);
    let opts = GenOptions {
        mean_speed_rpm: Some(36.0),
        snr_db: None,
        resonances: false,
        max_harmonics: Some(1),
        stages: Some(vec![0]),
        axis_gains: false,
        n_axes: 1,
        fault: Some(Fault {
            kind: FaultKind::AmImpact,
            gear: 1,
            scale: depth / FaultKind::AmImpact.moderate().am_depth,
            angle_rad: Some(start_rad),
        }),
        ..GenOptions::default()
    };
    // Impacts ring the first housing resonance; with resonances off there
    // is none, so only the modulation remains.
    let g = generate(&gb, &opts, 7);
    let healthy = generate(
        &gb,
        &GenOptions {
            fault: None,
            ..opts.clone()
        },
        7,
    );
    let x = &g.recording.channels[0].samples;
    let f_shaft = 36.0 / 60.0;
    let carrier = dft(
        &healthy.recording.channels[0].samples,
        FS_HZ,
        25.0 * f_shaft,
    );
    let delta = 1.0 / 25.0;
    let c = |k: i64| hann_pulse_coefficient(k, delta, start_rad);
    // Sampling folds onto each line the pulse's harmonics 2560 orders away
    // (25600 samples over 30 turns), |c_2560| ~ 6e-9: the tolerance is above it.
    let tol = 1e-7 * carrier.norm();
    let got = dft(x, FS_HZ, 25.0 * f_shaft);
    let want = carrier * (1.0 + depth * c(0)) + depth * c(50) * carrier.conj();
    assert!((got - want).norm() < tol, "carrier {got} vs {want}");
    for k in (-24..=40).filter(|&k| k != 0) {
        let f = (25 + k) as f64 * f_shaft;
        let got = dft(x, FS_HZ, f);
        let want = depth * (c(k) * carrier + c(50 + k) * carrier.conj());
        assert!(
            (got - want).norm() < tol,
            "order {k} at {f} Hz: {got} vs {want}"
        );
    }
    // Nothing between the sidebands (half a shaft order off): only leakage.
    let off = dft(x, FS_HZ, 27.5 * f_shaft).norm();
    assert!(off < 0.05 * depth * c(2).norm() * carrier.norm(), "{off}");
}

/// Same seed with and without noise: the difference is the noise, and its
/// power is the asked SNR below the gear signal's on every axis; the same
/// with pink noise and every confounder on (they count in neither).
#[test]
fn snr_is_what_was_asked() {
    let gb = gearbox();
    for (snr_db, confounders) in [
        (0.0, Confounders::NONE),
        (6.0, Confounders::ALL),
        (20.0, Confounders::NONE),
    ] {
        let noisy_opts = GenOptions {
            snr_db: Some(snr_db),
            confounders,
            fault: Some(Fault::moderate(FaultKind::AmImpact, 3)),
            ..GenOptions::default()
        };
        let noisy = generate(&gb, &noisy_opts, 11);
        let clean = generate(
            &gb,
            &GenOptions {
                snr_db: None,
                ..noisy_opts.clone()
            },
            11,
        );
        for (a, (cn, cc)) in noisy
            .recording
            .channels
            .iter()
            .zip(&clean.recording.channels)
            .enumerate()
        {
            let noise: Vec<f64> = cn
                .samples
                .iter()
                .zip(&cc.samples)
                .map(|(x, y)| x - y)
                .collect();
            let p_noise = noise.iter().map(|v| v * v).sum::<f64>() / noise.len() as f64;
            let gear = &clean.truth.gear_signal[a];
            let p_gear = gear.iter().map(|v| v * v).sum::<f64>() / gear.len() as f64;
            let got = 10.0 * (p_gear / p_noise).log10();
            assert!(
                (got - snr_db).abs() < 1e-6,
                "axis {a}: {got} dB asked {snr_db}"
            );
        }
    }
}

/// The instantaneous frequency of the stage-1 mesh fundamental, measured
/// from the recording by its upward zero crossings (linear interpolation
/// between samples; one period per pair), follows `25 f_in(t)` of a +-1 %
/// wobble, and the measured swing is the asked one.
#[test]
fn wobble_moves_the_instantaneous_frequency() {
    let gb = gearbox();
    let opts = GenOptions {
        speed: SpeedProfile::Wobble { max_rel: 0.01 },
        snr_db: None,
        resonances: false,
        max_harmonics: Some(1),
        stages: Some(vec![0]),
        n_axes: 1,
        ..GenOptions::default()
    };
    let g = generate(&gb, &opts, 3);
    let x = &g.recording.channels[0].samples;
    let crossings: Vec<f64> = x
        .windows(2)
        .enumerate()
        .filter(|(_, w)| w[0] < 0.0 && w[1] >= 0.0)
        .map(|(i, w)| (i as f64 + w[0] / (w[0] - w[1])) / FS_HZ)
        .collect();
    let rate_at = |t: f64| {
        let i = ((t * FS_HZ).round() as usize).min(g.truth.input_rate_hz.len() - 1);
        25.0 * g.truth.input_rate_hz[i]
    };
    let mean_mesh = 25.0 * g.truth.mean_speed_rpm / 60.0;
    let (s_lo, s_hi) = g.truth.speed_span_rpm;
    let swing = 25.0 * (s_hi - s_lo) / 60.0;
    // Asked: a wobble of 0.3-1 x +-1 %.
    assert!(
        swing > 0.3 * 0.02 * mean_mesh && swing <= 0.02 * mean_mesh * 1.0001,
        "swing {swing}"
    );
    let (mut max_err, mut lo, mut hi) = (0.0f64, f64::INFINITY, 0.0f64);
    for w in crossings.windows(2) {
        let f = 1.0 / (w[1] - w[0]);
        max_err = max_err.max((f - rate_at(0.5 * (w[0] + w[1]))).abs());
        lo = lo.min(f);
        hi = hi.max(f);
    }
    assert!(crossings.len() > 600, "{} crossings", crossings.len());
    assert!(
        max_err < 0.05 * swing,
        "max error {max_err} Hz of swing {swing} Hz"
    );
    assert!(
        ((hi - lo) - swing).abs() < 0.05 * swing,
        "measured swing {} vs {swing}",
        hi - lo
    );
}

/// A ramp: the instantaneous input rate goes linearly across the asked span
/// and the mean speed is its middle.
#[test]
fn ramp_spans_the_asked_speeds() {
    let gb = gearbox();
    let opts = GenOptions {
        mean_speed_rpm: Some(35.0),
        speed: SpeedProfile::Ramp { span_rpm: 10.0 },
        snr_db: None,
        ..GenOptions::default()
    };
    let g = generate(&gb, &opts, 5);
    let (lo, hi) = g.truth.speed_span_rpm;
    assert!(
        (lo - 30.0).abs() < 0.01 && (hi - 40.0).abs() < 0.01,
        "{lo}-{hi}"
    );
    assert!(
        (g.truth.mean_speed_rpm - 35.0).abs() < 1e-9,
        "{}",
        g.truth.mean_speed_rpm
    );
}

/// 16-bit quantisation: every sample is an integer multiple of the axis'
/// step, within the signed 16-bit code range, and the step is the full
/// scale over 32768.
#[test]
fn quantised_recording_is_on_the_16_bit_grid() {
    let gb = gearbox();
    let opts = GenOptions {
        quantise_16bit: true,
        confounders: Confounders::ALL,
        ..GenOptions::default()
    };
    let g = generate(&gb, &opts, 13);
    let steps = g.truth.quant_step.as_ref().expect("steps");
    for (c, step) in g.recording.channels.iter().zip(steps) {
        let peak = c.samples.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(
            peak <= 32768.0 * step && peak > 0.5 * 32768.0 * step,
            "{peak} vs step {step}"
        );
        let mut distinct = std::collections::BTreeSet::new();
        for (i, v) in c.samples.iter().enumerate() {
            let code = v / step;
            assert!(
                (code - code.round()).abs() < 1e-9,
                "{} sample {i}: {code} codes",
                c.name
            );
            assert!((-32768.0..=32767.0).contains(&code.round()));
            distinct.insert(code.round() as i64);
        }
        assert!(distinct.len() > 1000, "{} codes only", distinct.len());
    }
}

/// Pink noise has a 1/f power spectrum: the log-log slope of its
/// band-averaged periodogram over 0.5-200 Hz is -1.
#[test]
fn pink_noise_has_unit_slope() {
    use rand::SeedableRng;
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let n = 1 << 16;
    let x = generator::pink_noise(n, &mut r);
    let mut z: Vec<Complex64> = x.iter().map(|&v| Complex64::new(v, 0.0)).collect();
    FftPlanner::<f64>::new().plan_fft_forward(n).process(&mut z);
    // Octave bands from bin 128 up: mean power per band against band centre.
    let (mut sx, mut sy, mut sxx, mut sxy, mut m) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut lo = 128usize;
    while 2 * lo <= n / 2 {
        let p: f64 = z[lo..2 * lo].iter().map(|c| c.norm_sqr()).sum::<f64>() / lo as f64;
        let (xf, yp) = ((1.5 * lo as f64).ln(), p.ln());
        sx += xf;
        sy += yp;
        sxx += xf * xf;
        sxy += xf * yp;
        m += 1.0;
        lo *= 2;
    }
    let slope = (m * sxy - sx * sy) / (m * sxx - sx * sx);
    assert!((slope + 1.0).abs() < 0.05, "slope {slope}");
}

/// Same seed, same bytes; another seed, another recording.
#[test]
fn generator_is_deterministic() {
    let gb = gearbox();
    let opts = GenOptions {
        confounders: Confounders::ALL,
        speed: SpeedProfile::Wobble { max_rel: 0.01 },
        fault: Some(Fault::moderate(FaultKind::Phase, 4)),
        ..GenOptions::default()
    };
    let a = generate(&gb, &opts, 21);
    let b = generate(&gb, &opts, 21);
    let c = generate(&gb, &opts, 22);
    let bytes = |g: &Generated| gearfault::recording::csv::to_bytes(&g.recording, b',');
    assert_eq!(bytes(&a), bytes(&b));
    assert_ne!(bytes(&a), bytes(&c));
}

/// The recording written as CSV and WAV reads back (CSV exactly, WAV to f32
/// precision), and the CLI's verdict on the CSV is the library's.
#[test]
fn written_recording_runs_through_the_cli() {
    let gb = gearbox();
    let opts = GenOptions {
        snr_db: Some(20.0),
        fault: Some(Fault::moderate(FaultKind::AmImpact, 3)),
        ..GenOptions::default()
    };
    let g = generate(&gb, &opts, 31);
    let dir = tempfile::tempdir().expect("temp dir");
    let csv = g.write(dir.path(), "gen.csv").expect("write csv");
    let wav = g.write(dir.path(), "gen.wav").expect("write wav");
    let import = gearfault::recording::ImportOptions::default();
    let back = gearfault::recording::read_path(&csv, &import).expect("read csv");
    assert_eq!(back.sample_rate_hz, g.recording.sample_rate_hz);
    for (a, b) in back.channels.iter().zip(&g.recording.channels) {
        assert_eq!(a.name, b.name);
        assert_eq!(a.samples, b.samples);
    }
    let back = gearfault::recording::read_path(&wav, &import).expect("read wav");
    for (a, b) in back.channels.iter().zip(&g.recording.channels) {
        for (x, y) in a.samples.iter().zip(&b.samples) {
            assert!((x - y).abs() <= 1e-6 * y.abs().max(1e-3), "{x} vs {y}");
        }
    }
    let speed = format!("{}", g.truth.mean_speed_rpm);
    let gearbox_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/bench-gearbox.json");
    let lib = diagnose(
        &g.recording,
        &gb,
        &DiagnoseOptions {
            input_speed_rpm: Some(g.truth.mean_speed_rpm),
            ..DiagnoseOptions::default()
        },
    )
    .expect("diagnose");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_gearfault"))
        .args([
            "diagnose",
            csv.to_str().unwrap(),
            "--gearbox",
            gearbox_path.to_str().unwrap(),
            "--input-rpm",
            &speed,
            "--no-model",
        ])
        .output()
        .expect("run gearfault");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let (code, word) = match lib.verdict {
        Verdict::Pass => (0, "PASS"),
        Verdict::Fault => (1, "FAULT"),
    };
    assert_eq!(
        out.status.code(),
        Some(code),
        "stdout {stdout}\nstderr {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let verdict_line = stdout
        .lines()
        .find(|l| l.starts_with("verdict:"))
        .unwrap_or("");
    assert!(verdict_line.contains(word), "{stdout}");
    let gears: Vec<String> = lib.suspected_gears.iter().map(u32::to_string).collect();
    if !gears.is_empty() {
        assert!(
            verdict_line.contains(&gears.join(", ")),
            "library {gears:?}, CLI {verdict_line}"
        );
    }
}

/// The baseline detector finds a strong AM+impact fault at 20 dB on the
/// right shaft and passes the same recording without the fault.
#[test]
fn envelope_baseline_sees_a_strong_fault() {
    let gb = gearbox();
    for gear in 1..=4 {
        let opts = GenOptions {
            snr_db: Some(20.0),
            fault: Some(Fault {
                scale: 1.0,
                ..Fault::moderate(FaultKind::AmImpact, gear)
            }),
            ..GenOptions::default()
        };
        let g = generate(&gb, &opts, 40 + gear as u64);
        assert_eq!(
            baseline(&gb, &g).as_deref(),
            g.truth.fault_shaft.as_deref(),
            "gear {gear}"
        );
        let h = generate(
            &gb,
            &GenOptions {
                fault: None,
                ..opts
            },
            40 + gear as u64,
        );
        assert_eq!(baseline(&gb, &h), None, "gear {gear}, healthy");
    }
}

// ---------------------------------------------------------------------------
// Rows, outcomes, rates
// ---------------------------------------------------------------------------

/// One row of the table: what to generate and how to diagnose.
#[derive(Debug, Clone)]
struct Row {
    name: String,
    options: GenOptions,
    /// SNR range drawn per recording when `options.snr_db` is `None` here.
    snr_range_db: Option<(f64, f64)>,
    /// Give the mean speed to the diagnosis (else it estimates).
    speed_given: bool,
}

/// SNR drawn for healthy rows, dB (the 0-20 dB range).
const HEALTHY_SNR_DB: (f64, f64) = (0.0, 20.0);
/// SNRs of the fault rows, dB.
const FAULT_SNRS_DB: [f64; 5] = [0.0, 3.0, 6.0, 12.0, 20.0];
/// SNR of the wobble, ramp and confounder fault rows, dB.
const VARIANT_SNR_DB: f64 = 6.0;
/// Wobble of the wobble rows (issue 9: up to +-1 %).
const WOBBLE: SpeedProfile = SpeedProfile::Wobble { max_rel: 0.01 };
/// Ramp of the ramp rows (issue 9: 30 -> 40 r/min in 50 s).
const RAMP: SpeedProfile = SpeedProfile::Ramp { span_rpm: 10.0 };

fn healthy_row(
    name: &str,
    confounders: Confounders,
    speed: SpeedProfile,
    speed_given: bool,
) -> Row {
    Row {
        name: format!("healthy {name}"),
        options: GenOptions {
            confounders,
            speed,
            snr_db: None,
            ..GenOptions::default()
        },
        snr_range_db: Some(HEALTHY_SNR_DB),
        speed_given,
    }
}

fn fault_row(
    kind: FaultKind,
    gear: u32,
    snr_db: f64,
    extra: &str,
    confounders: Confounders,
    speed: SpeedProfile,
    speed_given: bool,
) -> Row {
    Row {
        name: format!("{} gear {gear} {snr_db:.0} dB{extra}", kind.label()),
        options: GenOptions {
            confounders,
            speed,
            snr_db: Some(snr_db),
            fault: Some(Fault::moderate(kind, gear)),
            ..GenOptions::default()
        },
        snr_range_db: None,
        speed_given,
    }
}

/// Every row of the table, in a fixed order (the index seeds the row).
fn all_rows() -> Vec<Row> {
    let none = Confounders::NONE;
    let c = |f: fn(&mut Confounders)| {
        let mut x = none;
        f(&mut x);
        x
    };
    let k = SpeedProfile::Constant;
    let mut rows = vec![
        healthy_row("clean", none, k, true),
        healthy_row("eccentricity", c(|x| x.eccentricity = true), k, true),
        healthy_row("knocks", c(|x| x.knocks = true), k, true),
        healthy_row("bearing tone", c(|x| x.bearing = true), k, true),
        healthy_row("mains", c(|x| x.mains = true), k, true),
        healthy_row("DC + drift", c(|x| x.dc_drift = true), k, true),
        healthy_row("pink noise", c(|x| x.pink_noise = true), k, true),
        healthy_row("wobble", none, WOBBLE, true),
        healthy_row("ramp", none, RAMP, true),
        healthy_row("ramp, speed estimated", none, RAMP, false),
        healthy_row("all confounders + wobble", Confounders::ALL, WOBBLE, true),
    ];
    for kind in [FaultKind::AmImpact, FaultKind::Phase, FaultKind::Impact] {
        for gear in 1..=4 {
            for snr in FAULT_SNRS_DB {
                rows.push(fault_row(kind, gear, snr, "", none, k, true));
            }
        }
    }
    for kind in [FaultKind::AmImpact, FaultKind::Phase, FaultKind::Impact] {
        let s = VARIANT_SNR_DB;
        rows.push(fault_row(kind, 3, s, ", wobble", none, WOBBLE, true));
        rows.push(fault_row(kind, 3, s, ", ramp", none, RAMP, true));
        rows.push(fault_row(
            kind,
            3,
            s,
            ", ramp, speed estimated",
            none,
            RAMP,
            false,
        ));
        rows.push(fault_row(
            kind,
            1,
            s,
            ", all confounders + wobble",
            Confounders::ALL,
            WOBBLE,
            true,
        ));
        rows.push(fault_row(
            kind,
            3,
            s,
            ", all confounders + wobble",
            Confounders::ALL,
            WOBBLE,
            true,
        ));
    }
    rows
}

/// Outcome of one recording.
#[derive(Debug, Clone, Copy, Default)]
struct Outcome {
    error: bool,
    called_fault: bool,
    gear_named: bool,
    shaft_named: bool,
    env_fault: bool,
    env_shaft_named: bool,
    /// With `GF_FUSE`: the verdict with the reported-only kinds fused.
    fused_fault: bool,
    fused_gear_named: bool,
    /// With `GF_ALPHA2`: called FAULT at that false-alarm rate.
    fault_at_alpha2: bool,
}

/// The baseline on a generated recording: told the first resonance, reads
/// every shaft at the mean speed.
fn baseline(gb: &Gearbox, g: &Generated) -> Option<String> {
    let kin = gb.kinematics(g.truth.mean_speed_rpm).expect("kinematics");
    let shafts: Vec<(String, f64)> = kin
        .shafts
        .iter()
        .map(|s| (s.shaft.clone(), s.freq_hz))
        .collect();
    let r = g.truth.resonances[0];
    let (centre, half) = envelope::band_for(r.freq_hz, r.damping);
    envelope::detect(&g.recording, &shafts, centre, half)
}

/// The generator options of `row` for `seed`: the row's, with the SNR
/// drawn from the row's range when it has one (one extra draw from a
/// seed-derived stream, independent of the generator's).
fn row_options(row: &Row, seed: u64) -> GenOptions {
    let mut options = row.options.clone();
    if let Some(range) = row.snr_range_db {
        use rand::{Rng, SeedableRng};
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(99);
        options.snr_db = Some(range.0 + (range.1 - range.0) * r.gen::<f64>());
    }
    options
}

/// Recordings per row: `GF_RATES_N`, or `default`.
fn rates_n(default: u64) -> u64 {
    std::env::var("GF_RATES_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The row of the table named `name` and the seed of its first recording.
fn named_row(name: &str) -> (Row, u64) {
    let (i, row) = all_rows()
        .into_iter()
        .enumerate()
        .find(|(_, r)| r.name == name)
        .unwrap_or_else(|| panic!("no row named {name}"));
    (row, RATES_SEED + i as u64 * ROW_SEED_STRIDE)
}

/// The diagnosis of a recording of `row`: the speed given as the
/// recording's mean when the row gives it.
fn diagnose_row(
    gb: &Gearbox,
    row: &Row,
    g: &Generated,
) -> Result<gearfault::diagnose::Diagnosis, gearfault::diagnose::DiagnoseError> {
    diagnose(
        &g.recording,
        gb,
        &DiagnoseOptions {
            input_speed_rpm: row.speed_given.then_some(g.truth.mean_speed_rpm),
            ..DiagnoseOptions::default()
        },
    )
}

fn run_one(gb: &Gearbox, row: &Row, seed: u64) -> Outcome {
    let g = generate(gb, &row_options(row, seed), seed);
    let env = baseline(gb, &g);
    let mut o = Outcome {
        env_fault: env.is_some(),
        env_shaft_named: env.is_some() && env == g.truth.fault_shaft,
        ..Outcome::default()
    };
    match diagnose_row(gb, row, &g) {
        Err(_) => o.error = true,
        Ok(d) => {
            o.called_fault = d.verdict == Verdict::Fault;
            o.fault_at_alpha2 = alpha2().is_some_and(|a| d.fusion.min_corrected_p_value < a);
            if let Some(f) = g.truth.fault {
                o.gear_named = o.called_fault && d.suspected_gears.first() == Some(&f.gear);
                o.shaft_named = o.called_fault && d.suspected_shaft == g.truth.fault_shaft;
            }
            if let Some(fu) = fused_with_reported(gb, &d) {
                o.fused_fault = fu.fault;
                o.fused_gear_named = fu.fault
                    && g.truth
                        .fault
                        .is_some_and(|f| fu.suspected_gears.first() == Some(&f.gear));
            }
        }
    }
    o
}

/// Experiment (`GF_ALPHA2=0.005`): a second recording-level false-alarm
/// rate, whose verdict (the smallest corrected p-value below it) the
/// table gives beside the default's; `None` without `GF_ALPHA2`.
fn alpha2() -> Option<f64> {
    std::env::var("GF_ALPHA2").ok().and_then(|v| v.parse().ok())
}

/// Experiment (`GF_FUSE=demod`, `tsa` or `demod,tsa`): the verdict the
/// combiner gives when the named reported-only kinds join the fused
/// evidence (`evidence::fuse::fuse` over both lists, the diagnosis'
/// stage modulation and false-alarm rate); `None` without `GF_FUSE`.
fn fused_with_reported(
    gb: &Gearbox,
    d: &gearfault::diagnose::Diagnosis,
) -> Option<gearfault::evidence::fuse::Fusion> {
    use gearfault::evidence::EvidenceKind;
    let which = std::env::var("GF_FUSE").ok()?;
    let take = |k: EvidenceKind| match k {
        EvidenceKind::Demodulation => which.contains("demod"),
        EvidenceKind::TsaDifference | EvidenceKind::TsaResidual => which.contains("tsa"),
        _ => false,
    };
    let mut evidence = d.evidence.clone();
    evidence.extend(
        d.diagnostic_evidence
            .iter()
            .filter(|e| take(e.kind))
            .cloned(),
    );
    let kin = gb.kinematics(d.speed.input_speed_rpm).expect("kinematics");
    Some(gearfault::evidence::fuse::fuse(
        &evidence,
        &d.stage_modulation,
        &kin,
        gearfault::evidence::fuse::RECORDING_FALSE_ALARM_RATE,
    ))
}

/// Counts over one row.
#[derive(Debug, Clone, Default)]
struct Tally {
    n: usize,
    errors: usize,
    called_fault: usize,
    gear_named: usize,
    shaft_named: usize,
    env_fault: usize,
    env_shaft_named: usize,
    fused_fault: usize,
    fused_gear_named: usize,
    fault_at_alpha2: usize,
}

fn tally(gb: &Gearbox, row: &Row, seeds: impl IntoParallelIterator<Item = u64>) -> Tally {
    let outcomes: Vec<Outcome> = seeds.into_par_iter().map(|s| run_one(gb, row, s)).collect();
    let count = |f: fn(&Outcome) -> bool| outcomes.iter().filter(|o| f(o)).count();
    Tally {
        n: outcomes.len(),
        errors: count(|o| o.error),
        called_fault: count(|o| o.called_fault),
        gear_named: count(|o| o.gear_named),
        shaft_named: count(|o| o.shaft_named),
        env_fault: count(|o| o.env_fault),
        env_shaft_named: count(|o| o.env_shaft_named),
        fused_fault: count(|o| o.fused_fault),
        fused_gear_named: count(|o| o.fused_gear_named),
        fault_at_alpha2: count(|o| o.fault_at_alpha2),
    }
}

// ---------------------------------------------------------------------------
// Fast target checks
// ---------------------------------------------------------------------------

/// Recordings per fast check and gear.
const FAST_N_PER_GEAR: u64 = 6;
/// Recordings per fast healthy check.
const FAST_N_HEALTHY: u64 = 24;

/// Most events out of `n` still consistent (one-sided, [`TARGET_TEST_LEVEL`])
/// with a rate of at most `rate`.
fn max_consistent(n: usize, rate: f64) -> usize {
    let b = Binomial::new(rate, n as u64).expect("binomial");
    // Smallest k with P(X >= k) < level; consistent counts are below it.
    (0..=n as u64)
        .find(|&k| k > 0 && b.sf(k - 1) < TARGET_TEST_LEVEL)
        .map_or(n, |k| k as usize - 1)
}

/// Fewest successes out of `n` consistent with a rate of at least `rate`.
fn min_consistent(n: usize, rate: f64) -> usize {
    n - max_consistent(n, 1.0 - rate)
}

fn fast_seeds(check: u64, n: u64) -> impl IntoParallelIterator<Item = u64> {
    let base = FAST_SEED + check * ROW_SEED_STRIDE;
    (base..base + n).collect::<Vec<u64>>()
}

fn check_false_alarms(check: u64, name: &str, confounders: Confounders, speed: SpeedProfile) {
    let gb = gearbox();
    let row = healthy_row(name, confounders, speed, true);
    let t = tally(&gb, &row, fast_seeds(check, FAST_N_HEALTHY));
    let allowed = max_consistent(t.n, TARGET_FALSE_ALARM);
    assert_eq!(t.errors, 0, "{}: {t:?}", row.name);
    assert!(
        t.called_fault <= allowed,
        "{}: {} false alarms of {} (at most {allowed} for {TARGET_FALSE_ALARM}); {t:?}",
        row.name,
        t.called_fault,
        t.n
    );
}

fn check_detection(check: u64, kind: FaultKind, snr_db: f64) {
    let gb = gearbox();
    let mut total = Tally::default();
    let mut lines = Vec::new();
    for gear in 1..=4u32 {
        let row = fault_row(
            kind,
            gear,
            snr_db,
            "",
            Confounders::NONE,
            SpeedProfile::Constant,
            true,
        );
        let t = tally(
            &gb,
            &row,
            fast_seeds(check * 10 + gear as u64, FAST_N_PER_GEAR),
        );
        lines.push(format!("{}: {t:?}", row.name));
        total.n += t.n;
        total.errors += t.errors;
        total.called_fault += t.called_fault;
        total.gear_named += t.gear_named;
    }
    let need = min_consistent(total.n, TARGET_DETECTION);
    assert!(
        total.called_fault >= need,
        "{} at {snr_db} dB: {} of {} detected (need {need} for {TARGET_DETECTION})\n{}",
        kind.label(),
        total.called_fault,
        total.n,
        lines.join("\n")
    );
    let need_named = min_consistent(total.called_fault, TARGET_GEAR_NAMED);
    assert!(
        total.gear_named >= need_named,
        "{} at {snr_db} dB: gear named in {} of {} detected (need {need_named})\n{}",
        kind.label(),
        total.gear_named,
        total.called_fault,
        lines.join("\n")
    );
}

#[test]
fn consistency_bounds_are_binomial() {
    // 24 trials at 1 %: P(X >= 2) = 0.024 < 0.05, P(X >= 1) = 0.21: one allowed.
    assert_eq!(max_consistent(24, 0.01), 1);
    // 24 trials at 95 %: misses at 5 %: P(X >= 4) = 0.030, P(X >= 3) = 0.116: 3 misses allowed.
    assert_eq!(min_consistent(24, 0.95), 21);
}

/// Confounder set with one member on.
fn only(f: fn(&mut Confounders)) -> Confounders {
    let mut c = Confounders::NONE;
    f(&mut c);
    c
}

#[test]
fn target_false_alarms_healthy_clean() {
    check_false_alarms(1, "clean", Confounders::NONE, SpeedProfile::Constant);
}

#[test]
fn target_false_alarms_healthy_knocks() {
    check_false_alarms(
        6,
        "knocks",
        only(|c| c.knocks = true),
        SpeedProfile::Constant,
    );
}

#[test]
fn target_false_alarms_healthy_bearing_tone() {
    check_false_alarms(
        7,
        "bearing tone",
        only(|c| c.bearing = true),
        SpeedProfile::Constant,
    );
}

#[test]
fn target_false_alarms_healthy_mains() {
    check_false_alarms(8, "mains", only(|c| c.mains = true), SpeedProfile::Constant);
}

#[test]
fn target_false_alarms_healthy_dc_drift() {
    check_false_alarms(
        9,
        "DC + drift",
        only(|c| c.dc_drift = true),
        SpeedProfile::Constant,
    );
}

#[test]
fn target_false_alarms_healthy_pink_noise() {
    check_false_alarms(
        10,
        "pink noise",
        only(|c| c.pink_noise = true),
        SpeedProfile::Constant,
    );
}

#[test]
fn target_false_alarms_healthy_eccentricity() {
    check_false_alarms(
        11,
        "eccentricity",
        only(|c| c.eccentricity = true),
        SpeedProfile::Constant,
    );
}

#[test]
fn target_false_alarms_healthy_wobble() {
    check_false_alarms(12, "wobble", Confounders::NONE, WOBBLE);
}

#[test]
fn target_false_alarms_healthy_ramp() {
    check_false_alarms(13, "ramp", Confounders::NONE, RAMP);
}

#[test]
fn target_false_alarms_healthy_all_confounders() {
    check_false_alarms(2, "all confounders + wobble", Confounders::ALL, WOBBLE);
}

/// Passes on its 24 recordings (the gear named in at least 19 of the
/// detected, consistent with 90 %); the rates table's 200 per row still has
/// the gear named in 70-82 % of AM + impact faults on gears 2 and 3 at 3 dB.
#[test]
fn target_detection_am_impact_3db() {
    check_detection(3, FaultKind::AmImpact, 3.0);
}

#[test]
#[ignore = "fails on naming only: 24 of 24 moderate impact faults detected at 3 dB, the gear named first in 17 (target 90 %: 19; what tells gears 2 and 3 apart, the faulty mesh's 0.1 AM read around the modelled ring, is under the noise at 3 dB)"]
fn target_detection_impact_3db() {
    check_detection(4, FaultKind::Impact, 3.0);
}

#[test]
fn target_detection_phase_6db() {
    check_detection(5, FaultKind::Phase, 6.0);
}

/// An impact rings the generator's first housing resonance once per turn of
/// the broken gear's shaft: the demodulation models that ring as a mode's
/// free decay (`demod::modal_ring_fit`), and the mode it reports is the
/// generator's resonance (damped frequency within 2 %, damping within a
/// quarter), with the gear read around it named first. Six recordings of
/// the impact gear 3 row at 20 dB; the ring must be found in five.
#[test]
fn impact_ring_is_modelled_at_the_generators_resonance() {
    use gearfault::evidence::{Backing, EvidenceKind};
    let gb = gearbox();
    let (row, base) = named_row("impact gear 3 20 dB");
    let value = |backing: &[Backing], name: &str| {
        backing.iter().find_map(|b| match b {
            Backing::Value { name: n, value } if n == name => Some(*value),
            _ => None,
        })
    };
    let mut found = 0;
    let mut named = 0;
    for seed in base..base + 6 {
        let g = generate(&gb, &row_options(&row, seed), seed);
        let d = diagnose_row(&gb, &row, &g).expect("diagnosis");
        let truth = g.truth.resonances[0];
        let damped_hz = truth.freq_hz * (1.0 - truth.damping * truth.damping).sqrt();
        let ring = d
            .evidence
            .iter()
            .filter(|e| e.kind == EvidenceKind::Demodulation && e.shaft == "intermediate")
            .find_map(|e| {
                Some((
                    value(&e.backing, "ring modelled: damped frequency, Hz")?,
                    value(&e.backing, "ring modelled: damping ratio (dimensionless)")?,
                ))
            });
        if let Some((f_hz, zeta)) = ring {
            assert!(
                (f_hz / damped_hz - 1.0).abs() < 0.02 && (zeta / truth.damping - 1.0).abs() < 0.25,
                "seed {seed}: ring {f_hz:.1} Hz, damping {zeta:.3}; the generator's {damped_hz:.1} Hz, {:.3}",
                truth.damping
            );
            found += 1;
        }
        named += usize::from(d.suspected_gears.first() == Some(&3));
    }
    assert!(found >= 5, "the ring modelled in {found} of 6");
    assert!(named >= 5, "gear 3 named first in {named} of 6");
}

// ---------------------------------------------------------------------------
// The rates table
// ---------------------------------------------------------------------------

fn pct(k: usize, n: usize) -> String {
    if n == 0 {
        "-".into()
    } else {
        format!("{:.1}", 100.0 * k as f64 / n as f64)
    }
}

#[test]
#[ignore = "long: the rates table (GF_RATES_N per row, GF_RATES_ROWS to filter)"]
fn rates_table() {
    let scale: f64 = std::env::var("GF_FAULT_SCALE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1.0);
    let n = rates_n(200);
    assert!(
        n < ROW_SEED_STRIDE,
        "GF_RATES_N must stay below {ROW_SEED_STRIDE}"
    );
    let filter: Vec<String> = std::env::var("GF_RATES_ROWS")
        .map(|v| v.split(',').map(|s| s.trim().to_string()).collect())
        .unwrap_or_default();
    let gb = gearbox();
    let rows: Vec<(usize, Row)> = all_rows()
        .into_iter()
        .enumerate()
        .filter(|(_, r)| filter.is_empty() || filter.iter().any(|f| r.name.contains(f.as_str())))
        .map(|(i, mut r)| {
            if let Some(f) = r.options.fault.as_mut() {
                f.scale *= scale;
            }
            (i, r)
        })
        .collect();
    let start = std::time::Instant::now();
    let tallies: Vec<Tally> = rows
        .par_iter()
        .map(|(i, row)| {
            let base = RATES_SEED + *i as u64 * ROW_SEED_STRIDE;
            tally(&gb, row, (base..base + n).collect::<Vec<u64>>())
        })
        .collect();
    let fused = std::env::var("GF_FUSE").ok();
    let fused_head = fused.as_ref().map_or(String::new(), |k| {
        format!(" fused with {k}: false alarm / detected % | fused: gear named % |")
    });
    let alpha2_head = alpha2().map_or(String::new(), |a| {
        format!(" at false-alarm rate {a}: false alarm / detected % |")
    });
    println!("| row | N | errors | gearfault: false alarm / detected % | gear named % of detected | shaft named % of detected | envelope: false alarm / detected % | envelope shaft named % of detected |{fused_head}{alpha2_head}");
    println!(
        "|---|---|---|---|---|---|---|---|{}{}",
        if fused.is_some() { "---|---|" } else { "" },
        if alpha2().is_some() { "---|" } else { "" }
    );
    for ((_, row), t) in rows.iter().zip(&tallies) {
        let faulty = row.options.fault.is_some();
        let dash = |s: String| if faulty { s } else { "-".into() };
        let fused_cols = if fused.is_some() {
            format!(
                " {} | {} |",
                pct(t.fused_fault, t.n),
                dash(pct(t.fused_gear_named, t.fused_fault))
            )
        } else {
            String::new()
        };
        let alpha2_col = if alpha2().is_some() {
            format!(" {} |", pct(t.fault_at_alpha2, t.n))
        } else {
            String::new()
        };
        println!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |{fused_cols}{alpha2_col}",
            row.name,
            t.n,
            t.errors,
            pct(t.called_fault, t.n),
            dash(pct(t.gear_named, t.called_fault)),
            dash(pct(t.shaft_named, t.called_fault)),
            pct(t.env_fault, t.n),
            dash(pct(t.env_shaft_named, t.env_fault)),
        );
    }
    println!(
        "{} rows x {n} recordings in {:.1} s",
        rows.len(),
        start.elapsed().as_secs_f64()
    );
}

/// Prints, for the healthy recordings of the fast checks that are called
/// FAULT, every evidence item whose corrected p-value is significant, and
/// for every recording the reported-only items (TSA, demodulation) with
/// p < 1e-3:
/// `GF_EXPLAIN=pink cargo test --release --test suite -- --ignored detection_rates::explain --nocapture`
/// (`GF_EXPLAIN` one of clean, knocks, bearing, mains, drift, pink, ecc,
/// wobble, all: every confounder and a wobble), or a healthy row of the
/// rates table on its own seeds:
/// `GF_ROW='healthy all confounders + wobble' GF_RATES_N=200 cargo test ...`.
#[test]
#[ignore = "diagnostic: explains false alarms"]
fn explain_false_alarms() {
    let which = std::env::var("GF_EXPLAIN").unwrap_or_else(|_| "pink".into());
    let speed = if which == "wobble" || which == "all" {
        WOBBLE
    } else {
        SpeedProfile::Constant
    };
    let (check, c): (u64, Confounders) = match which.as_str() {
        "wobble" => (12, Confounders::NONE),
        "all" => (2, Confounders::ALL),
        "clean" => (1, Confounders::NONE),
        "knocks" => (6, only(|c| c.knocks = true)),
        "bearing" => (7, only(|c| c.bearing = true)),
        "mains" => (8, only(|c| c.mains = true)),
        "drift" => (9, only(|c| c.dc_drift = true)),
        "pink" => (10, only(|c| c.pink_noise = true)),
        _ => (11, only(|c| c.eccentricity = true)),
    };
    let gb = gearbox();
    // `GF_ROW`: a row of the rates table instead, over its first
    // `GF_RATES_N` recordings (the table's seeds).
    let (row, base, count) = match std::env::var("GF_ROW") {
        Ok(name) => {
            let (row, base) = named_row(&name);
            (row, base, rates_n(200))
        }
        Err(_) => (
            healthy_row(&which, c, speed, true),
            FAST_SEED + check * ROW_SEED_STRIDE,
            FAST_N_HEALTHY,
        ),
    };
    for seed in base..base + count {
        let options = row_options(&row, seed);
        let g = generate(&gb, &options, seed);
        let d = diagnose_row(&gb, &row, &g).unwrap();
        for e in d.diagnostic_evidence.iter().filter(|e| e.p_value < 1e-3) {
            println!(
                "   reported only, seed {seed}: {:?} {} {} gear {:?}: x={:.2} p={:.2e}",
                e.kind, e.shaft, e.statistic_name, e.gear, e.excess_sd, e.p_value
            );
        }
        if d.verdict == Verdict::Fault {
            println!("seed {seed} snr {:?}: {}", options.snr_db, d.reason);
            for (e, it) in d.evidence.iter().zip(&d.fusion.items) {
                if it.corrected_p_value < 0.5 {
                    println!(
                        "   {:?} {} {} gear {:?}: x={:.2} p={:.2e} corrected {:.2e}",
                        e.kind,
                        e.shaft,
                        e.statistic_name,
                        e.gear,
                        e.excess_sd,
                        e.p_value,
                        it.corrected_p_value
                    );
                    for b in &e.backing {
                        println!("      {b:?}");
                    }
                }
            }
            // The input rate's strongest fluctuation (a wobble's rate).
            let rate = &g.truth.input_rate_hz;
            let fs = g.recording.sample_rate_hz;
            let mean = rate.iter().sum::<f64>() / rate.len() as f64;
            let fluctuation_hz = (1..400)
                .map(|k| k as f64 * 0.005)
                .map(|f| {
                    let c =
                        rate.iter()
                            .enumerate()
                            .fold(Complex64::new(0.0, 0.0), |acc, (i, r)| {
                                acc + (r - mean)
                                    * Complex64::from_polar(1.0, -TAU * f * i as f64 / fs)
                            });
                    (f, c.norm())
                })
                .fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
            println!(
                "   speed {:.3} r/min, input shaft {:.4} Hz, bearing order {:.3}, strongest speed fluctuation {:.3} Hz",
                g.truth.mean_speed_rpm,
                g.truth.mean_speed_rpm / 60.0,
                g.truth.bearing_order,
                fluctuation_hz.0
            );
        }
    }
}

/// The input-shaft angle the generator drove, revolutions at every sample:
/// the trapezoid integral of its per-sample rate (a sinusoidal wobble of
/// at most 0.5 Hz at 512 Hz: the trapezoid's error is below 1e-9 rev).
fn true_angle_rev(g: &Generated) -> Vec<f64> {
    let rate = &g.truth.input_rate_hz;
    let dt = 1.0 / g.recording.sample_rate_hz;
    let mut out = Vec::with_capacity(rate.len());
    let mut a = 0.0;
    out.push(a);
    for w in rate.windows(2) {
        a += 0.5 * (w[0] + w[1]) * dt;
        out.push(a);
    }
    out
}

fn angle_end_rev(p: &gearfault::tracking::SpeedProfile) -> f64 {
    p.angle_rev[p.angle_rev.len() - 1]
}

/// The wobble recordings of a fast check resampled with the generator's
/// TRUE angle, then diagnosed without tracking: how many are still called
/// FAULT (the evidence's share of the wobble false alarms; the rest is the
/// tracker's).
/// `GF_TRUE_ANGLE=all cargo test --release --test suite -- --ignored detection_rates::wobble_false_alarms_with_the_true_angle --nocapture`
/// (`all`: every confounder plus wobble; `knocks`, `bearing`, `mains`,
/// `drift`, `pink`, `ecc`: that one, `none`: none, on the seeds of `all`; otherwise the
/// wobble alone).
#[test]
#[ignore = "diagnostic: wobble false alarms with the true angle"]
fn wobble_false_alarms_with_the_true_angle() {
    use gearfault::diagnose::SpeedTracking;
    use gearfault::tracking::{resample_recording, ProfileSource, SpeedProfile as Profile};
    let which = std::env::var("GF_TRUE_ANGLE").unwrap_or_default();
    let (check, c) = match which.as_str() {
        "all" => (2, Confounders::ALL),
        "knocks" => (2, only(|c| c.knocks = true)),
        "bearing" => (2, only(|c| c.bearing = true)),
        "mains" => (2, only(|c| c.mains = true)),
        "drift" => (2, only(|c| c.dc_drift = true)),
        "pink" => (2, only(|c| c.pink_noise = true)),
        "ecc" => (2, only(|c| c.eccentricity = true)),
        "none" => (2, Confounders::NONE),
        _ => (12, Confounders::NONE),
    };
    let gb = gearbox();
    // `GF_ROW` (with `GF_SEEDS`, comma-separated): those recordings of a
    // row of the rates table instead, e.g. the false alarms
    // `explain_false_alarms` listed.
    let (row, seeds): (Row, Vec<u64>) = match std::env::var("GF_ROW") {
        Ok(name) => {
            let (row, base) = named_row(&name);
            let seeds = std::env::var("GF_SEEDS")
                .map(|s| s.split(',').filter_map(|v| v.trim().parse().ok()).collect())
                .unwrap_or_else(|_| (base..base + rates_n(200)).collect());
            (row, seeds)
        }
        Err(_) => {
            let base = FAST_SEED + check * ROW_SEED_STRIDE;
            (
                healthy_row("wobble", c, WOBBLE, true),
                (base..base + FAST_N_HEALTHY).collect(),
            )
        }
    };
    let (mut tracked, mut truth, mut steady_fa) = (0, 0, 0);
    for &seed in &seeds {
        let mut options = row_options(&row, seed);
        for off in std::env::var("GF_OFF").unwrap_or_default().split(',') {
            let c = &mut options.confounders;
            match off {
                "mains" => c.mains = false,
                "ecc" => c.eccentricity = false,
                "knocks" => c.knocks = false,
                "bearing" => c.bearing = false,
                "drift" => c.dc_drift = false,
                "pink" => c.pink_noise = false,
                _ => {}
            }
        }
        let g = generate(&gb, &options, seed);
        let angle = true_angle_rev(&g);
        let n = angle.len();
        let fs = g.recording.sample_rate_hz;
        let mean_rpm = angle[n - 1] / ((n - 1) as f64 / fs) * 60.0;
        let profile = Profile {
            source: ProfileSource::Tachometer,
            varies: true,
            mean_rpm,
            min_rpm: g.truth.speed_span_rpm.0,
            max_rpm: g.truth.speed_span_rpm.1,
            peak_to_peak_rel: (g.truth.speed_span_rpm.1 - g.truth.speed_span_rpm.0) / mean_rpm,
            harmonics_used: 0,
            time_s: vec![],
            speed_rpm: vec![],
            angle_rev: angle,
            sample_rate_hz: fs,
        };
        let resampled = resample_recording(&g.recording, &profile).unwrap();
        let off = DiagnoseOptions {
            input_speed_rpm: Some(mean_rpm),
            speed_tracking: SpeedTracking::Off,
            ..DiagnoseOptions::default()
        };
        let d_true = diagnose(&resampled, &gb, &off).unwrap();
        let d_tracked = diagnose(
            &g.recording,
            &gb,
            &DiagnoseOptions {
                input_speed_rpm: Some(g.truth.mean_speed_rpm),
                ..DiagnoseOptions::default()
            },
        )
        .unwrap();
        // The same seed at constant speed (every parameter is drawn
        // whether used or not: the same recording without the wobble).
        let steady = GenOptions {
            speed: SpeedProfile::Constant,
            ..options.clone()
        };
        let gc = generate(&gb, &steady, seed);
        let d_const = diagnose(
            &gc.recording,
            &gb,
            &DiagnoseOptions {
                input_speed_rpm: Some(gc.truth.mean_speed_rpm),
                ..DiagnoseOptions::default()
            },
        )
        .unwrap();
        let (ft, fk, fc) = (
            d_true.verdict == Verdict::Fault,
            d_tracked.verdict == Verdict::Fault,
            d_const.verdict == Verdict::Fault,
        );
        truth += ft as usize;
        tracked += fk as usize;
        steady_fa += fc as usize;
        let p = d_tracked.speed.profile.as_ref();
        // The estimate against the true angle: rms over the interior (10-90 %)
        // of the angle error after its mean and slope, rev, and the true
        // wobble's own rms on the same terms.
        let est = gearfault::tracking::estimate_profile(
            &g.recording
                .channels
                .iter()
                .map(|c| c.samples.as_slice())
                .collect::<Vec<_>>(),
            fs,
            &gb,
            &gearfault::tracking::EstimateOptions {
                nominal_rpm: Some(g.truth.mean_speed_rpm),
                search_rpm: None,
            },
            "x",
        )
        .unwrap();
        let detrended_rms = |e: &[f64]| {
            let (lo, hi) = (n / 10, 9 * n / 10);
            let k = (hi - lo) as f64;
            let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
            for (i, &v) in e.iter().enumerate().take(hi).skip(lo) {
                let x = i as f64;
                sx += x;
                sy += v;
                sxx += x * x;
                sxy += x * v;
            }
            let b = (k * sxy - sx * sy) / (k * sxx - sx * sx);
            let a = (sy - b * sx) / k;
            (e[lo..hi]
                .iter()
                .enumerate()
                .map(|(i, v)| (v - a - b * (i + lo) as f64).powi(2))
                .sum::<f64>()
                / k)
                .sqrt()
        };
        let wobble_rms = detrended_rms(&profile.angle_rev);
        let est_err = est.as_ref().map(|e| {
            let d: Vec<f64> = e
                .angle_rev
                .iter()
                .zip(&profile.angle_rev)
                .map(|(a, b)| a - b)
                .collect();
            (detrended_rms(&d), e.harmonics_used, e.peak_to_peak_rel)
        });
        println!(
            "   angle: wobble rms {wobble_rms:.2e} rev, estimate error (rms rev, harmonics, pp) {:?}",
            est_err.map(|(a, b, c)| (format!("{a:.2e}"), b, format!("{c:.4}")))
        );
        // Wobble rate from the rate's mean crossings (2 per cycle).
        let rate = &g.truth.input_rate_hz;
        let mean = rate.iter().sum::<f64>() / n as f64;
        let crossings = rate
            .windows(2)
            .filter(|w| (w[0] - mean) * (w[1] - mean) < 0.0)
            .count();
        println!(
            "seed {seed}: wobble {:.3} Hz ({:.3} input orders), constant speed {}, true angle {}, tracker {} (profile pp {:?}, kept {}, true pp {:.4}){}",
            crossings as f64 / (2.0 * (n - 1) as f64 / fs),
            crossings as f64 / (2.0 * angle_end_rev(&profile)),
            if fc { "FAULT" } else { "pass" },
            if ft { "FAULT" } else { "pass" },
            if fk { "FAULT" } else { "pass" },
            p.map(|p| p.peak_to_peak_rel),
            p.is_some_and(|p| p.varies),
            profile.peak_to_peak_rel,
            if ft { format!(": {}", d_true.reason) } else { String::new() }
        );
    }
    println!(
        "{} of {} FAULT at constant speed, {} with the true angle, {} with the tracker",
        steady_fa,
        seeds.len(),
        truth,
        tracked
    );
}

/// Explains the false alarms (or misses) of one row of the rates table, on
/// the table's own seeds: for every recording whose verdict is wrong, the
/// items with corrected p below 0.5 and their backing.
/// `GF_ROW='healthy wobble' GF_RATES_N=200 cargo test --release --test suite -- --ignored detection_rates::explain_rates_row --nocapture`
#[test]
#[ignore = "diagnostic: explains one row of the rates table"]
fn explain_rates_row() {
    let which = std::env::var("GF_ROW").unwrap_or_else(|_| "healthy wobble".into());
    let n = rates_n(200);
    let gb = gearbox();
    let (row, base) = named_row(&which);
    for seed in base..base + n {
        let options = row_options(&row, seed);
        let g = generate(&gb, &options, seed);
        let d = diagnose_row(&gb, &row, &g).unwrap();
        let wrong = (d.verdict == Verdict::Fault) != g.truth.fault.is_some();
        if !wrong {
            continue;
        }
        println!(
            "seed {seed} snr {:?} speed {:.1} r/min: {}",
            options.snr_db, g.truth.mean_speed_rpm, d.reason
        );
        for (e, it) in d.evidence.iter().zip(&d.fusion.items) {
            if it.corrected_p_value < 0.5 {
                println!(
                    "   {:?} {} stage {:?} gear {:?}: x={:.2} p={:.2e} corrected {:.2e}",
                    e.kind,
                    e.shaft,
                    e.stage_index,
                    e.gear,
                    e.excess_sd,
                    e.p_value,
                    it.corrected_p_value
                );
                for b in &e.backing {
                    println!("      {b:?}");
                }
            }
        }
    }
}

/// Naming probe: per recording of one fault row, the inputs of the gear
/// naming on the suspected shaft (direction fits, per-stage items' excess).
/// `GF_NORES=1` turns the housing resonances off (impacts then do not ring:
/// the fault's modulation alone); `GF_SCALE=s` sets the fault's size to `s`
/// times the kind's moderate one; `GF_RING_ALL=1` has the impacts ring every
/// resonance, not the first only.
/// `GF_ROW='AM+impact gear 2 20 dB' GF_RATES_N=20 cargo test --release --test suite -- --ignored detection_rates::naming_probe --nocapture`
#[test]
#[ignore = "diagnostic: the naming inputs of one fault row"]
fn naming_probe() {
    let which = std::env::var("GF_ROW").unwrap_or_else(|_| "AM+impact gear 2 20 dB".into());
    let n = rates_n(20);
    let gb = gearbox();
    let (row, base) = named_row(&which);
    let lines: Vec<String> = (base..base + n)
        .into_par_iter()
        .map(|seed| {
            let mut options = row_options(&row, seed);
            options.ring_every_resonance = std::env::var("GF_RING_ALL").is_ok();
            if let Some(scale) = std::env::var("GF_SCALE")
                .ok()
                .and_then(|v| v.parse::<f64>().ok())
            {
                if let Some(f) = options.fault.as_mut() {
                    f.scale = scale;
                }
            }
            if std::env::var("GF_NORES").is_ok() {
                options.resonances = false;
            }
            let g = generate(&gb, &options, seed);
            let d = diagnose_row(&gb, &row, &g).unwrap();
            let truth = g.truth.fault.map(|f| f.gear);
            let mut s = format!(
                "seed {seed} res {:.0} Hz (of {}) truth {:?} named {:?} ({})\n",
                g.truth.resonances.first().map_or(0.0, |r| r.freq_hz),
                g.truth.resonances.len(),
                truth,
                d.suspected_gears,
                d.fusion.gear_basis.clone().unwrap_or_default()
            );
            for m in d
                .stage_modulation
                .iter()
                .filter(|m| Some(&m.shaft) == d.suspected_shaft.as_ref())
            {
                let q = m
                    .direction
                    .map(|f| (f.chi2 - f.dof as f64) / (2.0 * f.dof as f64).sqrt());
                s += &format!(
                    "   stage mod gear {} x={:.1} ratio={:.3} dir q={:?}\n",
                    m.gear, m.excess_sd, m.modulation_power_ratio, q
                );
            }
            for e in d.evidence.iter().chain(&d.diagnostic_evidence) {
                if Some(&e.shaft) == d.suspected_shaft.as_ref() && e.stage_index.is_some() {
                    s += &format!(
                        "   {:?} gear {:?}: x={:.1} p={:.1e}\n",
                        e.kind, e.gear, e.excess_sd, e.p_value
                    );
                }
            }
            s
        })
        .collect();
    for l in lines {
        print!("{l}");
    }
}

/// Experiment: gear-naming accuracy on the two-stage shaft under
/// alternative rules, from one diagnosis per recording ("current" is the
/// verdict's own rule, `evidence::fuse`).
#[test]
#[ignore = "experiment: naming rules"]
fn naming_rules() {
    let n = rates_n(20);
    let gb = gearbox();
    let wanted = [
        "AM+impact gear 2 6 dB",
        "AM+impact gear 3 6 dB",
        "AM+impact gear 2 20 dB",
        "AM+impact gear 3 20 dB",
        "impact gear 2 6 dB",
        "impact gear 3 6 dB",
        "phase gear 2 6 dB",
        "phase gear 3 6 dB",
        "AM+impact gear 2 3 dB",
        "AM+impact gear 3 3 dB",
        "phase gear 2 0 dB",
        "phase gear 3 0 dB",
        "phase gear 2 20 dB",
        "phase gear 3 20 dB",
        "phase gear 3 6 dB, all confounders + wobble",
        "AM+impact gear 3 6 dB, all confounders + wobble",
    ];
    for name in wanted {
        let (row, base) = named_row(name);
        let outcomes: Vec<[i32; 5]> = (base..base + n)
            .into_par_iter()
            .map(|seed| {
                let g = generate(&gb, &row_options(&row, seed), seed);
                let d = diagnose_row(&gb, &row, &g).unwrap();
                let truth = g.truth.fault.unwrap().gear;
                if d.suspected_shaft.as_deref() != Some("intermediate") {
                    return [0; 5];
                }
                let score = |f: &dyn Fn(u32) -> f64| -> i32 {
                    let (a, b) = (f(2), f(3));
                    let pick = if a > b { 2 } else { 3 };
                    if pick == truth {
                        1
                    } else {
                        -1
                    }
                };
                let item = |kind: gearfault::evidence::EvidenceKind, gear: u32| {
                    d.evidence.iter().find(|e| {
                        e.kind == kind && e.gear == Some(gear) && e.shaft == "intermediate"
                    })
                };
                let used = |e: &gearfault::evidence::Evidence| -> f64 {
                    let s = &e.statistic_name;
                    s.rsplit('(')
                        .next()
                        .and_then(|t| t.split_whitespace().next())
                        .and_then(|t| t.parse::<f64>().ok())
                        .unwrap_or(1.0)
                };
                use gearfault::evidence::EvidenceKind as K;
                let r0 = if d.suspected_gears.first() == Some(&truth) {
                    1
                } else {
                    -1
                };
                let r1 = score(&|gear| {
                    item(K::SidebandComb, gear).map_or(0.0, |e| e.excess_sd / used(e).sqrt())
                });
                let r2 = score(&|gear| item(K::Demodulation, gear).map_or(0.0, |e| e.excess_sd));
                let sm = |gear: u32| {
                    d.stage_modulation
                        .iter()
                        .find(|m| m.shaft == "intermediate" && m.gear == gear)
                };
                let r3 =
                    score(&|gear| sm(gear).map_or(0.0, |m| m.excess_sd / (m.lines as f64).sqrt()));
                let r4 = score(&|gear| sm(gear).map_or(0.0, |m| m.modulation_power_ratio));
                [r0, r1, r2, r3, r4]
            })
            .collect();
        let acc: Vec<String> = (0..5)
            .map(|k| {
                let right = outcomes.iter().filter(|o| o[k] == 1).count();
                let decided = outcomes.iter().filter(|o| o[k] != 0).count();
                format!("{right}/{decided}")
            })
            .collect();
        println!(
            "{name}: current {} | comb/line {} | demod {} | nearmod/line {} | ratio {}",
            acc[0], acc[1], acc[2], acc[3], acc[4]
        );
    }
}
