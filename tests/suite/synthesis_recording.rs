//! The synthetic recording against analytic expectations: tone gains and
//! phases through projection, housing mode and anti-alias filter; no
//! aliasing; noise rms; seeds; timing; shaft lines; errors.

use gearfault::gearbox::{Gearbox, SensorPath};
use gearfault::model::synthesis::{
    housing_transmissibility, ForceIncrement, MeshForceSeries, NoiseSpec, Provenance, ShaftLine,
    SynthesisError, SynthesisOptions, Synthesiser, HOUSING_SETTLE_RESIDUAL,
};
use gearfault::recording::Recording;
use std::f64::consts::PI;

/// Fine rate of the tests, Hz (32 x 512).
const FINE_RATE_HZ: f64 = 16384.0;
/// Passband ripple allowance of the two-stage anti-alias cascade: each Kaiser
/// stage at 90 dB ripples by about 3e-5; 1e-4 covers both with margin.
const FIR_RIPPLE: f64 = 1e-4;
/// Required alias suppression: 80 dB.
const ALIAS_SUPPRESSION: f64 = 1e-4;

fn sensor() -> SensorPath {
    Gearbox::seed_bench()
        .sensor
        .expect("bench has a sensor path")
}

fn quiet() -> SynthesisOptions {
    SynthesisOptions {
        noise: NoiseSpec::Off,
        ..SynthesisOptions::default()
    }
}

/// A force series of `duration_s` at the fine rate with a cosine of
/// amplitude 1 N at `freq_hz` on `stage` (the other stage zero).
fn tone(stage: usize, freq_hz: f64, duration_s: f64, start_time_s: f64) -> MeshForceSeries {
    let n = (duration_s * FINE_RATE_HZ) as usize;
    let mut forces = vec![vec![0.0; n]; 2];
    for (i, f) in forces[stage].iter_mut().enumerate() {
        let t = start_time_s + i as f64 / FINE_RATE_HZ;
        *f = (2.0 * PI * freq_hz * t).cos();
    }
    MeshForceSeries {
        sample_rate_hz: FINE_RATE_HZ,
        start_time_s,
        stage_forces_n: forces,
    }
}

fn run(forces: &MeshForceSeries, options: &SynthesisOptions) -> (Synthesiser, Recording) {
    let synth = Synthesiser::new(&sensor(), options, forces.sample_rate_hz).unwrap();
    let rec = synth.run(forces, &Provenance::default()).unwrap();
    (synth, rec)
}

/// Bilinear-transform view of the analog mode: the discretised housing
/// responds at `f` as the analog mode does at the warped frequency
/// `K tan(pi f / fs) / (2 pi)`, `K = wn / tan(wn / (2 fs))` (prewarped at wn).
fn warped_hz(f: f64, fn_hz: f64, fs: f64) -> f64 {
    let wn = 2.0 * PI * fn_hz;
    let k = wn / (wn / (2.0 * fs)).tan();
    k * (PI * f / fs).tan() / (2.0 * PI)
}

/// Expected projection (m/s^2 per N) of `stage` on `axis` from MODEL.md's
/// geometry: line of action at 90 - phi from x for stage 1, mirrored for stage 2.
fn projection(sensor: &SensorPath, stage: usize, axis: usize) -> f64 {
    let phi = 20f64.to_radians();
    let angle = if stage == 0 {
        PI / 2.0 - phi
    } else {
        -(PI / 2.0 - phi)
    };
    let g = sensor.stage_gains_m_per_s2_per_n[stage];
    g * [angle.cos(), angle.sin(), sensor.axial_coupling][axis]
}

