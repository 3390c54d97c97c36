//! Demo of the plots and the HTML report on synthetic data (no model, no
//! recording): an amplitude-modulated two-mesh bench signal like the seed
//! bench at 35 r/min, its spectra, a logistic-map stand-in for a
//! bifurcation diagram and a Henon-map stand-in for a chaotic Poincare map.
//!
//! `cargo run --example report_demo -- OUT.html [PLOT_DIR]` writes the report
//! and, with PLOT_DIR, every plot as SVG and PNG.

use std::f64::consts::PI;
use std::path::PathBuf;

use gearfault::report::html::{
    render_html, Figure, Finding, FindingLevel, HtmlReport, Outcome, Section, Table, Verdict,
};
use gearfault::report::plots::{
    bifurcation_diagram, phase_portrait, poincare_map, shaft_rate_markers, sideband_markers,
    spectrum, time_series, write_plot, Plot, Series, SeriesStyle,
};
use gearfault::spectrum::{AmplitudeOptions, SpectrumPlanner};

/// Acquisition rate and duration of the seed bench (MODEL.md).
const RATE_HZ: f64 = 512.0;
const DURATION_S: f64 = 50.0;
/// Bench kinematics at 35 r/min input, teeth 25/60 then 45/60.
const INPUT_HZ: f64 = 35.0 / 60.0;
const MESH1_HZ: f64 = INPUT_HZ * 25.0;
const SHAFT2_HZ: f64 = INPUT_HZ * 25.0 / 60.0;
const MESH2_HZ: f64 = SHAFT2_HZ * 45.0;

/// Synthetic bench signal: two mesh tones, amplitude-modulated at the
/// intermediate shaft rate with depth `depth` (0 healthy), a short pulse
/// once per intermediate-shaft turn when faulty, and deterministic noise.
fn bench_signal(depth: f64, noise: f64) -> Vec<f64> {
    let n = (RATE_HZ * DURATION_S) as usize;
    // xorshift noise: deterministic, no RNG crate needed for a demo.
    let mut state = 0x9E37_79B9_7F4A_7C15_u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    (0..n)
        .map(|i| {
            let t = i as f64 / RATE_HZ;
            let am = 1.0 + depth * (2.0 * PI * SHAFT2_HZ * t).cos();
            let phase = (t * SHAFT2_HZ).fract();
            let pulse = if depth > 0.0 && phase < 0.02 {
                2.0 * depth
            } else {
                0.0
            };
            am * (2.0 * PI * MESH1_HZ * t).cos()
                + 0.6 * am * (2.0 * PI * MESH2_HZ * t).cos()
                + pulse
                + noise * uniform()
        })
        .collect()
}

/// One-sided Hann amplitude spectrum (a sine of amplitude A reads about A),
/// by the library's planner.
fn amplitude_spectrum(x: &[f64]) -> Vec<(f64, f64)> {
    let options = AmplitudeOptions {
        remove_mean: false,
        ..AmplitudeOptions::default()
    };
    let s = SpectrumPlanner::new()
        .amplitude_spectrum(x, RATE_HZ, &options)
        .expect("a finite signal");
    s.values
        .iter()
        .enumerate()
        .map(|(k, &a)| (k as f64 * s.freq_step_hz, a))
        .collect()
}

/// Hilbert envelope (the library's, SciPy's analytic signal), mean removed.
fn envelope(x: &[f64]) -> Vec<f64> {
    let mut env = Vec::new();
    SpectrumPlanner::new()
        .envelope_into(x, &mut env)
        .expect("a finite signal");
    let mean = env.iter().sum::<f64>() / env.len() as f64;
    env.iter().map(|v| v - mean).collect()
}

