//! Tacho-less speed estimate against analytic angle laws (tests/tracking_support).
//!
//! Accuracy is stated over the interior: the first and last
//! [`EDGE_FRACTION`] of the record are excluded from the speed's rms, where
//! the centred angle-domain windows have no room and the profile is
//! extrapolated (measured there: up to 0.6 % on the ramp; see the report).

use crate::tracking_support;

use gearfault::gearbox::Gearbox;
use gearfault::tracking::{estimate_profile, EstimateOptions, SpeedProfile};
use tracking_support::{AngleLaw, Synth};

/// Speed accuracy asked of the estimate: 0.1 % rms (issue 9, section 3).
const SPEED_REL_RMS_TOL: f64 = 1e-3;
/// Fraction of the record at each end left out of the rms.
const EDGE_FRACTION: f64 = 0.1;

fn estimate(s: &Synth) -> SpeedProfile {
    estimate_profile(
        &s.channels(),
        s.fs_hz,
        &Gearbox::seed_bench(),
        &EstimateOptions::default(),
        "synthetic",
    )
    .expect("estimate runs")
    .expect("mesh harmonics are strong")
}

/// Relative rms speed error over the interior, and over the whole record.
fn errors(law: &AngleLaw, p: &SpeedProfile, duration_s: f64) -> (f64, f64) {
    let rel = |t: f64, v: f64| (v - law.speed_rpm(t)) / law.speed_rpm(t);
    let all: Vec<(f64, f64)> = p
        .time_s
        .iter()
        .zip(&p.speed_rpm)
        .map(|(&t, &v)| (t, rel(t, v)))
        .collect();
    let rms = |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt();
    let inner: Vec<f64> = all
        .iter()
        .filter(|(t, _)| *t > EDGE_FRACTION * duration_s && *t < (1.0 - EDGE_FRACTION) * duration_s)
        .map(|x| x.1)
        .collect();
    let whole: Vec<f64> = all.iter().map(|x| x.1).collect();
    (rms(&inner), rms(&whole))
}

fn check(law: AngleLaw, seed: u64, expect_varies: bool) -> SpeedProfile {
    let s = Synth::new(law, seed);
    let p = estimate(&s);
    let (inner, whole) = errors(&law, &p, s.duration_s);
    eprintln!(
        "{law:?}: interior rel rms {inner:.2e}, whole {whole:.2e}, pp {:.4}",
        p.peak_to_peak_rel
    );
    assert!(
        inner < SPEED_REL_RMS_TOL,
        "{law:?}: interior rms {inner:.2e}"
    );
    assert_eq!(
        p.varies, expect_varies,
        "{law:?}: pp {}",
        p.peak_to_peak_rel
    );
    // Mean speed: total angle over duration, against the law's.
    let n = s.samples();
    let true_mean = law.angle_rev((n - 1) as f64 / s.fs_hz) / ((n - 1) as f64 / s.fs_hz) * 60.0;
    assert!(
        ((p.mean_rpm - true_mean) / true_mean).abs() < SPEED_REL_RMS_TOL,
        "{law:?}: mean {}",
        p.mean_rpm
    );
    p
}

#[test]
fn ramp_30_to_40_rpm_in_50_s_is_tracked_within_0_1_percent() {
    let p = check(
        AngleLaw::Ramp {
            from_rpm: 30.0,
            to_rpm: 40.0,
            duration_s: 50.0,
        },
        11,
        true,
    );
    assert!(
        (p.min_rpm - 30.0).abs() < 0.3 && (p.max_rpm - 40.0).abs() < 0.3,
        "{} {}",
        p.min_rpm,
        p.max_rpm
    );
}

#[test]
fn one_percent_sinusoidal_wobble_is_tracked_within_0_1_percent() {
    let p = check(
        AngleLaw::Wobble {
            mean_rpm: 35.0,
            rel: 0.01,
            freq_hz: 0.04,
        },
        12,
        true,
    );
    // The wobble's 2 % peak to peak is seen.
    assert!(
        (p.peak_to_peak_rel - 0.02).abs() < 0.002,
        "{}",
        p.peak_to_peak_rel
    );
}

