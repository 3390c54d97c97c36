//! The HTML report of one diagnosed recording ([`build_report`]) and the
//! index of a batch ([`render_index`]).
//!
//! Sections: the verdict box; speed and mesh lines; a zoomed spectrum
//! around each stage's mesh fundamental (and every other harmonic holding
//! significant sidebands) with the expected sideband positions marked and
//! the detected ones highlighted; the envelope spectrum with shaft-rate
//! markers; the start of the time series with the suspected shaft's turns
//! marked; the indicators table; then the model validation's sections
//! (`extra`). Spectra are recomputed from the recording (Hann, mean
//! removed, root-sum-square over the channels: the amplitudes the JSON
//! report gives).

use crate::diagnose::indicators::IndicatorTable;
use crate::diagnose::{Diagnosis, Verdict as SpectrumVerdict};
use crate::gearbox::Gearbox;
use crate::recording::Recording;
use crate::report::html::{
    escape, Figure, Finding, FindingLevel, HtmlReport, Outcome, Section, Table, Verdict,
};
use crate::report::json::{FileReport, VerdictSource};
use crate::report::plots::{
    shaft_rate_markers, sideband_markers, spectrum, time_series, Marker, MarkerKind, Plot,
    PlotError, Series, SeriesStyle,
};
use crate::spectrum::{AmplitudeOptions, SpectrumPlanner, Window};

/// Plot size in the page, px (scales down to the page width).
const PLOT_W_PX: u32 = 940;
/// Plot height, px.
const PLOT_H_PX: u32 = 340;
/// Most points per plotted line: longer series are reduced to min/max
/// pairs per bucket, which keeps every peak and bounds the SVG size.
const MAX_PLOT_POINTS: usize = 3000;
/// Shortest time-series window shown, s.
const MIN_TIME_WINDOW_S: f64 = 2.0;
/// Turns of the suspected (or slowest) shaft the time-series window covers.
const TIME_WINDOW_TURNS: f64 = 3.0;
/// Most harmonics per stage given a zoomed spectrum.
const MAX_ZOOMS_PER_STAGE: usize = 3;
/// Shaft-rate harmonics marked in the envelope spectrum.
const ENVELOPE_MARKED_HARMONICS: u32 = 3;

/// Builds the HTML report of one recording. `extra` are the model
/// validation's sections, appended after the spectrum-only ones.
///
/// # Errors
/// [`PlotError`] when a plot cannot be drawn (e.g. non-finite samples).
pub fn build_report(
    report: &FileReport,
    recording: &Recording,
    gearbox: &Gearbox,
    extra: Vec<Section>,
) -> Result<HtmlReport, PlotError> {
    let d = &report.spectrum;
    let fv = &report.final_verdict;
    let gear_text = |n: u32| {
        gearbox.gear(n).map_or(format!("gear {n}"), |g| {
            format!("gear {n} ({} teeth, {} shaft)", g.teeth, g.shaft)
        })
    };
    let mut reasons = fv.reasons.join(" ");
    match fv.verdict_source {
        VerdictSource::Spectrum => {
            reasons.push_str(" Spectrum-only verdict: no model-based confidence.")
        }
        VerdictSource::Baseline => reasons.push_str(
            " Verdict against the machine's healthy baseline: no model-based confidence.",
        ),
        VerdictSource::Model => {}
    }
    let verdict = Verdict {
        outcome: match fv.verdict {
            SpectrumVerdict::Pass => Outcome::Pass,
            SpectrumVerdict::Fault => Outcome::Fault,
        },
        suspected_gears: fv.suspected_gears.iter().map(|&g| gear_text(g)).collect(),
        severity: fv
            .severity
            .map(|s| format!("broken tooth, degree about {s:.2}")),
        confidence: fv.confidence.unwrap_or(f64::NAN),
        low_confidence: fv.low_confidence,
        reasons,
    };
    let mut planner = SpectrumPlanner::new();
    let mut sections = vec![
        overview(report),
        zoomed_spectra(d, recording, &mut planner)?,
    ];
    sections.push(envelope(d, recording, &mut planner)?);
    if let Some(sec) = speed_profile_section(d)? {
        sections.push(sec);
    }
    sections.push(time_section(report, recording, gearbox)?);
    if let Some(b) = &report.baseline {
        sections.push(baseline_section(b));
    }
    sections.push(indicator_section(&report.indicators));
    sections.extend(extra);
    let title = format!(
        "Gearbox diagnosis: {}",
        std::path::Path::new(&report.file)
            .file_name()
            .map_or(report.file.clone(), |n| n.to_string_lossy().into_owned())
    );
    Ok(HtmlReport {
        title,
        source: report.file.clone(),
        generated_by: format!("gearfault {}", report.tool_version),
        verdict,
        sections,
    })
}

