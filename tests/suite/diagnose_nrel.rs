//! The real SpectraQuest/NREL rig recordings (../shared/data/nrel-gfd):
//! mesh lines of both stages are found with the speed estimated, at the
//! README's sampling-rate hypothesis. Loaded here with flate2 and a minimal
//! parser so the test does not depend on the importer.

use gearfault::diagnose::{diagnose, DiagnoseOptions, SpeedSource};
use gearfault::gearbox::Gearbox;
use gearfault::recording::{Channel, Recording};
use std::io::Read;
use std::path::Path;

const DATA_DIR: &str = "/work/shared/data/nrel-gfd";
/// README hypothesis: the 30 Hz input shaft is the line at 0.002325 cycles/sample.
const INPUT_CYCLES_PER_SAMPLE: f64 = 0.002325;
const NOMINAL_INPUT_HZ: f64 = 30.0;

fn load(name: &str) -> Option<Recording> {
    let path = Path::new(DATA_DIR).join(name);
    let file = std::fs::File::open(&path).ok()?;
    let mut text = String::new();
    flate2::read::GzDecoder::new(file)
        .read_to_string(&mut text)
        .ok()?;
    let mut lines = text.lines();
    let names: Vec<String> = lines
        .next()?
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    let mut cols = vec![Vec::new(); names.len()];
    for line in lines.filter(|l| !l.trim().is_empty()) {
        for (c, v) in cols.iter_mut().zip(line.split(',')) {
            c.push(v.trim().parse::<f64>().ok()?);
        }
    }
    Some(Recording {
        sample_rate_hz: NOMINAL_INPUT_HZ / INPUT_CYCLES_PER_SAMPLE,
        channels: names
            .into_iter()
            .zip(cols)
            .map(|(name, samples)| Channel {
                name,
                unit: None,
                samples,
            })
            .collect(),
        source: path.display().to_string(),
        metadata: Vec::new(),
    })
}

fn gearbox() -> Gearbox {
    Gearbox::from_path(&Path::new(env!("CARGO_MANIFEST_DIR")).join("data/nrel-gfd-gearbox.json"))
        .unwrap()
}

#[test]
fn nrel_mesh_lines_found_with_speed_estimated() {
    for name in ["h30hz0.csv.gz", "b30hz0.csv.gz"] {
        let Some(rec) = load(name) else {
            eprintln!("skipping: {DATA_DIR}/{name} not available");
            return;
        };
        let d = diagnose(&rec, &gearbox(), &DiagnoseOptions::default()).unwrap();
        assert_eq!(d.speed.source, SpeedSource::Estimated);
        // The rate hypothesis makes the input 30 Hz = 1800 r/min; the
        // estimate must land within 1 % (line at 0.002325 is given to 4 digits).
        let rpm = d.speed.input_speed_rpm;
        assert!((rpm / 1800.0 - 1.0).abs() < 0.01, "{name}: {rpm} r/min");
        for st in &d.stages {
            let f1 = st.mesh_lines.iter().find(|l| l.harmonic == 1).unwrap();
            assert!(f1.detected, "{name} {}: {f1:?}", st.name);
            assert!(
                (f1.measured_hz / f1.expected_hz - 1.0).abs() < 0.002,
                "{name}: {f1:?}"
            );
        }
        eprintln!(
            "{name}: {:?} gears {:?} shaft {:?}; {:.2} r/min; {}",
            d.verdict, d.suspected_gears, d.suspected_shaft, rpm, d.reason
        );
        for g in &d.decision.groups {
            eprintln!(
                "  stage {} {} sig {}/{} p {:.2e}",
                g.stage_index, g.shaft, g.significant, g.tested, g.corrected_p_value
            );
        }
    }
}
