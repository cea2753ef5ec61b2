//! Episodes and batches: `sim WORLD…` (one episode or the Table II columns) and `sim eval`
//! (collision rates with intervals, throughput, and the CI gate).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use crate::episode_print::print_episode;
use crate::output::write_output;
use anyhow::{bail, Context, Result};
use bliss_planner::{Belief, MilpPlanner, World};
use bliss_sim::episode::recording::McapLog;
use bliss_sim::experiments::results::{CellInfo, Header, ResultsFile, FORMAT};
use bliss_sim::report::episode_plot::episode_plot;
use bliss_sim::report::stats::Proportion;
use bliss_sim::report::reliability::Verdict;
use bliss_sim::report::tables::{clearance_histogram, eval_table, runs_csv, summaries_csv, table, RUNS_CSV_HEADER};
use bliss_sim::robot::Robot;
use bliss_sim::{
    run_episode_until, run_seed, Cell, EpisodeEnd, EpisodeSettings, FullBodyPlant, Plant, PointMassParams,
    PointMassPlant, RunOutcome, Summary,
};

use crate::args::{EstimatorArgs, GateArgs, MergeArgs, PlantKind, RunArgs};
use crate::driver::{drive, interrupted_error, parse_shard};
use crate::planner_of;

/// What to print after the batches.
pub enum Mode {
    /// One episode's details, or the Table II columns.
    Table,
    /// The evaluation table, throughput, and the gate if asked for.
    Eval(GateArgs),
    /// Importance-sampling estimates of the collision probability (`eval --estimator is`).
    Importance(EstimatorArgs),
}

/// Loads a world and applies the command-line overrides.
fn load_world(path: &Path, a: &RunArgs) -> Result<World> {
    let world = crate::load_world(path)?;
    let mut cfg = world.planner.clone();
    if let Some(r) = a.risk {
        cfg.risk = r;
    }
    if let Some(s) = a.risk_semantics {
        cfg.risk_semantics = s;
    }
    if let Some(m) = a.risk_measure {
        cfg.risk_measure = m;
    }
    if a.horizon.is_some() {
        cfg.horizon = a.horizon;
    }
    if let Some(i) = a.inflation {
        cfg.inflation = i;
    }
    if let Some(t) = a.time_limit {
        cfg.solver.time_limit = t;
    }
    if let Some(g) = a.mip_gap {
        cfg.solver.mip_gap = g;
    }
    if let Some(t) = a.threads {
        cfg.solver.threads = t;
    }
    if let Some(n) = a.node_limit {
        cfg.solver.node_limit = n;
    }
    if let Some(al) = a.algorithm {
        cfg.solver.algorithm = al;
    }
    world
        .with_planner(cfg)
        .with_context(|| format!("{}: command-line overrides", path.display()))
}

/// `sim merge`: the table, CSV and JSON of the whole batch from its shards' files.
pub fn merge_command(m: MergeArgs) -> Result<()> {
    crate::output::claim_stdout(&[("--json", m.json.as_deref()), ("--csv", m.csv.as_deref())])?;
    check_gate_args(&m.gate)?;
    let files: Vec<ResultsFile> = m.files.iter().map(|p| ResultsFile::read(p)).collect::<Result<_, _>>()?;
    let merged = bliss_sim::experiments::results::merge(&files, m.allow_missing)?;
    let h = &merged.header;
    if h.command == "tune" {
        let results = crate::experiments::tune_from_grid(h, &merged.runs)?;
        return crate::experiments::print_tune(&results, m.json.as_deref());
    }
    if !matches!(h.command.as_str(), "eval" | "sweep") {
        bail!(
            "{}: results of `sim {}`, which `sim merge` does not know",
            m.files[0].display(),
            h.command
        );
    }
    let mut summaries = Vec::new();
    let mut all_runs: Vec<(String, String, Vec<RunOutcome>)> = Vec::new();
    for (info, runs) in h.cells.iter().zip(merged.runs) {
        summaries.push(Summary::new(
            &info.world,
            &info.planner,
            &info.plant,
            &info.config,
            &runs,
        ));
        all_runs.push((info.world.clone(), info.planner.clone(), runs));
    }
    report!("{}", eval_table(&summaries));
    report!("{}", clearance_histogram(&all_runs));
    let episodes: usize = all_runs.iter().map(|(_, _, r)| r.len()).sum();
    reportln!(
        "{episodes} episodes from {} files ({} shards){}",
        files.len(),
        files[0].header.shard.count,
        if merged.missing > 0 {
            format!(", {} missing", merged.missing)
        } else {
            String::new()
        }
    );
    write_files(m.csv.as_deref(), m.json.as_deref(), &summaries, &all_runs)?;
    if h.command == "sweep" {
        crate::experiments::write_sweep_outputs(&summaries, &m.out)?;
    }
    if m.gate.gate {
        gate(&summaries, &m.gate)?;
    }
    Ok(())
}

