//! No input makes an importer panic: arbitrary bytes and mutated valid
//! files (including the committed MAT, LVM and UFF reference files) go to
//! the CSV/text, WAV, MAT, LVM, UFF, gzip and sniffing paths.

use gearfault::recording::{import_bytes, write_path, Channel, ImportOptions, Recording};
use proptest::prelude::*;
use std::path::Path;

const NAMES: [&str; 9] = [
    "f.csv", "f.wav", "f.csv.gz", "f.bin", "f.tsv", "f.mat", "f.lvm", "f.uff", "f.tdms",
];

/// Committed reference files of the structured formats, as mutation seeds.
fn format_seeds() -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/formats");
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            !p.to_string_lossy().ends_with(".expected.csv")
                && !p.extension().is_some_and(|e| e == "py" || e == "txt")
        })
        .collect();
    names.sort();
    names.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

fn try_all(bytes: &[u8]) {
    let options = [
        ImportOptions::default(),
        ImportOptions {
            sample_rate_hz: Some(512.0),
            channels: vec!["1".into(), "x".into()],
            wav_full_scale: Some(2.0),
            ..ImportOptions::default()
        },
    ];
    for name in NAMES {
        for o in &options {
            // Errors are fine; a panic fails the test.
            let _ = import_bytes(Path::new(name), bytes, o);
        }
    }
}

/// A valid CSV and a valid WAV written by gearfault, as mutation seeds.
fn seeds() -> (Vec<u8>, Vec<u8>) {
    let dir = tempfile::tempdir().unwrap();
    let rec = Recording {
        sample_rate_hz: 512.0,
        channels: ["x", "y", "z"]
            .iter()
            .enumerate()
            .map(|(k, n)| Channel {
                name: (*n).into(),
                unit: Some("g".into()),
                samples: (0..24)
                    .map(|i| ((i * (k + 1)) as f64 * 0.37).sin())
                    .collect(),
            })
            .collect(),
        source: String::new(),
        metadata: vec![("rig".into(), "bench".into())],
    };
    write_path(&dir.path().join("s.csv"), &rec).unwrap();
    write_path(&dir.path().join("s.wav"), &rec).unwrap();
    (
        std::fs::read(dir.path().join("s.csv")).unwrap(),
        std::fs::read(dir.path().join("s.wav")).unwrap(),
    )
}

fn mutate(mut bytes: Vec<u8>, edits: &[(usize, u8, u8)], cut: usize) -> Vec<u8> {
    for &(at, value, op) in edits {
        if bytes.is_empty() {
            break;
        }
        let i = at % bytes.len();
        match op % 3 {
            0 => bytes[i] = value,
            1 => bytes.insert(i, value),
            _ => {
                bytes.remove(i);
            }
        }
    }
    let keep = bytes.len() - cut.min(bytes.len());
    bytes.truncate(keep);
    bytes
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        try_all(&bytes);
    }

    #[test]
    fn arbitrary_text_never_panics(text in "[0-9a-z,;\t .:=#\"\r\n+-]{0,300}") {
        try_all(text.as_bytes());
    }

    #[test]
    fn mutated_valid_files_never_panic(
        edits in proptest::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..8),
        cut in 0usize..64,
        header_edits in proptest::collection::vec((0usize..48, any::<u8>()), 0..4),
    ) {
        let (csv, wav) = seeds();
        try_all(&mutate(csv, &edits, cut));
        let mut w = wav.clone();
        for &(i, v) in &header_edits {
            w[i] = v;
        }
        try_all(&w);
        try_all(&mutate(wav, &edits, cut));
        for seed in format_seeds() {
            let mut h = seed.clone();
            for &(i, v) in &header_edits {
                let i = (i * 7) % h.len().max(1);
                if let Some(b) = h.get_mut(i) {
                    *b = v;
                }
            }
            try_all(&h);
            try_all(&mutate(seed, &edits, cut));
        }
    }
}

/// The committed TDMS fixtures.
fn tdms_seeds() -> Vec<(String, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/formats");
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "tdms"))
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect();
    v.sort();
    assert_eq!(v.len(), 4, "TDMS fixtures");
    v
}

fn tdms_options(name: &str) -> ImportOptions {
    ImportOptions {
        group: name.contains("two_groups").then(|| "fast".to_string()),
        ..ImportOptions::default()
    }
}

/// Byte offsets where the segments of a (valid) TDMS file start.
fn segment_starts(bytes: &[u8]) -> Vec<usize> {
    let mut starts = vec![];
    let mut pos = 0;
    while pos + 28 <= bytes.len() {
        starts.push(pos);
        let big = u32::from_le_bytes(bytes[pos + 4..pos + 8].try_into().unwrap()) & (1 << 6) != 0;
        let raw: [u8; 8] = bytes[pos + 12..pos + 20].try_into().unwrap();
        let next = if big {
            u64::from_be_bytes(raw)
        } else {
            u64::from_le_bytes(raw)
        };
        pos += 28 + next as usize;
    }
    starts
}

/// Every truncation of every TDMS fixture is an error naming the file, or
/// (cut exactly at a segment boundary, which TDMS cannot tell from a
/// shorter file) the recording of the segments before the cut: never a
/// partial segment passed off as whole.
#[test]
fn tdms_truncations_are_errors_or_whole_segments() {
    for (name, bytes) in tdms_seeds() {
        let o = tdms_options(&name);
        let path = Path::new("cut.tdms");
        let whole = import_bytes(path, &bytes, &o).unwrap().recording;
        let starts = segment_starts(&bytes);
        for cut in 0..bytes.len() {
            match import_bytes(path, &bytes[..cut], &o) {
                Ok(r) => {
                    assert!(starts.contains(&cut), "{name}: cut {cut} read as whole");
                    let n = r.recording.len_samples();
                    assert!(n < whole.len_samples(), "{name}: cut {cut}");
                    for (c, w) in r.recording.channels.iter().zip(&whole.channels) {
                        assert_eq!(c.samples, w.samples[..n], "{name}: cut {cut}");
                    }
                }
                Err(e) => assert!(e.to_string().starts_with("cut.tdms: "), "{name}: {e}"),
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Lying lengths: any value in a lead-in offset or the first value
    /// count never panics or allocates without bound; an error names the
    /// file and a byte offset.
    #[test]
    fn tdms_lying_lengths_never_panic(
        which in 0usize..4,
        field in 0usize..3,
        value in prop_oneof![any::<u64>(), 0u64..4096, Just(u64::MAX), Just(u64::MAX / 2)],
    ) {
        let (name, mut bytes) = tdms_seeds().swap_remove(which);
        let big = u32::from_le_bytes(bytes[4..8].try_into().unwrap()) & (1 << 6) != 0;
        let enc = |v: u64| if big { v.to_be_bytes() } else { v.to_le_bytes() };
        let at = match field {
            0 => 12, // next-segment offset
            1 => 20, // raw-data offset
            // The first raw-data index's value count: after the first
            // channel path (/'g'/'c'), its index length, type and dimension.
            _ => {
                let p = bytes.windows(3).position(|w| w == b"'/'").unwrap();
                let end = p + 3 + bytes[p + 3..].iter().position(|&b| b == b'\'').unwrap() + 1;
                end + 12
            }
        };
        bytes[at..at + 8].copy_from_slice(&enc(value));
        if let Err(e) = import_bytes(Path::new("l.tdms"), &bytes, &tdms_options(&name)) {
            prop_assert!(e.to_string().starts_with("l.tdms: "), "{}", e);
        }
    }
}