#[test]
fn tone_below_nyquist_comes_out_with_analytic_gain_and_phase() {
    let s = sensor();
    for stage in 0..2 {
        for f in [10.9375, 14.583, 50.0, 150.0, 200.0] {
            let forces = tone(stage, f, 3.0, 0.125);
            let (synth, rec) = run(&forces, &quiet());
            let mean_force = forces.stage_forces_n[stage].iter().sum::<f64>()
                / forces.stage_forces_n[stage].len() as f64;
            let t_analog =
                housing_transmissibility(f, s.housing_resonance_hz, s.housing_damping_ratio);
            let t_warped = housing_transmissibility(
                warped_hz(f, s.housing_resonance_hz, FINE_RATE_HZ),
                s.housing_resonance_hz,
                s.housing_damping_ratio,
            );
            // Tolerance: the bilinear transform's frequency warping (computed
            // analytically, not measured) plus the FIR ripple.
            let warp = (t_warped.0 - t_analog.0).hypot(t_warped.1 - t_analog.1);
            let mag = t_analog.0.hypot(t_analog.1);
            let tol_rel = (warp + FIR_RIPPLE * mag) / mag + 1e-9;
            let phase = t_analog.1.atan2(t_analog.0);
            let t0 = forces.start_time_s + synth.lead_in_s();
            for axis in 0..3 {
                let p = projection(&s, stage, axis);
                let amp = p.abs() * mag;
                for (k, got) in rec.channels[axis].samples.iter().enumerate() {
                    let t = t0 + k as f64 / rec.sample_rate_hz;
                    // The mean of the finite cosine is removed before filtering (DC gain 1).
                    let want = p * (mag * (2.0 * PI * f * t + phase).cos() - mean_force);
                    assert!(
                        (got - want).abs() <= tol_rel * amp,
                        "stage {stage} {f} Hz axis {axis} sample {k}: {got} vs {want} (tol {})",
                        tol_rel * amp
                    );
                }
            }
        }
    }
}

#[test]
fn tones_above_output_nyquist_are_suppressed_by_80_db() {
    let s = sensor();
    // 258 Hz: just above Nyquist; 300, 511, 767 and 790 Hz alias into the
    // band after the first stage or the second; high ones test the first stage.
    for f in [
        258.0, 300.0, 511.0, 767.0, 790.0, 1000.0, 1536.0, 3001.0, 8000.0,
    ] {
        let forces = tone(0, f, 1.5, 0.0);
        let (_, rec) = run(&forces, &quiet());
        let before_aa = housing_transmissibility(
            warped_hz(f, s.housing_resonance_hz, FINE_RATE_HZ),
            s.housing_resonance_hz,
            s.housing_damping_ratio,
        );
        let mean_force =
            forces.stage_forces_n[0].iter().sum::<f64>() / forces.stage_forces_n[0].len() as f64;
        for axis in 0..3 {
            let p = projection(&s, 0, axis);
            let level = p.abs() * before_aa.0.hypot(before_aa.1);
            let worst = rec.channels[axis]
                .samples
                .iter()
                .map(|v| (v + p * mean_force).abs())
                .fold(0.0, f64::max);
            assert!(
                worst <= ALIAS_SUPPRESSION * level,
                "{f} Hz axis {axis}: {worst} vs level {level}"
            );
        }
    }
}

#[test]
fn output_sample_k_is_at_lead_in_plus_k_over_rate() {
    // Fit the phase of a 200 Hz tone by least squares: a shift of one fine
    // sample (61 us) would move it by 0.077 rad, of one output sample by 2.5 rad.
    let s = sensor();
    let f = 200.0;
    let forces = tone(0, f, 4.0, 1.0);
    let (synth, rec) = run(&forces, &quiet());
    let t0 = forces.start_time_s + synth.lead_in_s();
    let x = &rec.channels[0].samples;
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let (mut sc, mut ss) = (0.0, 0.0);
    for (k, v) in x.iter().enumerate() {
        let w = 2.0 * PI * f * (t0 + k as f64 / rec.sample_rate_hz);
        sc += (v - mean) * w.cos();
        ss += (v - mean) * w.sin();
    }
    let measured = (-ss).atan2(sc);
    let t = housing_transmissibility(
        warped_hz(f, s.housing_resonance_hz, FINE_RATE_HZ),
        s.housing_resonance_hz,
        s.housing_damping_ratio,
    );
    let want = t.1.atan2(t.0);
    let diff = (measured - want + PI).rem_euclid(2.0 * PI) - PI;
    // Record length is not a whole number of cycles: the least-squares phase
    // then leaks by about 1/(cycles) rad; 200 Hz x 3.6 s = 720 cycles.
    assert!(diff.abs() < 2e-3, "phase {measured} vs {want}");
    let start: f64 = rec
        .metadata
        .iter()
        .find(|(k, _)| k == "start_time_s")
        .unwrap()
        .1
        .parse()
        .unwrap();
    assert!((start - t0).abs() < 1e-12);
}