#[test]
fn constant_speed_is_not_varying() {
    for (seed, rpm) in [(13, 35.0), (14, 31.0), (15, 39.0)] {
        let p = check(AngleLaw::Constant { rpm }, seed, false);
        // The estimate's noise stays well below the threshold: 0.16-0.27 %
        // peak to peak measured (the tracked bandwidth, 0.75 input orders,
        // lets through more phase noise than the earlier one-revolution
        // boxes, under 0.1 %).
        assert!(
            p.peak_to_peak_rel < 0.7 * gearfault::tracking::SPEED_VARIATION_THRESHOLD,
            "{rpm} r/min: pp {}",
            p.peak_to_peak_rel
        );
    }
}

#[test]
fn phase_pulse_fault_is_not_absorbed_into_the_angle() {
    // A gear-3 transmission-error pulse of 0.3 stage-2 mesh cycles: if the
    // speed estimate absorbed it, the estimated angle would carry a pulse of
    // 0.3 / 18.75 = 0.016 rev once per intermediate-shaft turn.
    let law = AngleLaw::Ramp {
        from_rpm: 32.0,
        to_rpm: 38.0,
        duration_s: 50.0,
    };
    let mut s = Synth::new(law, 21);
    s.phase_pulse_cycles = 0.3;
    let p = estimate(&s);
    // At the pulse instants the error must not follow the pulse.
    let (at_pulse, pulse_rev) = error_at_pulses(&s, &p);
    eprintln!("angle error at the pulses {at_pulse:.2e} rev, pulse {pulse_rev:.2e} rev");
    assert!(
        at_pulse < 0.05 * pulse_rev,
        "{at_pulse:.2e} of {pulse_rev:.2e}"
    );
}

/// Angle error of the estimate over the interior at the pulse instants
/// (the largest deviation from its mean there), and the pulse's size, rev.
fn error_at_pulses(s: &Synth, p: &SpeedProfile) -> (f64, f64) {
    let law = s.law;
    let pulse_rev = s.phase_pulse_cycles / tracking_support::STAGE_ORDERS[1];
    let n = s.samples();
    let lo = (EDGE_FRACTION * n as f64) as usize;
    let hi = ((1.0 - EDGE_FRACTION) * n as f64) as usize;
    let err: Vec<f64> = (lo..hi)
        .map(|k| p.angle_rev[k] - law.angle_rev(k as f64 / s.fs_hz))
        .collect();
    let mean = err.iter().sum::<f64>() / err.len() as f64;
    let mut at_pulse = 0.0f64;
    for (i, e) in err.iter().enumerate() {
        let t = (lo + i) as f64 / s.fs_hz;
        let bump = s.pulse(law.angle_rev(t)) / tracking_support::STAGE_ORDERS[1];
        if bump > 0.5 * pulse_rev {
            at_pulse = at_pulse.max((e - mean).abs());
        }
    }
    (at_pulse, pulse_rev)
}

/// Peak-to-peak of the estimated profile of a 2 % peak-to-peak wobble:
/// within this of 2 %. The estimate's own noise reaches 0.16-0.27 % peak to
/// peak at constant speed (measured, 31-39 r/min), on top of the wobble.
const WOBBLE_PP_TOL: f64 = 0.004;

/// Bench shaft harmonics at 35 r/min: input 0.583 Hz, intermediate 0.243,
/// 0.486, 0.729 Hz, output 0.182, 0.365, 0.547 Hz. The wobbles below sit
/// 2.8 or more record bins (0.02 Hz) from every one, where they are told
/// from a synchronous modulation: 0.1 Hz (0.171 input orders) and 0.3 Hz
/// (0.514); the wobble range is 0.05-0.5 Hz.
#[test]
fn faster_wobbles_of_1_percent_are_tracked_within_0_1_percent() {
    for (seed, freq_hz) in [(31, 0.1), (32, 0.3)] {
        let p = check(
            AngleLaw::Wobble {
                mean_rpm: 35.0,
                rel: 0.01,
                freq_hz,
            },
            seed,
            true,
        );
        assert!(
            (p.peak_to_peak_rel - 0.02).abs() < WOBBLE_PP_TOL,
            "{freq_hz} Hz: pp {}",
            p.peak_to_peak_rel
        );
    }
}