fn overview(r: &FileReport) -> Section {
    let d = &r.spectrum;
    let speed = &d.speed;
    let mut findings: Vec<Finding> = r
        .label
        .iter()
        .map(|note| Finding {
            label: "Sidecar note".into(),
            text: note.clone(),
            level: FindingLevel::Info,
        })
        .collect();
    findings.push(Finding {
        label: "Speed".into(),
        text: match speed.source {
            crate::diagnose::SpeedSource::Given => format!(
                "{:.3} r/min, given as {:.3} r/min{}",
                speed.input_speed_rpm,
                speed.given_rpm.unwrap_or(f64::NAN),
                if speed.refined_from_mesh_lines {
                    ", refined on the mesh lines"
                } else {
                    ""
                }
            ),
            crate::diagnose::SpeedSource::Estimated => format!(
                "{:.3} r/min, estimated from the spectrum (no speed given)",
                speed.input_speed_rpm
            ),
        },
        level: FindingLevel::Info,
    });
    findings.push(Finding {
        label: "Data".into(),
        text: format!(
            "{} Hz, {:.1} s, channels {}, resolution {:.4} Hz",
            d.recording.sample_rate_hz,
            d.recording.duration_s,
            d.recording.channels.join(", "),
            d.recording.freq_resolution_hz
        ),
        level: FindingLevel::Info,
    });
    findings.push(Finding {
        label: "Spectrum rule".into(),
        text: d.reason.clone(),
        level: match d.verdict {
            SpectrumVerdict::Pass => FindingLevel::Ok,
            SpectrumVerdict::Fault => FindingLevel::Warning,
        },
    });
    if let Some(e) = &r.validation_error {
        findings.push(Finding {
            label: "Model".into(),
            text: format!("validation could not run: {e}"),
            level: FindingLevel::Warning,
        });
    } else if !r.settings.model {
        findings.push(Finding {
            label: "Model".into(),
            text: "not run (--no-model)".into(),
            level: FindingLevel::Info,
        });
    }
    let mesh = Table {
        caption: "Mesh lines (fundamental of each stage)".into(),
        headers: ["stage", "gears", "expected Hz", "measured Hz", "SNR dB"]
            .map(String::from)
            .to_vec(),
        rows: d
            .stages
            .iter()
            .map(|s| {
                let l = s.mesh_lines.iter().find(|l| l.harmonic == 1);
                vec![
                    s.name.clone(),
                    format!("{}/{}", s.driving_gear, s.driven_gear),
                    format!("{:.3}", s.expected_mesh_hz),
                    s.measured_mesh_hz
                        .map_or("not found".into(), |f| format!("{f:.3}")),
                    l.map_or("-".into(), |l| format!("{:.1}", l.snr_db)),
                ]
            })
            .collect(),
    };
    let evidence = Table {
        caption: format!(
            "Evidence, each against its own null, combined by {} at a {} % recording-level false-alarm rate ({} items)",
            d.fusion.method,
            100.0 * d.fusion.alpha,
            d.fusion.tests
        ),
        headers: [
            "evidence",
            "shaft",
            "gear",
            "statistic",
            "excess (null sd)",
            "p",
            "corrected p",
            "flag",
        ]
        .map(String::from)
        .to_vec(),
        rows: d
            .evidence
            .iter()
            .zip(&d.fusion.items)
            .map(|(e, it)| {
                vec![
                    e.kind.label().to_string(),
                    e.shaft.clone(),
                    e.gear.map_or("-".into(), |g| g.to_string()),
                    format!("{}: {:.4}", e.statistic_name, e.statistic),
                    format!("{:.2}", e.excess_sd),
                    format!("{:.2e}", e.p_value),
                    format!("{:.2e}", it.corrected_p_value),
                    if it.significant {
                        "FAULT".into()
                    } else {
                        String::new()
                    },
                ]
            })
            .collect(),
    };
    for x in &d.discounted {
        findings.push(Finding {
            label: "Discounted".into(),
            text: x.sentence.clone(),
            level: FindingLevel::Info,
        });
    }
    Section {
        title: "Speed, mesh lines and sidebands".into(),
        intro: None,
        figures: vec![],
        tables: vec![mesh, evidence],
        findings,
    }
}

