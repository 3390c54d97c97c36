//! Which gear the model-validated verdict names for a broken tooth on
//! gear 3 (or the gear given third) at one operating point: 6 recordings
//! per degree through the bench recording path (fresh noise seeds, pulse
//! starts 5-40 mesh periods), speed given. For docs/validation.md:
//! `cargo run --release --example naming_rates -- RPM SECONDS [GEAR]`.
use gearfault::diagnose::validate::{validate, ModelCache, ValidationOptions};
use gearfault::diagnose::{diagnose, DiagnoseOptions};
use gearfault::gearbox::Gearbox;
use gearfault::model::recording::{BenchRecordingOptions, RecordingPlan};
use gearfault::model::synthesis::{NoiseSpec, SynthesisOptions};
use gearfault::model::{GearModel, ModelParams, Speed, ToothFault};
fn main() {
    let gb = Gearbox::seed_bench();
    let params = ModelParams::from_gearbox(&gb).unwrap();
    let rpm: f64 = std::env::args().nth(1).unwrap().parse().unwrap();
    let dur: f64 = std::env::args().nth(2).unwrap().parse().unwrap();
    let gear: u32 = std::env::args().nth(3).map_or(3, |v| v.parse().unwrap());
    let cache = ModelCache::new();
    for degree in [0.2, 0.4] {
        let mut named = vec![0; 5];
        for (i, phase) in [5.0, 17.0, 31.0, 8.0, 23.0, 40.0].iter().enumerate() {
            let model = GearModel::new(
                params.clone(),
                Speed::InputRpm(rpm),
                Some(ToothFault {
                    gear,
                    degree,
                    start_mesh_periods: *phase,
                }),
            )
            .unwrap();
            let plan = RecordingPlan::new(
                gb.sensor.as_ref().unwrap(),
                &BenchRecordingOptions {
                    duration_s: dur,
                    transient_s: 1.5,
                    synthesis: SynthesisOptions {
                        output_rate_hz: Some(512.0),
                        noise: NoiseSpec::SensorDefault,
                        seed: 9_000 + i as u64,
                        ..Default::default()
                    },
                    ..Default::default()
                },
            )
            .unwrap();
            let rec = plan.run(&model, "x").unwrap().recording;
            let opts = DiagnoseOptions {
                input_speed_rpm: Some(rpm),
                ..Default::default()
            };
            let d = diagnose(&rec, &gb, &opts).unwrap();
            let v = validate(
                &rec,
                &gb,
                &d,
                &cache,
                &ValidationOptions {
                    diagnose: opts.clone(),
                    ..Default::default()
                },
            )
            .unwrap();
            let g = v.verdict.suspected_gears.first().copied().unwrap_or(0) as usize;
            named[g] += 1;
            let r = &v.signature.as_ref().unwrap().gear_ranking;
            println!(
                "deg {degree} phase {phase}: {:?} named {g} rank {:?}",
                v.verdict.verdict,
                &r[..2]
            );
        }
        println!("degree {degree}: named {:?}", named);
    }
}