#[test]
fn wobble_at_the_tracked_bandwidth_is_mostly_tracked() {
    // 0.425 Hz at 35 r/min is 0.729 input orders, at the low-pass's
    // half-power point (0.75): followed only in part. Measured: interior
    // rms 1.4e-3 against the wobble's own 7.1e-3 (80 % followed); asked:
    // under a quarter of it. Not within the 0.1 % of slower wobbles.
    let law = AngleLaw::Wobble {
        mean_rpm: 35.0,
        rel: 0.01,
        freq_hz: 0.425,
    };
    let s = Synth::new(law, 33);
    let p = estimate(&s);
    let (inner, _) = errors(&law, &p, s.duration_s);
    let wobble_rms = 0.01 / 2f64.sqrt();
    eprintln!(
        "0.425 Hz: interior rms {inner:.2e}, wobble rms {wobble_rms:.2e}, pp {:.4}",
        p.peak_to_peak_rel
    );
    assert!(p.varies);
    assert!(inner < 0.25 * wobble_rms, "interior rms {inner:.2e}");
}

#[test]
fn wobble_next_to_a_shaft_rate_is_tracked() {
    check(
        AngleLaw::Wobble {
            mean_rpm: 35.0,
            rel: 0.01,
            freq_hz: 0.2,
        },
        34,
        true,
    );
}

#[test]
fn phase_pulse_fault_under_a_wobble_is_not_absorbed_and_the_wobble_is_tracked() {
    // The gear-3 pulse of the ramp test above, under a 1 % wobble at 0.3 Hz:
    // the wobble must be followed (check: interior rms under 0.1 %) and the
    // pulse, synchronous with the intermediate shaft, must not.
    let law = AngleLaw::Wobble {
        mean_rpm: 35.0,
        rel: 0.01,
        freq_hz: 0.3,
    };
    let mut s = Synth::new(law, 22);
    s.phase_pulse_cycles = 0.3;
    let p = estimate(&s);
    let (inner, _) = errors(&law, &p, s.duration_s);
    assert!(inner < SPEED_REL_RMS_TOL, "interior rms {inner:.2e}");
    let (at_pulse, pulse_rev) = error_at_pulses(&s, &p);
    eprintln!("wobble + pulse: interior rms {inner:.2e}; angle error at the pulses {at_pulse:.2e} rev, pulse {pulse_rev:.2e} rev");
    assert!(
        at_pulse < 0.05 * pulse_rev,
        "{at_pulse:.2e} of {pulse_rev:.2e}"
    );
}

#[test]
fn wobble_at_a_shaft_rate_below_the_input_rate_is_tracked() {
    // A wobble at exactly the intermediate shaft's rate (0.243 Hz at
    // 35 r/min, 0.42 input orders) is followed as speed: synchronous terms
    // slower than the input shaft's rate are not fitted (module docs of
    // `gearfault::tracking::phase`, MIN_FITTED_INPUT_ORDER).
    let f_int_hz = 35.0 / 60.0 * tracking_support::INTERMEDIATE_ORDER;
    check(
        AngleLaw::Wobble {
            mean_rpm: 35.0,
            rel: 0.01,
            freq_hz: f_int_hz,
        },
        23,
        true,
    );
}

