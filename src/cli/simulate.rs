//! `gearfault simulate`: states of the gear model (`--states OUT.csv`)
//! and/or a synthetic accelerometer recording (`-o OUT.csv|OUT.wav`, through
//! [`crate::model::recording`]).

use super::model_args::{build_model_from, ModelArgs, ModelChoice};
use crate::error::{Error, ExitStatus};
use crate::gearbox::Gearbox;
use crate::model::recording::{BenchRecordingOptions, RecordingPlan, DEFAULT_INTERNAL_RATE_FACTOR};
use crate::model::synthesis::{NoiseSpec, SynthesisOptions};
use crate::model::{simulate, GearModel, SimulationOptions, Span, Trajectory};
use std::path::{Path, PathBuf};

/// Arguments of `gearfault simulate` (boxed: the flag set is large and the
/// subcommand enum holds it by value).
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub flags: Box<Flags>,
}

/// The flags of `gearfault simulate`.
#[derive(Debug, clap::Args)]
pub struct Flags {
    /// Write the model states as CSV: time_s, x1_m, dx1_m_per_s, x2_m,
    /// dx2_m_per_s, f12_n, f34_n, contact1, contact2 (contact, separated or
    /// backside). Time is model time: t = 0 is the static-equilibrium start.
    #[arg(long, value_name = "OUT.csv")]
    pub states: Option<PathBuf>,
    /// Write a synthetic accelerometer recording (CSV or WAV by extension).
    #[arg(short = 'o', long = "output", value_name = "OUT.csv|OUT.wav")]
    pub output: Option<PathBuf>,
    /// Input shaft speed, r/min (default: the gearbox file's operating point).
    #[arg(long, value_name = "R", conflicts_with = "omega1")]
    pub input_rpm: Option<f64>,
    /// Dimensionless speed Omega1 = wm1 / w_h instead of --input-rpm.
    #[arg(long, value_name = "W")]
    pub omega1: Option<f64>,
    /// Input torque, N m (default: the gearbox file's; output torque follows).
    #[arg(long, value_name = "NM")]
    pub input_torque: Option<f64>,
    /// `--fault-degree`, `--fault-gear`, `--gearbox`, `--preset`.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Recorded duration, s.
    #[arg(long, value_name = "S", default_value_t = 50.0)]
    pub duration: f64,
    /// Transient simulated before recording, s.
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    pub transient: f64,
    /// Output rate, Hz (states default: 64 samples per stage-1 mesh period;
    /// recordings: the gearbox file's acquisition rate).
    #[arg(long, value_name = "HZ")]
    pub rate: Option<f64>,
    /// Rectangular-wave mesh stiffness with this many Fourier harmonics
    /// (default: the first harmonic only).
    #[arg(long, value_name = "N")]
    pub stiffness_harmonics: Option<usize>,
    /// Relative integration tolerance (default: 1e-8 for --states,
    /// model::SYNTHESIS_RTOL = 1e-6 for -o, where it is also the absolute
    /// tolerance in units of b1).
    #[arg(long, value_name = "RTOL")]
    pub rtol: Option<f64>,
    /// Internal force rate over the recording rate (recordings only).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_INTERNAL_RATE_FACTOR)]
    pub force_rate_factor: usize,
    /// Integrate the whole recording instead of evaluating the steady state
    /// from one stored forcing period once the response repeats (recordings
    /// only; the default shortcut falls back to the full integration by
    /// itself when the response does not repeat, and is within the
    /// integrator's error of the full run, not bit-identical to it; the
    /// committed fixtures are made with this flag).
    #[arg(long)]
    pub no_periodic_shortcut: bool,
    /// Sensor noise rms, m/s^2 (recordings only).
    #[arg(long, value_name = "RMS", conflicts_with = "snr_db")]
    pub noise_rms: Option<f64>,
    /// Sensor noise by signal-to-noise ratio, dB (recordings only).
    #[arg(long, value_name = "DB")]
    pub snr_db: Option<f64>,
    /// Noise seed (recordings only).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub seed: u64,
}

