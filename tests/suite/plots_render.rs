//! Plots: SVG structure, PNG pixels, bad input, determinism, file output.

use crate::plots_support as support;

use gearfault::report::plots::{
    bifurcation_diagram, fault_pulse_markers, render_png, render_svg, sideband_markers, spectrum,
    time_series, write_plot, LinePlot, Marker, MarkerKind, Plot, PlotError, ScatterLayout,
    ScatterPlot, Series, SeriesStyle, MAX_SIDE_PX,
};

const W: u32 = 800;
const H: u32 = 400;
/// Okabe-Ito colours as drawn (sRGB), see src/report/plots.rs.
const ORANGE: [u8; 3] = [0xE6, 0x9F, 0x00];
const VERMILLION: [u8; 3] = [0xD5, 0x5E, 0x00];
const BLUE: [u8; 3] = [0x00, 0x72, 0xB2];

/// An AM tone's spectrum, analytically: carrier 1.0 at 10 Hz, sidebands
/// m/2 = 0.25 at 10 +- 0.5 Hz over a floor of 1e-3, bins 0.05 Hz apart.
fn am_spectrum() -> Vec<(f64, f64)> {
    (0..=400)
        .map(|k| {
            let f = k as f64 * 0.05;
            let a = if (f - 10.0).abs() < 1e-9 {
                1.0
            } else if ((f - 10.0).abs() - 0.5).abs() < 1e-9 {
                0.25
            } else {
                1e-3
            };
            (f, a)
        })
        .collect()
}

fn am_plot() -> LinePlot {
    spectrum(
        "AM tone <10 Hz> & sidebands",
        "Amplitude (m/s²)",
        vec![Series {
            name: "recording".into(),
            points: am_spectrum(),
            style: SeriesStyle::Measured,
        }],
        sideband_markers("mesh 1", 10.0, 0.5, "shaft 2", 3, &[-1, 1]),
        Some((8.0, 12.0)),
        true,
    )
}

