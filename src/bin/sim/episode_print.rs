//! The single episode's printout: outcome, collisions, ET, CT, every planning call and its
//! refinement, drift, clearance, tracking error.

use bliss_planner::World;
use bliss_sim::RunOutcome;

pub fn print_episode(world: &World, r: &RunOutcome) {
    reportln!("world          {}", world.name);
    reportln!("outcome        {:?}", r.end);
    reportln!("success        {}", r.success);
    reportln!("collisions     {}", r.collisions.len());
    for c in &r.collisions {
        reportln!(
            "  t = {:.1} s  {} hit '{}' at ({:.2}, {:.2})",
            c.time,
            c.link,
            c.obstacle,
            c.point.x,
            c.point.y
        );
    }
    reportln!(
        "ET             {:.2} s ({} moves, {} scans)",
        r.execution_time,
        r.moves,
        r.scans
    );
    reportln!("CT             {:.3} s over {} planning calls", r.compute_time, r.plans);
    for (i, p) in r.plan_log.iter().enumerate() {
        let size = if p.stats.iterations > 0 {
            format!("{} search iterations", p.stats.iterations)
        } else if p.stats.binaries == 0 && p.stats.pieces > 0 {
            format!("{} reachable-set pieces", p.stats.pieces)
        } else {
            format!("{} binaries, {} rows", p.stats.binaries, p.stats.rows)
        };
        reportln!(
            "  plan {}: {} in {:.3} s, N = {}, {size}, objective {:.2} s ({} moves, {} scans)",
            i + 1,
            p.status,
            p.stats.wall_time,
            p.stats.horizon,
            p.objective,
            p.moves,
            p.scans
        );
        reportln!(
            "    collision probability {:.2e} computed, {:.2e} union bound (planner's model)",
            p.predicted_risk,
            p.risk
        );
        if let Some(f) = &p.refine {
            let radius = f
                .turning_radius
                .map_or("no turning limit".to_string(), |r| format!("R_min {r:.2} m"));
            let added = if f.added_moves > 0 {
                format!(", {} moves added", f.added_moves)
            } else {
                String::new()
            };
            let detail = f.detail.as_ref().map_or(String::new(), |d| format!(": {d}"));
            reportln!(
                "    refinement: {} ({radius}{added}), smallest margin {:.3} → {:.3} m, {:.3} m at the moved points{detail}",
                f.status.label(),
                f.margin_before,
                f.margin_after,
                f.slack
            );
        }
    }
    reportln!(
        "reached goal   {}",
        if r.end == bliss_sim::EpisodeEnd::Reached {
            "yes"
        } else {
            "no"
        }
    );
    reportln!(
        "risk           {:.2e} computed, {:.2e} union bound spent (planner's model)",
        r.predicted_risk,
        r.risk_spent
    );
    reportln!("max drift      {:.3} m", r.max_drift);
    reportln!("min clearance  {:.3} m (true body to obstacles)", r.min_clearance);
    reportln!(
        "tracking error {:.3} m (largest, estimate to planned path)",
        r.max_tracking_error
    );
    reportln!("goal error     {:.3} m (true position)", r.final_goal_error);
    reportln!("seed           {}", r.seed);
}
