//! Import throughput: CSV (MB/s of text), gzip CSV and WAV, from memory
//! (file-system time excluded). Inputs are generated deterministically:
//! a 50 s, 512 Hz triaxial recording written by `write_path` (shortest
//! round-trip floats), and a ~30 MB plain CSV of three columns with six
//! decimals like a DAQ export.
//!
//! The structured formats (MAT v5, LVM, UFF 58, TDMS plain and
//! interleaved) are the same 50 s recording laid out as each format's
//! writer does (built here by hand, so the bench needs no Python). The
//! streamed path (`import_path` on a plain CSV file, page cache warm) is
//! measured on the 30 MB file. Run: `cargo bench --features bench --bench import -- --warm-up-time 1 --measurement-time 3`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use gearfault::recording::{
    import_bytes, import_path, write_path, Channel, ImportOptions, Recording,
};
use rand::{Rng, SeedableRng};
use std::hint::black_box;
use std::path::Path;

/// Bench recording: 50 s at 512 Hz, three axes.
const BENCH_RATE_HZ: f64 = 512.0;
const BENCH_DURATION_S: f64 = 50.0;
/// Rows of the large file: ~30 bytes per row gives ~30 MB.
const LARGE_ROWS: usize = 1_000_000;

fn triaxial(n: usize) -> Recording {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    Recording {
        sample_rate_hz: BENCH_RATE_HZ,
        channels: ["x", "y", "z"]
            .iter()
            .map(|name| Channel {
                name: (*name).into(),
                unit: Some("m/s^2".into()),
                samples: (0..n).map(|_| rng.gen_range(-5.0..5.0)).collect(),
            })
            .collect(),
        source: "bench".into(),
        metadata: vec![],
    }
}

fn written(rec: &Recording, name: &str) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    write_path(&path, rec).unwrap();
    std::fs::read(path).unwrap()
}

fn large_csv() -> Vec<u8> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut s = String::from("# Sample rate: 12.8 kHz\nx,y,z\n");
    for _ in 0..LARGE_ROWS {
        use std::fmt::Write;
        let (a, b, c): (f64, f64, f64) = (
            rng.gen_range(-5.0..5.0),
            rng.gen_range(-5.0..5.0),
            rng.gen_range(-5.0..5.0),
        );
        let _ = writeln!(s, "{a:.6},{b:.6},{c:.6}");
    }
    s.into_bytes()
}

/// A headerless recorder export: time column + three channels, signed
/// exponents, LARGE_ROWS rows at 512 Hz (the time-column detection path).
fn headerless_time_csv() -> Vec<u8> {
    use std::fmt::Write;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
    let mut s = String::new();
    for i in 0..LARGE_ROWS {
        let t = i as f64 / BENCH_RATE_HZ;
        let (a, b, c): (f64, f64, f64) = (
            rng.gen_range(-5.0..5.0),
            rng.gen_range(-5.0..5.0),
            rng.gen_range(-5.0..5.0),
        );
        let _ = writeln!(s, "{t:+.9E}, {a:+.6E}, {b:+.6E}, {c:+.6E}");
    }
    s.into_bytes()
}

