//! The picture of one rig run, `run.png`, drawn after the run from its books: the path
//! against the reference, the tracking error, the applied tensions (from `trace.csv`) and each
//! stage's latency percentiles (from `report.json`).

use crate::plot::{SERIES_COLOURS, lines, log_label, log_range, log_ticks, range};
use cdpr_latency::Percentiles;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Why the picture could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    #[error("cannot read {}: {source}", path.display())]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{}, line {line}: {what}", path.display())]
    Parse { path: PathBuf, line: usize, what: String },
    #[error("{}: no `latency_us` percentiles ({detail})", path.display())]
    Latency { path: PathBuf, detail: String },
    #[error("drawing {}: {detail}", path.display())]
    Draw { path: PathBuf, detail: String },
}

/// One tick of `trace.csv`, as far as the picture needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceTick {
    pub t_s: f64,
    pub position_m: [f64; 3],
    pub reference_m: [f64; 3],
    pub tensions_n: [f64; 4],
}

/// The ticks of a run directory's `trace.csv` (its columns named by its header); `period_s`
/// turns ticks into seconds.
pub fn read_trace(path: &Path, period_s: f64) -> Result<Vec<TraceTick>, FigureError> {
    let text = std::fs::read_to_string(path).map_err(|source| FigureError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let parse = |line: usize, what: String| FigureError::Parse {
        path: path.to_path_buf(),
        line,
        what,
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| parse(1, format!("no column {name}")))
    };
    let cols = [
        "tick", "x_m", "y_m", "z_m", "ref_x_m", "ref_y_m", "ref_z_m", "t1_n", "t2_n", "t3_n", "t4_n",
    ]
    .map(col);
    let mut idx = [0usize; 11];
    for (i, c) in cols.into_iter().enumerate() {
        idx[i] = c?;
    }
    let mut ticks = Vec::new();
    for (n, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        let mut v = [0.0f64; 11];
        for (slot, &i) in v.iter_mut().zip(&idx) {
            let field = fields
                .get(i)
                .ok_or_else(|| parse(n + 2, format!("no field {}", header[i])))?;
            *slot = field
                .parse()
                .map_err(|_| parse(n + 2, format!("{}: '{field}' is not a number", header[i])))?;
        }
        ticks.push(TraceTick {
            t_s: v[0] * period_s,
            position_m: [v[1], v[2], v[3]],
            reference_m: [v[4], v[5], v[6]],
            tensions_n: [v[7], v[8], v[9], v[10]],
        });
    }
    Ok(ticks)
}

/// The `latency_us` percentiles and the period of a run directory's `report.json`.
pub fn read_latency(path: &Path) -> Result<(BTreeMap<String, Percentiles>, f64), FigureError> {
    #[derive(serde::Deserialize)]
    struct Books {
        latency_us: BTreeMap<String, Percentiles>,
        period_us: f64,
    }
    let text = std::fs::read_to_string(path).map_err(|source| FigureError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let b: Books = serde_json::from_str(&text).map_err(|e| FigureError::Latency {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })?;
    Ok((b.latency_us, b.period_us * 1e-6))
}

/// Draws `dir/run.png` from `dir/trace.csv` and `dir/report.json`; returns its path.
pub fn draw(dir: &Path, title: &str) -> Result<PathBuf, FigureError> {
    let (latency, period_s) = read_latency(&dir.join("report.json"))?;
    let trace = read_trace(&dir.join("trace.csv"), period_s)?;
    let file = dir.join("run.png");
    figure(&file, title, &trace, &latency).map_err(|e| FigureError::Draw {
        path: file.clone(),
        detail: e.to_string(),
    })?;
    Ok(file)
}

type Drawn = Result<(), Box<dyn std::error::Error>>;
type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// A panel over the run's time span with `y` as its value range; its series drawn by `draw`.
fn time_panel<'a>(
    area: &Area<'a>,
    caption: &str,
    t: (f64, f64),
    y: (f64, f64),
    draw: impl FnOnce(&mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<RangedCoordf64, RangedCoordf64>>) -> Drawn,
) -> Drawn {
    let mut c = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(t.0..t.1, y.0..y.1)?;
    c.configure_mesh().x_desc("t (s)").draw()?;
    draw(&mut c)
}

