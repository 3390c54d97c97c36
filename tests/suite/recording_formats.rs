//! Structured export formats (MAT v5, LVM, UFF 58, ...) against vectors
//! written by the reference tools (fixtures/formats/make.py: scipy.io,
//! pyuff, nptdms, hand-written LVM following NI's spec). Each file has a
//! `.expected.csv` with the samples the tool was given, compared exactly.

use gearfault::recording::{import_bytes, ImportOptions, Imported, RateSource, RecordingError};
use std::path::{Path, PathBuf};

use crate::common;
use common::{assert_exit, channel_names, run_in, text};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/formats")
        .join(name)
}

fn expected(stem: &str) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(fixture(&format!("{stem}.expected.csv"))).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    (0..rows[0].len())
        .map(|k| rows.iter().map(|r| r[k]).collect())
        .collect()
}

fn import(name: &str, options: &ImportOptions) -> Result<Imported, RecordingError> {
    gearfault::recording::import_path(&fixture(name), options)
}

fn assert_samples(r: &Imported, stem: &str) {
    assert_samples_in(r, stem, &[]);
}

/// As [`assert_samples`] for a file whose channels are in `file_units`:
/// the importer converts them to SI (`units::to_si`), so the expected
/// values are the tool's times that factor.
fn assert_samples_in(r: &Imported, stem: &str, file_units: &[Option<&str>]) {
    let mut want = expected(stem);
    for (w, u) in want.iter_mut().zip(file_units) {
        if let Some((_, factor)) = u.and_then(gearfault::recording::units::to_si) {
            if factor != 1.0 {
                w.iter_mut().for_each(|v| *v *= factor);
            }
        }
    }
    assert_eq!(r.recording.channels.len(), want.len(), "{stem}: channels");
    for (c, w) in r.recording.channels.iter().zip(&want) {
        assert_eq!(&c.samples, w, "{stem}: channel {}", c.name);
    }
}

#[test]
fn mat_v5_columns_with_fs() {
    let r = import("mat_v5_512hz_3ch.mat", &ImportOptions::default()).unwrap();
    assert_eq!(r.recording.sample_rate_hz, 512.0);
    assert_eq!(r.rate_source, RateSource::FormatHeader);
    assert_eq!(channel_names(&r.recording), ["x", "y", "z"]);
    assert_samples(&r, "mat_v5_512hz_3ch");
    assert!(
        r.format.contains("variable data 64x3, channels by column"),
        "{}",
        r.format
    );
    assert!(
        r.format.contains("rate from MAT variable fs"),
        "{}",
        r.format
    );
}

#[test]
fn mat_v5_compressed_int16_by_row_with_capital_fs() {
    let r = import(
        "mat_v5_rows_int16_compressed.mat",
        &ImportOptions::default(),
    )
    .unwrap();
    assert_eq!(r.recording.sample_rate_hz, 512.0);
    assert!(r.format.contains("3x64, channels by row"), "{}", r.format);
    assert_samples(&r, "mat_v5_rows_int16_compressed");
    // The char array is skipped, and said so.
    assert!(r
        .recording
        .metadata
        .iter()
        .any(|(k, v)| k == "skipped variable" && v.starts_with("operator")));
}

#[test]
fn mat_v5_two_arrays_need_var() {
    let e = import("mat_v5_two_arrays_single.mat", &ImportOptions::default()).unwrap_err();
    let m = e.to_string();
    assert!(
        m.contains("--var") && m.contains("vib (64x3)") && m.contains("speed (1x64)"),
        "{m}"
    );
    let opts = ImportOptions {
        var: Some("vib".into()),
        ..Default::default()
    };
    let r = import("mat_v5_two_arrays_single.mat", &opts).unwrap();
    assert_eq!(r.recording.sample_rate_hz, 512.0);
    assert_samples(&r, "mat_v5_two_arrays_single");
    let opts = ImportOptions {
        var: Some("speed".into()),
        ..Default::default()
    };
    let r = import("mat_v5_two_arrays_single.mat", &opts).unwrap();
    assert_eq!(channel_names(&r.recording), ["speed"]);
    assert_eq!(r.recording.channels[0].samples[63], 63.0);
    let opts = ImportOptions {
        var: Some("nope".into()),
        ..Default::default()
    };
    let e = import("mat_v5_two_arrays_single.mat", &opts).unwrap_err();
    assert!(
        e.to_string().contains("no real numeric variable \"nope\""),
        "{e}"
    );
}

