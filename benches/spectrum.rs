//! Spectrum of 25,600 samples (50 s at 512 Hz): amplitude (Hann), Welch,
//! envelope spectrum, both from one FFT, and the noise floor of the
//! 12,801-bin amplitude spectrum, with a reused planner.
use criterion::{criterion_group, criterion_main, Criterion};
use gearfault::sidebands::{noise_floor_power, SidebandOptions};
use gearfault::spectrum::{AmplitudeOptions, SpectrumPlanner, WelchOptions};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

fn bench(c: &mut Criterion) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let x: Vec<f64> = (0..25_600)
        .map(|_| StandardNormal.sample(&mut rng))
        .collect();
    let mut planner = SpectrumPlanner::new();
    let opts = AmplitudeOptions::default();
    let mut out = Vec::new();
    c.bench_function("amplitude_hann_25600", |b| {
        b.iter(|| planner.amplitude_into(&x, 512.0, &opts, &mut out).unwrap())
    });
    c.bench_function("welch_default_25600", |b| {
        b.iter(|| {
            planner
                .welch_psd(&x, 512.0, &WelchOptions::default())
                .unwrap()
        })
    });
    c.bench_function("envelope_spectrum_25600", |b| {
        b.iter(|| planner.envelope_spectrum(&x, 512.0, &opts).unwrap())
    });
    let mut env = Vec::new();
    c.bench_function("hann_amplitude_and_envelope_25600", |b| {
        b.iter(|| {
            planner
                .hann_amplitude_and_envelope_into(&x, 512.0, &mut out, &mut env)
                .unwrap()
        })
    });
    planner.amplitude_into(&x, 512.0, &opts, &mut out).unwrap();
    let half_window = SidebandOptions::default().floor_half_window_bins;
    let exclude: Vec<bool> = (0..out.len()).map(|k| k % 50 < 5).collect();
    c.bench_function("noise_floor_12801_bins", |b| {
        b.iter(|| noise_floor_power(&out, None, half_window))
    });
    c.bench_function("noise_floor_12801_bins_10pc_excluded", |b| {
        b.iter(|| noise_floor_power(&out, Some(&exclude), half_window))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
