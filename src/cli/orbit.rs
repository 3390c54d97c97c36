//! `gearfault orbit`: one operating point of the model as a dynamical
//! system (period, Lyapunov exponent, 0-1 test, rms), with plots.

use super::model_args::{build_model_from, parse_strobe, ModelArgs, ModelChoice};
use crate::error::{Error, ExitStatus};
use crate::model::analysis::{dimensionless_spectrum, omega_to_dimensionless_freq};
use crate::model::orbit::{analyse_orbit, OrbitAnalysis, OrbitOptions, OrbitSeries};
use crate::model::{GearModel, Span};
use crate::report::plots::{self, LinePlot, Marker, MarkerKind, Plot, Series, SeriesStyle};
use std::path::{Path, PathBuf};

/// Version of the `--json` report: `schema` = "gearfault-orbit/1".
pub const ORBIT_JSON_SCHEMA: &str = "gearfault-orbit/1";
/// Plot size, pixels.
const PLOT_SIZE_PX: (u32, u32) = (900, 600);
/// Phase portraits and time series show the last this many T1 of the
/// record (3 turns of gear 3: the fault's forcing period is 60 T1).
const PLOT_WINDOW_T1: f64 = 180.0;
/// Spectra are drawn up to this multiple of the stage-1 mesh frequency.
const SPECTRUM_MAX_MESH_ORDERS: f64 = 3.0;

/// Arguments of `gearfault orbit`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Dimensionless speed Omega1 = wm1 / w_h.
    #[arg(long, value_name = "W", conflicts_with = "input_rpm")]
    pub omega1: Option<f64>,
    /// Input shaft speed, r/min, instead of --omega1.
    #[arg(long, value_name = "R")]
    pub input_rpm: Option<f64>,
    /// `--fault-degree`, `--fault-gear`, `--gearbox`, `--preset`.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Transient, stage-1 mesh periods T1 (default 3000 healthy, 6000 faulty).
    #[arg(long, value_name = "N")]
    pub transient_periods: Option<f64>,
    /// Recorded length, T1.
    #[arg(long, value_name = "N", default_value_t = crate::model::orbit::DEFAULT_RECORD_T1)]
    pub record_periods: f64,
    /// Poincare strobe: t2 (stage-2 mesh period), t1, 4t1 or 60t1.
    #[arg(long, value_name = "S", default_value = "t2")]
    pub strobe: String,
    /// Strobe phase, fraction of the strobe period in [0, 1).
    #[arg(long, value_name = "F", default_value_t = 0.0)]
    pub strobe_phase: f64,
    /// Skip the Lyapunov exponent (about half the work).
    #[arg(long)]
    pub no_lyapunov: bool,
    /// Write the result as JSON to PATH, or to stdout with `-`.
    #[arg(long, value_name = "PATH|-")]
    pub json: Option<String>,
    /// Write plots (SVG and PNG) into this directory.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
}

/// Runs `gearfault orbit`.
///
/// # Errors
/// [`Error::Usage`] for bad flags, [`Error::Gearbox`], [`Error::Model`],
/// [`Error::Orbit`] for a failed run, [`Error::Output`] / [`Error::Plot`].
pub fn run(args: Args) -> Result<ExitStatus, Error> {
    if args.omega1.is_none() && args.input_rpm.is_none() {
        return Err(Error::Usage(
            "orbit: give --omega1 W or --input-rpm R".into(),
        ));
    }
    let strobe = parse_strobe(&args.strobe)?;
    let gearbox = args.model.load_gearbox()?;
    let model = build_model_from(
        &ModelChoice {
            model: &args.model,
            input_torque_n_m: None,
            input_rpm: args.input_rpm,
            omega1: args.omega1,
            stiffness_harmonics: None,
        },
        &gearbox,
    )?;
    let options = OrbitOptions {
        transient: args.transient_periods.map(Span::MeshPeriods),
        record: Span::MeshPeriods(args.record_periods),
        strobe,
        strobe_phase: args.strobe_phase,
        lyapunov: !args.no_lyapunov,
        keep_series: args.plot.is_some(),
        ..OrbitOptions::default()
    };
    let analysis = analyse_orbit(&model, &options)?;
    match args.json.as_deref() {
        Some("-") => println!("{}", json_report(&analysis)),
        Some(path) => {
            let text = json_report(&analysis);
            crate::output::write_atomically(Path::new(path), |w| writeln!(w, "{text}"))?;
            print_table(&analysis);
        }
        None => print_table(&analysis),
    }
    if let Some(dir) = &args.plot {
        std::fs::create_dir_all(dir).map_err(|e| Error::Output {
            path: dir.clone(),
            message: format!("cannot create the plot directory: {e}"),
        })?;
        write_plots(&model, &analysis, dir)?;
    }
    Ok(ExitStatus::Pass)
}