/// Root-sum-square over channels of the amplitude (or envelope) spectra.
fn combined_spectrum(
    recording: &Recording,
    planner: &mut SpectrumPlanner,
    envelope: bool,
) -> Result<(f64, Vec<f64>), PlotError> {
    let opts = AmplitudeOptions {
        window: Window::Hann,
        fft_len: None,
        remove_mean: true,
    };
    let mut power: Vec<f64> = Vec::new();
    let mut step = 0.0;
    for c in &recording.channels {
        let s = if envelope {
            planner.envelope_spectrum(&c.samples, recording.sample_rate_hz, &opts)
        } else {
            planner.amplitude_spectrum(&c.samples, recording.sample_rate_hz, &opts)
        }
        .map_err(|e| PlotError::Backend {
            title: "spectrum".into(),
            message: e.to_string(),
        })?;
        step = s.freq_step_hz;
        power.resize(s.values.len(), 0.0);
        power
            .iter_mut()
            .zip(&s.values)
            .for_each(|(p, v)| *p += v * v);
    }
    Ok((step, power.into_iter().map(f64::sqrt).collect()))
}

fn series_in(step_hz: f64, values: &[f64], lo_hz: f64, hi_hz: f64) -> Vec<(f64, f64)> {
    let lo = (lo_hz / step_hz).floor().max(0.0) as usize;
    let hi = ((hi_hz / step_hz).ceil() as usize).min(values.len().saturating_sub(1));
    reduce_points((lo..=hi).map(|k| (k as f64 * step_hz, values[k])).collect())
}

/// Min/max decimation to at most [`MAX_PLOT_POINTS`] points.
fn reduce_points(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    if points.len() <= MAX_PLOT_POINTS {
        return points;
    }
    let bucket = points.len().div_ceil(MAX_PLOT_POINTS / 2);
    let mut out = Vec::with_capacity(MAX_PLOT_POINTS + 2);
    for chunk in points.chunks(bucket) {
        let (mut lo, mut hi) = (chunk[0], chunk[0]);
        for &p in chunk {
            if p.1 < lo.1 {
                lo = p;
            }
            if p.1 > hi.1 {
                hi = p;
            }
        }
        if lo.0 <= hi.0 {
            out.extend([lo, hi]);
        } else {
            out.extend([hi, lo]);
        }
    }
    out.dedup();
    out
}

