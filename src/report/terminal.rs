//! Terminal report: a short table a person reads in ten seconds.

use crate::diagnose::batch::FileResult;
use crate::diagnose::{Diagnosis, SpeedSource, Verdict};
use crate::report::json::{FileReport, VerdictSource};
use std::fmt::Write;

fn gear_list(gears: &[u32]) -> String {
    let list = gears
        .iter()
        .map(u32::to_string)
        .collect::<Vec<_>>()
        .join(",");
    match gears.len() {
        0 => "-".to_string(),
        1 => format!("gear {list}"),
        _ => format!("gears {list}"),
    }
}

fn confidence_text(r: &FileReport) -> String {
    match r.final_verdict.confidence {
        Some(c) => format!(
            "{:.0} %{}",
            100.0 * c,
            if r.final_verdict.low_confidence {
                " (low)"
            } else {
                ""
            }
        ),
        None if r.final_verdict.verdict_source == VerdictSource::Baseline => {
            "not calibrated (a test against the baseline)".to_string()
        }
        None => "spectrum only".to_string(),
    }
}

fn speed_text(r: &FileReport) -> String {
    format!(
        "{:.3} r/min {}",
        r.speed.input_speed_rpm,
        match r.speed.source {
            SpeedSource::Given => "given",
            SpeedSource::Estimated => "estimated",
        }
    )
}

/// One line per recording of a batch:
/// `PASS|FAULT|ERROR  file  gears  confidence  speed` (the file column
/// padded to `file_width`). Errors give only the status and the file; the
/// message goes to stderr.
pub fn file_line(result: &FileResult, file_width: usize) -> String {
    match result {
        Ok(r) => {
            let status = match r.final_verdict.verdict {
                Verdict::Pass => "PASS",
                Verdict::Fault => "FAULT",
            };
            format!(
                "{status:<5}  {:<file_width$}  {:<14}  {:<15}  {}",
                r.file,
                gear_list(&r.final_verdict.suspected_gears),
                confidence_text(r),
                speed_text(r)
            )
        }
        Err(f) => format!("{:<5}  {}", "ERROR", f.path.display()),
    }
}

/// The summary line after a batch: counts of pass, fault and error.
pub fn summary_line(results: &[FileResult]) -> String {
    let fault = results
        .iter()
        .filter(|r| matches!(r, Ok(r) if r.final_verdict.verdict == Verdict::Fault))
        .count();
    let error = results.iter().filter(|r| r.is_err()).count();
    let pass = results.len() - fault - error;
    format!(
        "summary: {} recording{}: {pass} pass, {fault} fault, {error} error",
        results.len(),
        if results.len() == 1 { "" } else { "s" }
    )
}

