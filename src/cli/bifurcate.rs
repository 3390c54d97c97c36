//! `gearfault bifurcate`: bifurcation diagram over Omega1 or input speed,
//! parallel over all cores, deterministic whatever the thread count.
//!
//! Outputs:
//! - `-o OUT.csv`: one row per strobe point: `omega1, input_rpm, state
//!   (healthy|faulty), strobe_index, x1_over_b1, x2_over_b2`, in sweep
//!   order (healthy then faulty at each value).
//! - `OUT-regimes.csv` beside it (or `--regimes PATH`): one row per point:
//!   `omega1, input_rpm, state, regime (period-n|quasi-periodic|chaotic|
//!   unclassified|failed), period, distinct_points, zero_one_k, steps, error`.
//! - `--plot OUT.svg|png`: the diagram, healthy and faulty side by side.

use super::model_args::{params_with_preset, parse_strobe, ModelArgs};
use crate::error::{Error, ExitStatus};
use crate::model::bifurcation::{
    bifurcation_sweep, BifurcationOptions, BifurcationPoint, SweepVariable,
};
use crate::model::orbit::OrbitClass;
use crate::model::Span;
use crate::report::plots::{self, Series, SeriesStyle};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::path::{Path, PathBuf};

/// Plot size, pixels.
const PLOT_SIZE_PX: (u32, u32) = (1400, 600);
/// `--fault-degree` help: in a sweep the degree also decides whether a
/// faulty sweep runs beside the healthy one.
const FAULT_DEGREE_HELP: &str =
    "Fault degree alpha of the faulty sweep; > 0 sweeps healthy and faulty";

/// Arguments of `gearfault bifurcate`.
#[derive(Debug, clap::Args)]
#[command(mut_arg("fault_degree", |a| a.help(FAULT_DEGREE_HELP)))]
pub struct Args {
    /// First value of the swept variable.
    #[arg(long, value_name = "X", default_value_t = 0.1)]
    pub from: f64,
    /// Last value (inclusive).
    #[arg(long, value_name = "X", default_value_t = 1.5)]
    pub to: f64,
    /// Number of values.
    #[arg(long, value_name = "N", default_value_t = 200)]
    pub points: usize,
    /// Swept variable: omega1 (dimensionless) or rpm (input speed, r/min).
    #[arg(long, value_name = "V", default_value = "omega1")]
    pub variable: String,
    /// `--fault-degree` (here: of the faulty sweep), `--fault-gear`,
    /// `--gearbox`, `--preset`.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Transient per point, T1.
    #[arg(long, value_name = "N", default_value_t = crate::model::bifurcation::DEFAULT_BIFURCATION_TRANSIENT_T1)]
    pub transient_periods: f64,
    /// Recorded strobes per point span this many T1.
    #[arg(long, value_name = "N", default_value_t = crate::model::bifurcation::DEFAULT_BIFURCATION_RECORD_T1)]
    pub record_periods: f64,
    /// Poincare strobe: t2, t1, 4t1 or 60t1.
    #[arg(long, value_name = "S", default_value = "t2")]
    pub strobe: String,
    /// Relative integration tolerance.
    #[arg(long, value_name = "RTOL", default_value_t = crate::model::bifurcation::DEFAULT_BIFURCATION_RTOL)]
    pub rtol: f64,
    /// Relative integration tolerance of the transient.
    #[arg(long, value_name = "RTOL", default_value_t = crate::model::bifurcation::DEFAULT_BIFURCATION_TRANSIENT_RTOL)]
    pub transient_rtol: f64,
    /// Integrate every point's whole transient and record instead of
    /// ending them once the strobes repeat (the sweep's periodic shortcut).
    #[arg(long)]
    pub no_periodic_shortcut: bool,
    /// One point at a time with the model's own right-hand side (the
    /// arithmetic of `orbit`) instead of lockstep ensembles of points in
    /// SIMD lanes; with --no-periodic-shortcut, the reference sweep of
    /// docs/model.md, "Speed".
    #[arg(long)]
    pub no_lockstep: bool,
    /// Strobe points CSV.
    #[arg(short = 'o', long = "output", value_name = "OUT.csv")]
    pub output: PathBuf,
    /// Per-point regimes CSV (default: OUT-regimes.csv beside -o).
    #[arg(long, value_name = "PATH")]
    pub regimes: Option<PathBuf>,
    /// Diagram as SVG or PNG by extension.
    #[arg(long, value_name = "OUT.svg|OUT.png")]
    pub plot: Option<PathBuf>,
}

