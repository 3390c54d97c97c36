//! Renders a report in real headless Chromium (ignored by default: needs
//! /usr/bin/chromium, takes seconds). Run with
//! `cargo test --test suite html_chromium:: -- --ignored`.
//! The same command line as scripts/render_report.sh.

use std::path::Path;
use std::process::Command;

use gearfault::report::html::{render_html, Figure, HtmlReport, Outcome, Section, Verdict};
use gearfault::report::plots::{sideband_markers, spectrum, Series, SeriesStyle};

const CHROMIUM: &str = "/usr/bin/chromium";
const SHOT_W: u32 = 1200;
const SHOT_H: u32 = 1600;

fn chromium(profile: &Path, args: &[String]) -> std::process::Output {
    Command::new(CHROMIUM)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .output()
        .expect("chromium runs")
}

#[test]
#[ignore = "needs /usr/bin/chromium"]
fn report_renders_in_headless_chromium() {
    assert!(
        Path::new(CHROMIUM).exists(),
        "install chromium: apt-get install -y chromium"
    );
    let points: Vec<(f64, f64)> = (0..400)
        .map(|k| {
            let f = f64::from(k) * 0.05;
            let a = match k {
                200 => 1.0,
                190 | 210 => 0.25,
                _ => 1e-3,
            };
            (f, a)
        })
        .collect();
    let plot = spectrum(
        "AM tone",
        "Amplitude (m/s²)",
        vec![Series {
            name: "recording".into(),
            points,
            style: SeriesStyle::Measured,
        }],
        sideband_markers("mesh 1", 10.0, 0.5, "shaft 2", 3, &[-1, 1]),
        Some((8.0, 12.0)),
        true,
    );
    let report = HtmlReport {
        title: "Chromium check".into(),
        source: "synthetic".into(),
        generated_by: "test".into(),
        verdict: Verdict {
            outcome: Outcome::Fault,
            suspected_gears: vec!["gear 3".into()],
            severity: None,
            confidence: 0.9,
            low_confidence: false,
            reasons: "Sidebands at the shaft rate.".into(),
        },
        sections: vec![Section {
            title: "Spectrum".into(),
            figures: vec![Figure::from_plot(&plot.into(), 900, 420, "zoom").unwrap()],
            ..Section::default()
        }],
    };
    let dir = tempfile::tempdir().unwrap();
    let html_path = dir.path().join("report.html");
    std::fs::write(&html_path, render_html(&report)).unwrap();
    let url = format!("file://{}", html_path.display());

    // The browser's DOM has the verdict and the inline SVG with its markers.
    let profile = tempfile::tempdir().unwrap();
    let dom = chromium(profile.path(), &["--dump-dom".into(), url.clone()]);
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(dom.contains("verdict-fault"), "{dom}");
    assert_eq!(dom.matches("<svg").count(), 1);
    assert_eq!(dom.matches("class=\"marker ").count(), 7);

    // The screenshot has the window size and is not blank.
    let shot = dir.path().join("shot.png");
    let profile = tempfile::tempdir().unwrap();
    let out = chromium(
        profile.path(),
        &[
            format!("--screenshot={}", shot.display()),
            format!("--window-size={SHOT_W},{SHOT_H}"),
            url,
        ],
    );
    assert!(shot.exists(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(&shot).unwrap();
    let mut reader = png::Decoder::new(bytes.as_slice()).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (SHOT_W, SHOT_H));
    let channels = info.color_type.samples();
    let dark = buf[..info.buffer_size()]
        .chunks_exact(channels)
        .filter(|p| p[0] < 100 && p[1] < 100 && p[2] < 100)
        .count();
    assert!(dark > 5_000, "dark pixels {dark}");
}
