//! Units read from every format, `--unit` and `--scale`, and the SI
//! conversion (g -> m/s^2 with standard gravity 9.80665 m/s^2, mm/s -> m/s,
//! mV -> V): values compared exactly with the file's times the factor.

use gearfault::recording::units::STANDARD_GRAVITY_M_PER_S2 as G;
use gearfault::recording::{import_bytes, import_path, ImportOptions, Imported};
use std::path::{Path, PathBuf};

use crate::common;
use common::{assert_exit, run_in, text};

fn import(name: &str, body: &str, options: &ImportOptions) -> Imported {
    import_bytes(Path::new(name), body.as_bytes(), options).unwrap()
}

fn rate(hz: f64) -> ImportOptions {
    ImportOptions {
        sample_rate_hz: Some(hz),
        ..Default::default()
    }
}

fn unit(r: &Imported, k: usize) -> Option<&str> {
    r.recording.channels[k].unit.as_deref()
}

fn samples(r: &Imported, k: usize) -> &[f64] {
    &r.recording.channels[k].samples
}

const TABLE: &str = "x [g],y [mm/s],z (mV),w [V],q\n1,2,3,4,5\n-0.5,250,-7,0.25,6\n";

#[test]
fn header_units_convert_to_si() {
    let r = import("a.csv", TABLE, &rate(10.0));
    assert_eq!(unit(&r, 0), Some("m/s^2"));
    assert_eq!(samples(&r, 0), [G, -0.5 * G]);
    assert_eq!(unit(&r, 1), Some("m/s"));
    assert_eq!(samples(&r, 1), [2.0 * 1e-3, 250.0 * 1e-3]);
    assert_eq!(unit(&r, 2), Some("V"));
    assert_eq!(samples(&r, 2), [3.0 * 1e-3, -7.0 * 1e-3]);
    assert_eq!(unit(&r, 3), Some("V"));
    assert_eq!(samples(&r, 3), [4.0, 0.25]);
    assert_eq!(unit(&r, 4), None);
    assert_eq!(samples(&r, 4), [5.0, 6.0]);
    let notes: Vec<&str> = r
        .recording
        .metadata
        .iter()
        .filter(|(k, _)| k == "unit conversion")
        .map(|(_, v)| v.as_str())
        .collect();
    assert_eq!(
        notes,
        [
            "x: g -> m/s^2 (x 9.80665)",
            "y: mm/s -> m/s (x 0.001)",
            "z: mV -> V (x 0.001)"
        ]
    );
}

#[test]
fn unit_flag_fills_channels_without_one_and_scale_replaces() {
    let o = ImportOptions {
        unit: Some("g".into()),
        ..rate(10.0)
    };
    let r = import("a.csv", TABLE, &o);
    // q had no unit: now g, converted; x keeps the file's g.
    assert_eq!(unit(&r, 4), Some("m/s^2"));
    assert_eq!(samples(&r, 4), [5.0 * G, 6.0 * G]);
    assert_eq!(unit(&r, 1), Some("m/s"));
    assert!(r
        .recording
        .metadata
        .iter()
        .any(|(k, v)| k == "unit conversion" && v.contains("y: --unit g ignored")));
    // --scale with --unit: the unit of the scaled values, every channel.
    let o = ImportOptions {
        unit: Some("g".into()),
        scale: Some(0.01),
        ..rate(10.0)
    };
    let r = import("a.csv", TABLE, &o);
    for k in 0..5 {
        assert_eq!(unit(&r, k), Some("m/s^2"), "channel {k}");
    }
    assert_eq!(samples(&r, 3), [4.0 * 0.01 * G, 0.25 * 0.01 * G]);
    // --scale alone keeps the file's units.
    let o = ImportOptions {
        scale: Some(2.0),
        ..rate(10.0)
    };
    let r = import("a.csv", TABLE, &o);
    assert_eq!(samples(&r, 0), [2.0 * G, -G]);
    assert_eq!(samples(&r, 4), [10.0, 12.0]);
    // A zero or non-finite --scale is refused before reading.
    for bad in [0.0, f64::NAN, f64::INFINITY] {
        let o = ImportOptions {
            scale: Some(bad),
            ..rate(10.0)
        };
        let e = import_bytes(Path::new("a.csv"), TABLE.as_bytes(), &o).unwrap_err();
        assert!(e.to_string().contains("invalid --scale"), "{e}");
    }
}