#[test]
fn eccentricity_of_one_stage_is_not_read_as_speed() {
    // Gear 4's eccentricity phase-modulates stage 2's mesh at the output
    // shaft's rate (0.3125 input orders, below the input rate: an order the
    // tracker follows as speed). Stage 1 has no gear on the output shaft,
    // so the speed there is read from it (module docs of
    // `gearfault::tracking::phase`, SUBSTITUTED_SHAFT_ORDERS); averaged
    // over both stages, as before, the estimate took about stage 2's
    // share of the eccentricity. The wobble (a speed change both stages
    // see) is still followed.
    let law = AngleLaw::Wobble {
        mean_rpm: 35.0,
        rel: 0.01,
        freq_hz: 0.1,
    };
    let mut s = Synth::new(law, 29);
    // 0.05 rad of the mesh fundamental.
    s.gear4_eccentricity_cycles = 0.05 / std::f64::consts::TAU;
    let p = estimate(&s);
    // The eccentricity in input revolutions: stage-2 cycles over its order.
    let eccentricity_rev = s.gear4_eccentricity_cycles / tracking_support::STAGE_ORDERS[1];
    // The estimate's error at the output shaft's rate (Hann-weighted
    // projection over the record, peak amplitude).
    let n = s.samples();
    let (mut acc, mut weight) = (rustfft::num_complex::Complex64::new(0.0, 0.0), 0.0);
    for (k, est) in p.angle_rev.iter().enumerate() {
        let t = k as f64 / s.fs_hz;
        let truth = law.angle_rev(t);
        let w = (std::f64::consts::PI * k as f64 / n as f64).sin().powi(2);
        let ph = std::f64::consts::TAU * tracking_support::OUTPUT_ORDER * truth;
        acc += rustfft::num_complex::Complex64::from_polar(w * (est - truth), -ph);
        weight += w;
    }
    let error_rev = 2.0 * acc.norm() / weight;
    let (inner, _) = errors(&law, &p, s.duration_s);
    eprintln!(
        "error at the output rate {error_rev:.2e} rev of the eccentricity's {eccentricity_rev:.2e}; speed rms {inner:.2e}"
    );
    // Measured: 1.6e-5 of 4.2e-4 rev (4 %); averaged over both stages,
    // as before the substitution, 2.2e-4 (52 %).
    assert!(
        error_rev < 0.15 * eccentricity_rev,
        "the estimate followed {error_rev:.2e} of {eccentricity_rev:.2e} rev"
    );
    assert!(p.varies);
    assert!(inner < SPEED_REL_RMS_TOL, "speed rms {inner:.2e}");
}

/// Diagnostic: the estimate's speed error on one wobble
/// (`GF_PROBE_HZ`, `GF_PROBE_REL`, `GF_PROBE_NOISE`, `GF_PROBE_RPM`), printed.
#[test]
#[ignore = "diagnostic: prints one wobble's speed error"]
fn probe_wobble() {
    let get = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let law = AngleLaw::Wobble {
        mean_rpm: get("GF_PROBE_RPM", 35.0),
        rel: get("GF_PROBE_REL", 0.01),
        freq_hz: get("GF_PROBE_HZ", 0.1),
    };
    let mut s = Synth::new(law, 31);
    s.noise_rms = get("GF_PROBE_NOISE", 0.5);
    let p = estimate(&s);
    let (inner, whole) = errors(&law, &p, s.duration_s);
    println!(
        "{law:?} noise {}: interior {inner:.2e} whole {whole:.2e} pp {:.4} harmonics {}",
        s.noise_rms, p.peak_to_peak_rel, p.harmonics_used
    );
    // Error spectrum (interior, rectangular DFT scan), strongest lines.
    let pts: Vec<(f64, f64)> = p
        .time_s
        .iter()
        .zip(&p.speed_rpm)
        .filter(|(t, _)| **t > 5.0 && **t < 45.0)
        .map(|(&t, &v)| (t, (v - law.speed_rpm(t)) / law.speed_rpm(t)))
        .collect();
    let mut lines: Vec<(f64, f64)> = (1..200)
        .map(|k| {
            let f = k as f64 * 0.005;
            let (mut re, mut im) = (0.0, 0.0);
            for (t, e) in &pts {
                re += e * (std::f64::consts::TAU * f * t).cos();
                im += e * (std::f64::consts::TAU * f * t).sin();
            }
            (f, 2.0 * (re * re + im * im).sqrt() / pts.len() as f64)
        })
        .collect();
    let local: Vec<(f64, f64)> = (1..lines.len() - 1)
        .filter(|&i| lines[i].1 >= lines[i - 1].1 && lines[i].1 >= lines[i + 1].1)
        .map(|i| lines[i])
        .collect();
    lines = local;
    lines.sort_by(|a, b| b.1.total_cmp(&a.1));
    for (f, a) in lines.iter().take(5) {
        println!(
            "  error line {f:.3} Hz ({:.3} orders): {a:.2e}",
            f / (law.speed_rpm(0.0) / 60.0)
        );
    }
    for (t, v) in p.time_s.iter().zip(&p.speed_rpm).step_by(8) {
        println!(
            "  t {t:6.2} s: est {v:.4} true {:.4} err {:+.2e}",
            law.speed_rpm(*t),
            (v - law.speed_rpm(*t)) / law.speed_rpm(*t)
        );
    }
}