/// Runs `gearfault bifurcate`.
///
/// # Errors
/// [`Error::Usage`] for bad flags, [`Error::Gearbox`], [`Error::Orbit`] /
/// [`Error::Model`] for bad parameters, [`Error::Output`] / [`Error::Plot`].
pub fn run(args: Args) -> Result<ExitStatus, Error> {
    let variable = match args.variable.as_str() {
        "omega1" => SweepVariable::Omega1,
        "rpm" => SweepVariable::InputRpm,
        other => {
            return Err(Error::Usage(format!(
                "--variable {other}: expected omega1 or rpm"
            )))
        }
    };
    let strobe = parse_strobe(&args.strobe)?;
    let gearbox = args.model.load_gearbox()?;
    let params = params_with_preset(&gearbox, args.model.preset.as_deref())?;
    let options = BifurcationOptions {
        from: args.from,
        to: args.to,
        points: args.points,
        variable,
        transient: Span::MeshPeriods(args.transient_periods),
        record: Span::MeshPeriods(args.record_periods),
        strobe,
        fault: (args.model.fault_degree > 0.0).then(|| args.model.fault(&params)),
        rtol: args.rtol,
        transient_rtol: args.transient_rtol,
        periodic_shortcut: !args.no_periodic_shortcut,
        lockstep: !args.no_lockstep,
        ..BifurcationOptions::default()
    };
    let runs = args.points * if options.fault.is_some() { 2 } else { 1 };
    // ProgressDrawTarget::stderr() draws nothing when stderr is not a terminal.
    let bar = ProgressBar::with_draw_target(Some(runs as u64), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} points, {elapsed} elapsed, ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let result = bifurcation_sweep(&params, &options, || bar.inc(1));
    bar.finish_and_clear();
    let points = result?;
    write_points(&args.output, &points)?;
    let regimes = args
        .regimes
        .clone()
        .unwrap_or_else(|| regimes_path(&args.output));
    write_regimes(&regimes, &points)?;
    if let Some(path) = &args.plot {
        let mut series = vec![population(
            "healthy",
            &points,
            false,
            SeriesStyle::Healthy,
            variable,
        )];
        if options.fault.is_some() {
            series.push(population(
                &format!("faulty (\u{3b1} = {})", args.model.fault_degree),
                &points,
                true,
                SeriesStyle::Faulty,
                variable,
            ));
        }
        let mut plot = plots::bifurcation_diagram(
            &format!("Bifurcation diagram of x1 (strobe {})", strobe.name()),
            series,
        );
        if variable == SweepVariable::InputRpm {
            plot.x_label = "Input speed (r/min)".into();
        }
        plots::write_plot(&plot.into(), path, PLOT_SIZE_PX.0, PLOT_SIZE_PX.1)?;
    }
    let failed = points.iter().filter(|p| p.error.is_some()).count();
    let chaotic = |faulty: bool| {
        points
            .iter()
            .filter(|p| p.faulty == faulty && p.class == Some(OrbitClass::Chaotic))
            .count()
    };
    println!(
        "wrote {} ({} runs; chaotic: {} healthy, {} faulty; {failed} failed) and {}",
        args.output.display(),
        points.len(),
        chaotic(false),
        chaotic(true),
        regimes.display()
    );
    Ok(ExitStatus::Pass)
}

/// `OUT.csv` -> `OUT-regimes.csv`.
pub fn regimes_path(output: &Path) -> PathBuf {
    let stem = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "bifurcation".into());
    output.with_file_name(format!("{stem}-regimes.csv"))
}

fn state_name(p: &BifurcationPoint) -> &'static str {
    if p.faulty {
        "faulty"
    } else {
        "healthy"
    }
}

