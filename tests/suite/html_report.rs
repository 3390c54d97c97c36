//! HTML report: self-contained, escaped, well-formed, deterministic.

use crate::plots_support as support;

use gearfault::report::html::{
    escape, render_html, write_html, Figure, Finding, FindingLevel, HtmlReport, Outcome, Section,
    Table, Verdict,
};
use gearfault::report::plots::{
    sideband_markers, spectrum, time_series, Plot, Series, SeriesStyle,
};

const EVIL: &str = "<script>alert(\"x\")</script> & 'q'";

fn spectrum_plot(title: &str) -> Plot {
    let points: Vec<(f64, f64)> = (0..200)
        .map(|k| {
            let f = f64::from(k) * 0.1;
            (f, if k == 100 { 1.0 } else { 0.01 })
        })
        .collect();
    spectrum(
        title,
        "Amplitude (m/s²)",
        vec![Series {
            name: "recording".into(),
            points,
            style: SeriesStyle::Measured,
        }],
        sideband_markers("mesh 1", 10.0, 0.5, "shaft 2", 2, &[1]),
        None,
        true,
    )
    .into()
}

fn report(outcome: Outcome, low_confidence: bool) -> HtmlReport {
    let ts: Plot = time_series(
        "Time series",
        "Acceleration (m/s²)",
        vec![Series::from_xy(
            "recording",
            &[0.0, 1.0, 2.0, 3.0],
            &[0.0, 1.0, -1.0, 0.0],
            SeriesStyle::Measured,
        )],
        &[1.5],
    )
    .into();
    HtmlReport {
        title: format!("Report {EVIL}"),
        source: "dir/<bad>&\"name\".csv".into(),
        generated_by: "gearfault test".into(),
        verdict: Verdict {
            outcome,
            suspected_gears: vec![format!("gear 3 {EVIL}")],
            severity: Some("degree 0.3".into()),
            confidence: 0.73,
            low_confidence,
            reasons: format!("Because {EVIL}."),
        },
        sections: vec![
            Section {
                title: "Spectra".into(),
                intro: Some(format!("Intro {EVIL}")),
                figures: vec![
                    Figure::from_plot(&spectrum_plot("Zoom <mesh 1>"), 700, 350, "caption 1")
                        .unwrap(),
                    Figure::from_plot(&ts, 700, 350, &format!("caption {EVIL}")).unwrap(),
                ],
                tables: vec![Table {
                    caption: format!("Table {EVIL}"),
                    headers: vec!["a".into(), "b".into(), "c".into()],
                    rows: vec![vec!["1".into(), EVIL.into()], vec!["x".into(); 3]],
                }],
                findings: vec![],
            },
            Section {
                title: format!("Findings {EVIL}"),
                intro: None,
                figures: vec![],
                tables: vec![],
                findings: vec![
                    Finding {
                        label: "Regime".into(),
                        text: "chaotic (Lyapunov 0.12 per T1)".into(),
                        level: FindingLevel::Warning,
                    },
                    Finding {
                        label: "Record length".into(),
                        text: EVIL.into(),
                        level: FindingLevel::Ok,
                    },
                ],
            },
        ],
    }
}

#[test]
fn self_contained_no_network_no_script() {
    let html = render_html(&report(Outcome::Fault, false));
    for forbidden in [
        "http://", "https://", "<script", "<link", "<img", "<iframe", "src=", "url(", "@import",
    ] {
        assert!(!html.contains(forbidden), "found {forbidden}");
    }
    // The only hrefs are in-page anchors.
    for (at, _) in html.match_indices("href=\"") {
        assert_eq!(&html[at + 6..at + 7], "#", "non-local link at {at}");
    }
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("<style>"));
}

#[test]
fn plots_are_inline_svg() {
    let html = render_html(&report(Outcome::Fault, false));
    assert_eq!(html.matches("<svg ").count(), 2);
    assert_eq!(html.matches("</svg>").count(), 2);
    assert_eq!(html.matches("<figure>").count(), 2);
    // The plot title inside the SVG, escaped.
    assert!(html.contains("Zoom &lt;mesh 1&gt;"));
    // Markers survive inlining: mesh + 4 sidebands, and 1 fault pulse.
    assert_eq!(html.matches("class=\"marker ").count(), 5 + 1);
}

#[test]
fn all_text_is_escaped() {
    let html = render_html(&report(Outcome::Fault, false));
    support::check_well_formed(&html, true).unwrap();
    assert!(!html.contains(EVIL));
    assert!(!html.contains("<script>"));
    let escaped = escape(EVIL);
    assert_eq!(
        escaped,
        "&lt;script&gt;alert(&quot;x&quot;)&lt;/script&gt; &amp; &#39;q&#39;"
    );
    // Title, gear, reasons, intro, caption, table caption and cell, section
    // heading (twice: nav and h2), finding text.
    assert!(
        html.matches(&escaped).count() >= 10,
        "{}",
        html.matches(&escaped).count()
    );
    assert!(html.contains("dir/&lt;bad&gt;&amp;&quot;name&quot;.csv"));
}

#[test]
fn verdict_classes() {
    let fault = render_html(&report(Outcome::Fault, false));
    assert!(fault.contains("class=\"verdict verdict-fault\""));
    assert!(fault.contains(">FAULT<"));
    assert!(!fault.contains(">low confidence<"));
    assert!(fault.contains("73 %"));

    let pass = render_html(&report(Outcome::Pass, true));
    assert!(pass.contains("class=\"verdict verdict-pass low-confidence\""));
    assert!(pass.contains(">PASS<"));
    assert!(pass.contains(">low confidence<"));

    let mut r = report(Outcome::Pass, false);
    r.verdict.confidence = 1.7;
    assert!(render_html(&r).contains("100 %"));
    r.verdict.confidence = f64::NAN;
    assert!(render_html(&r).contains("<dt>Confidence</dt><dd>n/a"));
    r.verdict.suspected_gears.clear();
    assert!(render_html(&r).contains("<dt>Suspected gear</dt><dd>none</dd>"));
}

#[test]
fn tables_findings_and_sections() {
    let html = render_html(&report(Outcome::Fault, false));
    // A short row is padded to the widest row/header.
    let body = &html[html.find("<tbody>").unwrap()..html.find("</tbody>").unwrap()];
    let first_row = body.lines().nth(1).unwrap();
    assert_eq!(first_row.matches("<td>").count(), 3, "{first_row}");
    assert!(
        html.contains("<li class=\"finding-warning\"><span class=\"label\">Regime:</span> chaotic")
    );
    assert!(html.contains("<li class=\"finding-ok\">"));
    assert!(html.contains("id=\"section-1\"") && html.contains("id=\"section-2\""));
    assert!(html.contains("href=\"#section-2\""));
    assert!(html.find("Spectra").unwrap() < html.find("Findings").unwrap());
}

#[test]
fn deterministic_output_and_atomic_write() {
    let a = render_html(&report(Outcome::Fault, true));
    let b = render_html(&report(Outcome::Fault, true));
    assert_eq!(a, b);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.html");
    write_html(&report(Outcome::Fault, true), &path).unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), a);
    let missing = dir.path().join("no/such/dir/r.html");
    assert!(write_html(&report(Outcome::Pass, false), &missing).is_err());
}
