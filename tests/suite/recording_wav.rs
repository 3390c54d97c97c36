//! WAV import against WAV files assembled byte by byte here (an oracle
//! independent of hound's writer), and WAV export round trips.

use gearfault::recording::{
    import_bytes, read_path, write_path, Channel, ImportOptions, RateSource, Recording,
    RecordingError,
};
use std::path::Path;

use crate::common;
use common::channel_names;

const PCM: u16 = 1;
const IEEE_FLOAT: u16 = 3;
const EXTENSIBLE: u16 = 0xFFFE;
/// KSDATAFORMAT_SUBTYPE_* GUID tail (mmreg.h), after the 2-byte format code.
const GUID_TAIL: [u8; 14] = [0, 0, 0, 0, 0x10, 0, 0x80, 0, 0, 0xAA, 0, 0x38, 0x9B, 0x71];

/// A RIFF/WAVE file: `fmt ` (plain or extensible with `sub` as subformat)
/// and `data` whose declared size is `declared` (None: the real size).
fn wav(
    tag: u16,
    sub: u16,
    channels: u16,
    rate: u32,
    bits: u16,
    data: &[u8],
    declared: Option<u32>,
) -> Vec<u8> {
    let block = channels * bits.div_ceil(8);
    let mut fmt = Vec::new();
    fmt.extend_from_slice(&tag.to_le_bytes());
    fmt.extend_from_slice(&channels.to_le_bytes());
    fmt.extend_from_slice(&rate.to_le_bytes());
    fmt.extend_from_slice(&(rate * u32::from(block)).to_le_bytes());
    fmt.extend_from_slice(&block.to_le_bytes());
    fmt.extend_from_slice(&bits.to_le_bytes());
    if tag == EXTENSIBLE {
        fmt.extend_from_slice(&22u16.to_le_bytes());
        fmt.extend_from_slice(&bits.to_le_bytes());
        fmt.extend_from_slice(&0u32.to_le_bytes());
        fmt.extend_from_slice(&sub.to_le_bytes());
        fmt.extend_from_slice(&GUID_TAIL);
    }
    let mut body = b"WAVE".to_vec();
    body.extend_from_slice(b"fmt ");
    body.extend_from_slice(&(fmt.len() as u32).to_le_bytes());
    body.extend_from_slice(&fmt);
    body.extend_from_slice(b"data");
    body.extend_from_slice(&declared.unwrap_or(data.len() as u32).to_le_bytes());
    body.extend_from_slice(data);
    let mut out = b"RIFF".to_vec();
    out.extend_from_slice(&(body.len() as u32).to_le_bytes());
    out.extend_from_slice(&body);
    out
}

fn import(
    bytes: &[u8],
    options: &ImportOptions,
) -> Result<gearfault::recording::Imported, RecordingError> {
    import_bytes(Path::new("t.wav"), bytes, options)
}

#[test]
fn pcm16_mono_full_scale() {
    let data: Vec<u8> = [-32768i16, 0, 16384, 32767]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let r = import(
        &wav(PCM, 0, 1, 8000, 16, &data, None),
        &ImportOptions::default(),
    )
    .unwrap();
    assert_eq!(r.rate_source, RateSource::WavHeader);
    assert_eq!(r.recording.sample_rate_hz, 8000.0);
    assert_eq!(r.recording.channels[0].name, "ch1");
    assert_eq!(
        r.recording.channels[0].samples,
        [-1.0, 0.0, 0.5, 32767.0 / 32768.0]
    );
}

#[test]
fn pcm8_is_unsigned_offset_128() {
    let r = import(
        &wav(PCM, 0, 1, 100, 8, &[0, 128, 192, 255], None),
        &ImportOptions::default(),
    )
    .unwrap();
    assert_eq!(
        r.recording.channels[0].samples,
        [-1.0, 0.0, 0.5, 127.0 / 128.0]
    );
}

#[test]
fn pcm24_extensible_triaxial_named_xyz_with_scale() {
    let values = [-(1i32 << 23), 1 << 22, 1, (1 << 23) - 1, -1, 0];
    let data: Vec<u8> = values
        .iter()
        .flat_map(|v| v.to_le_bytes()[..3].to_vec())
        .collect();
    let options = ImportOptions {
        wav_full_scale: Some(9.81),
        ..Default::default()
    };
    let r = import(&wav(EXTENSIBLE, PCM, 3, 512, 24, &data, None), &options).unwrap();
    assert!(
        r.format.contains("EXTENSIBLE") && r.format.contains("24-bit"),
        "{}",
        r.format
    );
    let names = channel_names(&r.recording);
    assert_eq!(names, ["x", "y", "z"]);
    let full = f64::from(1 << 23);
    for (k, c) in r.recording.channels.iter().enumerate() {
        let expected: Vec<f64> = [values[k], values[k + 3]]
            .iter()
            .map(|&v| f64::from(v) / full * 9.81)
            .collect();
        assert_eq!(c.samples, expected);
    }
}