fn logistic_bifurcation(shift: f64) -> Vec<(f64, f64)> {
    let mut pts = Vec::new();
    for i in 0..500 {
        let omega = 0.1 + 1.4 * i as f64 / 499.0;
        let r = 2.8 + 1.2 * (omega - 0.1) / 1.4 + shift;
        let r = r.min(3.999);
        let mut v = 0.4;
        for _ in 0..600 {
            v = r * v * (1.0 - v);
        }
        for _ in 0..400 {
            v = r * v * (1.0 - v);
            pts.push((omega, 2.0 * v - 1.0));
        }
    }
    pts
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = PathBuf::from(args.next().unwrap_or_else(|| "report_demo.html".into()));
    let plot_dir = args.next().map(PathBuf::from);

    let measured = bench_signal(0.3, 0.4);
    let healthy = bench_signal(0.0, 0.4);
    let faulty = bench_signal(0.35, 0.1);
    let spec_m = amplitude_spectrum(&measured);
    let spec_h = amplitude_spectrum(&healthy);
    let spec_f = amplitude_spectrum(&faulty);
    let spec_env = amplitude_spectrum(&envelope(&measured));

    let mut plots: Vec<(String, Plot)> = Vec::new();
    for (name, mesh_hz) in [("mesh 1", MESH1_HZ), ("mesh 2", MESH2_HZ)] {
        let span = 6.5 * SHAFT2_HZ;
        plots.push((
            format!("zoom_{}", name.replace(' ', "")),
            spectrum(
                &format!("Spectrum around {name} ({mesh_hz:.2} Hz), z axis"),
                "Amplitude (m/s\u{b2})",
                vec![Series {
                    name: "recording".into(),
                    points: spec_m.clone(),
                    style: SeriesStyle::Measured,
                }],
                sideband_markers(name, mesh_hz, SHAFT2_HZ, "shaft 2", 6, &[-1, 1]),
                Some((mesh_hz - span, mesh_hz + span)),
                true,
            )
            .into(),
        ));
    }
    let mut env_markers = shaft_rate_markers("shaft 2", SHAFT2_HZ, 4);
    env_markers.extend(shaft_rate_markers("shaft 1", INPUT_HZ, 2));
    plots.push((
        "envelope".into(),
        spectrum(
            "Envelope spectrum, z axis",
            "Envelope amplitude (m/s\u{b2})",
            vec![Series {
                name: "recording".into(),
                points: spec_env,
                style: SeriesStyle::Measured,
            }],
            env_markers,
            Some((0.0, 2.0)),
            false,
        )
        .into(),
    ));
    plots.push((
        "overlay".into(),
        spectrum(
            "Recording against the model at 35 r/min",
            "Amplitude (m/s\u{b2})",
            vec![
                Series {
                    name: "model, healthy".into(),
                    points: spec_h,
                    style: SeriesStyle::Healthy,
                },
                Series {
                    name: "model, broken tooth on gear 3".into(),
                    points: spec_f,
                    style: SeriesStyle::Faulty,
                },
                Series {
                    name: "recording".into(),
                    points: spec_m.clone(),
                    style: SeriesStyle::Measured,
                },
            ],
            Vec::new(),
            Some((0.0, 40.0)),
            true,
        )
        .into(),
    ));
    let pulses: Vec<f64> = (0..)
        .map(|k| k as f64 / SHAFT2_HZ)
        .take_while(|&t| t <= 20.0)
        .collect();
    let ts: Vec<(f64, f64)> = measured
        .iter()
        .enumerate()
        .map(|(i, &v)| (i as f64 / RATE_HZ, v))
        .take_while(|p| p.0 <= 20.0)
        .collect();
    let ts_plot = time_series(
        "Time series, z axis",
        "Acceleration (m/s\u{b2})",
        vec![Series {
            name: "recording".into(),
            points: ts,
            style: SeriesStyle::Measured,
        }],
        &pulses,
    );
    plots.push(("time".into(), ts_plot.into()));

    let orbit = |period: usize, amp: f64| -> Vec<(f64, f64)> {
        (0..4000)
            .map(|i| {
                let t = i as f64 * 0.01 * period as f64;
                let x = t.cos() + amp * (t / period as f64).cos();
                let v = -t.sin() - amp / period as f64 * (t / period as f64).sin();
                (x, v)
            })
            .collect()
    };
    plots.push((
        "phase".into(),
        phase_portrait(
            "Phase portrait at \u{3a9}1 = 0.31",
            1,
            vec![
                Series {
                    name: "healthy (period 1)".into(),
                    points: orbit(1, 0.0),
                    style: SeriesStyle::Healthy,
                },
                Series {
                    name: "faulty (period 3)".into(),
                    points: orbit(3, 0.4),
                    style: SeriesStyle::Faulty,
                },
            ],
        )
        .into(),
    ));
    let mut henon = Vec::new();
    let (mut hx, mut hy) = (0.1_f64, 0.1_f64);
    for i in 0..3000 {
        let nx = 1.0 - 1.4 * hx * hx + hy;
        hy = 0.3 * hx;
        hx = nx;
        if i > 100 {
            henon.push((hx, hy * 3.0));
        }
    }
    let periodic: Vec<(f64, f64)> = (0..3)
        .map(|k| {
            let a = 2.0 * PI * k as f64 / 3.0;
            (0.8 * a.cos(), 0.8 * a.sin())
        })
        .collect();
    plots.push((
        "poincare".into(),
        poincare_map(
            "Poincar\u{e9} map at \u{3a9}1 = 0.64",
            1,
            vec![
                Series {
                    name: "healthy".into(),
                    points: periodic,
                    style: SeriesStyle::Healthy,
                },
                Series {
                    name: "faulty (chaotic)".into(),
                    points: henon,
                    style: SeriesStyle::Faulty,
                },
            ],
        )
        .into(),
    ));
    plots.push((
        "bifurcation".into(),
        bifurcation_diagram(
            "Bifurcation diagram (logistic-map stand-in)",
            vec![
                Series {
                    name: "healthy".into(),
                    points: logistic_bifurcation(0.0),
                    style: SeriesStyle::Healthy,
                },
                Series {
                    name: "faulty, \u{3b1} = 0.3".into(),
                    points: logistic_bifurcation(0.03),
                    style: SeriesStyle::Faulty,
                },
            ],
        )
        .into(),
    ));

    if let Some(dir) = &plot_dir {
        std::fs::create_dir_all(dir)?;
        for (name, plot) in &plots {
            let (w, h) = if name == "bifurcation" {
                (1200, 500)
            } else {
                (900, 450)
            };
            write_plot(plot, &dir.join(format!("{name}.svg")), w, h)?;
            write_plot(plot, &dir.join(format!("{name}.png")), w, h)?;
        }
    }

    let fig = |name: &str, caption: &str| -> Result<Figure, Box<dyn std::error::Error>> {
        let plot = &plots
            .iter()
            .find(|(n, _)| n == name)
            .expect("plot exists")
            .1;
        let (w, h) = if name == "bifurcation" {
            (1100, 460)
        } else {
            (900, 420)
        };
        Ok(Figure::from_plot(plot, w, h, caption)?)
    };
    let report = HtmlReport {
        title: "gearfault report: bench <demo> & \"synthetic\"".into(),
        source: "data/examples/bench-35rpm-<faulty>&.csv".into(),
        generated_by: format!("gearfault {} (report_demo example)", env!("CARGO_PKG_VERSION")),
        verdict: Verdict {
            outcome: Outcome::Fault,
            suspected_gears: vec!["gear 3 (intermediate shaft pinion, 45 teeth)".into()],
            severity: Some("broken tooth, degree about 0.3".into()),
            confidence: 0.86,
            low_confidence: false,
            reasons: "Sidebands at the intermediate-shaft rate (0.243 Hz) stand 14 dB over the \
                      noise floor around both mesh lines, and the recording is closest to the \
                      simulation with a broken tooth on gear 3."
                .into(),
        },
        sections: vec![
            Section {
                title: "Sidebands around the mesh lines".into(),
                intro: Some("Dashed: expected sideband positions at multiples of the intermediate-shaft rate; thick orange: sidebands detected as significant.".into()),
                figures: vec![
                    fig("zoom_mesh1", "Mesh 1 (input pinion 25 teeth with gear 60 teeth).")?,
                    fig("zoom_mesh2", "Mesh 2 (gear 3, 45 teeth, with gear 60 teeth).")?,
                ],
                tables: vec![Table {
                    caption: "Sideband families".into(),
                    headers: vec!["mesh".into(), "spacing (Hz)".into(), "significant".into(), "SER".into(), "SI".into()],
                    rows: vec![
                        vec!["1".into(), "0.243".into(), "2".into(), "0.045".into(), "0.151".into()],
                        vec!["2".into(), "0.243".into(), "2".into(), "0.044".into(), "0.149".into()],
                    ],
                }],
                findings: vec![],
            },
            Section {
                title: "Envelope spectrum".into(),
                intro: None,
                figures: vec![fig("envelope", "Hilbert envelope spectrum with shaft-rate harmonics.")?],
                tables: vec![],
                findings: vec![],
            },
            Section {
                title: "Recording against the model".into(),
                intro: None,
                figures: vec![fig("overlay", "Recording (black), healthy model (blue), faulty model (vermillion, crosses).")?],
                tables: vec![Table {
                    caption: "Frequencies: measured against model".into(),
                    headers: vec!["line".into(), "measured (Hz)".into(), "model (Hz)".into(), "difference (%)".into()],
                    rows: vec![
                        vec!["mesh 1".into(), format!("{MESH1_HZ:.3}"), format!("{MESH1_HZ:.3}"), "0.0".into()],
                        vec!["mesh 2".into(), format!("{MESH2_HZ:.3}"), format!("{MESH2_HZ:.3}"), "0.0".into()],
                    ],
                }],
                findings: vec![Finding {
                    label: "Signature".into(),
                    text: "closest to broken tooth on gear 3 (distance 0.8), healthy at distance 4.1".into(),
                    level: FindingLevel::Warning,
                }],
            },
            Section {
                title: "Time series".into(),
                intro: None,
                figures: vec![fig("time", "First 20 s with the expected fault-pulse times of gear 3.")?],
                tables: vec![],
                findings: vec![],
            },
            Section {
                title: "Condition indicators".into(),
                intro: None,
                figures: vec![],
                tables: vec![Table {
                    caption: "Indicators per shaft (time-synchronous average)".into(),
                    headers: vec!["shaft".into(), "FM0".into(), "FM4".into(), "NA4".into(), "M6A".into(), "M8A".into(), "kurtosis".into(), "crest factor".into(), "rms (m/s\u{b2})".into()],
                    rows: vec![
                        vec!["1".into(), "2.1".into(), "3.0".into(), "3.1".into(), "12.2".into(), "61.0".into(), "3.0".into(), "3.4".into(), "0.91".into()],
                        vec!["2".into(), "2.9".into(), "5.8".into(), "6.2".into(), "71.0".into(), "980.0".into(), "5.9".into(), "5.1".into(), "0.93".into()],
                    ],
                }],
                findings: vec![],
            },
            Section {
                title: "Dynamics and detectability".into(),
                intro: None,
                figures: vec![
                    fig("phase", "Phase portraits, dimensionless (MODEL.md).")?,
                    fig("poincare", "Poincar\u{e9} sections strobed once per mesh period.")?,
                    fig("bifurcation", "Stand-in data: logistic map.")?,
                ],
                tables: vec![],
                findings: vec![
                    Finding {
                        label: "Regime".into(),
                        text: "periodic, period 3 (largest Lyapunov exponent -0.021 per T1, 0-1 test K = 0.04)".into(),
                        level: FindingLevel::Ok,
                    },
                    Finding {
                        label: "Record length".into(),
                        text: "50 s gives 0.02 Hz resolution: sidebands 12 bins apart, resolved".into(),
                        level: FindingLevel::Ok,
                    },
                    Finding {
                        label: "Aliasing".into(),
                        text: "mesh harmonics up to 17 below 256 Hz; none alias".into(),
                        level: FindingLevel::Info,
                    },
                    Finding {
                        label: "Smallest detectable fault".into(),
                        text: "degree 0.08 at the measured noise level".into(),
                        level: FindingLevel::Info,
                    },
                ],
            },
        ],
    };
    let html = render_html(&report);
    gearfault::output::write_atomically(&out, |w| w.write_all(html.as_bytes()))?;
    println!("wrote {}", out.display());
    Ok(())
}
