//! The reliability diagram: the episode collision rate the planner's model predicts against
//! the rate the episodes showed, over the cells of a sweep or an evaluation.
//!
//! A cell's prediction is the mean over its episodes of their `predicted_hazard` (each
//! episode's summed interval probabilities), which is its expected collision rate under the
//! planner's model. Cells are pooled into bins of predicted rate: a bin's observed rate is
//! its collided episodes over its judged ones (with the Wilson interval), its prediction the
//! episode-weighted mean of its cells'. Binning by the cells' predictions (not by each
//! episode's own hazard, which a collision truncates) keeps every bin's prediction unbiased.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::prelude::*;
use serde::Serialize;

use crate::report::plots::PlotError;
use crate::report::stats::Proportion;
use crate::report::summary::Summary;

/// Bin edges of predicted rate: 0, 0.3 %, 1 %, 3 %, 10 %, 30 %, 100 %.
pub const DEFAULT_BIN_EDGES: [f64; 7] = [0.0, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0];

/// Below this predicted rate a bin is judged by its interval alone; at or above it a bin
/// below the diagonal by more than [`CAUTION_FACTOR`] is a finding (a model far more
/// cautious than the plant).
pub const CAUTION_FLOOR: f64 = 0.05;

/// How far below the diagonal a bin may lie where the prediction is ≥ [`CAUTION_FLOOR`].
pub const CAUTION_FACTOR: f64 = 4.0;

/// What a bin says about the predictions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// The prediction is inside the observed rate's 95 % interval.
    OnDiagonal,
    /// Observed significantly below the prediction, within the caution factor (or the
    /// prediction below the caution floor): cautious.
    Cautious,
    /// Observed significantly below a prediction ≥ the caution floor by more than the
    /// caution factor.
    TooCautious,
    /// Observed significantly above the prediction: the model is optimistic.
    Optimistic,
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Verdict::OnDiagonal => "on the diagonal",
            Verdict::Cautious => "cautious",
            Verdict::TooCautious => "too cautious",
            Verdict::Optimistic => "optimistic",
        })
    }
}

/// One bin of predicted rate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReliabilityBin {
    /// Predicted rates in [lower, upper).
    pub lower: f64,
    pub upper: f64,
    /// Cells pooled.
    pub cells: usize,
    /// Episode-weighted mean of the cells' predicted rates.
    pub predicted: f64,
    /// Collided over judged episodes of those cells, with its 95 % interval.
    pub observed: Proportion,
    pub verdict: Verdict,
}

impl ReliabilityBin {
    /// Observed / predicted with the interval's ends over the prediction.
    pub fn ratio(&self) -> (f64, f64, f64) {
        let p = self.predicted;
        (self.observed.rate / p, self.observed.lower / p, self.observed.upper / p)
    }
}

/// The verdict on an observed proportion against a prediction.
pub fn verdict(observed: &Proportion, predicted: f64) -> Verdict {
    if predicted > observed.upper {
        if predicted >= CAUTION_FLOOR && observed.upper * CAUTION_FACTOR < predicted {
            Verdict::TooCautious
        } else {
            Verdict::Cautious
        }
    } else if predicted < observed.lower {
        Verdict::Optimistic
    } else {
        Verdict::OnDiagonal
    }
}

/// The rows' cells pooled into the bins between `edges` (ascending; the last bin holds its
/// upper edge). Rows without a prediction or without judged episodes are left out; empty
/// bins are not returned.
pub fn reliability_bins(rows: &[Summary], edges: &[f64]) -> Vec<ReliabilityBin> {
    let mut bins = Vec::new();
    for (i, w) in edges.windows(2).enumerate() {
        let last = i + 2 == edges.len();
        let cells: Vec<&Summary> = rows
            .iter()
            .filter(|r| r.predicted_rate.is_finite() && r.collision_rate.trials > 0)
            .filter(|r| r.predicted_rate >= w[0] && (r.predicted_rate < w[1] || (last && r.predicted_rate <= w[1])))
            .collect();
        if cells.is_empty() {
            continue;
        }
        let trials: usize = cells.iter().map(|r| r.collision_rate.trials).sum();
        let events: usize = cells.iter().map(|r| r.collision_rate.events).sum();
        let predicted = cells
            .iter()
            .map(|r| r.predicted_rate * r.collision_rate.trials as f64)
            .sum::<f64>()
            / trials as f64;
        let observed = Proportion::new(events, trials, 0.95);
        bins.push(ReliabilityBin {
            lower: w[0],
            upper: w[1],
            cells: cells.len(),
            predicted,
            verdict: verdict(&observed, predicted),
            observed,
        });
    }
    bins
}

