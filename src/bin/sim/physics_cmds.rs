//! `sim physics-bench`, `sim physics-convergence` and `sim stability`.

use std::sync::Arc;

use anyhow::{bail, Context, Result};
use bliss_planner::World;
use bliss_sim::experiments::batch::progress_bar;
use bliss_sim::experiments::calibrate::CalibrationSpec;
use bliss_sim::experiments::convergence::{convergence_table, run_convergence, ConvergenceSpec};
use bliss_sim::experiments::physics_bench::{physics_bench_table, run_physics_bench};
use bliss_sim::robot::Robot;
use bliss_sim::{run_episode, run_seed, EpisodeEnd, EpisodeSettings, FullBodyPlant};
use rayon::prelude::*;

use crate::args::{ConvergenceArgs, PhysicsBenchArgs, PlannerKind, StabilityArgs};
use crate::planner_of;

pub fn physics_bench_command(b: PhysicsBenchArgs) -> Result<()> {
    if !(b.seconds.is_finite() && b.seconds > 0.0) || b.repeats == 0 {
        bail!("--seconds must be > 0 and --repeats >= 1");
    }
    let robot = Arc::new(Robot::load_or_bundled(b.robot.as_deref())?);
    let rows = run_physics_bench(robot.clone(), b.ground, b.seconds, b.repeats)?;
    report!("{}", physics_bench_table(&robot, b.ground, &rows));
    Ok(())
}

pub fn convergence_command(a: ConvergenceArgs) -> Result<()> {
    crate::output::claim_stdout(&[("--json", a.json.as_deref())])?;
    if a.dts.is_empty() || a.dts.iter().any(|&d| !(d.is_finite() && d > 0.0 && d <= 0.1)) {
        bail!("--dts must be time steps in (0, 0.1] s");
    }
    if a.iterations.is_empty() || a.iterations.contains(&0) || a.legs == 0 || a.leg_time.is_nan() || a.leg_time <= 0.0 {
        bail!("--iterations must be >= 1, --legs >= 1 and --leg-time > 0");
    }
    let robot = Robot::load_or_bundled(a.robot.as_deref())?;
    let world = a.world.as_ref().map(|p| crate::load_world(p)).transpose()?;
    let spec = ConvergenceSpec {
        dts: a.dts.clone(),
        iterations: a.iterations.clone(),
        legs: {
            let legs = CalibrationSpec {
                legs: a.legs,
                leg_time: a.leg_time,
                turn_sigma: a.turn_sigma,
                seed: a.seed,
                ..Default::default()
            };
            // The blind legs drive on the given world's ground (terrain, gravity, friction).
            match &world {
                Some(w) => legs.on_world(w),
                None => legs,
            }
        },
        world,
        episodes: a.episodes,
        seed: a.seed,
    };
    let bar = progress_bar((spec.dts.len() * spec.iterations.len()) as u64, "settings");
    let rows = run_convergence(&robot, &spec, |r| {
        bar.inc(1);
        bar.suspend(|| {
            eprintln!(
                "  dt {} s, {} iterations: σ_rate {:.5} m/s",
                r.dt, r.iterations, r.sigma_rate
            )
        });
    })?;
    bar.finish_and_clear();
    reportln!(
        "{} blind legs of {} s per setting (seed {}){}",
        a.legs,
        a.leg_time,
        a.seed,
        a.world.as_ref().map_or(String::new(), |w| format!(
            ", {} episodes on {}",
            a.episodes,
            w.display()
        ))
    );
    report!("{}", convergence_table(&rows));
    if let Some(p) = &a.json {
        crate::output::write_output(p, &serde_json::to_string_pretty(&rows)?)?;
    }
    Ok(())
}

pub fn stability_command(a: StabilityArgs) -> Result<()> {
    if a.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let robot = Arc::new(Robot::load_or_bundled(a.robot.as_deref())?);
    let worlds: Vec<World> = a
        .worlds
        .iter()
        .map(|p| {
            let w = crate::load_world(p)?;
            let mut cfg = robot.planner_config_for(&w);
            cfg.solver.time_limit = a.time_limit;
            w.with_planner(cfg)
                .with_context(|| format!("{} with robot {}", p.display(), robot.name))
        })
        .collect::<Result<_>>()?;
    let planner = planner_of(PlannerKind::Milp);
    let settings = EpisodeSettings {
        stop_on_collision: false,
        ..Default::default()
    };
    let bar = progress_bar(a.episodes as u64, "stability");
    let runs: Vec<_> = (0..a.episodes)
        .into_par_iter()
        .map(|i| {
            let world = &worlds[i % worlds.len()];
            let seed = run_seed(a.seed, i as u64);
            let mut plant = FullBodyPlant::new(robot.clone());
            let r = run_episode(world, planner.as_ref(), &mut plant, seed, &settings);
            bar.inc(1);
            (world.name.clone(), r)
        })
        .collect();
    bar.finish_and_clear();
    reportln!("world        seed                  end           stepped s  × real time  collisions  min clearance m");
    let mut unstable = 0;
    let mut stepped = 0.0;
    let mut wall = 0.0;
    for (w, r) in &runs {
        let end = match &r.end {
            EpisodeEnd::Reached => "reached".to_string(),
            EpisodeEnd::Unstable { message } => {
                unstable += 1;
                format!("UNSTABLE: {message}")
            }
            other => format!("{other:?}"),
        };
        let p = r.physics.unwrap_or_default();
        stepped += p.stepped_time;
        wall += p.wall_time;
        reportln!(
            "{:<12} {:<20} {:<14} {:>10.1} {:>12.0} {:>11} {:>16.3}",
            w,
            r.seed,
            end,
            p.stepped_time,
            p.real_time_factor(),
            r.collisions.len(),
            r.min_clearance
        );
    }
    reportln!(
        "{} episodes, {} unstable (NaN, > {} m/s, or a body below the ground); {:.0} s stepped at {:.0}× real time",
        runs.len(),
        unstable,
        bliss_sim::plants::full_body::monitor::MAX_SANE_SPEED,
        stepped,
        stepped / wall.max(1e-9)
    );
    if unstable > 0 {
        return Err(crate::CheckFailed(format!("{unstable} episode(s) went unstable")).into());
    }
    Ok(())
}