#[test]
fn noise_rms_matches_request_within_sampling_error() {
    let n = synth_len_for_seconds(50.0);
    let forces = MeshForceSeries {
        sample_rate_hz: FINE_RATE_HZ,
        start_time_s: 0.0,
        stage_forces_n: vec![vec![0.0; n]; 2],
    };
    let rms_req = 0.02;
    let options = SynthesisOptions {
        noise: NoiseSpec::Rms(rms_req),
        seed: 7,
        ..SynthesisOptions::default()
    };
    let (_, rec) = run(&forces, &options);
    for ch in &rec.channels {
        let m = ch.samples.len() as f64;
        let rms = (ch.samples.iter().map(|v| v * v).sum::<f64>() / m).sqrt();
        // Sample rms of m Gaussian values: relative standard deviation 1/sqrt(2 m); 5 sigma.
        let tol = 5.0 / (2.0 * m).sqrt();
        assert!((rms / rms_req - 1.0).abs() < tol, "{}: rms {rms}", ch.name);
        let mean = ch.samples.iter().sum::<f64>() / m;
        assert!(
            mean.abs() < 5.0 * rms_req / m.sqrt(),
            "{}: mean {mean}",
            ch.name
        );
    }
}

fn synth_len_for_seconds(seconds: f64) -> usize {
    let synth = Synthesiser::new(&sensor(), &quiet(), FINE_RATE_HZ).unwrap();
    synth.input_len_for((seconds * 512.0) as usize)
}

#[test]
fn snr_sets_noise_relative_to_pooled_signal_rms() {
    let forces = tone(0, 14.583, 20.0, 0.0);
    let (_, clean) = run(&forces, &quiet());
    let snr_db = 20.0;
    let (_, noisy) = run(
        &forces,
        &SynthesisOptions {
            noise: NoiseSpec::SnrDb(snr_db),
            seed: 3,
            ..SynthesisOptions::default()
        },
    );
    let count = (clean.len_samples() * clean.channels.len()) as f64;
    let signal_ms: f64 = clean
        .channels
        .iter()
        .flat_map(|c| &c.samples)
        .map(|v| v * v)
        .sum::<f64>()
        / count;
    let want = signal_ms.sqrt() / 10f64.powf(snr_db / 20.0);
    for (c, n) in clean.channels.iter().zip(&noisy.channels) {
        let m = c.samples.len() as f64;
        let rms = (c
            .samples
            .iter()
            .zip(&n.samples)
            .map(|(a, b)| (b - a).powi(2))
            .sum::<f64>()
            / m)
            .sqrt();
        assert!(
            (rms / want - 1.0).abs() < 5.0 / (2.0 * m).sqrt(),
            "{}: {rms} vs {want}",
            c.name
        );
    }
}

#[test]
fn same_seed_same_output_different_seed_different() {
    let forces = tone(1, 10.9375, 2.0, 0.0);
    let with_seed = |seed| SynthesisOptions {
        seed,
        ..SynthesisOptions::default()
    };
    let (_, a) = run(&forces, &with_seed(11));
    let (_, b) = run(&forces, &with_seed(11));
    let (_, c) = run(&forces, &with_seed(12));
    assert_eq!(a, b);
    for (ca, cc) in a.channels.iter().zip(&c.channels) {
        assert!(
            ca.samples
                .iter()
                .zip(&cc.samples)
                .filter(|(x, y)| x != y)
                .count()
                > ca.samples.len() / 2
        );
    }
}

