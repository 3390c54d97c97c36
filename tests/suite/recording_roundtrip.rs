//! Round trips through `write_path` and `read_path`: CSV is bit-exact for
//! any finite f64 (including -0, subnormals, extremes); WAV for f32 data;
//! units already SI come back unchanged, others come back in SI.

use gearfault::recording::{
    parse_rate_entry, read_path, write_path, Channel, ImportOptions, Recording,
};
use proptest::prelude::*;

fn finite_f64() -> impl Strategy<Value = f64> + Clone {
    prop_oneof![
        any::<f64>().prop_filter("finite", |v| v.is_finite()),
        Just(-0.0),
        Just(0.0),
        Just(f64::MIN_POSITIVE),
        Just(5e-324),
        Just(f64::MAX),
        Just(-f64::MAX),
        -1e3..1e3f64,
    ]
}

fn recording(
    sample: impl Strategy<Value = f64> + Clone + 'static,
) -> impl Strategy<Value = Recording> {
    (1usize..5, 1usize..40).prop_flat_map(move |(n_channels, n_samples)| {
        let channel = (
            "[a-z][a-z0-9_]{0,6}|[0-9]{1,3}|[A-Z][a-z]{0,3} [0-9]",
            // SI or unrecognised units: those read back unchanged (g,
            // mV, ... are converted to SI on reading, tested below).
            proptest::option::of("m/s\\^2|m/s|V|counts|Pa"),
            proptest::collection::vec(sample.clone(), n_samples),
        )
            .prop_map(|(name, unit, samples)| Channel {
                name,
                unit,
                samples,
            });
        (
            proptest::collection::vec(channel, n_channels),
            prop_oneof![1e-3..1e6f64, Just(512.0), Just(12_800.0)],
            proptest::collection::vec(("[a-z][a-z ]{0,8}[a-z]", "[a-zA-Z0-9.,;=_ -]{0,20}"), 0..3),
        )
            .prop_map(|(channels, sample_rate_hz, metadata)| Recording {
                sample_rate_hz,
                channels,
                source: "proptest".into(),
                metadata: metadata
                    .into_iter()
                    .map(|(k, v): (String, String)| (k, v.trim().to_string()))
                    .filter(|(k, v)| parse_rate_entry(k, v).is_none())
                    .collect(),
            })
    })
}

/// Metadata the reader adds (the rate line, the writer's time-column marker).
fn user_metadata(r: &Recording) -> Vec<(String, String)> {
    r.metadata
        .iter()
        .filter(|(k, _)| k != "sample_rate_hz" && k != "time_column")
        .cloned()
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn csv_round_trip_is_bit_exact(rec in recording(finite_f64()), ext in prop_oneof![Just("csv"), Just("tsv"), Just("csv.gz"), Just("txt")]) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(format!("r.{ext}"));
        write_path(&path, &rec).unwrap();
        let back = read_path(&path, &ImportOptions::default()).unwrap();
        prop_assert_eq!(back.sample_rate_hz.to_bits(), rec.sample_rate_hz.to_bits());
        prop_assert_eq!(back.channels.len(), rec.channels.len());
        for (a, b) in back.channels.iter().zip(&rec.channels) {
            prop_assert_eq!(&a.name, &b.name);
            prop_assert_eq!(&a.unit, &b.unit);
            let bits_a: Vec<u64> = a.samples.iter().map(|v| v.to_bits()).collect();
            let bits_b: Vec<u64> = b.samples.iter().map(|v| v.to_bits()).collect();
            prop_assert_eq!(bits_a, bits_b);
        }
        prop_assert_eq!(user_metadata(&back), rec.metadata.clone());
        // Writing what was read gives the same bytes (a fixed point).
        let again = dir.path().join(format!("s.{ext}"));
        write_path(&again, &back).unwrap();
        prop_assert_eq!(std::fs::read(&path).unwrap(), std::fs::read(&again).unwrap());
    }

    #[test]
    fn wav_round_trip_is_exact_for_f32(rec in recording(any::<f32>().prop_filter("finite", |v| v.is_finite()).prop_map(f64::from))) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.wav");
        // WAV headers hold whole rates of at least 1 Hz (the exact rate goes in gfmd).
        let rec = Recording { sample_rate_hz: rec.sample_rate_hz.max(1.0), ..rec };
        write_path(&path, &rec).unwrap();
        let back = read_path(&path, &ImportOptions::default()).unwrap();
        prop_assert_eq!(back.sample_rate_hz.to_bits(), rec.sample_rate_hz.to_bits());
        prop_assert_eq!(&back.channels, &rec.channels);
        prop_assert_eq!(&back.metadata, &rec.metadata);
    }
}

#[test]
fn refuses_to_write_what_cannot_be_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let mut rec = Recording {
        sample_rate_hz: 10.0,
        channels: vec![Channel {
            name: "x".into(),
            unit: None,
            samples: vec![1.0, f64::NAN],
        }],
        source: String::new(),
        metadata: vec![],
    };
    let path = dir.path().join("r.csv");
    let err = write_path(&path, &rec).unwrap_err().to_string();
    assert!(err.contains("sample 1"), "{err}");
    assert!(!path.exists(), "nothing written on error");
    rec.channels[0].samples[1] = 2.0;
    assert!(write_path(&dir.path().join("r.xyz"), &rec).is_err());
    rec.sample_rate_hz = 0.0;
    assert!(write_path(&path, &rec).is_err());
}

#[test]
fn non_si_units_read_back_in_si() {
    let g = gearfault::recording::units::STANDARD_GRAVITY_M_PER_S2;
    let dir = tempfile::tempdir().unwrap();
    let rec = Recording {
        sample_rate_hz: 100.0,
        channels: vec![
            Channel {
                name: "a".into(),
                unit: Some("g".into()),
                samples: vec![1.0, -0.5, 3.25],
            },
            Channel {
                name: "v".into(),
                unit: Some("mV".into()),
                samples: vec![2.0, 0.0, -4.0],
            },
        ],
        source: "test".into(),
        metadata: vec![],
    };
    for ext in ["csv", "wav"] {
        let path = dir.path().join(format!("r.{ext}"));
        write_path(&path, &rec).unwrap();
        let back = read_path(&path, &ImportOptions::default()).unwrap();
        assert_eq!(back.channels[0].unit.as_deref(), Some("m/s^2"), "{ext}");
        assert_eq!(back.channels[0].samples, [g, -0.5 * g, 3.25 * g], "{ext}");
        assert_eq!(back.channels[1].unit.as_deref(), Some("V"), "{ext}");
        assert_eq!(
            back.channels[1].samples,
            [2.0 * 1e-3, 0.0, -4.0 * 1e-3],
            "{ext}"
        );
    }
}
