//! Plots of a Δc sweep (SVG and PNG, plotters): collision rate against Δc with the y = x
//! line and 95 % intervals, execution time, scans and planning time against Δc. One figure
//! per quantity; one panel per world × risk semantics; one line per plant.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::report::summary::Summary;

/// A plotting failure (file or drawing).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("plot {path}: {message}")]
pub struct PlotError {
    pub path: String,
    pub message: String,
}

/// The quantities plotted against Δc.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    CollisionRate,
    ExecutionTime,
    Scans,
    ComputeTime,
}

impl Quantity {
    pub const ALL: [Quantity; 4] = [
        Quantity::CollisionRate,
        Quantity::ExecutionTime,
        Quantity::Scans,
        Quantity::ComputeTime,
    ];
    fn file_stem(self) -> &'static str {
        match self {
            Quantity::CollisionRate => "collision-rate",
            Quantity::ExecutionTime => "execution-time",
            Quantity::Scans => "scans",
            Quantity::ComputeTime => "compute-time",
        }
    }
    fn axis(self) -> &'static str {
        match self {
            Quantity::CollisionRate => "episodes with a collision",
            Quantity::ExecutionTime => "ET [s] (successful runs)",
            Quantity::Scans => "scans per successful run",
            Quantity::ComputeTime => "CT [s] per episode",
        }
    }
    /// (value, lower, upper) of a row.
    fn value(self, s: &Summary) -> (f64, f64, f64) {
        match self {
            Quantity::CollisionRate => (s.collision_rate.rate, s.collision_rate.lower, s.collision_rate.upper),
            Quantity::ExecutionTime => band(s.execution_time.mean, s.execution_time.sd),
            Quantity::Scans => band(s.scans.mean, s.scans.sd),
            Quantity::ComputeTime => band(s.compute_time.mean, s.compute_time.sd),
        }
    }
}

fn band(mean: f64, sd: f64) -> (f64, f64, f64) {
    (mean, mean - sd, mean + sd)
}

fn colour(plant: &str) -> RGBColor {
    match plant {
        "full-body" => RGBColor(230, 120, 20),
        _ => RGBColor(30, 100, 200),
    }
}

fn distinct<'a>(rows: &'a [Summary], key: impl Fn(&'a Summary) -> &'a str) -> Vec<&'a str> {
    let mut v: Vec<&str> = Vec::new();
    for r in rows {
        let k = key(r);
        if !v.contains(&k) {
            v.push(k);
        }
    }
    v
}

/// The distinct semantics labels, in order of first appearance.
fn distinct_labels(labels: &[String]) -> Vec<&str> {
    let mut v: Vec<&str> = Vec::new();
    for l in labels {
        if !v.contains(&l.as_str()) {
            v.push(l);
        }
    }
    v
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, rows: &[Summary], q: Quantity) -> Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let title = format!(
        "{} against Δc (MILP; lines: plants; bars: 95 % CI or ± 1 sd)",
        q.file_stem()
    );
    let root = root.titled(&title, ("sans-serif", 22)).map_err(e)?;
    let worlds = distinct(rows, |r| r.world.as_str());
    let labels: Vec<String> = rows.iter().map(|r| r.semantics_label()).collect();
    let semantics = distinct_labels(&labels);
    let plants = distinct(rows, |r| r.plant.as_str());
    let panels = root.split_evenly((worlds.len(), semantics.len()));
    let risks: Vec<f64> = rows.iter().map(|r| r.risk).collect();
    let x_lo = 0.0;
    let x_hi = risks.iter().copied().fold(0.0, f64::max) * 1.1;
    for (wi, world) in worlds.iter().enumerate() {
        for (si, sem) in semantics.iter().enumerate() {
            let area = &panels[wi * semantics.len() + si];
            let cell: Vec<&Summary> = rows
                .iter()
                .filter(|r| r.world == *world && r.semantics_label() == *sem)
                .collect();
            let values: Vec<(f64, f64, f64)> = cell.iter().map(|r| q.value(r)).filter(|v| v.0.is_finite()).collect();
            let mut y_hi = values.iter().map(|v| v.2).fold(0.0, f64::max);
            if q == Quantity::CollisionRate {
                y_hi = y_hi.max(x_hi).min(1.0);
            }
            let y_hi = if y_hi > 0.0 { y_hi * 1.1 } else { 1.0 };
            let mut chart = ChartBuilder::on(area)
                .caption(format!("{world}, {sem}"), ("sans-serif", 16))
                .margin(8)
                .x_label_area_size(32)
                .y_label_area_size(52)
                .build_cartesian_2d(x_lo..x_hi, 0.0..y_hi)
                .map_err(e)?;
            chart
                .configure_mesh()
                .x_desc("Δc")
                .y_desc(q.axis())
                .x_label_formatter(&|x| format!("{x:.2}"))
                .x_labels(6)
                .light_line_style(WHITE)
                .draw()
                .map_err(e)?;
            if q == Quantity::CollisionRate {
                let top = x_hi.min(y_hi);
                let diag = vec![(0.0, 0.0), (top, top)];
                chart
                    .draw_series(DashedLineSeries::new(diag, 5, 4, BLACK.stroke_width(1)))
                    .map_err(e)?
                    .label("y = Δc")
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
            }
            for plant in &plants {
                let c = colour(plant);
                let mut pts: Vec<(f64, (f64, f64, f64))> = cell
                    .iter()
                    .filter(|r| r.plant == *plant)
                    .map(|r| (r.risk, q.value(r)))
                    .filter(|(_, v)| v.0.is_finite())
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                chart
                    .draw_series(LineSeries::new(pts.iter().map(|&(x, v)| (x, v.0)), c.stroke_width(2)))
                    .map_err(e)?
                    .label(*plant)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
                chart
                    .draw_series(
                        pts.iter()
                            .map(|&(x, v)| ErrorBar::new_vertical(x, v.1.max(0.0), v.0, v.2, c, 6)),
                    )
                    .map_err(e)?;
                chart
                    .draw_series(pts.iter().map(|&(x, v)| Circle::new((x, v.0), 3, c.filled())))
                    .map_err(e)?;
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(e)?;
        }
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Writes `<stem>.svg` and `<stem>.png` for every quantity into `dir`; returns the paths.
pub fn sweep_plots(rows: &[Summary], dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir).map_err(|e| PlotError {
        path: dir.display().to_string(),
        message: e.to_string(),
    })?;
    let worlds = distinct(rows, |r| r.world.as_str()).len().max(1) as u32;
    let labels: Vec<String> = rows.iter().map(|r| r.semantics_label()).collect();
    let semantics = distinct_labels(&labels).len().max(1) as u32;
    let size = (520 * semantics + 40, 360 * worlds + 60);
    let mut written = Vec::new();
    for q in Quantity::ALL {
        let svg = dir.join(format!("{}.svg", q.file_stem()));
        draw(SVGBackend::new(&svg, size).into_drawing_area(), rows, q).map_err(|m| PlotError {
            path: svg.display().to_string(),
            message: m,
        })?;
        written.push(svg);
        let png = dir.join(format!("{}.png", q.file_stem()));
        draw(BitMapBackend::new(&png, size).into_drawing_area(), rows, q).map_err(|m| PlotError {
            path: png.display().to_string(),
            message: m,
        })?;
        written.push(png);
    }
    Ok(written)
}