/// Hann peak amplitude of `x` near `f_hz` (within 3 bins).
fn peak(x: &[f64], fs: f64, f_hz: f64) -> f64 {
    use gearfault::spectrum::{AmplitudeOptions, SpectrumPlanner};
    let mut planner = SpectrumPlanner::new();
    let s = planner
        .amplitude_spectrum(x, fs, &AmplitudeOptions::default())
        .unwrap();
    let half = 3.0 * s.freq_step_hz;
    s.find_peak(f_hz - half, f_hz + half).unwrap().amplitude
}

/// Complex Hann-windowed Fourier coefficient of an angle-resampled `x`
/// (uniform over `span_rev` input revolutions) at `order`, evaluated
/// directly (an oracle at the exact order, no bin).
fn order_coefficient(x: &[f64], span_rev: f64, order: f64) -> rustfft::num_complex::Complex64 {
    let n = x.len();
    let step = span_rev / (n - 1) as f64;
    let mut acc = rustfft::num_complex::Complex64::new(0.0, 0.0);
    for (j, v) in x.iter().enumerate() {
        let w = 0.5 - 0.5 * (std::f64::consts::TAU * j as f64 / (n - 1) as f64).cos();
        let ph = order * step * j as f64;
        let ph = (ph - ph.floor()) * std::f64::consts::TAU;
        acc += rustfft::num_complex::Complex64::from_polar(v * w, -ph);
    }
    acc
}

/// Stage 2's mesh sidebands at +-3 and +-4 intermediate orders (the
/// lowest the comb reads) over its line (complex: a sideband replaced by another stage's at the same order
/// changes it), channel 0 of a recording resampled over `span_rev`.
fn stage2_sidebands(x: &[f64], span_rev: f64) -> Vec<rustfft::num_complex::Complex64> {
    let mesh = tracking_support::STAGE_ORDERS[1];
    let line = order_coefficient(x, span_rev, mesh);
    [-4.0, -3.0, 3.0, 4.0]
        .iter()
        .map(|k| {
            order_coefficient(x, span_rev, mesh + k * tracking_support::INTERMEDIATE_ORDER) / line
        })
        .collect()
}

/// The fault's sidebands against the same recording resampled with the
/// true angle: complex difference within 25 % of their size. Measured
/// (seed 51): 1-6 % (pulse) and 3-4 % (AM) at +-3 and +-4 orders. An angle
/// that absorbed the pulse differs by 176-180 %. (Orders 1 and 2, slower
/// than the input shaft, are followed as speed and not compared.)
const SIDEBAND_REL_TOL: f64 = 0.25;

