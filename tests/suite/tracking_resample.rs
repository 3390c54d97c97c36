//! Angular resampling: a ramp's mesh line, once resampled with the estimated
//! profile, is as sharp as at constant speed, and a phase-pulse fault's
//! sidebands survive.

use crate::tracking_support;

use gearfault::gearbox::Gearbox;
use gearfault::spectrum::{AmplitudeOptions, SpectrumPlanner};
use gearfault::tracking::{estimate_profile, resample_channels, EstimateOptions};
use tracking_support::{AngleLaw, Synth, INTERMEDIATE_ORDER, STAGE_ORDERS};

/// Interpolated Hann peak amplitude of the resampled ramp against the
/// constant-speed recording at the same mean speed: within 3 % (0.26 dB;
/// the interpolation's scalloping correction is good to about 1 %, the
/// rest is the estimate's residual phase error).
const PEAK_REL_TOL: f64 = 0.03;

/// Sideband amplitudes of the fault: within 10 % of the constant-speed ones.
const SIDEBAND_REL_TOL: f64 = 0.10;

fn peak(x: &[f64], fs: f64, f_hz: f64) -> f64 {
    let mut planner = SpectrumPlanner::new();
    let s = planner
        .amplitude_spectrum(x, fs, &AmplitudeOptions::default())
        .unwrap();
    let half = 3.0 * s.freq_step_hz;
    s.find_peak(f_hz - half, f_hz + half).unwrap().amplitude
}

fn resampled(s: &Synth) -> (Vec<Vec<f64>>, f64) {
    let ch = s.channels();
    let p = estimate_profile(
        &ch,
        s.fs_hz,
        &Gearbox::seed_bench(),
        &EstimateOptions::default(),
        "ramp",
    )
    .unwrap()
    .unwrap();
    assert!(p.varies);
    (resample_channels(&ch, &p, "ramp").unwrap(), p.mean_rpm)
}

#[test]
fn resampled_ramp_mesh_lines_are_as_sharp_as_at_constant_speed() {
    let law = AngleLaw::Ramp {
        from_rpm: 30.0,
        to_rpm: 40.0,
        duration_s: 50.0,
    };
    let ramp = Synth::new(law, 31);
    let (res, mean_rpm) = resampled(&ramp);
    let constant = Synth::new(AngleLaw::Constant { rpm: mean_rpm }, 32).channels();
    let raw = ramp.channels();
    let f_in = mean_rpm / 60.0;
    for (stage, &order) in STAGE_ORDERS.iter().enumerate() {
        let f = order * f_in;
        let (a_res, a_const, a_raw) = (
            peak(&res[0], ramp.fs_hz, f),
            peak(&constant[0], ramp.fs_hz, f),
            peak(&raw[0], ramp.fs_hz, f),
        );
        eprintln!(
            "stage {stage}: resampled {a_res:.4}, constant {a_const:.4}, raw ramp {a_raw:.4}"
        );
        assert!(
            ((a_res - a_const) / a_const).abs() < PEAK_REL_TOL,
            "stage {stage}: {a_res} vs {a_const}"
        );
        // Without resampling the ramp smears the line (the test can fail).
        assert!(a_raw < 0.2 * a_const);
    }
}

#[test]
fn phase_pulse_sidebands_survive_the_resampling() {
    let law = AngleLaw::Ramp {
        from_rpm: 32.0,
        to_rpm: 38.0,
        duration_s: 50.0,
    };
    // Low noise: the sidebands stand 25 dB over the floor, so the two
    // recordings' different noise moves them by a few percent at most.
    let mut ramp = Synth::new(law, 41);
    ramp.noise_rms = 0.05;
    ramp.phase_pulse_cycles = 0.3;
    let (res, mean_rpm) = resampled(&ramp);
    let mut constant = Synth::new(AngleLaw::Constant { rpm: mean_rpm }, 42);
    constant.phase_pulse_cycles = 0.3;
    constant.noise_rms = 0.05;
    let cst = constant.channels();
    let f_in = mean_rpm / 60.0;
    let mesh = STAGE_ORDERS[1] * f_in;
    // Orders 3 and 4, the lowest the comb reads: slower synchronous
    // changes (orders 1 and 2 of the intermediate shaft, 0.42 and 0.83
    // input orders) are followed as speed (gearfault::tracking::phase,
    // MIN_FITTED_INPUT_ORDER).
    for k in [-4.0, -3.0, 3.0, 4.0] {
        let f = mesh + k * INTERMEDIATE_ORDER * f_in;
        let (a_res, a_const) = (peak(&res[0], ramp.fs_hz, f), peak(&cst[0], ramp.fs_hz, f));
        eprintln!("sideband {k:+}: resampled {a_res:.4}, constant {a_const:.4}");
        assert!(
            ((a_res - a_const) / a_const).abs() < SIDEBAND_REL_TOL,
            "sideband {k}: {a_res} vs {a_const}"
        );
    }
}

/// Near Nyquist the resampled record holds the tone it should: a tone at
/// 0.45 fs, resampled to a 1 % wobble's angle grid, against its exact value
/// at the grid's instants (`cos(2 pi f u / fs)`, `u` the fractional sample
/// positions of `grid_positions`). The cubic spline alone errs by tens of
/// per cent there (its error grows as f^4 and depends on where between
/// samples each point falls, so it modulates the band); read from the
/// band-limited 4x grid (`RESAMPLE_UPSAMPLE_FACTOR`) the error is below
/// 1 % away from the record's ends (where the FFT's periodic extension
/// rings).
#[test]
fn a_tone_near_nyquist_survives_the_resampling() {
    use gearfault::tracking::resample::grid_positions;
    use gearfault::tracking::{ProfileSource, SpeedProfile};
    use std::f64::consts::TAU;
    const FS_HZ: f64 = 512.0;
    const N: usize = 25_600;
    let (input_hz, wobble_rel, wobble_hz) = (35.0 / 60.0, 0.01, 0.2);
    let angle_rev: Vec<f64> = (0..N)
        .map(|i| {
            let t = i as f64 / FS_HZ;
            input_hz * (t + wobble_rel * (TAU * wobble_hz * t).sin() / (TAU * wobble_hz))
        })
        .collect();
    let profile = SpeedProfile {
        source: ProfileSource::Tachometer,
        varies: true,
        mean_rpm: 35.0,
        min_rpm: 35.0 * (1.0 - wobble_rel),
        max_rpm: 35.0 * (1.0 + wobble_rel),
        peak_to_peak_rel: 2.0 * wobble_rel,
        harmonics_used: 0,
        time_s: vec![],
        speed_rpm: vec![],
        angle_rev: angle_rev.clone(),
        sample_rate_hz: FS_HZ,
    };
    let tone_hz = 0.45 * FS_HZ;
    let x: Vec<f64> = (0..N)
        .map(|i| (TAU * tone_hz * i as f64 / FS_HZ).cos())
        .collect();
    let y = resample_channels(&[x], &profile, "tone").unwrap().remove(0);
    let u = grid_positions(&angle_rev);
    let worst = (N / 10..N - N / 10)
        .map(|j| (y[j] - (TAU * tone_hz * u[j] / FS_HZ).cos()).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-2,
        "largest error {worst:.3e} of a unit tone at 0.45 fs"
    );
}