/// Four panels: path and reference per axis, error norm, tensions, latency percentiles.
fn figure<'a>(file: &'a Path, title: &str, trace: &[TraceTick], latency: &'a BTreeMap<String, Percentiles>) -> Drawn {
    let root = BitMapBackend::new(file, (1400, 1000)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 26))?;
    let panels = root.split_evenly((2, 2));
    let t = range(trace.iter().map(|r| r.t_s));
    let axis = |i: usize| move |r: &TraceTick| (r.t_s, r.position_m[i]);
    time_panel(
        &panels[0],
        "position (solid) and reference (dashed), m",
        t,
        range(trace.iter().flat_map(|r| r.position_m.into_iter().chain(r.reference_m))),
        |c| {
            lines(
                c,
                ["x", "y", "z"]
                    .into_iter()
                    .enumerate()
                    .map(|(i, n)| (n, trace.iter().map(axis(i)))),
            )?;
            for (i, colour) in SERIES_COLOURS.iter().take(3).enumerate() {
                let reference = trace.iter().map(|r| (r.t_s, r.reference_m[i]));
                c.draw_series(DashedLineSeries::new(reference, 6, 4, colour.mix(0.6).stroke_width(1)))?;
            }
            Ok(())
        },
    )?;
    let error_mm = |r: &TraceTick| {
        let e2: f64 = (0..3).map(|i| (r.reference_m[i] - r.position_m[i]).powi(2)).sum();
        (r.t_s, e2.sqrt() * 1e3)
    };
    time_panel(
        &panels[1],
        "tracking error |reference - position|, mm",
        t,
        range(trace.iter().map(|r| error_mm(r).1).chain([0.0])),
        |c| lines(c, std::iter::once(("error", trace.iter().map(error_mm)))),
    )?;
    time_panel(
        &panels[2],
        "applied tensions, N",
        t,
        range(trace.iter().flat_map(|r| r.tensions_n).chain([0.0])),
        |c| {
            let cable = |i: usize| trace.iter().map(move |r| (r.t_s, r.tensions_n[i]));
            lines(
                c,
                ["T1", "T2", "T3", "T4"]
                    .into_iter()
                    .enumerate()
                    .map(|(i, n)| (n, cable(i))),
            )
        },
    )?;
    latency_panel(&panels[3], latency)?;
    root.present()?;
    Ok(())
}

/// Each stage's percentiles (p50 .. max) on a log axis, one line per stage.
fn latency_panel<'a>(area: &Area<'a>, latency: &'a BTreeMap<String, Percentiles>) -> Drawn {
    const NAMES: [&str; 6] = ["p50", "p90", "p99", "p99.9", "p99.99", "max"];
    let values = |p: &Percentiles| [p.p50, p.p90, p.p99, p.p999, p.p9999, p.max];
    let measured: Vec<(&'a String, [f64; 6])> = latency
        .iter()
        .filter(|(_, p)| p.count > 0)
        .map(|(n, p)| (n, values(p)))
        .collect();
    let (lo, hi) = log_range(measured.iter().flat_map(|(_, v)| *v), 0.8, 1.25, (0.1, 1000.0));
    let mut c = ChartBuilder::on(area)
        .caption("latency per stage, us", ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..5.0f64, (lo..hi).log_scale().with_key_points(log_ticks(lo, hi)))?;
    c.configure_mesh()
        .x_labels(6)
        .x_label_formatter(&|x| NAMES.get(x.round() as usize).copied().unwrap_or("").to_string())
        .y_label_formatter(&log_label)
        .draw()?;
    let curve = |v: &[f64; 6]| {
        let v = *v;
        (0..6).filter(move |&x| v[x] > 0.0).map(move |x| (x as f64, v[x]))
    };
    lines(&mut c, measured.iter().map(|(name, v)| (name.as_str(), curve(v))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trace_is_read_by_its_header_and_a_bad_field_is_named() {
        let dir = tempfile::tempdir().expect("temp dir");
        let p = dir.path().join("trace.csv");
        std::fs::write(
            &p,
            "tick,x_m,y_m,z_m,t1_n,t2_n,t3_n,t4_n,ref_x_m,ref_y_m,ref_z_m\n2,1,2,3,10,20,30,40,4,5,6\n",
        )
        .expect("write");
        let t = read_trace(&p, 0.001).expect("read");
        assert_eq!(
            t,
            vec![TraceTick {
                t_s: 0.002,
                position_m: [1.0, 2.0, 3.0],
                reference_m: [4.0, 5.0, 6.0],
                tensions_n: [10.0, 20.0, 30.0, 40.0],
            }]
        );
        std::fs::write(
            &p,
            "tick,x_m,y_m,z_m,t1_n,t2_n,t3_n,t4_n,ref_x_m,ref_y_m,ref_z_m\n2,1,x,3,10,20,30,40,4,5,6\n",
        )
        .expect("write");
        let e = read_trace(&p, 0.001).expect_err("a bad field").to_string();
        assert!(e.contains("line 2") && e.contains("y_m: 'x'"), "{e}");
    }
}
