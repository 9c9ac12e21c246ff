//! PNG figures drawn with plotters: the paper's figures 6-11 equivalents (desired and actual
//! path, error per axis) and the cable tensions.

use cdpr_model::episode::StepRecord;
use plotters::prelude::*;
use std::error::Error;
use std::path::Path;

type PlotResult = Result<(), Box<dyn Error>>;

const AXIS_COLOURS: [RGBColor; 4] = [
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(31, 119, 180),
    RGBColor(148, 103, 189),
];

/// One colour per series of a figure (matplotlib's tab10), so no two curves share one.
pub(crate) const SERIES_COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Labels asked of a log axis (its ticks are [`log_ticks`]).
const LOG_LABELS: usize = 30;

/// Ticks of a log axis over `[lo, hi]`: the decades, or 1-2-5 of each, or 1-9 of each, the
/// first of these that gives at least three ticks; the ends for a range narrower than that.
/// (plotters' own labels only the decades inside the range: none for one within a decade.)
pub(crate) fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let mut ticks = Vec::new();
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo) {
        return ticks;
    }
    let steps: [&[f64]; 3] = [&[1.0], &[1.0, 2.0, 5.0], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]];
    for marks in steps {
        ticks.clear();
        let mut decade = 10f64.powf(lo.log10().floor());
        while decade <= hi {
            // A hair of slack at the ends: `0.1 * 6` is a little over 0.6.
            let within = |v: &f64| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9);
            ticks.extend(marks.iter().map(|m| decade * m).filter(within));
            decade *= 10.0;
        }
        if ticks.len() >= 3 {
            return ticks;
        }
    }
    if ticks.len() < 2 {
        ticks = vec![lo, hi];
    }
    ticks
}

/// The range of a log axis over the positive finite `values`, widened by the factors `below`
/// and `above`; `empty` when there is none.
pub(crate) fn log_range(values: impl Iterator<Item = f64>, below: f64, above: f64, empty: (f64, f64)) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo.is_finite() {
        (lo * below, hi * above)
    } else {
        empty
    }
}

