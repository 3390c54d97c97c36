//! Time-domain evidence (TSA difference, mesh demodulation, envelope) of
//! the bench case: 3 axes x 25,600 samples (50 s at 512 Hz), 35 r/min
//! input (intermediate shaft 0.243 Hz, 12 revolutions), mesh tones of both
//! stages with three harmonics each plus white noise at 6 dB.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use gearfault::evidence::demod::{demod_evidence, tsa_and_demod_evidence, DemodOptions};
use gearfault::evidence::envelope::{envelope_evidence, EnvelopeOptions};
use gearfault::evidence::tsa::{tsa_evidence, TsaEvidenceOptions};
use gearfault::evidence::EvidenceInput;
use gearfault::gearbox::Gearbox;
use gearfault::sidebands::CombinedSpectrum;
use gearfault::spectrum::Window;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;

const FS_HZ: f64 = 512.0;
const SAMPLES: usize = 25_600;
const INPUT_RPM: f64 = 35.0;

fn bench(c: &mut Criterion) {
    let gearbox = Gearbox::seed_bench();
    let k = gearbox.kinematics(INPUT_RPM).unwrap();
    let (fm1, fm2) = (k.meshes[0].freq_hz, k.meshes[1].freq_hz);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let channels: Vec<Vec<f64>> = (0..3)
        .map(|a| {
            (0..SAMPLES)
                .map(|n| {
                    let t = n as f64 / FS_HZ;
                    let noise: f64 = StandardNormal.sample(&mut rng);
                    let mut s = 0.0;
                    for (h, amp) in [1.0, 0.5, 0.25].iter().enumerate() {
                        let hf = (h + 1) as f64;
                        s += amp * (2.0 * PI * hf * fm1 * t + a as f64).sin();
                        s += amp * (2.0 * PI * hf * fm2 * t + 2.0 * a as f64).sin();
                    }
                    s + 0.57 * noise
                })
                .collect()
        })
        .collect();
    let chans: Vec<&[f64]> = channels.iter().map(|c| c.as_slice()).collect();
    let spectrum = CombinedSpectrum {
        freq_step_hz: FS_HZ / SAMPLES as f64,
        n_axes: 3,
        window: Window::Hann,
        amplitude: Vec::new(),
        noise_power: Vec::new(),
        z: Vec::new(),
        floor_dof: Vec::new(),
    };
    let input = EvidenceInput {
        channels: &chans,
        sample_rate_hz: FS_HZ,
        kinematics: &k,
        gearbox: &gearbox,
        spectrum: &spectrum,
        discounted_hz: &[],
        discounted_bands_hz: &[],
        tracking_error_band_hz: 0.0,
        faithful_band_hz: FS_HZ / 2.0,
    };
    let (t, d, e) = (
        TsaEvidenceOptions::default(),
        DemodOptions::default(),
        EnvelopeOptions::default(),
    );
    let mut group = c.benchmark_group("evidence_3x25600");
    group.bench_function("tsa", |b| b.iter(|| black_box(tsa_evidence(&input, &t))));
    group.bench_function("demod", |b| {
        b.iter(|| black_box(demod_evidence(&input, &d)))
    });
    group.bench_function("envelope", |b| {
        b.iter(|| black_box(envelope_evidence(&input, &e)))
    });
    group.bench_function("all_three_shared_spectra", |b| {
        b.iter(|| {
            black_box(tsa_and_demod_evidence(&input, &t, &d));
            black_box(envelope_evidence(&input, &e));
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