pub fn run_command(a: RunArgs, mode: Mode) -> Result<()> {
    crate::output::claim_stdout(&[("--json", a.json.as_deref()), ("--csv", a.csv.as_deref())])?;
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    if !(a.noise_scale.is_finite() && a.noise_scale >= 0.0) {
        bail!("--noise-scale must be a finite number >= 0, got {}", a.noise_scale);
    }
    let robot = match a.plant {
        PlantKind::FullBody => Some(Arc::new(Robot::load_or_bundled(a.robot.as_deref())?)),
        PlantKind::PointMass => None,
    };
    let planning_robot = match (&robot, a.robot_planner) {
        (Some(r), _) => Some(r.clone()),
        (None, true) => Some(Arc::new(Robot::load_or_bundled(a.robot.as_deref())?)),
        (None, false) => None,
    };
    let mut worlds: Vec<World> = a.worlds.iter().map(|p| load_world(p, &a)).collect::<Result<_>>()?;
    if let Some(robot) = &planning_robot {
        for w in &mut worlds {
            let cfg = robot.planner_config_for(w);
            *w = w
                .with_planner(cfg)
                .with_context(|| format!("world '{}' with robot '{}'", w.name, robot.name))?;
        }
    }
    if let Some(path) = &a.export_model {
        let w = &worlds[0];
        MilpPlanner.export_model(w, &Belief::scanned_at(w.start), path)?;
        reportln!("wrote the MILP for {} from its start to {}", w.name, path.display());
        return Ok(());
    }
    if let Some(j) = a.jobs {
        rayon::ThreadPoolBuilder::new()
            .num_threads(j.max(1))
            .build_global()
            .context("thread pool")?;
    }
    if let Mode::Eval(g) = &mode {
        check_gate_args(g)?;
    }
    if !(a.collision_distance.is_finite() && a.collision_distance >= 0.0) {
        bail!(
            "--collision-distance must be a finite number >= 0 m, got {}",
            a.collision_distance
        );
    }
    let settings = EpisodeSettings {
        collision_distance: a.collision_distance,
        ..a.episode.settings()
    };
    let started = Instant::now();
    let params = PointMassParams {
        noise_scale: a.noise_scale,
        error: a.point_mass_error,
        ..Default::default()
    };
    let plant_kind = a.plant;
    let robot_for_plants = robot.clone();
    let make_plant = move || -> Box<dyn Plant> {
        match plant_kind {
            PlantKind::FullBody => Box::new(FullBodyPlant::new(robot_for_plants.clone().expect("robot loaded"))),
            PlantKind::PointMass => Box::new(PointMassPlant::new(params)),
        }
    };
    let plant_name = match a.plant {
        PlantKind::FullBody => "full-body",
        PlantKind::PointMass => "point-mass",
    };
    if let Mode::Importance(e) = &mode {
        return crate::importance_cmd::run(&a, e, &worlds, &make_plant, &settings);
    }
    // A sharded, streamed or resumed run is a batch, even of one episode.
    let batch_flags = a.batch.shard.is_some() || a.batch.stream.is_some() || a.batch.resume.is_some();
    let single = !batch_flags && worlds.len() == 1 && a.planner.len() == 1 && a.runs == 1;
    if a.mcap.is_some() && !(single && robot.is_some()) {
        bail!("--mcap logs a single full-body episode: one world, one planner, --runs 1, --plant full-body");
    }
    if let Some(p) = &a.plot {
        if !single {
            bail!("--plot draws a single episode: one world, one planner, --runs 1");
        }
        if !matches!(p.extension().and_then(|x| x.to_str()), Some("svg" | "png")) {
            bail!("--plot {}: the file must end in .svg or .png", p.display());
        }
    }
    if single && (robot.is_some() || a.plot.is_some()) {
        let world = &worlds[0];
        let planner = planner_of(a.planner[0]);
        let seed = a.replay.unwrap_or_else(|| run_seed(a.seed, 0));
        let settings = EpisodeSettings {
            record_trace: settings.record_trace || a.plot.is_some(),
            ..settings
        };
        let wall = std::time::Instant::now();
        let (run, log) = if let Some(robot) = &robot {
            let mut plant = FullBodyPlant::new(robot.clone());
            let path = (!a.no_mcap).then(|| {
                a.mcap
                    .clone()
                    .unwrap_or_else(|| Path::new("out").join(format!("{}-seed{}.mcap", world.name, a.seed)))
            });
            if let Some(p) = &path {
                plant = plant.with_log(McapLog::create(p)?);
            }
            let run = run_episode_until(world, planner.as_ref(), &mut plant, seed, &settings, &crate::STOP);
            (run, plant.take_log())
        } else {
            let mut plant = make_plant();
            let run = run_episode_until(world, planner.as_ref(), plant.as_mut(), seed, &settings, &crate::STOP);
            (run, None)
        };
        let wall = wall.elapsed().as_secs_f64();
        print_episode(world, &run);
        if let Some(p) = &run.physics {
            reportln!(
                "physics        {} steps, {:.1} s stepped in {:.2} s: {:.0}× real time (episode wall {:.2} s)",
                p.steps,
                p.stepped_time,
                p.wall_time,
                p.real_time_factor(),
                wall
            );
        }
        if let Some(p) = &a.plot {
            if run.end != EpisodeEnd::Interrupted {
                episode_plot(world, &run, p)?;
                reportln!("plot           {}", p.display());
            }
        }
        if let Some(log) = log {
            let summary = log.finish()?;
            let total: u64 = summary.counts.values().sum();
            reportln!(
                "MCAP log       {} ({} messages; open it in Foxglove: File > Open local file)",
                summary.path.display(),
                total
            );
        }
        if run.end == EpisodeEnd::Interrupted {
            bail!(crate::Interrupted("the episode was stopped before it ended".into()));
        }
        return write_reports(
            &a,
            &[Summary::new(
                &world.name,
                planner.name(),
                plant_name,
                &world.planner,
                std::slice::from_ref(&run),
            )],
            &[(world.name.clone(), planner.name().to_string(), vec![run])],
        );
    }

    if a.replay.is_some() && (a.batch.shard.is_some() || a.batch.stream.is_some() || a.batch.resume.is_some()) {
        bail!("--replay runs one episode: it takes no --shard, --stream or --resume");
    }
    let shard = parse_shard(&a.batch)?;
    let planners: Vec<Box<dyn bliss_planner::Planner>> = a.planner.iter().map(|&k| planner_of(k)).collect();
    let mut cells = Vec::new();
    let mut infos = Vec::new();
    for world in &worlds {
        for planner in &planners {
            cells.push(Cell {
                world,
                planner: planner.as_ref(),
                make_plant: &make_plant,
                seed: a.seed,
            });
            infos.push(CellInfo {
                world: world.name.clone(),
                planner: planner.name().to_string(),
                plant: plant_name.to_string(),
                config: world.planner.clone(),
            });
        }
    }
    let runs_per_cell = if a.replay.is_some() { 1 } else { a.runs };
    let header = Header {
        format: FORMAT.to_string(),
        command: "eval".to_string(),
        config: batch_config(&a, &worlds, robot.as_deref(), plant_name, &settings),
        cells: infos,
        runs: runs_per_cell,
        shard,
    };
    let (finished, interrupted) = match a.replay {
        // Exactly this episode seed in every cell.
        Some(seed) => {
            let mut finished = BTreeMap::new();
            for (c, cell) in cells.iter().enumerate() {
                let mut o = run_episode_until(
                    cell.world,
                    cell.planner,
                    make_plant().as_mut(),
                    seed,
                    &settings,
                    &crate::STOP,
                );
                if a.batch.no_timing {
                    o.strip_timing();
                }
                if o.end != EpisodeEnd::Interrupted {
                    finished.insert((c, 0), o);
                }
            }
            (finished, crate::STOP.load(std::sync::atomic::Ordering::Relaxed))
        }
        None => {
            let d = drive(
                &header,
                &cells,
                &a.batch,
                a.csv.as_deref(),
                &settings,
                a.quiet || single,
                &|_, _| {},
            )?;
            (d.finished, d.interrupted)
        }
    };
    let mut summaries = Vec::new();
    let mut all_runs: Vec<(String, String, Vec<RunOutcome>)> = Vec::new();
    for (c, info) in header.cells.iter().enumerate() {
        let runs: Vec<RunOutcome> = finished.range((c, 0)..(c + 1, 0)).map(|(_, o)| o.clone()).collect();
        let label = format!("{} / {}", info.world, info.planner);
        for r in runs.iter().filter(|r| !r.success) {
            eprintln!("{label}: run seed {} ended {:?}", r.seed, r.end);
        }
        summaries.push(Summary::new(
            &info.world,
            &info.planner,
            &info.plant,
            &info.config,
            &runs,
        ));
        all_runs.push((info.world.clone(), info.planner.clone(), runs));
    }
    let wall = started.elapsed().as_secs_f64();
    let episodes: usize = all_runs.iter().map(|(_, _, r)| r.len()).sum();
    match &mode {
        // (An interrupted single episode has no outcome: the interrupt is reported below.)
        Mode::Table if single => {
            if let Some(run) = all_runs[0].2.first() {
                print_episode(&worlds[0], run);
            }
        }
        Mode::Table => report!("{}", table(&summaries)),
        Mode::Eval(_) | Mode::Importance(_) => {
            report!("{}", eval_table(&summaries));
            report!("{}", clearance_histogram(&all_runs));
            reportln!(
                "{episodes} episodes in {wall:.1} s wall on {} threads: {:.2} episodes/s (planning included)",
                rayon::current_num_threads(),
                episodes as f64 / wall.max(1e-9)
            );
        }
    }
    write_reports(&a, &summaries, &all_runs)?;
    if interrupted {
        return Err(interrupted_error(&header, &finished, &a.batch));
    }
    if let Mode::Eval(g) = &mode {
        if g.gate {
            gate(&summaries, g)?;
        }
    }
    Ok(())
}