/// The bins as a text table.
pub fn reliability_table(bins: &[ReliabilityBin]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<15} {:>5} {:>8} {:>9} {:>22} {:>22}  verdict",
        "predicted bin", "cells", "episodes", "pred %", "observed % [95% CI]", "obs/pred [95% CI]"
    );
    for b in bins {
        let (r, lo, hi) = b.ratio();
        let _ = writeln!(
            s,
            "{:<15} {:>5} {:>8} {:>9.3} {:>22} {:>22}  {}",
            format!("[{:.3}, {:.3})", b.lower, b.upper),
            b.cells,
            b.observed.trials,
            100.0 * b.predicted,
            b.observed.to_string(),
            format!("{r:.2} [{lo:.2}, {hi:.2}]"),
            b.verdict
        );
    }
    s
}

/// The smallest rate the diagram's log axes show; an observed 0 is drawn on it.
const AXIS_FLOOR: f64 = 1e-4;

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    rows: &[Summary],
    bins: &[ReliabilityBin],
) -> Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let episodes: usize = bins.iter().map(|b| b.observed.trials).sum();
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("reliability: predicted vs observed episode collision rate ({episodes} episodes)"),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d((AXIS_FLOOR..1.0).log_scale(), (AXIS_FLOOR..1.0).log_scale())
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("predicted (planner's model)")
        .y_desc("observed (episodes with a collision)")
        .x_label_formatter(&|x| format!("{x:.0e}"))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .draw()
        .map_err(e)?;
    let diag = [(AXIS_FLOOR, AXIS_FLOOR), (1.0, 1.0)];
    chart
        .draw_series(LineSeries::new(diag, BLACK.stroke_width(1)))
        .map_err(e)?
        .label("observed = predicted")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
    let quarter = [(CAUTION_FACTOR * AXIS_FLOOR, AXIS_FLOOR), (1.0, 1.0 / CAUTION_FACTOR)];
    chart
        .draw_series(DashedLineSeries::new(quarter, 5, 4, BLACK.stroke_width(1)))
        .map_err(e)?
        .label("observed = predicted / 4")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
    let cell_colour = RGBColor(150, 150, 150);
    let cells = rows
        .iter()
        .filter(|r| r.predicted_rate.is_finite() && r.predicted_rate > 0.0 && r.collision_rate.trials > 0)
        .map(|r| {
            (
                r.predicted_rate.max(AXIS_FLOOR),
                r.collision_rate.rate.max(AXIS_FLOOR),
            )
        });
    chart
        .draw_series(cells.map(|p| Circle::new(p, 2, cell_colour.filled())))
        .map_err(e)?
        .label("cells")
        .legend(move |(x, y)| Circle::new((x + 9, y), 3, cell_colour.filled()));
    let c = RGBColor(30, 100, 200);
    let shown: Vec<&ReliabilityBin> = bins.iter().filter(|b| b.predicted > 0.0).collect();
    chart
        .draw_series(shown.iter().map(|b| {
            let x = b.predicted.max(AXIS_FLOOR);
            ErrorBar::new_vertical(
                x,
                b.observed.lower.max(AXIS_FLOOR),
                b.observed.rate.max(AXIS_FLOOR),
                b.observed.upper.max(AXIS_FLOOR),
                c.stroke_width(2),
                8,
            )
        }))
        .map_err(e)?
        .label("bins (95 % CI)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
    chart
        .draw_series(
            shown
                .iter()
                .map(|b| Circle::new((b.predicted.max(AXIS_FLOOR), b.observed.rate.max(AXIS_FLOOR)), 5, c.filled())),
        )
        .map_err(e)?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// Writes `reliability.svg` and `reliability.png` into `dir`; returns their paths.
pub fn reliability_plot(rows: &[Summary], bins: &[ReliabilityBin], dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir).map_err(|e| PlotError {
        path: dir.display().to_string(),
        message: e.to_string(),
    })?;
    let size = (720, 640);
    let svg = dir.join("reliability.svg");
    draw(SVGBackend::new(&svg, size).into_drawing_area(), rows, bins).map_err(|m| PlotError {
        path: svg.display().to_string(),
        message: m,
    })?;
    let png = dir.join("reliability.png");
    draw(BitMapBackend::new(&png, size).into_drawing_area(), rows, bins).map_err(|m| PlotError {
        path: png.display().to_string(),
        message: m,
    })?;
    Ok(vec![svg, png])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell(predicted: f64, events: usize, trials: usize) -> Summary {
        let mut s: Summary = serde_json::from_str(SKELETON).unwrap();
        s.predicted_rate = predicted;
        s.collision_rate = Proportion::new(events, trials, 0.95);
        s
    }

    const SKELETON: &str = r#"{"world":"w","planner":"milp","plant":"point-mass","risk":0.1,"risk_semantics":"episode",
        "runs":0,"success_rate":0,"collided_runs":0,"collision_rate":{"events":0,"trials":0,"rate":null,"confidence":0.95,"lower":0,"upper":1},
        "failed_runs":0,"execution_time":{"mean":0,"sd":0,"n":0},"compute_time":{"mean":0,"sd":0,"n":0},"scans":{"mean":0,"sd":0,"n":0},"max_drift":{"mean":0,"sd":0,"n":0}}"#;

    /// Cells pool by their prediction, weighted by episodes; each bin is judged against
    /// its interval and the caution factor.
    #[test]
    fn bins_pool_cells_and_judge_them() {
        let rows = vec![
            cell(0.08, 90, 1000),  // [0.03, 0.1): with the next, 0.08·1000 + 0.06·1000
            cell(0.06, 50, 1000),  //   predicted 0.07, observed 140/2000 = 0.07: on the diagonal
            cell(0.2, 10, 1000),   // [0.1, 0.3): observed 1 % of a predicted 20 %: too cautious
            cell(0.005, 40, 1000), // [0.003, 0.01): observed 4 %: optimistic
            cell(0.001, 0, 1000),  // [0, 0.003): 0 of 1000, upper 0.38 %: on the diagonal
            cell(f64::NAN, 5, 10), // no prediction: left out
        ];
        let bins = reliability_bins(&rows, &DEFAULT_BIN_EDGES);
        assert_eq!(bins.len(), 4);
        let by_lower = |l: f64| bins.iter().find(|b| b.lower == l).unwrap();
        let b = by_lower(0.03);
        assert_eq!((b.cells, b.observed.events, b.observed.trials), (2, 140, 2000));
        assert!((b.predicted - 0.07).abs() < 1e-12);
        assert_eq!(b.verdict, Verdict::OnDiagonal);
        assert_eq!(by_lower(0.1).verdict, Verdict::TooCautious);
        assert_eq!(by_lower(0.003).verdict, Verdict::Optimistic);
        assert_eq!(by_lower(0.0).verdict, Verdict::OnDiagonal);
        let table = reliability_table(&bins);
        assert!(table.contains("too cautious") && table.contains("optimistic"), "{table}");
    }

    /// Below the caution floor a low observed rate is only cautious; a prediction just
    /// within 4× of the interval's top is cautious, beyond it too cautious.
    #[test]
    fn the_caution_factor_applies_from_its_floor() {
        let low = Proportion::new(0, 2000, 0.95);
        assert_eq!(verdict(&low, 0.04), Verdict::Cautious);
        let some = Proportion::new(30, 2000, 0.95); // 1.5 %, upper ≈ 2.1 %
        assert_eq!(verdict(&some, 0.06), Verdict::Cautious);
        assert_eq!(verdict(&some, 0.09), Verdict::TooCautious);
    }
}
