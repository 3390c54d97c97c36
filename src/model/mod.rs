//! The two-stage torsional gear model (MODEL.md).
//!
//! - [`params`]: parameters from a gearbox file, presets, derived masses.
//! - [`dynamics`]: the equations of motion ([`GearModel`], SI) and the
//!   paper's dimensionless form ([`DimensionlessGearModel`]).
//! - [`integrator`]: adaptive Dormand-Prince 5(4) for any [`integrator::OdeSystem`].
//! - [`simulate`]: trajectories on an output grid and the fast mesh-force
//!   path for synthesis.
//! - [`orbit`]: one operating point as a dynamical system (Poincare,
//!   period, Lyapunov exponent, 0-1 test).
//! - [`bifurcation`]: parallel sweeps over Omega1 or input speed.
//! - [`ensemble`]: the sweeps' lockstep ensembles (several points per
//!   thread in SIMD lanes).
//! - [`synthesis`]: accelerometer recordings from mesh forces.
//! - [`recording`]: simulation and synthesis in one call (`gearfault simulate -o`).

pub mod analysis;
pub mod bifurcation;
pub mod dynamics;
pub mod ensemble;
pub mod integrator;
pub mod orbit;
pub mod params;
pub mod recording;
pub mod simulate;
pub mod stream;
pub mod synthesis;
pub mod tiled;

pub use dynamics::{
    ContactState, DimensionlessGearModel, GearModel, PulseTrain, Speed, StiffnessShape, ToothFault,
};
pub use params::{ModelParams, Preset, StageParams, DEFAULT_FAULT_DEGREE};
pub use simulate::{
    mesh_forces_on_grid, observe_on_grid, simulate, SimulationOptions, Span, Trajectory,
    UniformGrid, SYNTHESIS_RTOL,
};

/// Errors of the model: bad parameters or a failed integration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("gearbox cannot be modelled: {message}")]
    Gearbox { message: String },
    #[error("invalid model parameter {name} = {value}: expected {expected}")]
    Parameter {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("simulation failed: {0}")]
    Integration(#[from] integrator::IntegratorError),
}