#[test]
fn shaft_synchronous_faults_under_a_wobble_stay_in_the_resampled_signal_at_full_size() {
    use gearfault::tracking::resample_channels;
    // A 1 % wobble at 0.3 Hz (0.51 input orders, off every shaft harmonic)
    // with a gear-3 fault once per intermediate turn: a 0.3-cycle phase
    // pulse, or an amplitude modulation doubling the mesh over one tooth.
    // Low noise, as in tests/suite/tracking_resample.rs.
    let law = AngleLaw::Wobble {
        mean_rpm: 35.0,
        rel: 0.01,
        freq_hz: 0.3,
    };
    for (name, pulse, am) in [("phase pulse", 0.3, 0.0), ("AM", 0.0, 1.0)] {
        let mut s = Synth::new(law, 51);
        s.noise_rms = 0.05;
        s.phase_pulse_cycles = pulse;
        s.am_depth = am;
        let ch = s.channels();
        let p = estimate(&s);
        assert!(p.varies, "{name}: pp {}", p.peak_to_peak_rel);
        if pulse > 0.0 {
            // The angle does not follow the pulse.
            let (at_pulse, pulse_rev) = error_at_pulses(&s, &p);
            assert!(
                at_pulse < 0.05 * pulse_rev,
                "{at_pulse:.2e} of {pulse_rev:.2e}"
            );
        }
        let span = |q: &SpeedProfile| q.angle_rev[q.angle_rev.len() - 1] - q.angle_rev[0];
        let res = resample_channels(&ch, &p, "wobble").unwrap();
        // The reference: the same recording resampled with the true angle
        // (the same noise: what a perfect tracker would give).
        let n = s.samples();
        let truth = SpeedProfile {
            angle_rev: (0..n).map(|k| law.angle_rev(k as f64 / s.fs_hz)).collect(),
            ..p.clone()
        };
        let ideal = resample_channels(&ch, &truth, "true angle").unwrap();
        let (a_res, a_true) = (
            stage2_sidebands(&res[0], span(&p)),
            stage2_sidebands(&ideal[0], span(&truth)),
        );
        let show = |v: &[rustfft::num_complex::Complex64]| {
            v.iter()
                .map(|c| format!("{:.4}", c.norm()))
                .collect::<Vec<_>>()
        };
        eprintln!(
            "{name}: sidebands / line resampled {:?}, with the true angle {:?}",
            show(&a_res),
            show(&a_true)
        );
        let rel: Vec<String> = a_res
            .iter()
            .zip(&a_true)
            .map(|(r, t)| format!("{:.3}", (r - t).norm() / t.norm()))
            .collect();
        eprintln!("{name}: relative complex differences {rel:?}");
        for (k, (r, t)) in a_res.iter().zip(&a_true).enumerate() {
            assert!(
                (r - t).norm() < SIDEBAND_REL_TOL * t.norm(),
                "{name}, sideband {k}: {r} vs {t}"
            );
        }
        if pulse > 0.0 {
            // The measure can fail: an angle that absorbed the pulse (the
            // true angle plus the pulse in input revolutions) changes them.
            let wrong = SpeedProfile {
                angle_rev: truth
                    .angle_rev
                    .iter()
                    .map(|&a| a + s.pulse(a) / tracking_support::STAGE_ORDERS[1])
                    .collect(),
                ..p.clone()
            };
            let absorbed = resample_channels(&ch, &wrong, "absorbed").unwrap();
            let a_wrong = stage2_sidebands(&absorbed[0], span(&wrong));
            let rel: Vec<String> = a_wrong
                .iter()
                .zip(&a_true)
                .map(|(r, t)| format!("{:.3}", (r - t).norm() / t.norm()))
                .collect();
            eprintln!(
                "{name}: with the pulse absorbed {:?}, differences {rel:?}",
                show(&a_wrong)
            );
            for (w, t) in a_wrong.iter().zip(&a_true) {
                assert!((w - t).norm() > 2.0 * SIDEBAND_REL_TOL * t.norm());
            }
        }
        // The wobble is gone: stage 1's 4th harmonic (100 orders, FM index
        // 0.01 * 58 Hz / 0.3 Hz = 1.9 in the raw signal) is as sharp as
        // with the true angle.
        let f4 = 4.0 * tracking_support::STAGE_ORDERS[0] * p.mean_rpm / 60.0;
        let (l_res, l_true, l_raw) = (
            peak(&res[0], s.fs_hz, f4),
            peak(&ideal[0], s.fs_hz, f4),
            peak(&ch[0], s.fs_hz, f4),
        );
        eprintln!("{name}: stage-1 h4 resampled {l_res:.4}, with the true angle {l_true:.4}, raw {l_raw:.4}");
        assert!(
            ((l_res - l_true) / l_true).abs() < 0.05,
            "{l_res} vs {l_true}"
        );
        assert!(l_raw < 0.5 * l_true, "{l_raw} vs {l_true}");
    }
}
