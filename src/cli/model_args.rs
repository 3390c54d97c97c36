//! The model flags shared by `gearfault simulate`, `orbit` and `bifurcate`
//! (`#[command(flatten)]` in each): which gearbox, which parameter preset,
//! which tooth fault; and the model they select. Also the `--strobe` name
//! of `orbit` and `bifurcate`.

use crate::error::Error;
use crate::gearbox::Gearbox;
use crate::model::orbit::Strobe;
use crate::model::{GearModel, ModelParams, Preset, Speed, StiffnessShape, ToothFault};
use std::path::PathBuf;

/// `--fault-degree`, `--fault-gear`, `--gearbox`, `--preset`.
#[derive(Debug, Clone, clap::Args)]
pub struct ModelArgs {
    /// Tooth-fault degree alpha, fraction of the mesh stiffness lost (0 = healthy).
    #[arg(long, value_name = "A", default_value_t = 0.0)]
    pub fault_degree: f64,
    /// Number of the faulty gear (default: the second stage's driving gear, gear 3 on the bench).
    #[arg(long, value_name = "N")]
    pub fault_gear: Option<u32>,
    /// Gearbox file (default: the compiled-in seed bench, data/bench-gearbox.json).
    #[arg(long, value_name = "GEARBOX.json")]
    pub gearbox: Option<PathBuf>,
    /// Named parameter set: `paper-damping` (MODEL.md section 5).
    #[arg(long, value_name = "NAME")]
    pub preset: Option<String>,
}

impl ModelArgs {
    /// The `--gearbox` file, or the compiled-in seed bench without one.
    ///
    /// # Errors
    /// [`Error::Gearbox`] for a file that cannot be read or is invalid.
    pub fn load_gearbox(&self) -> Result<Gearbox, Error> {
        match &self.gearbox {
            Some(path) => Ok(Gearbox::from_path(path)?),
            None => Ok(Gearbox::seed_bench()),
        }
    }

    /// The tooth fault the flags select: `--fault-degree` on `--fault-gear`,
    /// by default the second stage's driving gear (`params.gear_numbers[2]`).
    pub fn fault(&self, params: &ModelParams) -> ToothFault {
        let gear = self.fault_gear.unwrap_or(params.gear_numbers[2]);
        ToothFault::new(gear, self.fault_degree)
    }
}

/// The `--strobe` of `orbit` and `bifurcate` by name.
///
/// # Errors
/// [`Error::Usage`] naming the valid strobes.
pub fn parse_strobe(name: &str) -> Result<Strobe, Error> {
    Strobe::from_name(name)
        .ok_or_else(|| Error::Usage(format!("--strobe {name}: expected t2, t1, 4t1 or 60t1")))
}

/// The gearbox's model parameters with the named `--preset` applied.
///
/// # Errors
/// [`Error::Usage`] for an unknown preset; model errors for a gearbox the
/// model cannot take.
pub fn params_with_preset(gearbox: &Gearbox, preset: Option<&str>) -> Result<ModelParams, Error> {
    let mut params = ModelParams::from_gearbox(gearbox)?;
    if let Some(name) = preset {
        let preset = Preset::from_name(name).ok_or_else(|| {
            Error::Usage(format!(
                "--preset {name}: unknown preset (expected paper-damping or gearbox)"
            ))
        })?;
        preset.apply(&mut params);
    }
    Ok(params)
}

/// Everything that selects the model of `simulate` and `orbit`: the shared
/// [`ModelArgs`] plus the speed and the subcommand's own model flags.
#[derive(Debug, Clone, Copy)]
pub struct ModelChoice<'a> {
    /// `--fault-degree`, `--fault-gear`, `--gearbox`, `--preset`.
    pub model: &'a ModelArgs,
    /// `--input-torque`, N m.
    pub input_torque_n_m: Option<f64>,
    /// `--input-rpm`, r/min.
    pub input_rpm: Option<f64>,
    /// `--omega1` (dimensionless); wins over `input_rpm`.
    pub omega1: Option<f64>,
    /// `--stiffness-harmonics`: rectangular-wave stiffness with N harmonics.
    pub stiffness_harmonics: Option<usize>,
}

/// Builds the model a [`ModelChoice`] selects, defaults from the gearbox file.
///
/// # Errors
/// [`Error::Usage`] for an unknown preset or a missing speed; model errors
/// for a gearbox the model cannot take or a bad fault.
pub fn build_model_from(choice: &ModelChoice, gearbox: &Gearbox) -> Result<GearModel, Error> {
    let mut params = params_with_preset(gearbox, choice.model.preset.as_deref())?;
    if let Some(t) = choice.input_torque_n_m {
        params.input_torque_n_m = t;
    }
    let speed = match (choice.input_rpm, choice.omega1) {
        (_, Some(w)) => Speed::Omega1(w),
        (Some(n), None) => Speed::InputRpm(n),
        (None, None) => match &gearbox.operating_point {
            Some(op) => Speed::InputRpm(op.input_speed_rpm),
            None => {
                return Err(Error::Usage(
                    "give --input-rpm or --omega1 (the gearbox file has no operating point)".into(),
                ))
            }
        },
    };
    let fault = Some(choice.model.fault(&params));
    let mut model = GearModel::new(params, speed, fault)?;
    if let Some(harmonics) = choice.stiffness_harmonics {
        model = model.with_stiffness_shape(StiffnessShape::RectangularWave { harmonics })?;
    }
    Ok(model)
}