#[test]
fn mat_v73_names_the_format_and_how_to_convert() {
    let e = import("mat_v73_hdf5.mat", &ImportOptions::default()).unwrap_err();
    let m = e.to_string();
    assert!(
        m.contains("MAT v7.3 (HDF5) is not supported") && m.contains("-v7"),
        "{m}"
    );
}

#[test]
fn mat_sniffed_without_extension_and_flag_overrides_with_a_note() {
    let bytes = std::fs::read(fixture("mat_v5_512hz_3ch.mat")).unwrap();
    let opts = ImportOptions {
        sample_rate_hz: Some(500.0),
        ..Default::default()
    };
    let r = import_bytes(Path::new("<stdin>"), &bytes, &opts).unwrap();
    assert_eq!(r.rate_source, RateSource::Flag);
    assert!(r
        .recording
        .metadata
        .iter()
        .any(|(k, v)| k == "note" && v.contains("overrides 512 Hz")));
}

/// Truncations and corruptions of every binary fixture: an error naming
/// the file (and a byte offset when the structure is broken), never a
/// panic, never a shorter recording passed off as whole.
#[test]
fn truncated_and_corrupt_mat_files_are_located_errors() {
    let bytes = std::fs::read(fixture("mat_v5_512hz_3ch.mat")).unwrap();
    let whole = import_bytes(Path::new("f.mat"), &bytes, &ImportOptions::default()).unwrap();
    for cut in [0, 10, 127, 128, 130, 200, bytes.len() / 2, bytes.len() - 1] {
        match import_bytes(Path::new("f.mat"), &bytes[..cut], &ImportOptions::default()) {
            Ok(r) => assert_eq!(
                r.recording, whole.recording,
                "cut {cut} read a different recording"
            ),
            Err(e) => assert!(e.to_string().starts_with("f.mat: "), "{e}"),
        }
    }
    // The last element (fs) cut short: its tag promises more bytes.
    let e = import_bytes(
        Path::new("f.mat"),
        &bytes[..bytes.len() - 8],
        &ImportOptions::default(),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("byte ") && e.to_string().contains("truncated"),
        "{e}"
    );
    // The data array's byte count lies (one value fewer than 64x3).
    let mut lying = bytes.clone();
    // The miDOUBLE (type 9) tag of the 64x3 real part.
    let mut tag = 9u32.to_le_bytes().to_vec();
    tag.extend_from_slice(&(64u32 * 3 * 8).to_le_bytes());
    let i = lying.windows(8).position(|w| w == tag.as_slice()).unwrap() + 4;
    lying[i..i + 4].copy_from_slice(&(64u32 * 3 * 8 - 8).to_le_bytes());
    let e = import_bytes(Path::new("f.mat"), &lying, &ImportOptions::default()).unwrap_err();
    assert!(e.to_string().contains("expected 1536"), "{e}");
    // A NaN in the samples.
    let mut nan = bytes.clone();
    let needle = 0.5f64.to_le_bytes();
    let i = nan.windows(8).position(|w| w == needle).unwrap();
    nan[i..i + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    let e = import_bytes(Path::new("f.mat"), &nan, &ImportOptions::default()).unwrap_err();
    assert!(e.to_string().contains("expected finite samples"), "{e}");
}

#[test]
fn info_reads_mat_with_var_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let f = fixture("mat_v5_two_arrays_single.mat");
    let f = f.to_str().unwrap();
    let out = run_in(dir.path(), &["info", f, "--var", "vib", "--json"]);
    assert_exit(&out, 0, "info --var vib");
    let v: serde_json::Value = serde_json::from_str(&text(&out.stdout)).unwrap();
    assert_eq!(v["sample_rate_hz"], 512.0);
    assert_eq!(v["sample_rate_source"], "format_header");
    let out = run_in(dir.path(), &["info", f]);
    assert_exit(&out, 2, "info without --var");
    assert!(text(&out.stderr).contains("--var NAME"));
}

