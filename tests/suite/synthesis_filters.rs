//! The shared filters against analytic responses: the Kaiser FIR's DTFT,
//! the bilinear section's warping identity, and the housing mode's step
//! response against its closed form.

use gearfault::dsp::{bessel_i0, kaiser_lowpass, Biquad, Decimator};
use std::f64::consts::PI;

/// DTFT magnitude of taps at `freq_hz` (the direct sum: the oracle).
fn fir_magnitude(taps: &[f64], freq_hz: f64, rate_hz: f64) -> f64 {
    let w = 2.0 * PI * freq_hz / rate_hz;
    let (re, im) = taps
        .iter()
        .enumerate()
        .fold((0.0, 0.0), |(re, im), (n, h)| {
            let (s, c) = (w * n as f64).sin_cos();
            (re + h * c, im - h * s)
        });
    (re * re + im * im).sqrt()
}

#[test]
fn bessel_i0_matches_tables() {
    // Abramowitz & Stegun Table 9.8 (I0(x) e^-x): I0(1) = 1.266065878, I0(5) = 27.23987182.
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    assert!(rel(bessel_i0(0.0), 1.0) < 1e-15);
    assert!(rel(bessel_i0(1.0), 1.266_065_877_752_008_4) < 1e-14);
    assert!(rel(bessel_i0(5.0), 27.239_871_823_604_44) < 1e-14);
}

#[test]
fn kaiser_lowpass_meets_its_specification() {
    let (rate, pass, stop, att_db) = (8192.0, 204.8, 768.0, 90.0);
    let taps = kaiser_lowpass(rate, pass, stop, att_db);
    assert_eq!(taps.len() % 2, 1);
    // Linear phase: symmetric taps.
    for (a, b) in taps.iter().zip(taps.iter().rev()) {
        assert_eq!(a, b);
    }
    // Passband ripple of a Kaiser design is about 10^(-A/20); allow 3x for the
    // empirical length formula.
    let ripple = 3.0 * 10f64.powf(-att_db / 20.0);
    // Required stopband: 80 dB (the recording's specification), designed at 90.
    let stop_gain = 10f64.powf(-80.0 / 20.0);
    for i in 0..=200 {
        let f = pass * i as f64 / 200.0;
        let g = fir_magnitude(&taps, f, rate);
        assert!((g - 1.0).abs() < ripple, "passband {f} Hz: gain {g}");
    }
    for i in 0..=2000 {
        let f = stop + (rate / 2.0 - stop) * i as f64 / 2000.0;
        let g = fir_magnitude(&taps, f, rate);
        assert!(g < stop_gain, "stopband {f} Hz: gain {g}");
    }
}

#[test]
fn decimator_cascade_response_is_flat_then_at_least_80_db_down() {
    // 16384 Hz -> 512 Hz: the cascade's aliasing-relevant response is the
    // product of the stage responses at the input frequency.
    let (rate, factor) = (16384.0, 32);
    let dec = Decimator::design(rate, factor, 0.4 * 512.0, 90.0);
    assert_eq!(dec.factor(), factor);
    let cascade = |f: f64| {
        let mut r = rate;
        dec.stages().iter().fold(1.0, |g, s| {
            let v = g * fir_magnitude(s.taps(), f, r);
            r /= s.factor() as f64;
            v
        })
    };
    for i in 0..=100 {
        let f = 204.8 * i as f64 / 100.0;
        assert!((cascade(f) - 1.0).abs() < 1e-3, "{f} Hz: {}", cascade(f));
    }
    for i in 0..=4000 {
        let f = 256.0 + (rate / 2.0 - 256.0) * i as f64 / 4000.0;
        assert!(cascade(f) < 1e-4, "{f} Hz: {}", cascade(f));
    }
}

#[test]
fn bilinear_section_obeys_the_warping_identity() {
    // H_d(e^{jwT}) = H(j K tan(wT/2)), K = w0 / tan(w0 T/2): the defining
    // property of the prewarped bilinear transform, here for the housing
    // transmissibility (2 z wn s + wn^2) / (s^2 + 2 z wn s + wn^2).
    let (rate, fn_hz, zeta): (f64, f64, f64) = (8192.0, 150.0, 0.05);
    let wn = 2.0 * PI * fn_hz;
    let bq = Biquad::bilinear(
        [0.0, 2.0 * zeta * wn, wn * wn],
        [1.0, 2.0 * zeta * wn, wn * wn],
        rate,
        wn,
    );
    let k = wn / (wn / (2.0 * rate)).tan();
    for f in [0.0, 1.0, 14.58, 100.0, 150.0, 200.0, 1000.0, 3000.0] {
        let wa = k * (PI * f / rate).tan();
        let r = wa / wn;
        let (nr, ni) = (1.0, 2.0 * zeta * r);
        let (dr, di) = (1.0 - r * r, 2.0 * zeta * r);
        let d = dr * dr + di * di;
        let want = ((nr * dr + ni * di) / d, (ni * dr - nr * di) / d);
        let got = bq.response(f, rate);
        let err = ((got.0 - want.0).powi(2) + (got.1 - want.1).powi(2)).sqrt();
        assert!(
            err < 1e-9 * (1.0 + want.0.hypot(want.1)),
            "{f} Hz: {got:?} vs {want:?}"
        );
    }
    // Exact at the resonance: |T(j wn)| = sqrt(1 + 4 zeta^2) / (2 zeta).
    let (re, im) = bq.response(fn_hz, rate);
    let want = (1.0 + 4.0 * zeta * zeta).sqrt() / (2.0 * zeta);
    assert!((re.hypot(im) - want).abs() < 1e-9 * want);
}

#[test]
fn housing_step_response_matches_closed_form() {
    // Step response of T(s): y(t) = 1 - e^{-z wn t} (cos wd t - (z wn / wd) sin wd t).
    let (rate, fn_hz, zeta): (f64, f64, f64) = (16384.0, 150.0, 0.05);
    let wn = 2.0 * PI * fn_hz;
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let bq = Biquad::bilinear(
        [0.0, 2.0 * zeta * wn, wn * wn],
        [1.0, 2.0 * zeta * wn, wn * wn],
        rate,
        wn,
    );
    // Input: 0 before t = 0 (sample 0 is the zero the filter starts from), 1 after.
    let n = 4096;
    let mut x = vec![1.0; n];
    x[0] = 0.0;
    bq.filter_in_place(&mut x);
    // The bilinear transform integrates like the trapezoidal rule: its
    // step response is the analog one at t = (n - 1/2) T to second order,
    // error of order (wn T)^2 relative to the peak (wn T = 0.058 here).
    let wt = wn / rate;
    let tol = wt * wt;
    for (i, y) in x.iter().enumerate().skip(1) {
        let t = (i as f64 - 0.5) / rate;
        let want =
            1.0 - (-zeta * wn * t).exp() * ((wd * t).cos() - zeta * wn / wd * (wd * t).sin());
        assert!((y - want).abs() < tol, "sample {i}: {y} vs {want}");
    }
}

#[test]
fn filter_starts_in_dc_steady_state() {
    let bq = Biquad::bilinear([0.0, 10.0, 1000.0], [1.0, 10.0, 1000.0], 1000.0, 30.0);
    let mut x = vec![2.5; 100];
    bq.filter_in_place(&mut x);
    for y in x {
        assert!((y - 2.5 * bq.dc_gain()).abs() < 1e-12);
    }
}