/// The single-recording report: the final verdict, speed, mesh lines, the
/// strongest sideband groups, key indicators and the model's findings, one
/// line each; read in ten seconds.
pub fn render_report(r: &FileReport) -> String {
    let d = &r.spectrum;
    let fv = &r.final_verdict;
    let mut s = String::new();
    let _ = writeln!(s, "{}", r.file);
    let verdict = match fv.verdict {
        Verdict::Pass => "PASS".to_string(),
        Verdict::Fault => {
            let mut shafts: Vec<&str> = fv
                .suspected_gears
                .iter()
                .filter_map(|g| {
                    d.shafts
                        .iter()
                        .find(|s| s.gears.contains(g))
                        .map(|s| s.shaft.as_str())
                })
                .collect();
            shafts.dedup();
            format!(
                "FAULT  suspected gear{} {} (shaft '{}')",
                if fv.suspected_gears.len() == 1 {
                    ""
                } else {
                    "s"
                },
                fv.suspected_gears
                    .iter()
                    .map(u32::to_string)
                    .collect::<Vec<_>>()
                    .join(", "),
                if shafts.is_empty() {
                    "?".to_string()
                } else {
                    shafts.join("', '")
                }
            )
        }
    };
    let source = match fv.verdict_source {
        VerdictSource::Model => "model-validated",
        VerdictSource::Spectrum => "spectrum only",
        VerdictSource::Baseline => "against the machine's baseline",
    };
    let _ = writeln!(s, "verdict: {verdict}");
    let _ = writeln!(
        s,
        "confidence: {} [{source}]{}",
        confidence_text(r),
        fv.severity.map_or(String::new(), |a| format!(
            ", severity (fault degree) {a:.2}"
        ))
    );
    for reason in &fv.reasons {
        let _ = writeln!(s, "why:     {reason}");
    }
    let refined = if d.speed.refined_from_mesh_lines {
        ", refined on the mesh lines"
    } else {
        ""
    };
    let _ = writeln!(
        s,
        "speed:   {:.3} r/min ({}{refined})",
        d.speed.input_speed_rpm,
        match d.speed.source {
            SpeedSource::Given => "given",
            SpeedSource::Estimated => "estimated from the spectrum",
        }
    );
    let _ = writeln!(
        s,
        "data:    {} Hz, {:.1} s, {} ({})",
        d.recording.sample_rate_hz,
        d.recording.duration_s,
        d.recording.channels.join(","),
        r.settings.gearbox_name
    );
    let _ = writeln!(s);
    write_mesh_table(&mut s, d);
    if let Some(b) = &r.baseline {
        write_baseline_table(&mut s, b);
    }
    write_evidence_table(&mut s, d);
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "{:<6} {:<14} {:>4} {:>7} {:>7} {:>7} {:>7} {:>7}   (indicators, best axis)",
        "gear", "shaft", "axis", "FM4", "NA4", "M6A", "crest", "ER"
    );
    for g in &r.indicators.gears {
        match g.summary() {
            Some(a) => {
                let c = a.indicators.as_ref().expect("summary axis has indicators");
                let _ = writeln!(
                    s,
                    "{:<6} {:<14} {:>4} {:>7.2} {:>7.2} {:>7.1} {:>7.2} {:>7.3}",
                    g.gear, g.shaft, a.channel, c.fm4, c.na4, c.m6a, c.crest_factor, c.energy_ratio
                );
            }
            None => {
                let why = g
                    .axes
                    .first()
                    .and_then(|a| a.error.as_deref())
                    .unwrap_or("no channel");
                let _ = writeln!(s, "{:<6} {:<14} n/a: {why}", g.gear, g.shaft);
            }
        }
    }
    if let Some(e) = &r.validation_error {
        let _ = writeln!(s);
        let _ = writeln!(s, "model:   not run: {e}");
    } else if !r.settings.model {
        let _ = writeln!(s);
        let _ = writeln!(s, "model:   not run (--no-model)");
    }
    s
}

/// Renders the diagnosis as a few lines of plain text (no colour; the
/// caller decides where it goes).
pub fn render(d: &Diagnosis) -> String {
    let mut s = String::new();
    let verdict = match d.verdict {
        Verdict::Pass => "PASS".to_string(),
        Verdict::Fault => format!(
            "FAULT  suspected gear{} {} (shaft '{}')",
            if d.suspected_gears.len() == 1 {
                ""
            } else {
                "s"
            },
            d.suspected_gears
                .iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(", "),
            d.suspected_shaft.as_deref().unwrap_or("?")
        ),
    };
    let _ = writeln!(s, "{}", d.recording.source);
    let _ = writeln!(s, "verdict: {verdict}");
    let _ = writeln!(s, "why:     {}", d.reason);
    let source = match d.speed.source {
        SpeedSource::Given => "given",
        SpeedSource::Estimated => "estimated from the spectrum",
    };
    let refined = if d.speed.refined_from_mesh_lines {
        ", refined on the mesh lines"
    } else {
        ""
    };
    let _ = writeln!(
        s,
        "speed:   {:.3} r/min ({source}{refined})",
        d.speed.input_speed_rpm
    );
    let _ = writeln!(
        s,
        "data:    {} Hz, {:.1} s, {} channel{} ({}), resolution {:.4} Hz",
        d.recording.sample_rate_hz,
        d.recording.duration_s,
        d.recording.channels.len(),
        if d.recording.channels.len() == 1 {
            ""
        } else {
            "s"
        },
        d.recording.channels.join(","),
        d.recording.freq_resolution_hz
    );
    let _ = writeln!(s);
    write_mesh_table(&mut s, d);
    let _ = writeln!(s);
    write_evidence_table(&mut s, d);
    s
}