fn zoomed_spectra(
    d: &Diagnosis,
    recording: &Recording,
    planner: &mut SpectrumPlanner,
) -> Result<Section, PlotError> {
    let (step, amp) = combined_spectrum(recording, planner, false)?;
    let mut figures = Vec::new();
    for st in &d.stages {
        let mut harmonics: Vec<usize> = vec![1];
        for f in d
            .families
            .iter()
            .filter(|f| f.stage_index == st.stage_index)
        {
            if f.metrics.significant > 0 && !harmonics.contains(&f.harmonic) {
                harmonics.push(f.harmonic);
            }
        }
        harmonics.sort_unstable();
        harmonics.truncate(MAX_ZOOMS_PER_STAGE);
        for h in harmonics {
            let fams: Vec<_> = d
                .families
                .iter()
                .filter(|f| f.stage_index == st.stage_index && f.harmonic == h)
                .collect();
            let Some(first) = fams.first() else { continue };
            let centre = first.centre_hz;
            let half = fams
                .iter()
                .map(|f| (f.max_order as f64 + 1.5) * f.spacing_hz)
                .fold(0.0, f64::max);
            let mut markers: Vec<Marker> = Vec::new();
            let mut detected_total = 0;
            for (i, f) in fams.iter().enumerate() {
                let detected: Vec<i32> = f
                    .lines
                    .iter()
                    .filter(|l| l.significant)
                    .map(|l| l.order)
                    .collect();
                detected_total += detected.len();
                let m = sideband_markers(
                    &format!("{} h{h}", st.name),
                    centre,
                    f.spacing_hz,
                    &format!("{} shaft", f.shaft),
                    f.max_order as u32,
                    &detected,
                );
                markers.extend(
                    m.into_iter()
                        .filter(|m| i == 0 || m.kind != MarkerKind::Mesh),
                );
            }
            let plot = spectrum(
                &format!("{} mesh harmonic {h} at {centre:.3} Hz", st.name),
                "Amplitude (signal units, rss of channels)",
                vec![Series {
                    name: "recording".into(),
                    points: series_in(step, &amp, centre - half, centre + half),
                    style: SeriesStyle::Measured,
                }],
                markers,
                Some((centre - half, centre + half)),
                true,
            );
            let spacing: Vec<String> = fams
                .iter()
                .map(|f| {
                    format!(
                        "{} shaft {:.4} Hz: {}/{} significant",
                        f.shaft, f.spacing_hz, f.metrics.significant, f.metrics.tested
                    )
                })
                .collect();
            figures.push(Figure::from_plot(
                &Plot::Line(plot),
                PLOT_W_PX,
                PLOT_H_PX,
                &format!(
                    "Dashed blue: expected sidebands; thick orange: detected ({detected_total}). Spacings: {}.",
                    spacing.join("; ")
                ),
            )?);
        }
    }
    Ok(Section {
        title: "Spectra around the mesh frequencies".into(),
        intro: Some(
            "Amplitude spectrum (Hann window), zoomed on each mesh line. A broken tooth modulates \
             the mesh once per turn of its shaft: sidebands at that shaft's rate."
                .into(),
        ),
        figures,
        tables: vec![],
        findings: vec![],
    })
}

fn envelope(
    d: &Diagnosis,
    recording: &Recording,
    planner: &mut SpectrumPlanner,
) -> Result<Section, PlotError> {
    let (step, env) = combined_spectrum(recording, planner, true)?;
    let top = d.shafts.iter().map(|s| s.freq_hz).fold(0.0, f64::max);
    let hi = (top * (ENVELOPE_MARKED_HARMONICS as f64 + 0.5)).max(10.0 * step);
    let lo = step; // skip DC
    let markers: Vec<Marker> = d
        .shafts
        .iter()
        .flat_map(|s| shaft_rate_markers(&s.shaft, s.freq_hz, ENVELOPE_MARKED_HARMONICS))
        .collect();
    let plot = spectrum(
        "Envelope spectrum",
        "Envelope amplitude (signal units, rss of channels)",
        vec![Series {
            name: "recording".into(),
            points: series_in(step, &env, lo, hi),
            style: SeriesStyle::Measured,
        }],
        markers,
        Some((0.0, hi)),
        false,
    );
    let findings = d
        .envelope
        .iter()
        .map(|e| Finding {
            label: format!("{} shaft ({:.4} Hz)", e.shaft, e.freq_hz),
            text: format!(
                "{} of {} harmonics significant in the envelope",
                e.significant,
                e.lines.len()
            ),
            level: if e.significant > 0 {
                FindingLevel::Warning
            } else {
                FindingLevel::Ok
            },
        })
        .collect();
    Ok(Section {
        title: "Envelope spectrum".into(),
        intro: Some(
            "Spectrum of the Hilbert envelope: impacts once per turn show as lines at the shaft rate and its harmonics (green markers)."
                .into(),
        ),
        figures: vec![Figure::from_plot(
            &Plot::Line(plot),
            PLOT_W_PX,
            PLOT_H_PX,
            "Envelope amplitude spectrum with shaft-rate markers (1x-3x).",
        )?],
        tables: vec![],
        findings,
    })
}