/// The `--json` report: [`OrbitAnalysis`]'s fields (class as
/// `{"kind": "periodic", "period": 3}`, `quasi-periodic` or `chaotic`),
/// plus `schema` and `integrator` (steps, rejected, rhs_evaluations).
pub fn json_report(a: &OrbitAnalysis) -> String {
    let mut value = serde_json::to_value(a).unwrap_or_default();
    if let Some(map) = value.as_object_mut() {
        map.insert("schema".into(), ORBIT_JSON_SCHEMA.into());
        map.insert("classification".into(), a.class.label().into());
        map.insert(
            "integrator".into(),
            serde_json::json!({
                "steps": a.stats.accepted_steps,
                "rejected": a.stats.rejected_steps,
                "rhs_evaluations": a.stats.rhs_evaluations,
                "discontinuities": a.stats.discontinuities,
            }),
        );
    }
    serde_json::to_string_pretty(&value).unwrap_or_default()
}

fn print_table(a: &OrbitAnalysis) {
    let state = if a.faulty { "faulty" } else { "healthy" };
    println!(
        "Omega1 {:.4} ({:.1} r/min), {state}, strobe {}",
        a.omega1,
        a.input_speed_rpm,
        a.strobe.name()
    );
    println!("  classification      {}", a.class.label());
    println!(
        "  Poincare points     {} distinct of {} (tolerance {:.2e} b1)",
        a.distinct_points, a.strobe_points, a.period_tolerance
    );
    match (a.lyapunov_per_s, a.lyapunov_per_forcing_period) {
        (Some(l), Some(lf)) => {
            println!("  Lyapunov exponent   {l:.2} 1/s ({lf:.4} per forcing period)")
        }
        _ => println!("  Lyapunov exponent   not computed"),
    }
    match a.zero_one_k {
        Some(k) => println!("  0-1 test K          {k:.3}"),
        None => println!("  0-1 test K          not computed (fewer than 100 strobes)"),
    }
    println!(
        "  rms x1/b1, x2/b2    {:.4}, {:.4}",
        a.rms_x1_over_b1, a.rms_x2_over_b2
    );
    println!(
        "  peak-to-peak        {:.4}, {:.4}",
        a.peak_to_peak_x1_over_b1, a.peak_to_peak_x2_over_b2
    );
    println!(
        "  integrator          {} steps, {} rejected, {} rhs evaluations",
        a.stats.accepted_steps, a.stats.rejected_steps, a.stats.rhs_evaluations
    );
}

fn write_both(plot: Plot, dir: &Path, stem: &str) -> Result<(), Error> {
    for ext in ["svg", "png"] {
        plots::write_plot(
            &plot,
            &dir.join(format!("{stem}.{ext}")),
            PLOT_SIZE_PX.0,
            PLOT_SIZE_PX.1,
        )?;
    }
    Ok(())
}

