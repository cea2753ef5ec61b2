//! Top view of one episode (SVG or PNG, plotters): the obstacles and the planner's
//! inflation of them, the goal set, every plan sent (with σ at each planned step), the
//! true and the estimated path, the scans, the contacts and, for a plant with a body, its
//! outline every few seconds. The outcome must have been recorded with `record_trace`.

use std::path::Path;

use bliss_planner::{Plan, Step, Vec2, World};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::episode::RunOutcome;
use crate::report::plots::PlotError;

/// Pixels per metre of the longer world side is chosen to make the plot this wide.
const WIDTH_PX: u32 = 1000;

/// Colours of successive plans (they cycle).
const PLAN_COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
    RGBColor(140, 86, 75),
];

/// Points of a circle of `radius` about `c` (a polygon, in world units).
fn circle(c: Vec2, radius: f64) -> Vec<(f64, f64)> {
    (0..=24)
        .map(|k| {
            let a = k as f64 / 24.0 * std::f64::consts::TAU;
            (c.x + radius * a.cos(), c.y + radius * a.sin())
        })
        .collect()
}

fn closed(points: &[Vec2]) -> Vec<(f64, f64)> {
    points.iter().chain(points.first()).map(|p| (p.x, p.y)).collect()
}

/// The planned path: the start, then every Move's end; with σ at each.
fn plan_points(plan: &Plan) -> Vec<(Vec2, f64)> {
    let mut v = vec![(plan.start.position, f64::NAN)];
    for s in &plan.steps {
        if let Step::Move { to, sigma } = *s {
            v.push((to, sigma));
        }
    }
    v
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, world: &World, run: &RunOutcome) -> Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let [x0, y0] = world.bounds.min;
    let [x1, y1] = world.bounds.max;
    let title = format!(
        "{} — seed {}: {:?}, ET {:.0} s, {} scans, {} contacts",
        world.name,
        run.seed,
        run.end,
        run.execution_time,
        run.scans,
        run.collisions.len()
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(44)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("x [m] (east)")
        .y_desc("y [m] (north)")
        .light_line_style(RGBColor(240, 240, 240))
        .draw()
        .map_err(e)?;
    // Obstacles, then the planner's inflation of them (body radius + margin).
    let grey = RGBColor(120, 120, 120);
    for (i, o) in world.obstacles.iter().enumerate() {
        let s = chart
            .draw_series(std::iter::once(Polygon::new(
                closed(o.polygon.vertices()),
                grey.mix(0.6).filled(),
            )))
            .map_err(e)?;
        if i == 0 {
            s.label("obstacle")
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], grey.mix(0.6).filled()));
        }
    }
    if world.planner.inflation > 0.0 {
        for (i, p) in world.inflated_polygons().iter().enumerate() {
            let s = chart
                .draw_series(DashedLineSeries::new(closed(p.vertices()), 6, 4, grey.stroke_width(1)))
                .map_err(e)?;
            if i == 0 {
                s.label(format!("inflated by {:.2} m", world.planner.inflation))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], grey));
            }
        }
    }
    // The goal set (L1 ball) and the start.
    let g = world.goal;
    let r = world.planner.goal_tolerance;
    let diamond = vec![
        (g.x + r, g.y),
        (g.x, g.y + r),
        (g.x - r, g.y),
        (g.x, g.y - r),
        (g.x + r, g.y),
    ];
    let gold = RGBColor(230, 170, 0);
    chart
        .draw_series(std::iter::once(Polygon::new(diamond, gold.mix(0.5).filled())))
        .map_err(e)?
        .label("goal set")
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], gold.mix(0.5).filled()));
    chart
        .draw_series(std::iter::once(TriangleMarker::new(
            (world.start.x, world.start.y),
            7,
            BLACK.filled(),
        )))
        .map_err(e)?;
    // Body outlines.
    let orange = RGBColor(240, 130, 20);
    for (i, o) in run.outlines.iter().enumerate() {
        let s = chart
            .draw_series(
                o.links
                    .iter()
                    .map(|l| Polygon::new(closed(l), orange.mix(0.35).filled())),
            )
            .map_err(e)?;
        if i == 0 {
            s.label(format!("body every {:.0} s", crate::episode::OUTLINE_INTERVAL))
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], orange.mix(0.35).filled()));
        }
    }
    // Every plan sent, with σ at its planned steps.
    for (i, plan) in run.sent_plans.iter().enumerate() {
        let c = PLAN_COLOURS[i % PLAN_COLOURS.len()];
        let pts = plan_points(plan);
        chart
            .draw_series(
                pts.iter()
                    .filter(|(_, s)| s.is_finite() && *s > 0.0)
                    .map(|&(p, s)| PathElement::new(circle(p, s), c.mix(0.5).stroke_width(1))),
            )
            .map_err(e)?;
        chart
            .draw_series(LineSeries::new(pts.iter().map(|(p, _)| (p.x, p.y)), c.stroke_width(2)))
            .map_err(e)?
            .label(format!("plan {} (circles: σ)", i + 1))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2)));
    }
    // True and estimated paths.
    let truth: Vec<(f64, f64)> = run.trace.iter().map(|t| (t.truth.x, t.truth.y)).collect();
    let estimate: Vec<(f64, f64)> = run.trace.iter().map(|t| (t.estimate.x, t.estimate.y)).collect();
    chart
        .draw_series(LineSeries::new(truth, BLACK.stroke_width(2)))
        .map_err(e)?
        .label("true path")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.stroke_width(2)));
    let red = RGBColor(214, 39, 40);
    chart
        .draw_series(DashedLineSeries::new(estimate, 4, 3, red.stroke_width(1)))
        .map_err(e)?
        .label("estimated path (odometry)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], red));
    // Scans (at the true position) and contacts.
    let scans: Vec<(f64, f64)> = run
        .trace
        .iter()
        .skip(1)
        .filter(|t| t.scan)
        .map(|t| (t.truth.x, t.truth.y))
        .collect();
    chart
        .draw_series(scans.iter().map(|&p| Circle::new(p, 6, BLACK.stroke_width(2))))
        .map_err(e)?
        .label("scan")
        .legend(|(x, y)| Circle::new((x + 8, y), 5, BLACK.stroke_width(2)));
    if !run.collisions.is_empty() {
        chart
            .draw_series(
                run.collisions
                    .iter()
                    .map(|c| Cross::new((c.point.x, c.point.y), 7, red.stroke_width(3))),
            )
            .map_err(e)?
            .label("contact")
            .legend(move |(x, y)| Cross::new((x + 8, y), 5, red.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// Writes the top view of `run` in `world` to `path` (`.svg` or `.png`).
pub fn episode_plot(world: &World, run: &RunOutcome, path: &Path) -> Result<(), PlotError> {
    let err = |message: String| PlotError {
        path: path.display().to_string(),
        message,
    };
    if run.trace.is_empty() {
        return Err(err("the episode has no trace (run it with record_trace)".into()));
    }
    let [x0, y0] = world.bounds.min;
    let [x1, y1] = world.bounds.max;
    let aspect = (y1 - y0) / (x1 - x0);
    let size = (WIDTH_PX, ((WIDTH_PX as f64 - 56.0) * aspect + 92.0).round() as u32);
    match path.extension().and_then(|x| x.to_str()) {
        Some("svg") => draw(SVGBackend::new(path, size).into_drawing_area(), world, run),
        Some("png") => draw(BitMapBackend::new(path, size).into_drawing_area(), world, run),
        _ => Err("the plot must be a .svg or .png file".to_string()),
    }
    .map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{run_episode, EpisodeSettings};
    use crate::plants::point_mass::PointMassPlant;
    use bliss_planner::MilpPlanner;

    fn standard() -> World {
        crate::worlds::load_world(Path::new("standard")).unwrap().0
    }

    /// The plot shows what the episode recorded: one line per plan sent, the paths, the
    /// scans; it refuses an outcome without a trace and a file it cannot draw.
    #[test]
    fn an_episode_plot_draws_every_plan_the_paths_and_the_scans() {
        let w = standard();
        let settings = EpisodeSettings {
            record_trace: true,
            ..EpisodeSettings::default()
        };
        let mut plant = PointMassPlant::new(Default::default());
        let run = run_episode(&w, &MilpPlanner, &mut plant, 7, &settings);
        assert!(run.sent_plans.len() >= 2 && run.scans >= 1, "{run:?}");
        assert!(run.outlines.is_empty(), "a point has no body");
        let dir = std::env::temp_dir().join(format!("bliss-episode-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let svg = dir.join("episode.svg");
        episode_plot(&w, &run, &svg).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        for k in 1..=run.sent_plans.len() {
            assert!(text.contains(&format!("plan {k} (circles: σ)")), "plan {k} missing");
        }
        assert!(!text.contains(&format!("plan {} (", run.sent_plans.len() + 1)));
        for label in ["true path", "estimated path", "scan", "goal set", "obstacle"] {
            assert!(text.contains(label), "{label} missing");
        }
        let png = dir.join("episode.png");
        episode_plot(&w, &run, &png).unwrap();
        assert!(std::fs::metadata(&png).unwrap().len() > 1000);
        let e = episode_plot(&w, &run, &dir.join("episode.pdf")).unwrap_err();
        assert!(e.to_string().contains(".svg or .png"), "{e}");
        let mut bare = run.clone();
        bare.trace.clear();
        assert!(episode_plot(&w, &bare, &svg).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