/// Runs `gearfault simulate`.
///
/// # Errors
/// [`Error::Usage`] for missing outputs or bad option values,
/// [`Error::Gearbox`], [`Error::Model`] for a failed run, [`Error::Output`].
pub fn run(args: Args) -> Result<ExitStatus, Error> {
    let args = *args.flags;
    if args.states.is_none() && args.output.is_none() {
        return Err(Error::Usage(
            "simulate: give --states OUT.csv and/or -o OUT.csv|OUT.wav".into(),
        ));
    }
    let gearbox = args.model.load_gearbox()?;
    let model = build_model(&args, &gearbox)?;
    // Plan the recording first: bad synthesis options fail before any work.
    let plan = match &args.output {
        Some(_) => Some(recording_plan(&args, &gearbox)?),
        None => None,
    };
    if let Some(path) = &args.states {
        let options = SimulationOptions {
            duration: Span::Seconds(args.duration),
            transient: Span::Seconds(args.transient),
            output_rate_hz: args.rate,
            rtol: args.rtol.unwrap_or(crate::model::simulate::DEFAULT_RTOL),
            ..SimulationOptions::default()
        };
        let traj = simulate(&model, &options)?;
        write_states(path, &traj)?;
        println!(
            "wrote {} samples to {} (Omega1 = {:.4}, {:.2} r/min; {} steps, {} rejected, {} right-hand-side evaluations)",
            traj.time_s.len(),
            path.display(),
            model.omega1(),
            model.input_speed_rpm(),
            traj.stats.accepted_steps,
            traj.stats.rejected_steps,
            traj.stats.rhs_evaluations
        );
    }
    if let (Some(path), Some(plan)) = (&args.output, &plan) {
        let synthetic = plan.run(&model, &describe(&model))?;
        crate::recording::write_output(path, &synthetic.recording)?;
        let r = &synthetic.recording;
        println!(
            "wrote {} samples x {} axes at {} Hz to {} ({}; {} steps, {} right-hand-side evaluations)",
            r.len_samples(),
            r.channels.len(),
            r.sample_rate_hz,
            path.display(),
            describe(&model),
            synthetic.stats.accepted_steps,
            synthetic.stats.rhs_evaluations
        );
    }
    Ok(ExitStatus::Pass)
}

/// Short description of the simulated case for the recording's source.
pub fn describe(model: &GearModel) -> String {
    let fault = match model.fault() {
        Some(f) if f.degree > 0.0 => format!("fault {} on gear {}", f.degree, f.gear),
        _ => "healthy".to_string(),
    };
    format!(
        "{:.4} r/min (Omega1 = {:.4}), {fault}",
        model.input_speed_rpm(),
        model.omega1()
    )
}

/// The recording plan the flags describe.
///
/// # Errors
/// [`Error::Usage`] when the gearbox file has no sensor section,
/// [`Error::Model`] / [`Error::Synthesis`] for invalid values.
pub fn recording_plan(args: &Flags, gearbox: &Gearbox) -> Result<RecordingPlan, Error> {
    let sensor = gearbox.sensor.as_ref().ok_or_else(|| {
        Error::Usage(format!(
            "simulate -o: the gearbox file ({}) has no \"sensor\" section to synthesise a recording through",
            gearbox.name
        ))
    })?;
    let noise = match (args.noise_rms, args.snr_db) {
        (Some(r), _) => NoiseSpec::Rms(r),
        (None, Some(db)) => NoiseSpec::SnrDb(db),
        (None, None) => NoiseSpec::SensorDefault,
    };
    let options = BenchRecordingOptions {
        duration_s: args.duration,
        transient_s: args.transient,
        internal_rate_factor: args.force_rate_factor,
        periodic_shortcut: !args.no_periodic_shortcut,
        rtol: args.rtol.unwrap_or(crate::model::SYNTHESIS_RTOL),
        synthesis: SynthesisOptions {
            output_rate_hz: args.rate,
            noise,
            seed: args.seed,
            ..SynthesisOptions::default()
        },
        ..BenchRecordingOptions::default()
    };
    RecordingPlan::new(sensor, &options)
}

/// The model the flags describe.
///
/// # Errors
/// [`Error::Usage`] for an unknown preset, [`Error::Model`] for invalid values.
pub fn build_model(args: &Flags, gearbox: &Gearbox) -> Result<GearModel, Error> {
    build_model_from(
        &ModelChoice {
            model: &args.model,
            input_torque_n_m: args.input_torque,
            input_rpm: args.input_rpm,
            omega1: args.omega1,
            stiffness_harmonics: args.stiffness_harmonics,
        },
        gearbox,
    )
}

/// Writes a trajectory as CSV (shortest round-trip decimal numbers), atomically.
///
/// # Errors
/// [`Error::Output`] naming the file.
pub fn write_states(path: &Path, traj: &Trajectory) -> Result<(), Error> {
    crate::output::write_atomically(path, |w| {
        writeln!(
            w,
            "time_s,x1_m,dx1_m_per_s,x2_m,dx2_m_per_s,f12_n,f34_n,contact1,contact2"
        )?;
        for k in 0..traj.time_s.len() {
            let y = &traj.states[k];
            let f = &traj.forces_n[k];
            let c = &traj.contact[k];
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{}",
                traj.time_s[k],
                y[0],
                y[1],
                y[2],
                y[3],
                f[0],
                f[1],
                c[0].name(),
                c[1].name()
            )?;
        }
        Ok(())
    })
}