/// Phase portraits, Poincare maps, time series and spectra of x1 and x2.
fn write_plots(model: &GearModel, a: &OrbitAnalysis, dir: &Path) -> Result<(), Error> {
    let empty = OrbitSeries::default();
    let s = a.series.as_ref().unwrap_or(&empty);
    let style = if a.faulty {
        SeriesStyle::Faulty
    } else {
        SeriesStyle::Healthy
    };
    let state = if a.faulty { "faulty" } else { "healthy" };
    let scale = crate::model::orbit::dimensionless_scale(model);
    let wh = model.time_scale_rad_per_s();
    let b = model.params().stages.map(|st| st.half_backlash_m);
    let dt = if s.time_s.len() > 1 {
        s.time_s[1] - s.time_s[0]
    } else {
        1.0
    };
    let window = ((PLOT_WINDOW_T1 * model.mesh_period_s(0) / dt) as usize).min(s.states.len());
    let tail = &s.states[s.states.len() - window..];
    let tail_t = &s.time_s[s.time_s.len() - window..];
    let title = |what: &str| format!("{what}, \u{3a9}1 = {:.3}, {state}", a.omega1);
    for stage in [1u32, 2] {
        let i = 2 * (stage as usize - 1);
        let x: Vec<f64> = tail.iter().map(|y| y[i] * scale[i]).collect();
        let v: Vec<f64> = tail.iter().map(|y| y[i + 1] * scale[i + 1]).collect();
        let portrait = plots::phase_portrait(
            &title(&format!("Phase portrait of mesh {stage}")),
            stage,
            vec![Series::from_xy(state, &x, &v, style)],
        );
        write_both(portrait.into(), dir, &format!("phase_x{stage}"))?;
        let px: Vec<f64> = a.poincare.iter().map(|p| p[i]).collect();
        let pv: Vec<f64> = a.poincare.iter().map(|p| p[i + 1]).collect();
        let map = plots::poincare_map(
            &title(&format!(
                "Poincar\u{e9} map of mesh {stage} (strobe {}, {})",
                a.strobe.name(),
                a.class.label()
            )),
            stage,
            vec![Series::from_xy(state, &px, &pv, style)],
        );
        write_both(map.into(), dir, &format!("poincare_x{stage}"))?;

        let xs: Vec<f64> = tail.iter().map(|y| y[i] / b[stage as usize - 1]).collect();
        let pulses: Vec<f64> = match model.fault_pulse() {
            Some(p) => {
                let (t0, t1) = (tail_t[0], tail_t[tail_t.len() - 1]);
                let mut t = p.start + ((t0 - p.start) / p.period).ceil() * p.period;
                let mut out = Vec::new();
                while t <= t1 {
                    out.push(t);
                    t += p.period;
                }
                out
            }
            None => Vec::new(),
        };
        let ts = plots::time_series(
            &title(&format!("Mesh {stage} displacement")),
            &format!("x{stage}/b{stage} (dimensionless)"),
            vec![Series::from_xy(state, tail_t, &xs, style)],
            &pulses,
        );
        write_both(ts.into(), dir, &format!("time_x{stage}"))?;

        let full: Vec<f64> = s
            .states
            .iter()
            .map(|y| y[i] / b[stage as usize - 1])
            .collect();
        if full.len() >= 2 {
            let spec = dimensionless_spectrum(&full, dt * wh)?;
            let f_m = [0, 1].map(|st| omega_to_dimensionless_freq(model.mesh_rad_per_s(st) / wh));
            let f_max = SPECTRUM_MAX_MESH_ORDERS * f_m[0];
            let floor = spec.amplitude.iter().cloned().fold(0.0, f64::max) * 1e-8;
            let points: Vec<(f64, f64)> = spec
                .freq
                .iter()
                .zip(&spec.amplitude)
                .filter(|(f, _)| **f > 0.0 && **f <= f_max)
                .map(|(f, a)| (*f, a.max(floor)))
                .collect();
            let markers = vec![
                Marker {
                    x: f_m[0],
                    label: format!("f_m1 = {:.4}", f_m[0]),
                    kind: MarkerKind::Mesh,
                },
                Marker {
                    x: f_m[1],
                    label: format!("f_m2 = {:.4}", f_m[1]),
                    kind: MarkerKind::Mesh,
                },
            ];
            let plot = LinePlot {
                title: title(&format!("Spectrum of x{stage}")),
                x_label: "Frequency (cycles per unit \u{3c4} = w_h t, dimensionless)".into(),
                y_label: format!("Amplitude of x{stage}/b{stage} (dimensionless)"),
                series: vec![Series {
                    name: state.into(),
                    points,
                    style,
                }],
                markers,
                x_range: Some((0.0, f_max)),
                y_range: None,
                log_y: true,
            };
            write_both(plot.into(), dir, &format!("spectrum_x{stage}"))?;
        }
    }
    Ok(())
}