#[test]
fn pcm32_extensible_five_channels_and_selection() {
    let values: Vec<i32> = (0..10).map(|i| (i - 5) * 100_000_000).collect();
    let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    let options = ImportOptions {
        channels: vec!["ch5".into(), "1".into()],
        ..Default::default()
    };
    let r = import(&wav(EXTENSIBLE, PCM, 5, 1000, 32, &data, None), &options).unwrap();
    let full = 2f64.powi(31);
    assert_eq!(r.recording.channels[0].name, "ch5");
    assert_eq!(
        r.recording.channels[0].samples,
        [f64::from(values[4]) / full, f64::from(values[9]) / full]
    );
    assert_eq!(r.recording.channels[1].name, "ch2");
}

#[test]
fn float32_plain_and_extensible() {
    let values = [0.25f32, -1.5, 3.0e-8, 7.0];
    let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    for (tag, sub) in [(IEEE_FLOAT, 0), (EXTENSIBLE, IEEE_FLOAT)] {
        let r = import(
            &wav(tag, sub, 2, 44100, 32, &data, None),
            &ImportOptions::default(),
        )
        .unwrap();
        assert_eq!(
            r.recording.channels[0].samples,
            [0.25, f64::from(3.0e-8f32)]
        );
        assert_eq!(r.recording.channels[1].samples, [-1.5, 7.0]);
    }
}

#[test]
fn truncated_data_names_the_sample_frame() {
    let data: Vec<u8> = (0..10i16).flat_map(|v| v.to_le_bytes()).collect();
    // Header says 16 samples (8 stereo frames); 10 are there.
    let err = import(
        &wav(PCM, 0, 2, 100, 16, &data, Some(32)),
        &ImportOptions::default(),
    )
    .unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(
            err,
            RecordingError::WavData {
                frame: 5,
                frames: 8,
                ..
            }
        ),
        "{msg}"
    );
    assert!(
        msg.starts_with("t.wav: ") && msg.contains("sample frame 5"),
        "{msg}"
    );
}

#[test]
fn corrupt_headers_and_zero_rate() {
    let err = import(b"RIFF\x04\x00\x00\x00WAVE", &ImportOptions::default()).unwrap_err();
    assert!(matches!(err, RecordingError::WavFormat { .. }), "{err}");
    let err = import(b"not a wav at all", &ImportOptions::default()).unwrap_err();
    assert!(matches!(err, RecordingError::WavFormat { .. }), "{err}");
    let data = [0u8, 0, 1, 0];
    match import(
        &wav(PCM, 0, 1, 0, 16, &data, None),
        &ImportOptions::default(),
    ) {
        Err(RecordingError::InvalidSampleRate { origin, .. }) => {
            assert!(origin.contains("WAV header"))
        }
        Err(RecordingError::WavFormat { .. }) => {} // hound may refuse a zero rate itself
        other => panic!("zero rate accepted: {other:?}"),
    }
    let bad_scale = ImportOptions {
        wav_full_scale: Some(0.0),
        ..Default::default()
    };
    let err = import(&wav(PCM, 0, 1, 10, 16, &data, None), &bad_scale).unwrap_err();
    assert!(matches!(err, RecordingError::InvalidScale { .. }));
}

#[test]
fn written_wav_reads_back_with_names_units_exact_rate() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.wav");
    let rec = Recording {
        sample_rate_hz: 12.5,
        channels: vec![
            Channel {
                name: "acc x".into(),
                unit: Some("m/s^2".into()),
                samples: vec![0.1f32 as f64, -2.0, 1e-30f32 as f64],
            },
            Channel {
                name: "tacho".into(),
                unit: None,
                samples: vec![1.0, 0.0, -0.0],
            },
        ],
        source: "test".into(),
        metadata: vec![("operator".into(), "me".into())],
    };
    write_path(&path, &rec).unwrap();
    let back = read_path(&path, &ImportOptions::default()).unwrap();
    assert_eq!(back.sample_rate_hz, 12.5);
    assert_eq!(back.channels, rec.channels);
    assert_eq!(back.metadata, rec.metadata);
    // f64 data is rounded to f32.
    let rec64 = Recording {
        channels: vec![Channel {
            name: "x".into(),
            unit: None,
            samples: vec![0.1],
        }],
        ..rec.clone()
    };
    write_path(&path, &rec64).unwrap();
    let back = read_path(&path, &ImportOptions::default()).unwrap();
    assert_eq!(back.channels[0].samples, [f64::from(0.1f32)]);
}