/// The evidence table (kind, shaft, gear, statistic, null, p-values) and
/// what was discounted, shared by both terminal reports.
/// Features shown in the terminal against the baseline: the most extreme
/// (the JSON report has every one).
const BASELINE_ROWS_SHOWN: usize = 12;

/// Each feature against the baseline's range, most significant first.
fn write_baseline_table(s: &mut String, b: &crate::baseline::BaselineComparison) {
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "{:<58} {:>8} {:>17} {:>7} {:>10} flag   (against the baseline: {} of {} features, {} windows here, {} in {} baseline recording{})",
        "feature",
        "dB",
        "baseline dB",
        "t",
        "p (corr)",
        BASELINE_ROWS_SHOWN.min(b.features.len()),
        b.features.len(),
        b.windows,
        b.baseline_windows,
        b.baseline_recordings,
        if b.baseline_recordings == 1 { "" } else { "s" }
    );
    let order = b.by_significance();
    for &i in order.iter().take(BASELINE_ROWS_SHOWN) {
        let f = &b.features[i];
        let _ = writeln!(
            s,
            "{:<58} {:>8.1} {:>8.1}..{:<7.1} {:>7.2} {:>10.2e} {}",
            f.description,
            f.value_db,
            f.baseline_min_db,
            f.baseline_max_db,
            f.t,
            f.corrected_p_value,
            if f.significant { "CHANGED" } else { "" }
        );
    }
}

fn write_evidence_table(s: &mut String, d: &crate::diagnose::Diagnosis) {
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "{:<18} {:<14} {:>4} {:>9} {:>9} {:>10} {:>10} flag   (evidence, {} combined by {} at {})",
        "evidence",
        "shaft",
        "gear",
        "statistic",
        "excess sd",
        "p",
        "p (corr)",
        d.fusion.tests,
        d.fusion.method,
        d.fusion.alpha
    );
    for (e, it) in d.evidence.iter().zip(&d.fusion.items) {
        let _ = writeln!(
            s,
            "{:<18} {:<14} {:>4} {:>9.3} {:>9.2} {:>10.2e} {:>10.2e} {}",
            e.kind.label(),
            e.shaft,
            e.gear.map_or("-".to_string(), |g| g.to_string()),
            e.statistic,
            e.excess_sd,
            e.p_value,
            it.corrected_p_value,
            if it.significant { "FAULT" } else { "" }
        );
    }
    for x in &d.discounted {
        let _ = writeln!(s, "discounted: {}", x.sentence);
    }
}

/// The per-stage table of expected and measured mesh fundamentals (Hz) and
/// their SNR (dB), shared by both terminal reports.
fn write_mesh_table(s: &mut String, d: &crate::diagnose::Diagnosis) {
    let _ = writeln!(
        s,
        "{:<10} {:>12} {:>12} {:>8}",
        "stage", "mesh exp Hz", "measured Hz", "SNR dB"
    );
    for st in &d.stages {
        let (meas, snr) =
            st.mesh_lines
                .iter()
                .find(|l| l.harmonic == 1)
                .map_or(("-".into(), "-".into()), |l| {
                    if l.detected {
                        (format!("{:.3}", l.measured_hz), format!("{:.1}", l.snr_db))
                    } else {
                        ("not found".into(), format!("{:.1}", l.snr_db))
                    }
                });
        let _ = writeln!(
            s,
            "{:<10} {:>12.3} {:>12} {:>8}",
            st.name, st.expected_mesh_hz, meas, snr
        );
    }
}