#[test]
fn shaft_lines_rotate_in_the_gear_plane() {
    let n = synth_len_for_seconds(10.0);
    let forces = MeshForceSeries {
        sample_rate_hz: FINE_RATE_HZ,
        start_time_s: 2.0,
        stage_forces_n: vec![vec![5.0; n]; 2],
    };
    let line = ShaftLine {
        freq_hz: 0.2431,
        amplitude_m_per_s2: 0.01,
        phase_rad: 0.3,
    };
    let (synth, rec) = run(
        &forces,
        &SynthesisOptions {
            shaft_lines: vec![line],
            ..quiet()
        },
    );
    let t0 = 2.0 + synth.lead_in_s();
    for k in 0..rec.len_samples() {
        let w = 2.0 * PI * line.freq_hz * (t0 + k as f64 / 512.0) + line.phase_rad;
        // A constant force has no dynamic part: only the line remains.
        assert!((rec.channels[0].samples[k] - 0.01 * w.cos()).abs() < 1e-12);
        assert!((rec.channels[1].samples[k] - 0.01 * w.sin()).abs() < 1e-12);
        assert!(rec.channels[2].samples[k].abs() < 1e-12);
    }
}

#[test]
fn recording_names_axes_units_source_and_metadata() {
    let forces = tone(0, 14.583, 1.0, 0.0);
    let synth = Synthesiser::new(&sensor(), &SynthesisOptions::default(), FINE_RATE_HZ).unwrap();
    let rec = synth
        .run(
            &forces,
            &Provenance {
                description: "bench 35 r/min healthy".into(),
                metadata: vec![("fault_degree".into(), "0".into())],
            },
        )
        .unwrap();
    assert_eq!(rec.sample_rate_hz, 512.0);
    let names: Vec<&str> = rec.channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["x", "y", "z"]);
    assert!(rec
        .channels
        .iter()
        .all(|c| c.unit.as_deref() == Some("m/s^2")));
    assert_eq!(rec.source, "simulated: bench 35 r/min healthy");
    let get = |k: &str| {
        rec.metadata
            .iter()
            .find(|(key, _)| key == k)
            .map(|(_, v)| v.as_str())
    };
    assert_eq!(get("seed"), Some("0"));
    assert_eq!(get("fault_degree"), Some("0"));
    let noise_rms = sensor().noise_rms_m_per_s2.to_string();
    assert_eq!(get("noise_rms_m_per_s2"), Some(noise_rms.as_str()));
    // Length: what input_len_for promises.
    let n_in = forces.stage_forces_n[0].len();
    assert!(synth.input_len_for(rec.len_samples()) <= n_in);
    assert!(synth.input_len_for(rec.len_samples() + 1) > n_in);
}

#[test]
fn bad_inputs_give_typed_errors() {
    let s = sensor();
    let opts = quiet();
    assert!(matches!(
        Synthesiser::new(&s, &opts, 8000.0),
        Err(SynthesisError::RateNotMultiple { .. })
    ));
    let mut four = s.clone();
    four.axes.push("w".into());
    assert_eq!(
        Synthesiser::new(&four, &opts, FINE_RATE_HZ).unwrap_err(),
        SynthesisError::TooManyAxes { found: 4, max: 3 }
    );
    let synth = Synthesiser::new(&s, &opts, FINE_RATE_HZ).unwrap();
    let p = Provenance::default();
    let mut forces = tone(0, 10.0, 1.0, 0.0);
    forces.stage_forces_n[1][1234] = f64::NAN;
    assert_eq!(
        synth.run(&forces, &p).unwrap_err(),
        SynthesisError::NonFinite {
            stage: 1,
            sample: 1234
        }
    );
    let mut forces = tone(0, 10.0, 1.0, 0.0);
    forces.stage_forces_n[1].pop();
    assert!(matches!(
        synth.run(&forces, &p),
        Err(SynthesisError::UnequalLengths { stage: 1, .. })
    ));
    let mut forces = tone(0, 10.0, 1.0, 0.0);
    forces.stage_forces_n.pop();
    assert!(matches!(
        synth.run(&forces, &p),
        Err(SynthesisError::StageCountMismatch {
            expected: 2,
            found: 1
        })
    ));
    let forces = tone(0, 10.0, 0.01, 0.0);
    assert!(matches!(
        synth.run(&forces, &p),
        Err(SynthesisError::TooShort { .. })
    ));
    let mut forces = tone(0, 10.0, 1.0, 0.0);
    forces.sample_rate_hz = 8192.0;
    assert!(matches!(
        synth.run(&forces, &p),
        Err(SynthesisError::RateMismatch { .. })
    ));
    let bad_line = SynthesisOptions {
        shaft_lines: vec![ShaftLine {
            freq_hz: 300.0,
            amplitude_m_per_s2: 1.0,
            phase_rad: 0.0,
        }],
        ..quiet()
    };
    assert!(matches!(
        Synthesiser::new(&s, &bad_line, FINE_RATE_HZ),
        Err(SynthesisError::InvalidParameter {
            name: "shaft line freq_hz",
            ..
        })
    ));
}