#[test]
fn preamble_unit_applies_to_channels_without_one() {
    let body = "\"INTERVAL\", 1.0E-01\n\"VERTUNITS\", \"G\"\nTIME,CH1,CH2 [V]\n0,1,2\n0.1,3,4\n";
    let r = import("r.csv", body, &ImportOptions::default());
    assert_eq!(unit(&r, 0), Some("m/s^2"));
    assert_eq!(samples(&r, 0), [G, 3.0 * G]);
    assert_eq!(unit(&r, 1), Some("V"));
}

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

#[test]
fn format_unit_fields_convert() {
    // TDMS unit_string: g, m/s^2, V.
    let r = import_path(&fixture("tdms_group_2seg.tdms"), &ImportOptions::default()).unwrap();
    let want = expected("tdms_group_2seg");
    assert_eq!(unit(&r, 0), Some("m/s^2"));
    let scaled: Vec<f64> = want[0].iter().map(|v| v * G).collect();
    assert_eq!(samples(&r, 0), scaled.as_slice());
    assert_eq!(unit(&r, 1), Some("m/s^2"));
    assert_eq!(samples(&r, 1), want[1].as_slice());
    assert_eq!(unit(&r, 2), Some("V"));
    // TDMS mV.
    let o = ImportOptions {
        group: Some("fast".into()),
        ..Default::default()
    };
    let r = import_path(&fixture("tdms_two_groups_i32.tdms"), &o).unwrap();
    let want = expected("tdms_two_groups_i32");
    assert_eq!(unit(&r, 0), Some("V"));
    let scaled: Vec<f64> = want[0].iter().map(|v| v * 1e-3).collect();
    assert_eq!(samples(&r, 0), scaled.as_slice());
    // LVM Y_Unit_Label g, g, V.
    let r = import_path(&fixture("lvm_one_segment.lvm"), &ImportOptions::default()).unwrap();
    let want = expected("lvm_one_segment");
    assert_eq!(unit(&r, 0), Some("m/s^2"));
    let scaled: Vec<f64> = want[0].iter().map(|v| v * G).collect();
    assert_eq!(samples(&r, 0), scaled.as_slice());
    assert_eq!(unit(&r, 2), Some("V"));
    assert_eq!(samples(&r, 2), want[2].as_slice());
    // UFF record 9: m/s^2, unchanged.
    let r = import_path(&fixture("uff58_ascii_3ch.uff"), &ImportOptions::default()).unwrap();
    assert_eq!(unit(&r, 0), Some("m/s^2"));
    assert_eq!(samples(&r, 0), expected("uff58_ascii_3ch")[0].as_slice());
    // MAT has no unit field: --unit declares it.
    let o = ImportOptions {
        unit: Some("mm/s".into()),
        ..Default::default()
    };
    let r = import_path(&fixture("mat_v5_512hz_3ch.mat"), &o).unwrap();
    assert_eq!(unit(&r, 1), Some("m/s"));
    let scaled: Vec<f64> = expected("mat_v5_512hz_3ch")[1]
        .iter()
        .map(|v| v * 1e-3)
        .collect();
    assert_eq!(samples(&r, 1), scaled.as_slice());
}

#[test]
fn info_shows_units_and_flags_work_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.csv"), TABLE).unwrap();
    let out = run_in(dir.path(), &["info", "a.csv", "--sample-rate", "10"]);
    assert_exit(&out, 0, "info");
    let t = text(&out.stdout);
    assert!(t.contains("unit conversion: x: g -> m/s^2"), "{t}");
    let line = t.lines().find(|l| l.starts_with("x ")).unwrap();
    assert!(line.contains("m/s^2"), "{line}");
    let out = run_in(
        dir.path(),
        &[
            "info",
            "a.csv",
            "--sample-rate",
            "10",
            "--unit",
            "g",
            "--scale",
            "2",
            "--json",
        ],
    );
    assert_exit(&out, 0, "info --json");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["channels"][4]["unit"], "m/s^2", "{v}");
    assert_eq!(v["channels"][4]["max"], 12.0 * G, "{v}");
    let out = run_in(
        dir.path(),
        &["info", "a.csv", "--sample-rate", "10", "--scale", "0"],
    );
    assert_exit(&out, 2, "--scale 0");
    assert!(
        text(&out.stderr).contains("a.csv: invalid --scale 0"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn channel_labels_carry_the_si_unit_for_report_headers() {
    let r = import("a.csv", TABLE, &rate(10.0));
    assert_eq!(
        r.recording.channel_labels(),
        ["x [m/s^2]", "y [m/s]", "z [V]", "w [V]", "q"]
    );
}
