//! Wavelet denoising throughput: db8, level 5, universal soft thresholding
//! (the CLI default) on 25,600 samples (50 s at 512 Hz) and 4,000,000 samples,
//! reported in samples/s; plus wavedec and waverec alone, and the portable
//! kernels for comparison with the AVX2 ones.
//!
//! `cargo bench --features bench --bench denoise -- --warm-up-time 1 --measurement-time 3`

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use gearfault::denoise::{Coefficients, DenoiseConfig, Denoiser, Dwt, Extension, Wavelet};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn signal(n: usize) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let noise = Normal::new(0.0, 0.3).unwrap();
    (0..n)
        .map(|i| {
            (2.0 * std::f64::consts::PI * 14.58 * i as f64 / 512.0).sin() + noise.sample(&mut rng)
        })
        .collect()
}

fn bench_denoise(c: &mut Criterion) {
    let mut group = c.benchmark_group("denoise_db8_level5");
    for n in [25_600usize, 4_000_000] {
        let x = signal(n);
        group.throughput(Throughput::Elements(n as u64));
        if n > 1_000_000 {
            group.sample_size(10);
        }
        let config = DenoiseConfig::default();
        let mut plan = Denoiser::new(&config).unwrap();
        let mut out = Vec::with_capacity(n + 1);
        group.bench_with_input(BenchmarkId::new("denoise", n), &x, |b, x| {
            b.iter(|| plan.denoise_into(black_box(x), &mut out).unwrap())
        });
        let wavelet = Wavelet::new("db8").unwrap();
        for (label, mut dwt) in [
            ("simd", Dwt::new(wavelet.clone(), Extension::Symmetric)),
            (
                "portable",
                Dwt::new(wavelet.clone(), Extension::Symmetric).with_portable_kernels(),
            ),
        ] {
            let mut coeffs = Coefficients::default();
            group.bench_with_input(
                BenchmarkId::new(format!("wavedec_{label}"), n),
                &x,
                |b, x| {
                    b.iter(|| {
                        dwt.wavedec_into(black_box(x), Some(5), &mut coeffs)
                            .unwrap()
                    })
                },
            );
            group.bench_with_input(
                BenchmarkId::new(format!("waverec_{label}"), n),
                &x,
                |b, _| b.iter(|| dwt.waverec_into(black_box(&coeffs), &mut out).unwrap()),
            );
        }
    }
    group.finish();
}

criterion_group!(benches, bench_denoise);
criterion_main!(benches);
