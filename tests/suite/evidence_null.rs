//! The nulls of the TSA and demodulation evidence on healthy recordings of
//! the independent generator (`tests/suite/generator/`, issue 9): every item's
//! p-value must be uniform, with every confounder the generator has. The
//! table also lists the comb and envelope items (the fused kinds whose
//! nulls are analytic).
//!
//! `GF_NULL_N=200 cargo test --release --test suite -- --ignored evidence_null::null_table --nocapture`
//! prints, per confounder and (kind, shaft, stage), the items' counts below
//! 0.05, 0.01 and 1e-3, the smallest p and the Kolmogorov-Smirnov distance
//! from the uniform.

use crate::generator;

use gearfault::diagnose::{diagnose, DiagnoseOptions};
use gearfault::evidence::{Evidence, EvidenceKind};
use gearfault::gearbox::Gearbox;
use generator::{generate, Confounders, GenOptions, SpeedProfile};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use std::path::Path;

fn gearbox() -> Gearbox {
    Gearbox::from_path(&Path::new(env!("CARGO_MANIFEST_DIR")).join("data/bench-gearbox.json"))
        .expect("bench gearbox")
}

/// SNR drawn per healthy recording, dB (issue 9: 0-20 dB).
const SNR_DB: (f64, f64) = (0.0, 20.0);

/// Seeds of this file (apart from the detection-rate seeds).
const NULL_SEED: u64 = 3_000_000_000;
const SEED_STRIDE: u64 = 1_000_000;

fn only(f: fn(&mut Confounders)) -> Confounders {
    let mut c = Confounders::NONE;
    f(&mut c);
    c
}

/// The healthy scenes: name, confounders, speed profile.
fn scenes() -> Vec<(&'static str, Confounders, SpeedProfile)> {
    let k = SpeedProfile::Constant;
    vec![
        ("clean", Confounders::NONE, k),
        ("eccentricity", only(|c| c.eccentricity = true), k),
        ("knocks", only(|c| c.knocks = true), k),
        ("bearing tone", only(|c| c.bearing = true), k),
        ("mains", only(|c| c.mains = true), k),
        ("DC + drift", only(|c| c.dc_drift = true), k),
        ("pink noise", only(|c| c.pink_noise = true), k),
        ("all confounders", Confounders::ALL, k),
    ]
}

/// The TSA, demodulation, comb and envelope items of one healthy recording (speed given
/// as the recording's mean).
fn items(gb: &Gearbox, c: Confounders, speed: SpeedProfile, seed: u64) -> Vec<Evidence> {
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(99);
    let options = GenOptions {
        confounders: c,
        speed,
        snr_db: Some(SNR_DB.0 + (SNR_DB.1 - SNR_DB.0) * r.gen::<f64>()),
        ..GenOptions::default()
    };
    let g = generate(gb, &options, seed);
    let d = diagnose(
        &g.recording,
        gb,
        &DiagnoseOptions {
            input_speed_rpm: Some(g.truth.mean_speed_rpm),
            ..DiagnoseOptions::default()
        },
    )
    .expect("diagnosis");
    d.diagnostic_evidence
        .into_iter()
        .chain(d.evidence)
        .filter(|e| {
            matches!(
                e.kind,
                EvidenceKind::TsaDifference
                    | EvidenceKind::Demodulation
                    | EvidenceKind::SidebandComb
                    | EvidenceKind::Envelope
            )
        })
        .collect()
}

/// Kolmogorov-Smirnov distance of `p` from the uniform on [0, 1].
fn ks_uniform(p: &mut [f64]) -> f64 {
    p.sort_by(f64::total_cmp);
    let n = p.len() as f64;
    p.iter()
        .enumerate()
        .map(|(i, &x)| ((i + 1) as f64 / n - x).max(x - i as f64 / n))
        .fold(0.0, f64::max)
}

/// Per (scene, kind, shaft, stage): the p-values of `n` recordings.
type Key = (String, EvidenceKind, String, Option<usize>);

fn collect(n: u64, scene_filter: &[String]) -> Vec<(Key, Vec<f64>)> {
    let gb = gearbox();
    let mut out: Vec<(Key, Vec<f64>)> = Vec::new();
    for (si, (name, c, speed)) in scenes().into_iter().enumerate() {
        if !scene_filter.is_empty() && !scene_filter.iter().any(|f| name.contains(f.as_str())) {
            continue;
        }
        // GF_NULL_BASE: the first seed (e.g. a detection_rates row's,
        // whose SNR draw this file shares).
        let base = std::env::var("GF_NULL_BASE")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(NULL_SEED + si as u64 * SEED_STRIDE);
        let all: Vec<(u64, Vec<Evidence>)> = (base..base + n)
            .into_par_iter()
            .map(|s| (s, items(&gb, c, speed, s)))
            .collect();
        for (seed, e) in all
            .into_iter()
            .flat_map(|(s, v)| v.into_iter().map(move |e| (s, e)))
        {
            if e.p_value < 1e-3 && std::env::var("GF_NULL_SEEDS").is_ok() {
                println!(
                    "{name} seed {seed}: {:?} {} stage {:?} p {:.1e}",
                    e.kind, e.shaft, e.stage_index, e.p_value
                );
            }
            let key = (name.to_string(), e.kind, e.shaft.clone(), e.stage_index);
            match out.iter_mut().find(|(k, _)| *k == key) {
                Some((_, v)) => v.push(e.p_value),
                None => out.push((key, vec![e.p_value])),
            }
        }
    }
    out
}