/// Times (s) within `[0, window_s]` of the suspected gear's broken tooth:
/// its shaft's turns, phased at the peak of the difference signal of its
/// time-synchronous average (summary axis).
pub fn fault_pulse_times_s(indicators: &IndicatorTable, gear: u32, window_s: f64) -> Vec<f64> {
    let Some(g) = indicators.gears.iter().find(|g| g.gear == gear) else {
        return vec![];
    };
    let Some(phase) = g.summary().and_then(|a| a.difference_peak_turns) else {
        return vec![];
    };
    if !(g.shaft_freq_hz.is_finite() && g.shaft_freq_hz > 0.0) {
        return vec![];
    }
    let period = 1.0 / g.shaft_freq_hz;
    (0..)
        .map(|k| (k as f64 + phase) * period)
        .take_while(|&t| t <= window_s)
        .collect()
}

fn time_section(
    r: &FileReport,
    recording: &Recording,
    gearbox: &Gearbox,
) -> Result<Section, PlotError> {
    let fs = recording.sample_rate_hz;
    let fv = &r.final_verdict;
    let suspected = (fv.verdict == SpectrumVerdict::Fault)
        .then(|| fv.suspected_gears.first().copied())
        .flatten();
    let turn_hz = suspected
        .and_then(|g| r.indicators.gears.iter().find(|x| x.gear == g))
        .map(|g| g.shaft_freq_hz)
        .unwrap_or_else(|| {
            r.spectrum
                .shafts
                .iter()
                .map(|s| s.freq_hz)
                .fold(f64::INFINITY, f64::min)
        });
    let duration = recording.duration_s();
    let window = (TIME_WINDOW_TURNS / turn_hz)
        .max(MIN_TIME_WINDOW_S)
        .min(duration);
    let n = ((window * fs) as usize).min(recording.len_samples());
    // The channel with the largest rms.
    let channel = recording
        .channels
        .iter()
        .max_by(|a, b| {
            crate::indicators::rms(&a.samples[..n])
                .total_cmp(&crate::indicators::rms(&b.samples[..n]))
        })
        .ok_or(PlotError::Backend {
            title: "time series".into(),
            message: "no channels".into(),
        })?;
    let points = reduce_points(
        channel.samples[..n]
            .iter()
            .enumerate()
            .map(|(j, &v)| (j as f64 / fs, v))
            .collect(),
    );
    let pulses = suspected.map_or(vec![], |g| fault_pulse_times_s(&r.indicators, g, window));
    let plot = time_series(
        &format!(
            "Time series, channel {} (first {window:.1} s)",
            channel.name
        ),
        &format!(
            "Acceleration ({})",
            channel.unit.as_deref().unwrap_or("signal units")
        ),
        vec![Series {
            name: channel.name.clone(),
            points,
            style: SeriesStyle::Measured,
        }],
        &pulses,
    );
    let caption = match suspected {
        Some(g) if !pulses.is_empty() => format!(
            "Purple dashed: the turns of the {} shaft at the angle where gear {g}'s averaged difference signal peaks (the broken tooth in contact).",
            gearbox.gear(g).map_or("?", |x| x.shaft.as_str())
        ),
        _ => "No fault found: no pulses marked.".to_string(),
    };
    Ok(Section {
        title: "Time series".into(),
        intro: None,
        figures: vec![Figure::from_plot(
            &Plot::Line(plot),
            PLOT_W_PX,
            PLOT_H_PX,
            &caption,
        )?],
        tables: vec![],
        findings: vec![],
    })
}