/// Linearity check of [`Synthesiser::increment_axes`]: a run of the base
/// series plus sparse increments minus a run of the base alone. Tolerance:
/// the ring-out is cut where the housing's free decay reaches
/// HOUSING_SETTLE_RESIDUAL (1e-4) of the increment's response, and the
/// increment's mean enters through the DC gain (exact to the same residual
/// of that mean); measured 1e-5 of the response's peak.
#[test]
fn sparse_increment_equals_difference_of_full_runs() {
    const INCREMENT_TOLERANCE: f64 = HOUSING_SETTLE_RESIDUAL;
    let base = tone(0, 14.6, 6.0, 0.0);
    let n = base.stage_forces_n[0].len();
    let options = SynthesisOptions {
        output_rate_hz: Some(512.0),
        ..quiet()
    };
    let synth = Synthesiser::new(&sensor(), &options, FINE_RATE_HZ).unwrap();
    let provenance = Provenance {
        description: "increment".into(),
        metadata: Vec::new(),
    };
    // Stretches: inside the fade-in, mid-record, and running into the end.
    let stretch = |start: usize, len: usize, stage: usize, f_hz: f64| {
        let mut stage_forces_n = vec![vec![0.0; len]; 2];
        for (j, v) in stage_forces_n[stage].iter_mut().enumerate() {
            let t = j as f64 / FINE_RATE_HZ;
            *v = (2.0 * PI * f_hz * t).sin() * (-(t / 0.01)).exp() + 0.3;
        }
        ForceIncrement {
            start_sample: start,
            stage_forces_n,
        }
    };
    let increments = vec![
        stretch(10, 400, 1, 300.0),
        stretch(n / 3, 3000, 0, 60.0),
        stretch(n / 3 + 5000, 2500, 1, 120.0),
        stretch(n - 1200, 1200, 0, 40.0),
    ];
    let mut changed = base.clone();
    for inc in &increments {
        for (stage, f) in inc.stage_forces_n.iter().enumerate() {
            for (j, v) in f.iter().enumerate() {
                changed.stage_forces_n[stage][inc.start_sample + j] += v;
            }
        }
    }
    let a = synth.run(&base, &provenance).unwrap();
    let b = synth.run(&changed, &provenance).unwrap();
    let inc = synth.increment_axes(n, &increments).unwrap();
    let mut largest = 0.0f64;
    for (axis, d) in inc.iter().enumerate() {
        assert_eq!(d.len(), a.channels[axis].samples.len());
        let (before, after) = (&a.channels[axis].samples, &b.channels[axis].samples);
        for ((d, x), y) in d.iter().zip(before).zip(after) {
            largest = largest.max((d - (y - x)).abs());
        }
    }
    let scale = inc.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 1e-3, "the increments must show: {scale}");
    assert!(
        largest <= INCREMENT_TOLERANCE * scale.max(1.0),
        "largest difference {largest:e} (scale {scale:e})"
    );
    // Bad stretches are typed errors.
    let too_long = ForceIncrement {
        start_sample: n - 10,
        stage_forces_n: vec![vec![0.0; 20]; 2],
    };
    assert!(matches!(
        synth.increment_axes(n, &[too_long]),
        Err(SynthesisError::UnequalLengths { .. })
    ));
    let one_stage = ForceIncrement {
        start_sample: 0,
        stage_forces_n: vec![vec![0.0; 20]],
    };
    assert!(matches!(
        synth.increment_axes(n, &[one_stage]),
        Err(SynthesisError::StageCountMismatch { .. })
    ));
}