/// Everything the batch's results depend on, for the results file's header.
fn batch_config(
    a: &RunArgs,
    worlds: &[World],
    robot: Option<&Robot>,
    plant: &str,
    settings: &EpisodeSettings,
) -> serde_json::Value {
    serde_json::json!({
        "version": env!("CARGO_PKG_VERSION"),
        "worlds": worlds.iter().map(|w| w.spec()).collect::<Vec<_>>(),
        "planners": a.planner.iter().map(|&k| planner_of(k).name()).collect::<Vec<_>>(),
        "plant": plant,
        "robot": robot.map(crate::experiments::robot_digest),
        "seed": a.seed,
        "replay": a.replay,
        "noise_scale": a.noise_scale,
        "point_mass_error": a.point_mass_error,
        "episode": settings,
        "no_timing": a.batch.no_timing,
    })
}

/// The gate's options in range.
fn check_gate_args(g: &GateArgs) -> Result<()> {
    if !(g.confidence > 0.0 && g.confidence < 1.0) {
        bail!("--confidence must be in (0, 1), got {}", g.confidence);
    }
    if let Some(t) = g.target.filter(|t| !(0.0..=1.0).contains(t)) {
        bail!("--target must be in [0, 1], got {t}");
    }
    Ok(())
}

/// Fails when a row's collision rate is significantly above its target (the one-sided
/// lower confidence bound of the rate exceeds the target, by default the row's Δc), or
/// when it disagrees with the rate the planner's model predicts for the same episodes:
/// significantly above it (the model is optimistic), or below a prediction of at least 5 %
/// by more than 4× (far too cautious), each judged on the rate's 95 % interval.
fn gate(summaries: &[Summary], g: &GateArgs) -> Result<()> {
    let mut failed = Vec::new();
    for s in summaries {
        let target = g.target.unwrap_or(s.risk);
        let p = &s.collision_rate;
        let lower = Proportion::lower_bound(p.events, p.trials, g.confidence);
        let verdict = if lower > target { "FAIL" } else { "pass" };
        reportln!(
            "gate {verdict}: {} / {} / {}: {} of {} episodes collided ({:.1} %); {:.0} % lower bound {:.1} % vs target {:.1} %",
            s.world,
            s.planner,
            s.plant,
            p.events,
            p.trials,
            100.0 * p.rate,
            100.0 * g.confidence,
            100.0 * lower,
            100.0 * target
        );
        if lower > target {
            failed.push(format!("{} (significantly above the target)", s.world));
        }
        if s.predicted_rate.is_finite() && p.trials > 0 {
            let v = bliss_sim::report::reliability::verdict(p, s.predicted_rate);
            let bad = matches!(v, Verdict::Optimistic | Verdict::TooCautious);
            reportln!(
                "gate {}: {} / {} / {}: observed {} % against the predicted {:.2} %: {v}",
                if bad { "FAIL" } else { "pass" },
                s.world,
                s.planner,
                s.plant,
                p,
                100.0 * s.predicted_rate
            );
            if bad {
                failed.push(format!("{} (the prediction is {v})", s.world));
            }
        }
    }
    if !failed.is_empty() {
        return Err(crate::CheckFailed(format!("collision-rate gate failed on {}", failed.join(", "))).into());
    }
    Ok(())
}