fn decode_png(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(bytes);
    let mut reader = decoder.read_info().expect("valid PNG header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("valid PNG data");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn count_colour(rgb: &[u8], colour: [u8; 3]) -> usize {
    rgb.chunks_exact(3).filter(|p| *p == colour).count()
}

fn x_attr(element: &str) -> f64 {
    let at = element.find(" x1=\"").expect("x1 attribute") + 5;
    let end = element[at..].find('"').unwrap() + at;
    element[at..end].parse().unwrap()
}

#[test]
fn svg_is_well_formed_and_labelled() {
    let svg = render_svg(&am_plot().into(), W, H).unwrap();
    support::check_well_formed(&svg, false).unwrap();
    assert!(svg.starts_with("<svg"));
    // Title escaped, axis labels with units present as text.
    assert!(svg.contains("AM tone &lt;10 Hz&gt; &amp; sidebands"));
    assert!(svg.contains(">\nFrequency (Hz)\n<") || svg.contains(">Frequency (Hz)<"));
    assert!(svg.contains("Amplitude (m/s²)"));
    assert!(svg.contains("recording"), "legend entry");
    assert!(svg.contains("detected sideband") && svg.contains("expected sideband"));
}

#[test]
fn one_svg_element_per_marker_in_range_at_linear_positions() {
    let mut plot = am_plot();
    plot.log_y = false;
    // 7 markers from sideband_markers (mesh + 6), plus two outside the range.
    plot.markers.push(Marker {
        x: 3.0,
        label: "outside".into(),
        kind: MarkerKind::ShaftRate,
    });
    plot.markers.push(Marker {
        x: 20.0,
        label: "outside too".into(),
        kind: MarkerKind::FaultPulse,
    });
    let svg = render_svg(&plot.into(), W, H).unwrap();
    let markers: Vec<&str> = svg
        .lines()
        .filter(|l| l.contains("class=\"marker "))
        .collect();
    assert_eq!(markers.len(), 7);
    let count = |kind: &str| {
        markers
            .iter()
            .filter(|l| l.contains(&format!("class=\"marker marker-{kind}\"")))
            .count()
    };
    assert_eq!(count("mesh"), 1);
    assert_eq!(count("sideband-detected"), 2);
    assert_eq!(count("sideband"), 4);
    assert!(markers.iter().all(|l| !l.contains("outside")));
    // Positions 8.5 .. 11.5 Hz step 0.5: the pixel mapping is linear, so
    // consecutive markers are equally spaced to within a pixel's rounding.
    let mut xs: Vec<f64> = markers.iter().map(|l| x_attr(l)).collect();
    xs.sort_by(f64::total_cmp);
    let steps: Vec<f64> = xs.windows(2).map(|w| w[1] - w[0]).collect();
    let mean = steps.iter().sum::<f64>() / steps.len() as f64;
    const PIXEL_ROUNDING_PX: f64 = 1.0;
    assert!(mean > 10.0);
    assert!(
        steps.iter().all(|s| (s - mean).abs() <= PIXEL_ROUNDING_PX),
        "{steps:?}"
    );
    // Expected ones dashed, detected ones solid.
    assert!(markers
        .iter()
        .filter(|l| l.contains("marker-sideband\""))
        .all(|l| l.contains("stroke-dasharray")));
    assert!(markers
        .iter()
        .filter(|l| l.contains("marker-sideband-detected"))
        .all(|l| !l.contains("stroke-dasharray")));
}

#[test]
fn png_has_size_content_and_marker_colours() {
    let bytes = render_png(&am_plot().into(), W, H).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let (w, h, rgb) = decode_png(&bytes);
    assert_eq!((w, h), (W, H));
    // Not blank: luminance variance well above zero and plenty of ink.
    let lum: Vec<f64> = rgb
        .chunks_exact(3)
        .map(|p| (f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2])) / 3.0)
        .collect();
    let mean = lum.iter().sum::<f64>() / lum.len() as f64;
    let var = lum.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / lum.len() as f64;
    assert!(var > 100.0, "variance {var}");
    let ink = lum.iter().filter(|&&v| v < 128.0).count();
    assert!(ink > (W * H / 200) as usize, "ink pixels {ink}");
    // Detected sidebands drawn in orange, 3 px wide over the plot height.
    let orange = count_colour(&rgb, ORANGE);
    assert!(orange > 2 * 3 * (H as usize / 3), "orange pixels {orange}");
    // Without detected sidebands there is no orange (legend included).
    let mut plain = am_plot();
    plain.markers = sideband_markers("mesh 1", 10.0, 0.5, "shaft 2", 3, &[]);
    let (_, _, rgb) = decode_png(&render_png(&plain.into(), W, H).unwrap());
    assert_eq!(count_colour(&rgb, ORANGE), 0);
}

#[test]
fn faulty_and_healthy_differ_in_colour_and_shape() {
    let xs: Vec<f64> = (0..200).map(|i| f64::from(i) * 0.05).collect();
    let healthy: Vec<f64> = xs.iter().map(|x| x.sin()).collect();
    let faulty: Vec<f64> = xs.iter().map(|x| x.sin() + 0.3 * (5.0 * x).sin()).collect();
    let plot: Plot = time_series(
        "Healthy and faulty",
        "Acceleration (m/s²)",
        vec![
            Series::from_xy("healthy", &xs, &healthy, SeriesStyle::Healthy),
            Series::from_xy("faulty", &xs, &faulty, SeriesStyle::Faulty),
        ],
        &[],
    )
    .into();
    let (_, _, rgb) = decode_png(&render_png(&plot, W, H).unwrap());
    assert!(count_colour(&rgb, BLUE) > 500);
    assert!(count_colour(&rgb, VERMILLION) > 500);
    // Shapes: healthy circles, faulty crosses (plotters writes <circle> and
    // line pairs); in SVG the healthy series has circles, the faulty none.
    let svg = render_svg(&plot, W, H).unwrap();
    let circles_blue = svg
        .lines()
        .filter(|l| l.starts_with("<circle") && l.contains("#0072B2"))
        .count();
    let circles_red = svg
        .lines()
        .filter(|l| l.starts_with("<circle") && l.contains("#D55E00"))
        .count();
    assert!(circles_blue >= 5, "{circles_blue}");
    assert_eq!(circles_red, 0);
}