#[test]
fn lvm_one_segment_with_comment_column() {
    let r = import("lvm_one_segment.lvm", &ImportOptions::default()).unwrap();
    assert_eq!(r.recording.sample_rate_hz, 512.0);
    assert_eq!(r.rate_source, RateSource::FormatHeader);
    assert_eq!(channel_names(&r.recording), ["acc_x", "acc_y", "speed"]);
    assert_eq!(r.recording.channels[2].unit.as_deref(), Some("V"));
    assert_samples_in(&r, "lvm_one_segment", &[Some("g"), Some("g"), Some("V")]);
    assert!(r
        .recording
        .metadata
        .contains(&("Operator".into(), "gearfault fixtures".into())));
}

#[test]
fn lvm_two_segments_decimal_comma_multi_x() {
    let r = import(
        "lvm_two_segments_decimal_comma.lvm",
        &ImportOptions::default(),
    )
    .unwrap();
    assert_eq!(r.recording.sample_rate_hz, 512.0);
    assert!(
        r.format
            .contains("decimal comma, 2 segments, X columns multi"),
        "{}",
        r.format
    );
    assert_samples_in(
        &r,
        "lvm_two_segments_decimal_comma",
        &[Some("g"), Some("g"), Some("V")],
    );
    // Also as .txt (LVM saved under another extension) and sniffed.
    let bytes = std::fs::read(fixture("lvm_two_segments_decimal_comma.lvm")).unwrap();
    for name in ["export.txt", "<stdin>"] {
        let s = import_bytes(Path::new(name), &bytes, &ImportOptions::default()).unwrap();
        assert_eq!(s.recording.channels, r.recording.channels, "{name}");
        assert_eq!(s.recording.sample_rate_hz, 512.0, "{name}");
    }
}

#[test]
fn lvm_errors_name_the_line() {
    let text = std::fs::read_to_string(fixture("lvm_two_segments_decimal_comma.lvm")).unwrap();
    let lines: Vec<&str> = text.split("\r\n").collect();
    let first_row = lines.iter().position(|l| l.starts_with("0,0\t")).unwrap();
    let with = |edit: &dyn Fn(&mut Vec<String>)| {
        let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        edit(&mut l);
        import_bytes(
            Path::new("m.lvm"),
            l.join("\r\n").as_bytes(),
            &ImportOptions::default(),
        )
        .unwrap_err()
        .to_string()
    };
    // A text cell in a row (1-based line = index + 1).
    let e = with(&|l| l[first_row + 2] = l[first_row + 2].replacen("0,471397", "oops", 1));
    assert!(
        e.contains(&format!("line {}, column 2 (acc_x)", first_row + 3)),
        "{e}"
    );
    // NaN.
    let e = with(&|l| l[first_row] = l[first_row].replacen("-1,0", "NaN", 1));
    assert!(e.contains("expected a finite number"), "{e}");
    // A row removed: the segment is shorter than declared.
    let e = with(&|l| {
        l.remove(first_row + 5);
    });
    assert!(e.contains("declares 32 samples, 31 rows follow"), "{e}");
    // The second segment's Delta_X disagrees.
    let e = with(&|l| {
        let k = l.iter().rposition(|s| s.starts_with("Delta_X")).unwrap();
        l[k] = "Delta_X\t0,001\t0,001\t0,001".into();
    });
    assert!(e.contains("sample rates disagree"), "{e}");
    // The file cut inside the second segment header.
    let cut = &text[..text.rfind("Delta_X").unwrap()];
    let e = import_bytes(
        Path::new("m.lvm"),
        cut.as_bytes(),
        &ImportOptions::default(),
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("segment 2 header has no ***End_of_Header***"),
        "{e}"
    );
    // A truncated last row.
    let cut = text.trim_end().rsplit_once('\t').unwrap().0;
    let e = import_bytes(
        Path::new("m.lvm"),
        cut.as_bytes(),
        &ImportOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("expected 6 fields"), "{e}");
}