/// The speed profile, when it varies by more than
/// [`crate::tracking::SPEED_VARIATION_THRESHOLD`] (the spectra are then of the
/// recording resampled to the input-shaft angle).
fn speed_profile_section(d: &crate::diagnose::Diagnosis) -> Result<Option<Section>, PlotError> {
    let Some(p) = d.speed.profile.as_ref().filter(|p| p.varies) else {
        return Ok(None);
    };
    let source = match p.source {
        crate::tracking::ProfileSource::Estimated => "estimated from the mesh phase",
        crate::tracking::ProfileSource::Tachometer => "tachometer",
        crate::tracking::ProfileSource::Given => "given",
    };
    let plot = crate::report::plots::speed_profile(&p.time_s, &p.speed_rpm, p.mean_rpm, source);
    let caption = format!(
        "The input speed varies by {:.2} % peak to peak ({:.3} to {:.3} r/min, mean {:.3}): the diagnosis resampled every channel to the input-shaft angle and analysed that equivalent recording at the mean speed.",
        100.0 * p.peak_to_peak_rel,
        p.min_rpm,
        p.max_rpm,
        p.mean_rpm
    );
    Ok(Some(Section {
        title: "Speed profile".into(),
        intro: None,
        figures: vec![Figure::from_plot(
            &Plot::Line(plot),
            PLOT_W_PX,
            PLOT_H_PX,
            &caption,
        )?],
        tables: vec![],
        findings: vec![],
    }))
}

/// Every feature against the baseline's range, most significant first.
fn baseline_section(b: &crate::baseline::BaselineComparison) -> Section {
    let headers = [
        "feature",
        "here, dB",
        "baseline range, dB",
        "baseline mean, dB",
        "where",
        "prediction sd, dB",
        "t",
        "p (corrected)",
        "",
    ]
    .map(String::from)
    .to_vec();
    let order = b.by_significance();
    let rows = order
        .iter()
        .map(|&i| {
            let f = &b.features[i];
            let place = if f.value_db > f.baseline_max_db {
                format!("{:.1} dB above", f.value_db - f.baseline_max_db)
            } else if f.value_db < f.baseline_min_db {
                format!("{:.1} dB below", f.baseline_min_db - f.value_db)
            } else {
                "inside".to_string()
            };
            vec![
                f.description.clone(),
                format!("{:.1}", f.value_db),
                format!("{:.1} to {:.1}", f.baseline_min_db, f.baseline_max_db),
                format!("{:.1}", f.baseline_mean_db),
                place,
                format!("{:.2}", f.prediction_sd_db),
                format!("{:.2}", f.t),
                format!("{:.2e}", f.corrected_p_value),
                if f.significant { "CHANGED" } else { "" }.to_string(),
            ]
        })
        .collect();
    let plural = |n: usize| if n == 1 { "" } else { "s" };
    Section {
        title: "Against the machine's healthy baseline".into(),
        intro: Some(format!(
            "Each feature is the mean over this recording's {} windows ({} samples each); the range is that of the baseline's {} windows from {} healthy recording{}. Test: {}. {}",
            b.windows,
            b.window_samples,
            b.baseline_windows,
            b.baseline_recordings,
            plural(b.baseline_recordings),
            b.method,
            b.reason
        )),
        figures: vec![],
        tables: vec![Table {
            caption: format!(
                "{} features, false-alarm rate {} per recording",
                b.features.len(),
                b.alpha
            ),
            headers,
            rows,
        }],
        findings: vec![],
    }
}

