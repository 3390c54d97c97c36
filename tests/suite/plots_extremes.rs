//! Extreme but finite input: rendering returns Ok or a PlotError, never panics.

use gearfault::report::plots::{
    render_png, render_svg, LinePlot, Plot, ScatterLayout, ScatterPlot, Series, SeriesStyle,
};
use proptest::prelude::*;

fn line(points: Vec<(f64, f64)>, log_y: bool) -> Plot {
    LinePlot {
        title: "extreme".into(),
        x_label: "x (1)".into(),
        y_label: "y (1)".into(),
        series: vec![Series {
            name: "s".into(),
            points,
            style: SeriesStyle::Faulty,
        }],
        markers: vec![],
        x_range: None,
        y_range: None,
        log_y,
    }
    .into()
}

fn scatter(points: Vec<(f64, f64)>) -> Plot {
    ScatterPlot {
        title: "extreme".into(),
        x_label: "x (1)".into(),
        y_label: "y (1)".into(),
        series: vec![Series {
            name: "s".into(),
            points,
            style: SeriesStyle::Healthy,
        }],
        x_range: None,
        y_range: None,
        point_radius_px: 2,
        layout: ScatterLayout::Overlay,
    }
    .into()
}

#[test]
fn hand_picked_extremes() {
    let cases: Vec<Vec<(f64, f64)>> = vec![
        vec![(0.0, 0.0), (f64::MAX, f64::MAX)],
        vec![(-f64::MAX, -f64::MAX), (f64::MAX, f64::MAX)],
        vec![(0.0, 0.0), (f64::MIN_POSITIVE, 5e-324)],
        vec![(1.0, 1.0), (1.0 + f64::EPSILON, 1.0 + f64::EPSILON)],
        vec![(1e15, 3.0), (1e15 + 1.0, 3.0)],
        vec![(5.0, 0.0)],
    ];
    for pts in cases {
        for plot in [
            line(pts.clone(), false),
            line(pts.clone(), true),
            scatter(pts.clone()),
        ] {
            let _ = render_svg(&plot, 400, 300);
            let _ = render_png(&plot, 400, 300);
        }
    }
}

/// Any finite f64: normal, subnormal or zero, either sign.
fn finite() -> impl Strategy<Value = f64> {
    use proptest::num::f64::{NEGATIVE, NORMAL, POSITIVE, SUBNORMAL, ZERO};
    (NORMAL | SUBNORMAL | ZERO | POSITIVE | NEGATIVE).prop_filter("finite", |v| v.is_finite())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    #[test]
    fn arbitrary_finite_points_never_panic(
        pts in proptest::collection::vec((finite(), finite()), 1..20),
        log_y in any::<bool>(),
    ) {
        let _ = render_svg(&line(pts.clone(), log_y), 300, 200);
        let _ = render_svg(&scatter(pts), 300, 200);
    }
}