/// Record 7 holds the increment as E13.5: 1.95312e-03 s, not 1/512 s.
const UFF_RATE_HZ: f64 = 1.0 / 1.95312e-3;

#[test]
fn uff58_ascii_and_binary_group_one_dataset_per_channel() {
    for stem in ["uff58_ascii_3ch", "uff58b_binary_3ch"] {
        let r = import(&format!("{stem}.uff"), &ImportOptions::default()).unwrap();
        assert_eq!(r.recording.sample_rate_hz, UFF_RATE_HZ, "{stem}");
        assert_eq!(r.rate_source, RateSource::FormatHeader);
        assert_eq!(
            channel_names(&r.recording),
            ["acc_x", "acc_y", "acc_z"],
            "{stem}"
        );
        assert_eq!(r.recording.channels[0].unit.as_deref(), Some("m/s^2"));
        assert_samples(&r, stem);
        assert!(r.format.contains("3 datasets"), "{}", r.format);
        // Sniffed without an extension.
        let bytes = std::fs::read(fixture(&format!("{stem}.uff"))).unwrap();
        let s = import_bytes(Path::new("<stdin>"), &bytes, &ImportOptions::default()).unwrap();
        assert_eq!(s.recording.channels, r.recording.channels);
    }
}

#[test]
fn uff58_errors_name_the_line_or_byte() {
    let ascii = std::fs::read_to_string(fixture("uff58_ascii_3ch.uff")).unwrap();
    let err = |text: &str| {
        import_bytes(
            Path::new("u.uff"),
            text.as_bytes(),
            &ImportOptions::default(),
        )
        .unwrap_err()
        .to_string()
    };
    // Line 14 is the first data line of the first dataset.
    let lines: Vec<&str> = ascii.lines().collect();
    let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    l[13] = l[13].replacen("2.42980000000e-01", "nan", 1);
    assert!(
        err(&l.join("\n")).contains("line 14"),
        "{}",
        err(&l.join("\n"))
    );
    // A data line removed: fewer values than declared.
    let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    l.remove(14);
    let e = err(&l.join("\n"));
    assert!(
        e.contains("line 9") && e.contains("declares 64 points, 60 values follow"),
        "{e}"
    );
    // A frequency response function is not a time signal.
    let e = err(&ascii.replacen("    1         0    0", "    4         0    0", 1));
    assert!(
        e.contains("function type 4 (frequency response function)"),
        "{e}"
    );
    // Cut inside the second dataset's header.
    let cut = &ascii[..ascii.match_indices("    58").nth(1).unwrap().0 + 200];
    assert!(err(cut).contains("truncated file"), "{}", err(cut));

    let bin = std::fs::read(fixture("uff58b_binary_3ch.uff")).unwrap();
    let berr = |b: &[u8]| {
        import_bytes(Path::new("b.uff"), b, &ImportOptions::default())
            .unwrap_err()
            .to_string()
    };
    // Truncated inside the binary data of the last dataset.
    let e = berr(&bin[..bin.len() - 100]);
    assert!(
        e.contains("UFF 58b: byte") && e.contains("truncated"),
        "{e}"
    );
    // A lying byte count.
    let lying: Vec<u8> = {
        let at = bin.windows(9).position(|w| w == b"      512").unwrap();
        let mut b = bin.clone();
        b[at..at + 9].copy_from_slice(b"      504");
        b
    };
    assert!(berr(&lying).contains("lying header"), "{}", berr(&lying));
    // Every truncation: an error naming the file, or the whole recording.
    let whole = import_bytes(Path::new("b.uff"), &bin, &ImportOptions::default()).unwrap();
    for cut in (0..bin.len()).step_by(97) {
        match import_bytes(Path::new("b.uff"), &bin[..cut], &ImportOptions::default()) {
            Ok(r) => assert_eq!(r.recording, whole.recording, "cut {cut}"),
            Err(e) => assert!(e.to_string().starts_with("b.uff: "), "{e}"),
        }
    }
}