/// A log axis's tick label: short, without trailing zeros (0.02, 0.5, 3, 100, 2e5).
pub(crate) fn log_label(v: &f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.0e}")
    } else {
        let text = format!("{v:.4}");
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// The span of `values` with 5% of room either side; (0, 1) when there is none.
pub(crate) fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

/// Writes `path.png`, `errors.png` and `tensions.png` for one episode into `dir`.
pub fn episode_figures(dir: &Path, title: &str, series: &[StepRecord]) -> PlotResult {
    std::fs::create_dir_all(dir)?;
    path_figure(&dir.join("path.png"), title, series)?;
    time_figure(
        &dir.join("errors.png"),
        &format!("{title}: tracking error per axis"),
        "error (mm)",
        series,
        3,
        |r, i| r.error_m[i] * 1e3,
        &["x", "y", "z"],
    )?;
    time_figure(
        &dir.join("tensions.png"),
        &format!("{title}: cable tensions"),
        "tension (N)",
        series,
        4,
        |r, i| r.tensions_n[i],
        &["T1", "T2", "T3", "T4"],
    )?;
    Ok(())
}

fn path_figure(file: &Path, title: &str, series: &[StepRecord]) -> PlotResult {
    let root = BitMapBackend::new(file, (1200, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(600);
    // Top view: the circle in the x-y plane.
    let (x0, x1) = range(series.iter().flat_map(|r| [r.desired_m.x, r.position_m.x]));
    let (y0, y1) = range(series.iter().flat_map(|r| [r.desired_m.y, r.position_m.y]));
    let mut chart = ChartBuilder::on(&left)
        .caption(format!("{title}: path seen from above"), ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart.configure_mesh().x_desc("x (m)").y_desc("y (m)").draw()?;
    chart
        .draw_series(LineSeries::new(
            series.iter().map(|r| (r.desired_m.x, r.desired_m.y)),
            BLACK.stroke_width(2),
        ))?
        .label("desired")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
    chart
        .draw_series(LineSeries::new(
            series.iter().map(|r| (r.position_m.x, r.position_m.y)),
            AXIS_COLOURS[0],
        ))?
        .label("actual")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], AXIS_COLOURS[0]));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    // Height over time.
    let (t0, t1) = range(series.iter().map(|r| r.t_s));
    let (z0, z1) = range(series.iter().flat_map(|r| [r.desired_m.z, r.position_m.z]));
    let mut chart = ChartBuilder::on(&right)
        .caption("height", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(t0..t1, z0..z1)?;
    chart.configure_mesh().x_desc("t (s)").y_desc("z (m)").draw()?;
    chart.draw_series(LineSeries::new(
        series.iter().map(|r| (r.t_s, r.desired_m.z)),
        BLACK.stroke_width(2),
    ))?;
    chart.draw_series(LineSeries::new(
        series.iter().map(|r| (r.t_s, r.position_m.z)),
        AXIS_COLOURS[0],
    ))?;
    root.present()?;
    Ok(())
}

fn time_figure(
    file: &Path,
    title: &str,
    y_desc: &str,
    series: &[StepRecord],
    n: usize,
    value: impl Fn(&StepRecord, usize) -> f64,
    names: &[&str],
) -> PlotResult {
    let root = BitMapBackend::new(file, (1000, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let (t0, t1) = range(series.iter().map(|r| r.t_s));
    let (v0, v1) = range(
        series
            .iter()
            .flat_map(|r| (0..n).map(|i| value(r, i)).collect::<Vec<_>>()),
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(t0..t1, v0..v1)?;
    chart.configure_mesh().x_desc("t (s)").y_desc(y_desc).draw()?;
    for i in 0..n {
        let c = AXIS_COLOURS[i % AXIS_COLOURS.len()];
        chart
            .draw_series(LineSeries::new(series.iter().map(|r| (r.t_s, value(r, i))), c))?
            .label(names[i])
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

/// Best objective per iteration, one line per named curve, log-scaled objective.
pub fn convergence(file: &Path, curves: &[(String, &[f64])]) -> PlotResult {
    let root = BitMapBackend::new(file, (1000, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let n = curves.iter().map(|(_, c)| c.len()).max().unwrap_or(1).max(2);
    let (lo, hi) = log_range(
        curves.iter().flat_map(|(_, c)| c.iter().copied()),
        0.9,
        1.1,
        (1e-3, 1.0),
    );
    let mut chart = ChartBuilder::on(&root)
        .caption("Dragonfly Algorithm: best objective per iteration", ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(1.0..n as f64, (lo..hi).log_scale().with_key_points(log_ticks(lo, hi)))?;
    chart
        .configure_mesh()
        .x_desc("iteration")
        .x_label_formatter(&|k| format!("{k:.0}"))
        .y_desc("best objective")
        .y_labels(LOG_LABELS)
        .y_label_formatter(&log_label)
        .draw()?;
    lines(
        &mut chart,
        curves
            .iter()
            .map(|(name, c)| (name.as_str(), c.iter().enumerate().map(|(k, &v)| ((k + 1) as f64, v)))),
    )?;
    root.present()?;
    Ok(())
}

/// Latency distributions as HdrHistogram's plotter draws them: latency against percentile on a
/// log axis of `1/(1 - percentile)` (1 = p0, 10 = p90, 100 = p99, ...).
pub fn percentile_curves(file: &Path, title: &str, curves: &[(String, &[(f64, f64)])]) -> PlotResult {
    let root = BitMapBackend::new(file, (1000, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let x = |q: f64| 1.0 / (1.0 - q.min(0.999_999));
    let x_max = curves
        .iter()
        .flat_map(|(_, c)| c.iter().map(|p| x(p.0)))
        .fold(10.0f64, f64::max);
    let (lo, hi) = log_range(
        curves.iter().flat_map(|(_, c)| c.iter().map(|p| p.1)),
        0.8,
        1.25,
        (1.0, 1000.0),
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (1.0..x_max * 1.5)
                .log_scale()
                .with_key_points(log_ticks(1.0, x_max * 1.5)),
            (lo..hi).log_scale().with_key_points(log_ticks(lo, hi)),
        )?;
    chart
        .configure_mesh()
        .x_desc("percentile (1/(1-p): 10 = p90, 100 = p99, 1000 = p99.9)")
        .y_desc("latency (us)")
        .x_labels(LOG_LABELS)
        .x_label_formatter(&log_label)
        .y_labels(LOG_LABELS)
        .y_label_formatter(&log_label)
        .draw()?;
    lines(
        &mut chart,
        curves.iter().map(|(name, curve)| {
            (
                name.as_str(),
                curve.iter().filter(|p| p.1 > 0.0).map(|&(q, v)| (x(q), v)),
            )
        }),
    )?;
    root.present()?;
    Ok(())
}

/// Named series over time (seconds), optionally on a log-scaled value axis.
pub fn over_time(
    file: &Path,
    title: &str,
    y_desc: &str,
    series: &[(String, Vec<(f64, f64)>)],
    log_y: bool,
) -> PlotResult {
    let root = BitMapBackend::new(file, (1000, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let t_max = series
        .iter()
        .flat_map(|(_, s)| s.iter().map(|p| p.0))
        .fold(1.0f64, f64::max);
    let values = || series.iter().flat_map(|(_, s)| s.iter().map(|p| p.1));
    let mut chart = ChartBuilder::on(&root);
    chart
        .caption(title, ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(80);
    let named = series.iter().map(|(n, s)| (n.as_str(), s.iter().copied()));
    if log_y {
        let (lo, hi) = log_range(values(), 0.8, 1.25, (1.0, 1000.0));
        let mut chart =
            chart.build_cartesian_2d(0.0..t_max, (lo..hi).log_scale().with_key_points(log_ticks(lo, hi)))?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc(y_desc)
            .y_labels(LOG_LABELS)
            .y_label_formatter(&log_label)
            .draw()?;
        lines(&mut chart, named.map(|(n, s)| (n, s.filter(|p| p.1 > 0.0))))?;
    } else {
        let (lo, hi) = range(values());
        let mut chart = chart.build_cartesian_2d(0.0..t_max, lo..hi)?;
        chart.configure_mesh().x_desc("time (s)").y_desc(y_desc).draw()?;
        lines(&mut chart, named)?;
    }
    root.present()?;
    Ok(())
}

/// Draws each named series as a line in its colour, with a legend.
pub(crate) fn lines<'a, X, Y, S>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<X, Y>>,
    series: impl Iterator<Item = (&'a str, S)>,
) -> PlotResult
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
    S: Iterator<Item = (f64, f64)>,
{
    for (i, (name, points)) in series.enumerate() {
        let c = SERIES_COLOURS[i % SERIES_COLOURS.len()];
        chart
            .draw_series(LineSeries::new(points, c.stroke_width(2)))?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_series_of_a_figure_gets_a_colour_of_its_own() {
        for (i, a) in SERIES_COLOURS.iter().enumerate() {
            for b in &SERIES_COLOURS[i + 1..] {
                assert_ne!(a, b);
            }
        }
    }

    #[test]
    fn a_log_axis_gets_ticks_even_within_one_decade() {
        let near = |got: Vec<f64>, want: &[f64]| {
            got.len() == want.len() && got.iter().zip(want).all(|(a, b)| (a - b).abs() <= 1e-12 * b)
        };
        assert!(near(log_ticks(50.0, 200_000.0), &[100.0, 1000.0, 10_000.0, 100_000.0]));
        assert!(
            near(log_ticks(0.03, 0.2), &[0.05, 0.1, 0.2]),
            "{:?}",
            log_ticks(0.03, 0.2)
        );
        assert!(
            near(log_ticks(0.15, 0.6), &[0.2, 0.3, 0.4, 0.5, 0.6]),
            "{:?}",
            log_ticks(0.15, 0.6)
        );
        assert!(
            near(log_ticks(0.0341, 0.0342), &[0.0341, 0.0342]),
            "a narrow range shows its ends"
        );
        assert!(log_ticks(0.0, 1.0).is_empty() && log_ticks(f64::NAN, 1.0).is_empty());
    }

    #[test]
    fn log_axis_labels_are_short_and_name_their_decade() {
        let labels: Vec<String> = [0.02, 0.5, 1.0, 3.0, 100.0, 1500.0, 2e5, 1e-4]
            .iter()
            .map(log_label)
            .collect();
        assert_eq!(labels, ["0.02", "0.5", "1", "3", "100", "1500", "2e5", "1e-4"]);
    }
}