#[test]
fn dense_line_keeps_its_peak() {
    // 200,000 zeros with one spike: min-max decimation must keep the spike.
    let n = 200_000;
    let points: Vec<(f64, f64)> = (0..n)
        .map(|i| (i as f64, if i == 123_457 { 1.0 } else { 0.0 }))
        .collect();
    let plot: Plot = LinePlot {
        title: "spike".into(),
        x_label: "Sample (dimensionless)".into(),
        y_label: "Value (dimensionless)".into(),
        series: vec![Series {
            name: "data".into(),
            points,
            style: SeriesStyle::Measured,
        }],
        markers: vec![],
        x_range: None,
        y_range: Some((0.0, 1.0)),
        log_y: false,
    }
    .into();
    let svg = render_svg(&plot, W, H).unwrap();
    assert!(svg.len() < 200_000, "decimated SVG is {} bytes", svg.len());
    let line = svg
        .lines()
        .find(|l| l.starts_with("<polyline") && l.contains("#000000") && l.len() > 1000)
        .expect("data polyline");
    let at = line.find("points=\"").unwrap() + 8;
    let ys: Vec<i32> = line[at..line[at..].find('"').unwrap() + at]
        .split_whitespace()
        .map(|p| p.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    let (top, bottom) = (ys.iter().min().unwrap(), ys.iter().max().unwrap());
    // The spike reaches the top of the axis (y = 1.0), far from the baseline.
    assert!(bottom - top > (H as i32) / 2, "top {top} bottom {bottom}");
}

#[test]
fn scatter_side_by_side_and_overlay() {
    let pts = |shift: f64| -> Vec<(f64, f64)> {
        (0..500)
            .flat_map(|i| {
                (0..40).map(move |j| (f64::from(i) / 500.0, (f64::from(j) * 0.7 + shift).sin()))
            })
            .collect()
    };
    let mut plot = bifurcation_diagram(
        "Bifurcation",
        vec![
            Series {
                name: "healthy state".into(),
                points: pts(0.0),
                style: SeriesStyle::Healthy,
            },
            Series {
                name: "faulty state".into(),
                points: pts(0.3),
                style: SeriesStyle::Faulty,
            },
        ],
    );
    let svg = render_svg(&plot.clone().into(), 1000, 400).unwrap();
    support::check_well_formed(&svg, false).unwrap();
    assert!(svg.contains("healthy state") && svg.contains("faulty state"));
    assert!(svg.contains("Poincar"));
    let (_, _, rgb) = decode_png(&render_png(&plot.clone().into(), 1000, 400).unwrap());
    assert!(count_colour(&rgb, BLUE) > 1000 && count_colour(&rgb, VERMILLION) > 1000);
    plot.layout = ScatterLayout::Overlay;
    plot.point_radius_px = 3;
    let svg = render_svg(&plot.into(), 800, 400).unwrap();
    support::check_well_formed(&svg, false).unwrap();
}

fn assert_err(plot: &Plot, w: u32, h: u32, check: impl Fn(&PlotError) -> bool) {
    let svg = render_svg(plot, w, h);
    let png = render_png(plot, w, h);
    match (&svg, &png) {
        (Err(a), Err(b)) if check(a) && check(b) => {}
        _ => panic!("unexpected result: {:?} / {:?}", svg.err(), png.err()),
    }
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let base = am_plot();
    let mut empty = base.clone();
    empty.series.clear();
    assert_err(&empty.into(), W, H, |e| {
        matches!(e, PlotError::Empty { .. })
    });

    let mut empty_points = base.clone();
    empty_points.series[0].points.clear();
    assert_err(&empty_points.into(), W, H, |e| {
        matches!(e, PlotError::Empty { .. })
    });

    let mut nan = base.clone();
    nan.series[0].points[17].1 = f64::NAN;
    assert_err(
        &nan.into(),
        W,
        H,
        |e| matches!(e, PlotError::NonFinitePoint { index: 17, series, .. } if series == "recording"),
    );

    let mut inf_x = base.clone();
    inf_x.series[0].points[3].0 = f64::INFINITY;
    assert_err(&inf_x.into(), W, H, |e| {
        matches!(e, PlotError::NonFinitePoint { index: 3, .. })
    });

    let mut bad_marker = base.clone();
    bad_marker.markers[0].x = f64::NAN;
    assert_err(&bad_marker.into(), W, H, |e| {
        matches!(e, PlotError::NonFiniteMarker { .. })
    });

    for (w, h) in [(0, 0), (0, H), (W, 0), (10, 10), (MAX_SIDE_PX + 1, H)] {
        assert_err(&base.clone().into(), w, h, |e| {
            matches!(e, PlotError::BadSize { .. })
        });
    }

    let mut reversed = base.clone();
    reversed.x_range = Some((12.0, 8.0));
    assert_err(&reversed.into(), W, H, |e| {
        matches!(e, PlotError::BadRange { axis: "x", .. })
    });

    let mut log_zero = base.clone();
    log_zero.y_range = Some((0.0, 1.0));
    assert_err(&log_zero.into(), W, H, |e| {
        matches!(e, PlotError::BadRange { axis: "y", .. })
    });

    let mut outside = base.clone();
    outside.x_range = Some((100.0, 200.0));
    assert_err(&outside.into(), W, H, |e| {
        matches!(e, PlotError::NothingInRange { .. })
    });

    let mut non_positive = base.clone();
    for p in &mut non_positive.series[0].points {
        p.1 = -p.1;
    }
    assert_err(&non_positive.into(), W, H, |e| {
        matches!(e, PlotError::NoPositiveValue { .. })
    });

    let nan_scatter: Plot = ScatterPlot {
        title: "s".into(),
        x_label: "x".into(),
        y_label: "y".into(),
        series: vec![Series {
            name: "p".into(),
            points: vec![(0.0, 1.0), (f64::NAN, 0.0)],
            style: SeriesStyle::Healthy,
        }],
        x_range: None,
        y_range: None,
        point_radius_px: 2,
        layout: ScatterLayout::Overlay,
    }
    .into();
    assert_err(&nan_scatter, W, H, |e| {
        matches!(e, PlotError::NonFinitePoint { index: 1, .. })
    });
}

#[test]
fn degenerate_but_valid_input_draws() {
    // One point, constant series, zero values on a log axis: all drawable.
    let one: Plot = time_series(
        "one point",
        "y (m)",
        vec![Series::from_xy("p", &[1.0], &[2.0], SeriesStyle::Simulated)],
        &[1.0],
    )
    .into();
    render_svg(&one, W, H).unwrap();
    render_png(&one, W, H).unwrap();
    let mut zeros = am_plot();
    zeros.series[0].points[5].1 = 0.0;
    render_png(&zeros.into(), W, H).unwrap();
    let pulses: Plot = time_series(
        "pulses",
        "a (m/s²)",
        vec![Series::from_xy(
            "a",
            &[0.0, 1.0, 2.0],
            &[0.0, 1.0, 0.0],
            SeriesStyle::Measured,
        )],
        &[0.5, 1.5],
    )
    .into();
    let svg = render_svg(&pulses, W, H).unwrap();
    assert_eq!(
        svg.matches("class=\"marker marker-fault-pulse\"").count(),
        2
    );
    assert_eq!(fault_pulse_markers(&[0.5, 1.5]).len(), 2);
}

#[test]
fn rendering_is_deterministic() {
    let plot: Plot = am_plot().into();
    assert_eq!(
        render_svg(&plot, W, H).unwrap(),
        render_svg(&plot, W, H).unwrap()
    );
    assert_eq!(
        render_png(&plot, W, H).unwrap(),
        render_png(&plot, W, H).unwrap()
    );
}

#[test]
fn write_plot_chooses_format_by_extension_atomically() {
    let dir = tempfile::tempdir().unwrap();
    let plot: Plot = am_plot().into();
    let svg_path = dir.path().join("a.svg");
    let png_path = dir.path().join("b.PNG");
    write_plot(&plot, &svg_path, W, H).unwrap();
    write_plot(&plot, &png_path, W, H).unwrap();
    assert!(std::fs::read_to_string(&svg_path)
        .unwrap()
        .starts_with("<svg"));
    assert_eq!(&std::fs::read(&png_path).unwrap()[..4], b"\x89PNG");

    let other = dir.path().join("c.jpg");
    let err = write_plot(&plot, &other, W, H).unwrap_err();
    assert!(
        matches!(err, gearfault::Error::Plot(PlotError::UnknownFormat { .. })),
        "{err}"
    );
    assert!(!other.exists());

    // A failed render leaves an existing file untouched.
    std::fs::write(&svg_path, "precious").unwrap();
    let mut bad = am_plot();
    bad.series[0].points[0].1 = f64::NAN;
    assert!(write_plot(&bad.into(), &svg_path, W, H).is_err());
    assert_eq!(std::fs::read_to_string(&svg_path).unwrap(), "precious");
}