/// Names and `unit_string`s of a TDMS fixture's group, as nptdms read them.
fn tdms_channels(stem: &str) -> Vec<(String, Option<String>)> {
    std::fs::read_to_string(fixture(&format!("{stem}.channels.txt")))
        .unwrap()
        .lines()
        .map(|l| {
            let (n, u) = l.split_once('\t').unwrap();
            (n.to_string(), (!u.is_empty()).then(|| u.to_string()))
        })
        .collect()
}

/// Samples compared exactly with nptdms's reading; names from the file.
fn assert_tdms(r: &Imported, stem: &str) {
    let chans = tdms_channels(stem);
    let names: Vec<&str> = chans.iter().map(|c| c.0.as_str()).collect();
    assert_eq!(channel_names(&r.recording), names, "{stem}");
    let units: Vec<Option<&str>> = chans.iter().map(|c| c.1.as_deref()).collect();
    assert_samples_in(r, stem, &units);
    assert_eq!(r.recording.sample_rate_hz, 512.0, "{stem}");
    assert_eq!(r.rate_source, RateSource::FormatHeader, "{stem}");
}

#[test]
fn tdms_nptdms_writer_two_segments_f64_f32_scaled_i16() {
    let r = import("tdms_group_2seg.tdms", &ImportOptions::default()).unwrap();
    assert_tdms(&r, "tdms_group_2seg");
    assert!(
        r.format.contains("group vib, 3 channel(s), 2 segment(s)"),
        "{}",
        r.format
    );
    assert!(r.format.contains("wf_increment"), "{}", r.format);
    // Root properties reach the metadata.
    assert!(r
        .recording
        .metadata
        .iter()
        .any(|(k, v)| k == "operator" && v == "gearfault fixtures"));
    // Channel selection by name and index within the group.
    let opts = ImportOptions {
        channels: vec!["speed".into(), "0".into()],
        ..Default::default()
    };
    let r = import("tdms_group_2seg.tdms", &opts).unwrap();
    assert_eq!(channel_names(&r.recording), ["speed", "acc_x"]);
    assert_eq!(r.recording.channels[0].unit.as_deref(), Some("V"));
    assert_eq!(
        r.recording.channels[0].samples,
        expected("tdms_group_2seg")[2]
    );
}

#[test]
fn tdms_two_groups_need_group_and_read_i32() {
    let e = import("tdms_two_groups_i32.tdms", &ImportOptions::default()).unwrap_err();
    let m = e.to_string();
    assert!(
        m.contains("2 groups hold channels") && m.contains("--group") && m.contains("fast, slow"),
        "{m}"
    );
    let opts = ImportOptions {
        group: Some("fast".into()),
        ..Default::default()
    };
    let r = import("tdms_two_groups_i32.tdms", &opts).unwrap();
    assert_tdms(&r, "tdms_two_groups_i32");
    let opts = ImportOptions {
        group: Some("fastest".into()),
        ..Default::default()
    };
    let m = import("tdms_two_groups_i32.tdms", &opts)
        .unwrap_err()
        .to_string();
    assert!(m.contains("no group \"fastest\""), "{m}");
    // The slow group is read at its own rate (wf_increment 1/64 s).
    let opts = ImportOptions {
        group: Some("slow".into()),
        ..Default::default()
    };
    let r = import("tdms_two_groups_i32.tdms", &opts).unwrap();
    assert_eq!(r.recording.sample_rate_hz, 64.0);
    assert_eq!(r.recording.len_samples(), 8);
}

#[test]
fn tdms_interleaved_with_same_as_previous_indexes() {
    let r = import("tdms_interleaved_hand.tdms", &ImportOptions::default()).unwrap();
    assert_tdms(&r, "tdms_interleaved_hand");
    assert!(
        r.format.contains("2 segment(s), interleaved"),
        "{}",
        r.format
    );
}