fn population(
    name: &str,
    points: &[BifurcationPoint],
    faulty: bool,
    style: SeriesStyle,
    variable: SweepVariable,
) -> Series {
    let mut xy = Vec::new();
    for p in points.iter().filter(|p| p.faulty == faulty) {
        let x = match variable {
            SweepVariable::Omega1 => p.omega1,
            SweepVariable::InputRpm => p.input_speed_rpm,
        };
        xy.extend(p.x1_over_b1.iter().map(|&y| (x, y)));
    }
    Series {
        name: name.into(),
        points: xy,
        style,
    }
}

/// Writes the strobe points (numbers as shortest round-trip decimals, so
/// the bytes depend only on the values).
///
/// # Errors
/// [`Error::Output`] naming the file.
pub fn write_points(path: &Path, points: &[BifurcationPoint]) -> Result<(), Error> {
    crate::output::write_atomically(path, |w| {
        writeln!(
            w,
            "omega1,input_rpm,state,strobe_index,x1_over_b1,x2_over_b2"
        )?;
        // The same text as `{}` (format_f64 is std's shortest round-trip
        // decimal in [1e-5, 1e16)), the point's columns formatted once per point and the
        // rows written in chunks: std's formatting machinery was ~5 % of a
        // one-core 100-point sweep.
        use std::fmt::Write as _;
        // `format_f64` prints exponents outside [1e-5, 1e16); `{}` never does.
        let format_f64 = |x: f64, out: &mut String| {
            if (1e-5..1e16).contains(&x.abs()) {
                crate::recording::csv::format_f64(x, out);
            } else {
                let _ = write!(out, "{x}");
            }
        };
        const CHUNK_BYTES: usize = 1 << 16;
        let mut chunk = String::with_capacity(2 * CHUNK_BYTES);
        let mut prefix = String::new();
        for p in points {
            prefix.clear();
            format_f64(p.omega1, &mut prefix);
            prefix.push(',');
            format_f64(p.input_speed_rpm, &mut prefix);
            prefix.push(',');
            prefix.push_str(state_name(p));
            prefix.push(',');
            for (k, (&x1, &x2)) in p.x1_over_b1.iter().zip(&p.x2_over_b2).enumerate() {
                chunk.push_str(&prefix);
                let _ = write!(chunk, "{k}");
                chunk.push(',');
                format_f64(x1, &mut chunk);
                chunk.push(',');
                format_f64(x2, &mut chunk);
                chunk.push('\n');
                if chunk.len() >= CHUNK_BYTES {
                    w.write_all(chunk.as_bytes())?;
                    chunk.clear();
                }
            }
        }
        w.write_all(chunk.as_bytes())
    })
}

/// The regime column of a point (period-n, quasi-periodic, chaotic,
/// unclassified or failed) and its period when periodic.
pub fn regime_of(p: &BifurcationPoint) -> (String, Option<usize>) {
    match (&p.error, p.class) {
        (Some(_), _) => ("failed".to_string(), None),
        (None, Some(c @ OrbitClass::Periodic { period })) => (c.label(), Some(period)),
        (None, Some(c)) => (c.label(), None),
        (None, None) => ("unclassified".to_string(), None),
    }
}

/// Writes one row per point with its regime.
///
/// # Errors
/// [`Error::Output`] naming the file.
pub fn write_regimes(path: &Path, points: &[BifurcationPoint]) -> Result<(), Error> {
    crate::output::write_atomically(path, |w| {
        writeln!(
            w,
            "omega1,input_rpm,state,regime,period,distinct_points,zero_one_k,steps,error"
        )?;
        for p in points {
            let (regime, period) = regime_of(p);
            let period = period.map(|n| n.to_string()).unwrap_or_default();
            let k = p.zero_one_k.map(|k| k.to_string()).unwrap_or_default();
            let error = p
                .error
                .as_deref()
                .map(|e| format!("\"{}\"", e.replace('"', "'")))
                .unwrap_or_default();
            writeln!(
                w,
                "{},{},{},{regime},{period},{},{k},{},{error}",
                p.omega1,
                p.input_speed_rpm,
                state_name(p),
                p.distinct_points,
                p.steps
            )?;
        }
        Ok(())
    })
}