fn indicator_section(t: &IndicatorTable) -> Section {
    let headers = [
        "gear",
        "shaft",
        "axis",
        "revs",
        "rms",
        "crest",
        "kurtosis",
        "FM0",
        "FM4",
        "NA4",
        "M6A",
        "M8A",
        "energy ratio",
    ]
    .map(String::from)
    .to_vec();
    let mut rows = Vec::new();
    for g in &t.gears {
        for (i, a) in g.axes.iter().enumerate() {
            let mark = if g.summary_axis == Some(i) { " *" } else { "" };
            let mut row = vec![
                format!("{} ({} teeth)", g.gear, g.teeth),
                g.shaft.clone(),
                format!("{}{mark}", a.channel),
            ];
            match &a.indicators {
                Some(c) => row.extend([
                    c.tsa.revolutions.to_string(),
                    format!("{:.4}", c.rms),
                    format!("{:.2}", c.crest_factor),
                    format!("{:.2}", c.kurtosis),
                    format!("{:.2}", c.fm0),
                    format!("{:.2}", c.fm4),
                    format!("{:.2}", c.na4),
                    format!("{:.1}", c.m6a),
                    format!("{:.0}", c.m8a),
                    format!("{:.3}", c.energy_ratio),
                ]),
                None => row.push(a.error.clone().unwrap_or_default()),
            }
            rows.push(row);
        }
    }
    Section {
        title: "Condition indicators".into(),
        intro: Some(
            "From the time-synchronous average of each gear's shaft, per axis (* the axis with the largest average, used in the terminal summary). A healthy gear reads FM4 and NA4 about 3, M6A about 15, M8A about 105; a broken tooth raises them."
                .into(),
        ),
        figures: vec![],
        tables: vec![Table {
            caption: format!("Indicators at {:.3} r/min", t.input_speed_rpm),
            headers,
            rows,
        }],
        findings: vec![],
    }
}

/// One row of the batch index.
#[derive(Debug, Clone, PartialEq)]
pub struct IndexEntry {
    /// Recording path.
    pub file: String,
    /// Sidecar label.
    pub label: Option<String>,
    /// "PASS", "FAULT" or "ERROR".
    pub status: String,
    /// Suspected gears, comma-separated.
    pub gears: String,
    /// Confidence text.
    pub confidence: String,
    /// Speed text.
    pub speed: String,
    /// Relative link to the recording's report (none on error).
    pub href: Option<String>,
    /// The error message, on error.
    pub message: Option<String>,
}

/// The batch index: a self-contained page linking every recording's report
/// with its verdict.
pub fn render_index(title: &str, entries: &[IndexEntry], generated_by: &str) -> String {
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    h.push_str(&format!("<title>{}</title>\n", escape(title)));
    h.push_str("<style>body{font-family:\"DejaVu Sans\",Arial,sans-serif;max-width:1000px;margin:0 auto;padding:24px}table{border-collapse:collapse}th,td{border:1px solid #d0d0d0;padding:4px 10px;text-align:left}th{background:#f3f3f3}.PASS{color:#0072B2;font-weight:bold}.FAULT{color:#D55E00;font-weight:bold}.ERROR{color:#555;font-weight:bold}footer{margin-top:30px;color:#555;font-size:.85rem}</style>\n</head>\n<body>\n");
    h.push_str(&format!("<h1>{}</h1>\n", escape(title)));
    let count = |s: &str| entries.iter().filter(|e| e.status == s).count();
    h.push_str(&format!(
        "<p>{} recordings: {} pass, {} fault, {} error.</p>\n",
        entries.len(),
        count("PASS"),
        count("FAULT"),
        count("ERROR")
    ));
    h.push_str("<table>\n<thead><tr><th>verdict</th><th>recording</th><th>note</th><th>gears</th><th>confidence</th><th>speed</th></tr></thead>\n<tbody>\n");
    for e in entries {
        let file = match &e.href {
            Some(href) => format!("<a href=\"{}\">{}</a>", escape(href), escape(&e.file)),
            None => format!(
                "{}<br><small>{}</small>",
                escape(&e.file),
                escape(e.message.as_deref().unwrap_or(""))
            ),
        };
        h.push_str(&format!(
            "<tr><td class=\"{s}\">{s}</td><td>{file}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(e.label.as_deref().unwrap_or("")),
            escape(&e.gears),
            escape(&e.confidence),
            escape(&e.speed),
            s = escape(&e.status),
        ));
    }
    h.push_str("</tbody></table>\n");
    h.push_str(&format!(
        "<footer>Generated by {}. Self-contained: no scripts, no network resources.</footer>\n</body>\n</html>\n",
        escape(generated_by)
    ));
    h
}