#[test]
fn tdms_big_endian_and_raw_only_segment() {
    let r = import("tdms_big_endian_hand.tdms", &ImportOptions::default()).unwrap();
    assert_tdms(&r, "tdms_big_endian_hand");
    // Sniffed without the extension.
    let bytes = std::fs::read(fixture("tdms_big_endian_hand.tdms")).unwrap();
    let r2 = import_bytes(Path::new("noext"), &bytes, &ImportOptions::default()).unwrap();
    assert_eq!(r2.recording.channels, r.recording.channels);
}

/// Little-endian u64 at `at`.
fn le_u64(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

#[test]
fn tdms_errors_name_the_byte_offset() {
    let bytes = std::fs::read(fixture("tdms_group_2seg.tdms")).unwrap();
    let err = |b: &[u8]| {
        import_bytes(Path::new("t.tdms"), b, &ImportOptions::default())
            .unwrap_err()
            .to_string()
    };
    let second = 28 + le_u64(&bytes, 12) as usize;
    assert_eq!(&bytes[second..second + 4], b"TDSm");
    // Truncated inside the second segment's raw data.
    let e = err(&bytes[..bytes.len() - 3]);
    assert!(
        e.starts_with("t.tdms: TDMS: byte ")
            && e.contains(&format!("byte {}:", second + 12))
            && e.contains("truncated file or wrong length"),
        "{e}"
    );
    // A lying raw-data offset (beyond the segment).
    let mut b = bytes.clone();
    b[20..28].copy_from_slice(&(le_u64(&bytes, 12) + 1).to_le_bytes());
    let e = err(&b);
    assert!(
        e.contains("byte 20:") && e.contains("beyond the segment"),
        "{e}"
    );
    // A lying segment length that leaves a partial chunk.
    let mut b = bytes.clone();
    b[12..20].copy_from_slice(&(le_u64(&bytes, 12) - 8).to_le_bytes());
    let e = err(&b);
    assert!(e.contains("not a whole number of chunks"), "{e}");
    // An unknown data type in the first channel's raw-data index.
    let at = bytes.windows(7).position(|w| w == b"'acc_x'").unwrap() + 7 + 4;
    let mut b = bytes.clone();
    b[at..at + 4].copy_from_slice(&0x77u32.to_le_bytes());
    let e = err(&b);
    assert!(
        e.contains(&format!("byte {at}:")) && e.contains("unknown data type 0x77"),
        "{e}"
    );
    // An incomplete final segment (the writer crashed).
    let mut b = bytes.clone();
    b[second + 12..second + 20].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(err(&b).contains("incomplete"), "{}", err(&b));
    // Every truncation: an error naming the file, or the whole recording.
    let whole = import_bytes(Path::new("t.tdms"), &bytes, &ImportOptions::default()).unwrap();
    for cut in 0..bytes.len() {
        match import_bytes(
            Path::new("t.tdms"),
            &bytes[..cut],
            &ImportOptions::default(),
        ) {
            // Cut exactly at the second segment: a valid one-segment file
            // (TDMS cannot tell it from a shorter recording).
            Ok(r) if cut == second => assert_eq!(r.recording.len_samples(), 32),
            Ok(r) => assert_eq!(r.recording, whole.recording, "cut {cut}"),
            Err(e) => assert!(e.to_string().starts_with("t.tdms: "), "{e}"),
        }
    }
}

#[test]
fn info_reads_tdms_with_group_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let f = fixture("tdms_two_groups_i32.tdms");
    let f = f.to_str().unwrap();
    let out = run_in(dir.path(), &["info", f]);
    assert_exit(&out, 2, "info without --group");
    assert!(
        text(&out.stderr).contains("--group"),
        "{}",
        text(&out.stderr)
    );
    let out = run_in(dir.path(), &["info", f, "--group", "fast", "--json"]);
    assert_exit(&out, 0, "info --group fast");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["sample_rate_hz"], 512.0, "{v}");
}
