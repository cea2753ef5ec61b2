//! `sim`: closed-loop BLISS-TAMP episodes, batches, world generation and benchmarks.

#[macro_use]
mod output;
mod args;
mod driver;
mod episode_print;
mod experiments;
mod importance_cmd;
mod physics_cmds;
mod run;

use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result};
use bliss_planner::generator::{random_world, RandomWorldParams};
use bliss_planner::{MilpPlanner, Planner, PomdpPlanner, TwoStagePlanner, World};
use bliss_sim::experiments::bench::{
    bench_table, first_plan_table, first_plans, run_bench, stage_table, BenchSettings, FirstPlanWorld,
};
use clap::Parser;

use args::{BenchArgs, Cli, Command, PlannerKind, WorldCommand};

/// Set by SIGINT or SIGTERM: batches start no further episode, episodes end at their next
/// step, and every finished episode is kept. A second signal exits at once (the results
/// stream is flushed after every episode, so that loses only the unfinished ones).
pub(crate) static STOP: AtomicBool = AtomicBool::new(false);

/// The command was stopped by a signal: reported, exit status 130.
#[derive(Debug)]
pub(crate) struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "interrupted: {}", self.0)
    }
}

impl std::error::Error for Interrupted {}

/// A check the command exists to make failed (the collision-rate gate, the stability
/// check): reported, exit status 3.
#[derive(Debug)]
pub(crate) struct CheckFailed(pub String);

impl std::fmt::Display for CheckFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for CheckFailed {}

/// Exit statuses (also in `sim --help`).
pub(crate) const EXIT_ERROR: i32 = 1;
pub(crate) const EXIT_CHECK_FAILED: i32 = 3;
pub(crate) const EXIT_INTERRUPTED: i32 = 130;

fn main() {
    let cli = Cli::parse();
    // No world to run (`sim`, `sim eval`): the usage, as for any other usage error.
    let no_world = match &cli.command {
        None => cli.run.worlds.is_empty().then_some(None),
        Some(Command::Eval(e)) => e.run.worlds.is_empty().then_some(Some("eval")),
        Some(_) => None,
    };
    if let Some(sub) = no_world {
        use clap::CommandFactory;
        let mut cmd = Cli::command();
        cmd.build();
        let help = match sub.and_then(|s| cmd.find_subcommand_mut(s)) {
            Some(c) => c.render_help(),
            None => cmd.render_help(),
        };
        eprintln!("{help}");
        eprintln!("error: no world given: try `sim standard` (a shipped world, built in) or `sim --help`");
        std::process::exit(2);
    }
    let handler = ctrlc::set_handler(|| {
        if STOP.swap(true, Ordering::SeqCst) {
            eprintln!("\nsecond interrupt: exiting now");
            std::process::exit(EXIT_INTERRUPTED);
        }
        eprintln!("\ninterrupt: finishing up (the episodes in progress stop at their next step; again to exit now)");
    });
    if let Err(e) = handler {
        eprintln!("warning: no interrupt handler ({e}); Ctrl-C will not stop cleanly");
    }
    let result = match cli.command {
        Some(Command::World { kind }) => world_command(kind),
        Some(Command::Bench(b)) => bench_command(b),
        Some(Command::PhysicsBench(b)) => physics_cmds::physics_bench_command(b),
        Some(Command::PhysicsConvergence(a)) => physics_cmds::convergence_command(a),
        Some(Command::Stability(a)) => physics_cmds::stability_command(a),
        Some(Command::Sweep(a)) => experiments::sweep_command(a),
        Some(Command::Calibrate(a)) => experiments::calibrate_command(a),
        Some(Command::Tune(a)) => experiments::tune_command(a),
        Some(Command::Eval(e)) if e.estimator.estimator == args::Estimator::Is => {
            if e.gate.gate {
                Err(anyhow::anyhow!(
                    "--gate judges plain Monte Carlo rates; it does not take --estimator is"
                ))
            } else {
                run::run_command(e.run, run::Mode::Importance(e.estimator))
            }
        }
        Some(Command::Eval(e)) => run::run_command(e.run, run::Mode::Eval(e.gate)),
        Some(Command::Merge(m)) => run::merge_command(m),
        None => run::run_command(cli.run, run::Mode::Table),
    };
    if let Err(e) = result {
        if let Some(i) = e.downcast_ref::<Interrupted>() {
            eprintln!("{i}");
            std::process::exit(EXIT_INTERRUPTED);
        }
        if let Some(c) = e.downcast_ref::<CheckFailed>() {
            eprintln!("check failed: {c}");
            std::process::exit(EXIT_CHECK_FAILED);
        }
        eprintln!("error: {e:#}");
        std::process::exit(EXIT_ERROR);
    }
}