type Batches = [(String, String, Vec<RunOutcome>)];

fn write_reports(a: &RunArgs, summaries: &[Summary], all_runs: &Batches) -> Result<()> {
    write_files(a.csv.as_deref(), a.json.as_deref(), summaries, all_runs)
}

/// The per-run CSV and the JSON of summaries and runs (runs in run order per cell).
fn write_files(csv: Option<&Path>, json: Option<&Path>, summaries: &[Summary], all_runs: &Batches) -> Result<()> {
    if let Some(path) = csv {
        let mut text = String::from(RUNS_CSV_HEADER);
        // Each batch's plant is its summary's (a sweep mixes plants).
        for ((w, p, runs), sum) in all_runs.iter().zip(summaries) {
            text.push_str(&runs_csv(w, p, &sum.plant, runs));
        }
        write_output(path, &text)?;
    }
    if let Some(path) = json {
        let runs: Vec<_> = all_runs
            .iter()
            .zip(summaries)
            .map(|((w, p, r), sum)| serde_json::json!({"world": w, "planner": p, "plant": sum.plant, "runs": r}))
            .collect();
        let doc =
            serde_json::json!({"summaries": summaries, "batches": runs, "summaries_csv": summaries_csv(summaries)});
        write_output(path, &serde_json::to_string_pretty(&doc)?)?;
    }
    Ok(())
}