/// A TDMS file of `rec` in one segment, following NI's layout: a group
/// `g` and one f64 channel per axis with `wf_increment`, the raw data
/// channel after channel or interleaved value by value.
fn tdms_file(rec: &Recording, interleaved: bool) -> Vec<u8> {
    fn string(out: &mut Vec<u8>, s: &str) {
        out.extend_from_slice(&(s.len() as u32).to_le_bytes());
        out.extend_from_slice(s.as_bytes());
    }
    const F64_CODE: u32 = 10;
    let n = rec.len_samples();
    let mut meta = Vec::new();
    meta.extend_from_slice(&(rec.channels.len() as u32 + 1).to_le_bytes());
    string(&mut meta, "/'g'");
    meta.extend_from_slice(&u32::MAX.to_le_bytes());
    meta.extend_from_slice(&0u32.to_le_bytes());
    for c in &rec.channels {
        string(&mut meta, &format!("/'g'/'{}'", c.name));
        meta.extend_from_slice(&20u32.to_le_bytes());
        meta.extend_from_slice(&F64_CODE.to_le_bytes());
        meta.extend_from_slice(&1u32.to_le_bytes());
        meta.extend_from_slice(&(n as u64).to_le_bytes());
        meta.extend_from_slice(&1u32.to_le_bytes());
        string(&mut meta, "wf_increment");
        meta.extend_from_slice(&F64_CODE.to_le_bytes());
        meta.extend_from_slice(&(1.0 / rec.sample_rate_hz).to_le_bytes());
    }
    let mut raw = Vec::with_capacity(n * rec.channels.len() * 8);
    if interleaved {
        for i in 0..n {
            for c in &rec.channels {
                raw.extend_from_slice(&c.samples[i].to_le_bytes());
            }
        }
    } else {
        for c in &rec.channels {
            for v in &c.samples {
                raw.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    // ToC: metadata, new object list, raw data (+ interleaved).
    let toc: u32 = (1 << 1) | (1 << 2) | (1 << 3) | if interleaved { 1 << 5 } else { 0 };
    let mut out = b"TDSm".to_vec();
    out.extend_from_slice(&toc.to_le_bytes());
    out.extend_from_slice(&4713u32.to_le_bytes());
    out.extend_from_slice(&((meta.len() + raw.len()) as u64).to_le_bytes());
    out.extend_from_slice(&(meta.len() as u64).to_le_bytes());
    out.extend_from_slice(&meta);
    out.extend_from_slice(&raw);
    out
}

/// Appends one MAT v5 miMATRIX element holding a real double array
/// (column-major), as scipy.io.savemat lays it out (MAT-File Format, ch. 1).
fn mat_matrix(out: &mut Vec<u8>, name: &str, rows: u32, cols: u32, values: &[f64]) {
    let pad8 = |n: usize| (n + 7) & !7;
    let mut body = Vec::new();
    body.extend_from_slice(&6u32.to_le_bytes()); // miUINT32 array flags
    body.extend_from_slice(&8u32.to_le_bytes());
    body.extend_from_slice(&6u32.to_le_bytes()); // class mxDOUBLE
    body.extend_from_slice(&0u32.to_le_bytes());
    body.extend_from_slice(&5u32.to_le_bytes()); // miINT32 dimensions
    body.extend_from_slice(&8u32.to_le_bytes());
    body.extend_from_slice(&rows.to_le_bytes());
    body.extend_from_slice(&cols.to_le_bytes());
    body.extend_from_slice(&1u32.to_le_bytes()); // miINT8 name
    body.extend_from_slice(&(name.len() as u32).to_le_bytes());
    body.extend_from_slice(name.as_bytes());
    body.resize(pad8(body.len()), 0);
    body.extend_from_slice(&9u32.to_le_bytes()); // miDOUBLE real part
    body.extend_from_slice(&((values.len() * 8) as u32).to_le_bytes());
    for v in values {
        body.extend_from_slice(&v.to_le_bytes());
    }
    out.extend_from_slice(&14u32.to_le_bytes()); // miMATRIX
    out.extend_from_slice(&(body.len() as u32).to_le_bytes());
    out.extend_from_slice(&body);
}

fn mat_file(rec: &Recording) -> Vec<u8> {
    let mut out = b"MATLAB 5.0 MAT-file, bench".to_vec();
    out.resize(116, b' ');
    out.extend_from_slice(&[0; 8]);
    out.extend_from_slice(&0x0100u16.to_le_bytes());
    out.extend_from_slice(b"IM");
    let n = rec.len_samples();
    let values: Vec<f64> = rec
        .channels
        .iter()
        .flat_map(|c| c.samples.iter().copied())
        .collect();
    mat_matrix(
        &mut out,
        "data",
        n as u32,
        rec.channels.len() as u32,
        &values,
    );
    mat_matrix(&mut out, "fs", 1, 1, &[rec.sample_rate_hz]);
    out
}

/// An LVM file (NI writer version 2 layout) of the recording, one segment.
fn lvm_file(rec: &Recording) -> Vec<u8> {
    use std::fmt::Write;
    let mut s = String::from("LabVIEW Measurement\t\nWriter_Version\t2\nReader_Version\t2\nSeparator\tTab\nDecimal_Separator\t.\nX_Columns\tOne\n***End_of_Header***\t\n\n");
    let n = rec.len_samples();
    let _ = writeln!(s, "Channels\t3\nSamples\t{n}\t{n}\t{n}\nDelta_X\t{0}\t{0}\t{0}\n***End_of_Header***\nX_Value\tx\ty\tz\tComment", 1.0 / rec.sample_rate_hz);
    for i in 0..n {
        let _ = write!(s, "{}", i as f64 / rec.sample_rate_hz);
        for c in &rec.channels {
            let _ = write!(s, "\t{:.6}", c.samples[i]);
        }
        s.push('\n');
    }
    s.into_bytes()
}

/// A UFF dataset-58 ASCII file, one dataset per channel (4E20.12 data).
fn uff_file(rec: &Recording) -> Vec<u8> {
    use std::fmt::Write;
    let mut s = String::new();
    let n = rec.len_samples();
    for c in &rec.channels {
        let _ = write!(s, "    -1\n    58\n{}\nNONE\nNONE\nNONE\nNONE\n    1         0    0         0       NONE         1   1       NONE         0   0\n", c.name);
        let _ = writeln!(
            s,
            "{:>10}{:>10}{:>10}{:>13.5e}{:>13.5e}{:>13.5e}",
            4,
            n,
            1,
            0.0,
            1.0 / rec.sample_rate_hz,
            0.0
        );
        s.push_str("        17    0    0    0 NONE                 s                   \n        12    0    0    0 NONE                 m/s^2               \n        13    0    0    0 NONE                 NONE                \n         0    0    0    0 NONE                 NONE                \n");
        for chunk in c.samples.chunks(4) {
            for v in chunk {
                let _ = write!(s, "{v:>20.11e}");
            }
            s.push('\n');
        }
        s.push_str("    -1\n");
    }
    s.into_bytes()
}

fn bench(c: &mut Criterion) {
    let n = (BENCH_RATE_HZ * BENCH_DURATION_S) as usize;
    let rec = triaxial(n);
    let csv = written(&rec, "b.csv");
    let gz = written(&rec, "b.csv.gz");
    let wav = written(&rec, "b.wav");
    let large = large_csv();
    let headerless = headerless_time_csv();
    let mat = mat_file(&rec);
    let lvm = lvm_file(&rec);
    let uff = uff_file(&rec);
    let tdms = tdms_file(&rec, false);
    let tdms_interleaved = tdms_file(&rec, true);
    let opts = ImportOptions::default();
    let mut g = c.benchmark_group("import");
    g.sample_size(10);
    for (label, name, bytes) in [
        ("csv_50s_512hz_triaxial", "b.csv", &csv),
        ("csv_30mb_3col", "l.csv", &large),
        (
            "csv_gz_50s_512hz_triaxial (compressed bytes)",
            "b.csv.gz",
            &gz,
        ),
        ("wav_f32_50s_512hz_triaxial", "b.wav", &wav),
        ("csv_headerless_time_1m_rows", "h.csv", &headerless),
        ("mat_v5_50s_512hz_triaxial", "b.mat", &mat),
        ("lvm_50s_512hz_triaxial", "b.lvm", &lvm),
        ("uff58_50s_512hz_triaxial", "b.uff", &uff),
        ("tdms_50s_512hz_triaxial", "b.tdms", &tdms),
        (
            "tdms_interleaved_50s_512hz_triaxial",
            "b.tdms",
            &tdms_interleaved,
        ),
    ] {
        g.throughput(Throughput::Bytes(bytes.len() as u64));
        g.bench_function(label, |b| {
            b.iter(|| import_bytes(Path::new(name), black_box(bytes), &opts).unwrap())
        });
    }
    // The streamed path: a plain CSV file read block by block.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("l.csv");
    std::fs::write(&file, &large).unwrap();
    g.throughput(Throughput::Bytes(large.len() as u64));
    g.bench_function("csv_30mb_3col_streamed_from_file", |b| {
        b.iter(|| import_path(black_box(&file), &opts).unwrap())
    });
    g.finish();
    cpu_time_report(&[
        ("csv_50s_512hz_triaxial", "b.csv", &csv),
        ("csv_30mb_3col", "l.csv", &large),
        ("csv_gz_50s (compressed bytes)", "b.csv.gz", &gz),
        ("wav_f32_50s", "b.wav", &wav),
        ("csv_headerless_time_1m_rows", "h.csv", &headerless),
        ("mat_v5_50s", "b.mat", &mat),
        ("lvm_50s", "b.lvm", &lvm),
        ("uff58_50s", "b.uff", &uff),
        ("tdms_50s", "b.tdms", &tdms),
        ("tdms_interleaved_50s", "b.tdms", &tdms_interleaved),
    ]);
    let Some(start) = thread_cpu_ns() else { return };
    black_box(import_path(&file, &opts).unwrap());
    let cpu_s = (thread_cpu_ns().unwrap_or(start) - start) as f64 * 1e-9;
    println!(
        "cpu-time csv_30mb_3col_streamed_from_file: {:.2} ms per import, {:.0} MB/s per CPU-second",
        cpu_s * 1e3,
        large.len() as f64 / cpu_s / 1e6
    );
}

/// This thread's time on a CPU, ns (Linux `/proc/thread-self/schedstat`).
fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Throughput per CPU-second, which a shared, contended machine does not
/// distort the way wall time is distorted (criterion reports wall time).
fn cpu_time_report(cases: &[(&str, &str, &Vec<u8>)]) {
    const REPEATS: u32 = 5;
    let opts = ImportOptions::default();
    for (label, name, bytes) in cases {
        let Some(start) = thread_cpu_ns() else { return };
        for _ in 0..REPEATS {
            black_box(import_bytes(Path::new(name), black_box(bytes), &opts).unwrap());
        }
        let cpu_s = (thread_cpu_ns().unwrap_or(start) - start) as f64 * 1e-9 / f64::from(REPEATS);
        println!(
            "cpu-time {label}: {:.2} ms per import, {:.0} MB/s per CPU-second ({} bytes)",
            cpu_s * 1e3,
            bytes.len() as f64 / cpu_s / 1e6,
            bytes.len()
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