/// Recordings per scene of the fast null test.
const FAST_PER_SCENE: u64 = 12;
/// Level of each check of the fast null test: a null that holds fails it
/// with at most this probability (per check).
const NULL_TEST_LEVEL: f64 = 1e-3;
/// Seeds of the fast null test (apart from the table's).
const FAST_NULL_SEED: u64 = NULL_SEED + 100 * SEED_STRIDE;

/// Fewest of `n` items below `alpha` that a valid null gives with
/// probability below [`NULL_TEST_LEVEL`] (binomial; the items of one
/// recording are dependent, which widens the spread a little, hence the
/// strict level).
fn too_many(n: usize, alpha: f64) -> usize {
    use statrs::distribution::{Binomial, DiscreteCDF};
    let b = Binomial::new(alpha, n as u64).expect("binomial");
    (1..=n as u64)
        .find(|&k| b.sf(k - 1) < NULL_TEST_LEVEL)
        .map_or(n + 1, |k| k as usize)
}

/// Healthy recordings of every scene (each confounder alone and all of
/// them): per kind, no p-value below `NULL_TEST_LEVEL / items`
/// (Bonferroni over every item of the test), and no more p-values below
/// 0.01 than a valid null gives with probability `NULL_TEST_LEVEL`.
/// Before the band-limited resampling, the mains exclusion and the
/// second-order exclusion the demodulation gave p = 1e-14 with mains,
/// 1e-9 with a bearing tone and 1.6e-7 with pink noise on recordings of
/// this generator.
#[test]
fn demodulation_and_tsa_nulls_hold_with_every_confounder() {
    let gb = gearbox();
    let jobs: Vec<(usize, u64)> = (0..scenes().len())
        .flat_map(|si| {
            let base = FAST_NULL_SEED + si as u64 * SEED_STRIDE;
            (base..base + FAST_PER_SCENE).map(move |s| (si, s))
        })
        .collect();
    let all: Vec<(usize, u64, Vec<Evidence>)> = jobs
        .into_par_iter()
        .map(|(si, seed)| {
            let (_, c, speed) = scenes()[si];
            (si, seed, items(&gb, c, speed, seed))
        })
        .collect();
    for kind in [EvidenceKind::Demodulation, EvidenceKind::TsaDifference] {
        let p: Vec<(f64, String)> = all
            .iter()
            .flat_map(|(si, seed, v)| {
                v.iter().filter(|e| e.kind == kind).map(move |e| {
                    (
                        e.p_value,
                        format!(
                            "{} seed {seed} {} stage {:?}",
                            scenes()[*si].0,
                            e.shaft,
                            e.stage_index
                        ),
                    )
                })
            })
            .collect();
        let n = p.len();
        assert!(n >= 2 * all.len(), "{kind:?}: only {n} items");
        let (min, at) = p
            .iter()
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .cloned()
            .expect("items");
        assert!(
            min * n as f64 >= NULL_TEST_LEVEL,
            "{kind:?}: p = {min:.2e} ({at}) of {n} healthy items"
        );
        let below = p.iter().filter(|x| x.0 < 0.01).count();
        let limit = too_many(n, 0.01);
        eprintln!("{kind:?}: {n} items, {below} below 0.01 (fails at {limit}), smallest {min:.2e}");
        assert!(
            below < limit,
            "{kind:?}: {below} of {n} healthy items below 0.01 (a valid null: fewer than {limit})"
        );
    }
}