/// Loads a world argument: the file, or (when there is none) the built-in copy of the
/// shipped world it names, with a note on standard error.
pub(crate) fn load_world(path: &std::path::Path) -> Result<World> {
    let (w, source) = bliss_sim::worlds::load_world(path)?;
    if source == bliss_sim::worlds::WorldSource::Bundled {
        eprintln!(
            "note: {}: no such file here; using the built-in worlds/{}.toml",
            path.display(),
            w.name
        );
    }
    Ok(w)
}

pub(crate) fn planner_of(kind: PlannerKind) -> Box<dyn Planner> {
    match kind {
        PlannerKind::Milp => Box::new(MilpPlanner),
        PlannerKind::TwoStage => Box::new(TwoStagePlanner),
        PlannerKind::Pomdp => Box::new(PomdpPlanner),
    }
}

fn world_command(kind: WorldCommand) -> Result<()> {
    match kind {
        WorldCommand::Random {
            seed,
            obstacles,
            name,
            output,
        } => {
            let params = RandomWorldParams {
                obstacles,
                ..Default::default()
            };
            let mut spec = random_world(seed, &params)?;
            if let Some(n) = name {
                spec.name = n;
            }
            let world = World::from_spec(spec, "generated")?;
            let text = format!(
                "# generated by `sim world random --seed {seed} --obstacles {obstacles}`\n{}",
                world.to_toml()
            );
            match output {
                Some(p) => std::fs::write(&p, text).with_context(|| format!("cannot write {}", p.display()))?,
                None => std::io::Write::write_all(&mut std::io::stdout(), text.as_bytes())?,
            }
            Ok(())
        }
    }
}

fn bench_command(b: BenchArgs) -> Result<()> {
    output::claim_stdout(&[("--json", b.json.as_deref())])?;
    if !b.world_files.is_empty() {
        return first_plan_command(b);
    }
    eprintln!(
        "Planning time (1 thread; binaries and rows of the MILPs solved, 0 for reach), {} random worlds per row",
        b.worlds
    );
    let settings = BenchSettings {
        algorithms: b.algorithms.clone(),
        obstacle_counts: b.obstacles.clone(),
        horizons: b.horizons.clone(),
        horizon_obstacles: b.horizon_obstacles,
        worlds: b.worlds,
        seed: b.seed,
        time_limit: b.time_limit,
        node_limit: b.node_limit,
        mip_gap: b.mip_gap,
    };
    let rows = run_bench(&settings, |r| {
        eprintln!(
            "  {} obstacles {} N {}: median {:.3} s, max {:.3} s, {} optimal {}",
            r.algorithm,
            r.obstacles,
            r.horizon.map_or("auto".into(), |n| n.to_string()),
            r.median_time,
            r.max_time,
            r.optimal,
            r.others
        )
    })
    .map_err(anyhow::Error::msg)?;
    report!("{}", bench_table(&rows));
    if let Some(p) = b.json {
        output::write_output(&p, &serde_json::to_string_pretty(&rows)?)?;
    }
    Ok(())
}

/// `sim bench WORLD…`: the first planning call on each world file.
fn first_plan_command(b: BenchArgs) -> Result<()> {
    let robot = b
        .robot
        .as_ref()
        .map(bliss_sim::robot::Robot::load)
        .transpose()
        .context("loading the robot")?
        .map(std::sync::Arc::new);
    let mut worlds = Vec::new();
    for path in &b.world_files {
        let w = load_world(path)?;
        let mut cfg = w.planner.clone();
        cfg.solver.time_limit = b.time_limit;
        if let Some(n) = b.node_limit {
            cfg.solver.node_limit = n;
        }
        if let Some(g) = b.mip_gap {
            cfg.solver.mip_gap = g;
        }
        let name = w.name.clone();
        worlds.push(FirstPlanWorld {
            name: name.clone(),
            settings: "point-mass".to_string(),
            world: w.with_planner(cfg.clone())?,
            turning_radius: None,
            heading: None,
        });
        if let Some(r) = &robot {
            // Refined as the full body's episodes refine: to its turning radius, from its
            // heading at the start (towards the goal).
            let to_goal = w.goal - w.start;
            worlds.push(FirstPlanWorld {
                name,
                settings: "robot".to_string(),
                world: w.with_planner(r.planner_config(&cfg))?,
                turning_radius: bliss_sim::plants::Plant::turning_radius(
                    &bliss_sim::plants::full_body::FullBodyPlant::new(r.clone()),
                ),
                heading: Some(to_goal.y.atan2(to_goal.x)),
            });
        }
    }
    let rows = first_plans(&worlds, &b.algorithms, |r| {
        eprintln!(
            "  {} {} {}: {} in {:.3} s",
            r.world, r.settings, r.algorithm, r.status, r.time
        )
    })
    .map_err(anyhow::Error::msg)?;
    report!("{}", first_plan_table(&rows));
    if b.stages {
        report!("{}", stage_table(&rows));
    }
    if let Some(p) = b.json {
        output::write_output(&p, &serde_json::to_string_pretty(&rows)?)?;
    }
    Ok(())
}
