//! The averaging, the decomposition and the indicators against vectors from
//! an independent numpy/scipy implementation
//! (fixtures/indicators/make_vectors.py: scipy CubicSpline with clamped
//! ends, numpy rfft order masks, scipy.stats.kurtosis(fisher=False) and
//! scipy.stats.moment).

use gearfault::indicators::{
    na4, time_synchronous_average, IndicatorEngine, MeshOrders, TsaOptions,
};
use serde_json::Value;

/// Relative tolerance on values of order one: both sides evaluate the same
/// spline (scipy by a tridiagonal solve, gearfault by a recursive
/// prefilter) and the same FFT masks, so they agree to round-off of a
/// few-thousand-term sum.
const REL_TOL: f64 = 1e-10;

fn vectors() -> Value {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/indicators/vectors.json"
    ))
    .expect("fixture present");
    serde_json::from_str(&text).expect("fixture is JSON")
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is a number"))
}

/// max |a - b| over max |b|: a scale-aware error over the whole vector.
fn assert_close_vec(name: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{name}: length");
    let scale = want.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let err = got
        .iter()
        .zip(want)
        .fold(0.0_f64, |m, (g, w)| m.max((g - w).abs()));
    assert!(
        err <= REL_TOL * scale,
        "{name}: max error {err:e}, scale {scale}"
    );
}

fn assert_close(name: &str, got: f64, want: f64) {
    assert!(
        (got - want).abs() <= REL_TOL * want.abs(),
        "{name}: {got} vs reference {want}"
    );
}

fn mesh_orders(doc: &Value) -> MeshOrders {
    let mut mesh = MeshOrders::new(doc["gear_teeth"].as_u64().unwrap() as u32);
    mesh.other_gear_teeth = doc["other_gear_teeth"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as u32)
        .collect();
    mesh.shaft_harmonics = doc["shaft_harmonics"].as_u64().unwrap() as u32;
    mesh.sideband_orders = doc["sideband_orders"].as_u64().unwrap() as u32;
    mesh
}

#[test]
fn tsa_decomposition_and_indicators_match_scipy() {
    let doc = vectors();
    let fs = num(&doc, "sample_rate_hz");
    let fr = num(&doc, "shaft_freq_hz");
    let mesh = mesh_orders(&doc);
    let mut engine = IndicatorEngine::new();
    for case in doc["cases"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let x = floats(&case["samples"]);
        let tsa = time_synchronous_average(&x, fs, fr, &TsaOptions::default()).unwrap();
        assert_eq!(
            tsa.info.revolutions as u64,
            case["revolutions"].as_u64().unwrap(),
            "{name}"
        );
        assert_eq!(
            tsa.info.samples_per_revolution as u64,
            case["samples_per_revolution"].as_u64().unwrap(),
            "{name}"
        );
        assert_close_vec(&format!("{name} tsa"), &tsa.waveform, &floats(&case["tsa"]));

        let parts = engine.decompose(&tsa, &mesh).unwrap();
        assert_close_vec(
            &format!("{name} regular"),
            &parts.regular,
            &floats(&case["regular"]),
        );
        assert_close_vec(
            &format!("{name} residual"),
            &parts.residual,
            &floats(&case["residual"]),
        );
        assert_close_vec(
            &format!("{name} difference"),
            &parts.difference,
            &floats(&case["difference"]),
        );
        assert_close_vec(
            &format!("{name} mesh amplitudes"),
            &parts.mesh_amplitudes,
            &floats(&case["mesh_amplitudes"]),
        );

        let ci = engine.indicators(&tsa, &mesh).unwrap();
        for (key, got) in [
            ("rms", ci.rms),
            ("peak_to_peak", ci.peak_to_peak),
            ("crest_factor", ci.crest_factor),
            ("kurtosis", ci.kurtosis),
            ("fm0", ci.fm0),
            ("fm4", ci.fm4),
            ("na4", ci.na4),
            ("m6a", ci.m6a),
            ("m8a", ci.m8a),
            ("energy_ratio", ci.energy_ratio),
            ("residual_variance", ci.residual_variance),
        ] {
            assert_close(&format!("{name} {key}"), got, num(case, key));
        }
        assert_eq!(ci.na4_records, 1);
    }
}

#[test]
fn run_ensemble_na4_matches_scipy() {
    let doc = vectors();
    let fs = num(&doc, "sample_rate_hz");
    let fr = num(&doc, "shaft_freq_hz");
    let mesh = mesh_orders(&doc);
    let cases = doc["cases"].as_array().unwrap();
    let mut engine = IndicatorEngine::new();
    let mut history = Vec::new();
    let mut last = None;
    for case in cases {
        let x = floats(&case["samples"]);
        let tsa = time_synchronous_average(&x, fs, fr, &TsaOptions::default()).unwrap();
        let ci = engine
            .indicators_with_history(&tsa, &mesh, &history)
            .unwrap();
        assert_eq!(ci.na4_records, history.len() + 1);
        history.push(ci.residual_variance);
        last = Some((ci, engine.decompose(&tsa, &mesh).unwrap().residual));
    }
    let (ci, residual) = last.unwrap();
    let want = num(&doc, "na4_ensemble_last_with_history");
    assert_close("ensemble NA4", ci.na4, want);
    assert_close("na4()", na4(&residual, &history[..2]).unwrap(), want);
}