#[test]
#[ignore = "diagnostic: the null table (GF_NULL_N recordings per scene, GF_NULL_SCENES to filter)"]
fn null_table() {
    let n: u64 = std::env::var("GF_NULL_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100);
    let filter: Vec<String> = std::env::var("GF_NULL_SCENES")
        .map(|v| v.split(',').map(|s| s.trim().to_string()).collect())
        .unwrap_or_default();
    let start = std::time::Instant::now();
    let table = collect(n, &filter);
    println!("| scene | kind | shaft | stage | N | p<0.05 | p<0.01 | p<1e-3 | min p | KS D |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for ((scene, kind, shaft, stage), mut p) in table {
        let c = |a: f64| p.iter().filter(|&&x| x < a).count();
        let (c05, c01, c001) = (c(0.05), c(0.01), c(1e-3));
        let min = p.iter().copied().fold(1.0, f64::min);
        let d = ks_uniform(&mut p);
        println!(
            "| {scene} | {kind:?} | {shaft} | {} | {} | {c05} | {c01} | {c001} | {min:.1e} | {d:.3} |",
            stage.map_or("-".into(), |s| s.to_string()),
            p.len()
        );
    }
    println!("{:.1} s", start.elapsed().as_secs_f64());
}

/// For one healthy recording (`GF_PROBE_SCENE`, `GF_PROBE_SEED`): per shaft
/// and gear, the demodulation bands' orders whose synchronous bin stands
/// highest over the mean of its own order's surrogate offsets, summed over
/// axes, with the distance (in order-transform bins) to the nearest known
/// non-synchronous line.
#[test]
#[ignore = "diagnostic: where a small demodulation p-value comes from"]
fn probe() {
    use gearfault::evidence::tsa::{order_spectra, OrderOptions};
    use gearfault::evidence::EvidenceInput;
    use gearfault::sidebands::CombinedSpectrum;
    use gearfault::spectrum::Window;
    let scene_name = std::env::var("GF_PROBE_SCENE").unwrap_or_else(|_| "pink".into());
    let seed: u64 = std::env::var("GF_PROBE_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(NULL_SEED);
    let (_, c, speed) = scenes()
        .into_iter()
        .find(|s| s.0.contains(scene_name.as_str()))
        .expect("scene");
    let gb = gearbox();
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(99);
    let options = GenOptions {
        confounders: c,
        speed,
        snr_db: Some(SNR_DB.0 + (SNR_DB.1 - SNR_DB.0) * r.gen::<f64>()),
        ..GenOptions::default()
    };
    let g = generate(&gb, &options, seed);
    let d = diagnose(
        &g.recording,
        &gb,
        &DiagnoseOptions {
            input_speed_rpm: Some(g.truth.mean_speed_rpm),
            ..DiagnoseOptions::default()
        },
    )
    .expect("diagnosis");
    for e in d.diagnostic_evidence.iter() {
        println!(
            "{:?} {} gear {:?}: p={:.2e}",
            e.kind, e.shaft, e.gear, e.p_value
        );
    }
    for x in &d.discounted {
        println!("discounted: {} {:.3} Hz", x.what, x.freq_hz);
    }
    println!("bearing order {:.4}", g.truth.bearing_order);
    let kin = gb.kinematics(d.speed.input_speed_rpm).unwrap();
    let chans: Vec<&[f64]> = g
        .recording
        .channels
        .iter()
        .map(|c| c.samples.as_slice())
        .collect();
    let spectrum = CombinedSpectrum {
        freq_step_hz: 512.0 / chans[0].len() as f64,
        n_axes: chans.len(),
        window: Window::Hann,
        amplitude: Vec::new(),
        noise_power: Vec::new(),
        z: Vec::new(),
        floor_dof: Vec::new(),
    };
    let discounted_hz: Vec<f64> = Vec::new();
    let input = EvidenceInput {
        channels: &chans,
        sample_rate_hz: 512.0,
        kinematics: &kin,
        gearbox: &gb,
        spectrum: &spectrum,
        discounted_hz: &discounted_hz,
        discounted_bands_hz: &[],
        tracking_error_band_hz: 0.0,
        faithful_band_hz: 256.0,
    };
    for s in &kin.shafts {
        let spec = order_spectra(&input, &s.shaft, &OrderOptions::default()).unwrap();
        let rr = spec.revolutions;
        println!(
            "shaft {} R {} M {} S {:.3}",
            s.shaft,
            rr,
            spec.points_per_revolution,
            512.0 / s.freq_hz
        );
        let mut rows: Vec<(f64, usize)> = Vec::new();
        for k in 0..=spec.max_order() {
            if !spec.free[k] {
                continue;
            }
            let (mut p0, mut ps) = (0.0, 0.0);
            for a in 0..spec.bins.len() {
                p0 += spec.bin(a, k, 0).norm_sqr();
                for j in 1..rr {
                    ps += spec.bin(a, k, j).norm_sqr();
                }
            }
            ps /= (rr - 1) as f64;
            rows.push((p0 / ps, k));
        }
        rows.sort_by(|a, b| b.0.total_cmp(&a.0));
        for (ratio, k) in rows.iter().take(6) {
            let f = *k as f64 * s.freq_hz;
            println!("   order {k} ({f:.3} Hz): sync / surrogate power {ratio:.1}");
        }
    }
}
