//! `sim sweep`, `sim calibrate` and `sim tune`.

use std::path::Path;
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use bliss_planner::MilpPlanner;
use bliss_planner::World;
use bliss_sim::experiments::batch::progress_bar;
use bliss_sim::experiments::calibrate::slip::calibrate_odometry;
use bliss_sim::experiments::calibrate::{
    calibration_table, run_calibration, write_odometry_model, write_path_frame, write_planner_model, CalibrationSpec,
};
use bliss_sim::experiments::results::{CellInfo, Header, FORMAT};
use bliss_sim::experiments::shard::Shard;
use bliss_sim::experiments::sweep::{plant_maker, sweep_cells, sweep_jobs, sweep_summaries, SweepPlant, SweepSpec};
use bliss_sim::experiments::tune::{
    episodes_needed, sorted_candidates, tune_cell, tune_risk, tune_with, TuneResult, TuneSpec,
};
use bliss_sim::report::plots::sweep_plots;
use bliss_sim::report::reliability::{reliability_bins, reliability_plot, reliability_table, DEFAULT_BIN_EDGES};
use bliss_sim::report::tables::{eval_table, summaries_csv};
use bliss_sim::robot::Robot;
use bliss_sim::{Cell, RunOutcome};

use crate::driver::{drive, interrupted_error, parse_shard};

use crate::args::{CalibrateArgs, CalibrationFit, PlantKind, SweepArgs, TuneArgs};

fn set_jobs(jobs: Option<usize>) -> Result<()> {
    if let Some(j) = jobs {
        rayon::ThreadPoolBuilder::new()
            .num_threads(j.max(1))
            .build_global()
            .context("thread pool")?;
    }
    Ok(())
}

fn load_worlds(paths: &[std::path::PathBuf], time_limit: Option<f64>) -> Result<Vec<World>> {
    paths
        .iter()
        .map(|p| {
            let w = crate::load_world(p)?;
            let mut cfg = w.planner.clone();
            if let Some(t) = time_limit {
                cfg.solver.time_limit = t;
            }
            w.with_planner(cfg)
                .with_context(|| format!("{}: --time-limit", p.display()))
        })
        .collect()
}

fn check_unit_interval(name: &str, v: f64) -> Result<()> {
    if !(v > 0.0 && v < 1.0) {
        bail!("{name} must be in (0, 1), got {v}");
    }
    Ok(())
}

pub fn sweep_command(a: SweepArgs) -> Result<()> {
    if let Some(path) = &a.from_json {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
        let rows: Vec<bliss_sim::Summary> =
            serde_json::from_str(&text).with_context(|| format!("{}: not a sweep.json", path.display()))?;
        report!("{}", eval_table(&rows));
        let bins = reliability_bins(&rows, &DEFAULT_BIN_EDGES);
        report!("{}", reliability_table(&bins));
        let mut plots = sweep_plots(&rows, &a.out)?;
        plots.extend(reliability_plot(&rows, &bins, &a.out)?);
        reportln!("wrote {} plots in {}", plots.len(), a.out.display());
        return Ok(());
    }
    if a.runs == 0 || a.risks.is_empty() || a.plants.is_empty() || a.semantics.is_empty() {
        bail!("--runs, --risks, --plants and --semantics must not be empty");
    }
    for &r in &a.risks {
        check_unit_interval("every --risks value", r)?;
    }
    set_jobs(a.jobs)?;
    let robot = Arc::new(Robot::load_or_bundled(a.robot.as_deref())?);
    let worlds = load_worlds(&a.worlds, a.time_limit)?;
    let spec = SweepSpec {
        risks: a.risks.clone(),
        semantics: a.semantics.clone(),
        measures: a.measures.clone(),
        plants: a
            .plants
            .iter()
            .map(|p| match p {
                PlantKind::PointMass => SweepPlant::PointMass,
                PlantKind::FullBody => SweepPlant::FullBody,
            })
            .collect(),
        point_mass: bliss_sim::plants::point_mass::PointMassParams {
            error: a.point_mass_error,
            ..Default::default()
        },
        point_mass_world_settings: a.point_mass_world_settings,
        runs: a.runs,
        seed: a.seed,
    };
    let cells = sweep_cells(&worlds, &robot, &spec)?;
    let makers: Vec<_> = cells
        .iter()
        .map(|c| plant_maker(c.plant, robot.clone(), spec.point_mass))
        .collect();
    let jobs = sweep_jobs(&cells, &makers, spec.seed);
    let settings = a.episode.settings();
    let header = Header {
        format: FORMAT.to_string(),
        command: "sweep".to_string(),
        config: serde_json::json!({
            "version": env!("CARGO_PKG_VERSION"),
            "worlds": worlds.iter().map(|w| w.spec()).collect::<Vec<_>>(),
            "robot": robot_digest(&robot),
            "risks": spec.risks,
            "semantics": spec.semantics,
            "measures": spec.measures,
            "point_mass_error": spec.point_mass.error,
            "point_mass_world_settings": spec.point_mass_world_settings,
            "plants": spec.plants,
            "seed": spec.seed,
            "episode": settings,
            "no_timing": a.batch.no_timing,
        }),
        cells: cells
            .iter()
            .map(|c| CellInfo {
                world: c.world.name.clone(),
                planner: "milp".to_string(),
                plant: c.plant.label().to_string(),
                config: c.world.planner.clone(),
            })
            .collect(),
        runs: spec.runs,
        shard: parse_shard(&a.batch)?,
    };
    // Each finished cell, also when stderr is not a terminal (long unattended sweeps).
    let counts = std::sync::Mutex::new(vec![0usize; cells.len()]);
    let per_cell = header
        .cells
        .iter()
        .enumerate()
        .map(|(c, _)| header.episodes_of(header.shard).iter().filter(|(k, _)| *k == c).count())
        .collect::<Vec<_>>();
    let driven = drive(&header, &jobs, &a.batch, None, &settings, false, &|c, _| {
        let mut n = counts.lock().expect("no panics while counting");
        n[c] += 1;
        if n[c] == per_cell[c] {
            let info = &header.cells[c];
            eprintln!(
                "cell done: {} {} {} Δc {}",
                info.world, info.plant, info.config.risk_semantics, info.config.risk
            );
        }
    })?;
    let runs: Vec<Vec<RunOutcome>> = (0..cells.len()).map(|c| driven.cell_runs(c)).collect();
    let rows = sweep_summaries(&cells, &runs);
    report!("{}", eval_table(&rows));
    if header.shard != Shard::WHOLE {
        reportln!(
            "shard {}: results in {}; `sim merge` of all shards writes the sweep's table, CSV, JSON and plots",
            header.shard,
            a.batch
                .stream
                .as_ref()
                .or(a.batch.resume.as_ref())
                .map_or(String::new(), |p| p.display().to_string())
        );
    } else {
        write_sweep_outputs(&rows, &a.out)?;
    }
    if driven.interrupted {
        return Err(interrupted_error(&header, &driven.finished, &a.batch));
    }
    Ok(())
}

/// The robot in a results header: name, parameters and a digest of its model.
pub fn robot_digest(robot: &Robot) -> serde_json::Value {
    let digest = format!("{:?}", robot.model)
        .bytes()
        .fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3));
    serde_json::json!({"name": robot.name, "params": format!("{:?}", robot.params), "model": format!("{digest:016x}")})
}

/// The sweep's files in `out`: sweep.csv, sweep.json and the plots.
pub fn write_sweep_outputs(rows: &[bliss_sim::Summary], out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let csv = out.join("sweep.csv");
    std::fs::write(&csv, summaries_csv(rows)).with_context(|| format!("cannot write {}", csv.display()))?;
    let json = out.join("sweep.json");
    std::fs::write(&json, serde_json::to_string_pretty(rows)?)
        .with_context(|| format!("cannot write {}", json.display()))?;
    let mut plots = sweep_plots(rows, out)?;
    let bins = reliability_bins(rows, &DEFAULT_BIN_EDGES);
    let reliability = out.join("reliability.txt");
    std::fs::write(&reliability, reliability_table(&bins))
        .with_context(|| format!("cannot write {}", reliability.display()))?;
    plots.extend(reliability_plot(rows, &bins, out)?);
    reportln!(
        "wrote {}, {}, {} and {} plots in {}",
        csv.display(),
        json.display(),
        reliability.display(),
        plots.len(),
        out.display()
    );
    Ok(())
}

/// The legs `sim calibrate`'s flags ask for (the ground is set by the caller: open ground,
/// a world's, or each of the grid's).
fn leg_spec(a: &CalibrateArgs) -> CalibrationSpec {
    CalibrationSpec {
        legs: a.legs,
        leg_time: a.leg_time,
        turn_sigma: a.turn_sigma,
        start_turn_sigma: a.start_turn_sigma,
        seed: a.seed,
        fit_lag: a.fit_lag,
        ..Default::default()
    }
}

pub fn calibrate_command(a: CalibrateArgs) -> Result<()> {
    crate::output::claim_stdout(&[("--json", a.json.as_deref())])?;
    if a.legs == 0
        || a.leg_time.is_nan()
        || a.leg_time <= 0.0
        || a.turn_sigma.is_nan()
        || a.turn_sigma < 0.0
        || !(a.start_turn_sigma >= 0.0 && a.start_turn_sigma.is_finite())
    {
        bail!("--legs must be >= 1, --leg-time > 0, --turn-sigma >= 0 and --start-turn-sigma >= 0");
    }
    if (a.write || a.write_path_frame) && a.robot.is_none() {
        bail!("--write and --write-path-frame need --robot FILE: the bundled robot is built into sim and cannot be written (copy robots/eels.toml and its eels.urdf, then pass the copy)");
    }
    set_jobs(a.jobs)?;
    let robot = Arc::new(Robot::load_or_bundled(a.robot.as_deref())?);
    if a.grounds {
        return calibrate_grounds_command(&a, &robot);
    }
    // The ground is validated like a world file's.
    bliss_sim::experiments::calibrate::open_ground(a.gravity, a.ground_friction)
        .map_err(|e| anyhow::anyhow!("--gravity {} / --ground-friction {}: {e}", a.gravity, a.ground_friction))?;
    let world = a.world.as_ref().map(|p| crate::load_world(p)).transpose()?;
    let mut spec = CalibrationSpec {
        gravity: a.gravity,
        ground_friction: a.ground_friction,
        ..leg_spec(&a)
    };
    if let Some(w) = &world {
        spec = spec.on_world(w);
    }
    eprintln!(
        "calibrating {}: {} blind legs of {} s (heading random walk {} rad per step) at g = {} m/s², friction {}{}",
        robot.name,
        spec.legs,
        spec.leg_time,
        spec.turn_sigma,
        spec.gravity,
        spec.ground_friction,
        world.as_ref().map_or(String::new(), |w| format!(
            ", on the ground of '{}' from its start (obstacles removed)",
            w.name
        ))
    );
    let (robot, c) = if a.no_slip_fit {
        (robot.clone(), run_calibration(robot.clone(), &spec)?)
    } else {
        calibrate_odometry(robot.clone(), &spec)?
    };
    report!("{}", calibration_table(&c));
    reportln!(
        "robot file has σ(t) = {} m + {} m/s · t",
        robot.params.planner.sigma_scan,
        robot.params.planner.sigma_rate
    );
    if let Some(p) = &a.json {
        crate::output::write_output(p, &serde_json::to_string_pretty(&c)?)?;
    }
    if a.ablation {
        let times: Vec<f64> = if spec.leg_time > 30.0 {
            vec![30.0, spec.leg_time]
        } else {
            vec![spec.leg_time]
        };
        eprintln!(
            "drift ablation: {} more calibration runs",
            bliss_sim::plants::full_body::noise::NoiseSource::FULL_BODY.len() + 2
        );
        let rows = bliss_sim::experiments::drift_sources::drift_ablation(&robot, &spec, &times)?;
        report!(
            "{}",
            bliss_sim::experiments::drift_sources::ablation_table(&rows, &times)
        );
    }
    if (a.write || a.write_path_frame) && !c.unstable.is_empty() {
        // The legs that went unstable are likely the worst-drifting ones: a fit without
        // them is biased low, so it does not go into the robot file.
        bail!(
            "not writing the fit: {} of {} legs went unstable (listed above); a fit without them is biased low",
            c.unstable.len(),
            spec.legs
        );
    }
    if let (true, Some(file)) = (a.write_path_frame, a.robot.as_deref()) {
        write_path_frame(file, &c.path_frame_table)?;
        reportln!("wrote the direction-aware table into [planner.path_frame] of {}", file.display());
    }
    if a.write {
        let on_earth_ice = world.is_none()
            && a.gravity == bliss_planner::world::DEFAULT_GRAVITY
            && a.ground_friction == bliss_planner::world::DEFAULT_GROUND_FRICTION;
        let note = match &world {
            Some(w) => format!("calibrated on the ground of world '{}'", w.name),
            None => format!(
                "calibrated at g = {} m/s², ground friction {}",
                a.gravity, a.ground_friction
            ),
        };
        // σ just after a scan is at least the scan's own noise (a fit through 0 would give
        // a robot file the validation refuses).
        let (fit_scan, fit_rate, which) = match a.fit {
            CalibrationFit::Envelope => (c.envelope_sigma_scan, c.envelope_sigma_rate, "envelope fit"),
            CalibrationFit::Tail => (c.tail_sigma_scan, c.tail_sigma_rate, "tail fit"),
            CalibrationFit::Rms => (c.sigma_scan, c.sigma_rate, "RMS fit"),
        };
        if !(fit_rate > 0.0) {
            bail!(
                "not writing the {which}: its σ_rate {fit_rate:.5} m/s is not positive (the legs' error does not grow like σ_scan + σ_rate·t; largest residual {:.3} m): the slip model cannot express this ground's drift",
                c.max_residual
            );
        }
        let sigma_scan = fit_scan.max(robot.params.scan.position_sigma);
        if sigma_scan > fit_scan {
            reportln!("σ_scan raised to the scan's position noise, {sigma_scan} m");
        }
        let Some(file) = a.robot.as_deref() else {
            unreachable!("--write without --robot was refused above");
        };
        write_planner_model(file, sigma_scan, fit_rate, (!on_earth_ice).then_some(note.as_str()))?;
        write_path_frame(file, &c.path_frame_table)?;
        reportln!("wrote the {which} and the direction-aware table into [planner] of {}", file.display());
        if let Some(slip) = &c.slip {
            write_odometry_model(file, &slip.model)?;
            reportln!("wrote the calibrated slip model into [odometry] of {}", file.display());
        }
    }
    Ok(())
}

pub fn tune_command(a: TuneArgs) -> Result<()> {
    crate::output::claim_stdout(&[("--json", a.json.as_deref())])?;
    check_unit_interval("--target", a.target)?;
    check_unit_interval("--confidence", a.confidence)?;
    for &r in &a.candidates {
        check_unit_interval("every --candidates value", r)?;
    }
    if a.runs == 0 || a.candidates.is_empty() {
        bail!("--runs must be >= 1 and --candidates must not be empty");
    }
    set_jobs(a.jobs)?;
    let robot = Arc::new(Robot::load_or_bundled(a.robot.as_deref())?);
    let worlds = load_worlds(&a.worlds, a.time_limit)?;
    let need = episodes_needed(a.target, a.confidence);
    if a.runs < need {
        eprintln!(
            "note: with {} runs even 0 collisions cannot show a rate ≤ {} at {:.0} % confidence (needs ≥ {need} runs)",
            a.runs,
            a.target,
            100.0 * a.confidence
        );
    }
    let spec = TuneSpec {
        target: a.target,
        confidence: a.confidence,
        runs: a.runs,
        candidates: a.candidates.clone(),
        semantics: a.risk_semantics,
        seed: a.seed,
    };
    let grid = a.batch.shard.is_some() || a.batch.stream.is_some() || a.batch.resume.is_some();
    if grid {
        return tune_grid(&a, &worlds, robot, &spec);
    }
    let mut results = Vec::new();
    for w in &worlds {
        let bar = progress_bar(0, &format!("tune {}", w.name));
        bar.set_length((spec.runs * (spec.candidates.len() as f64).log2().ceil() as usize + spec.runs) as u64);
        let r = tune_risk(w, robot.clone(), &spec, &a.episode.settings(), Some(&bar))?;
        bar.finish_and_clear();
        results.push(r);
    }
    print_tune(&results, a.json.as_deref())
}

/// `sim tune` over the whole grid of candidates through the batch driver (shards, stream,
/// resume); the bisection then reads the grid.
fn tune_grid(a: &TuneArgs, worlds: &[World], robot: Arc<Robot>, spec: &TuneSpec) -> Result<()> {
    let candidates = sorted_candidates(spec);
    let mut cells = Vec::new();
    for w in worlds {
        for &risk in &candidates {
            cells.push(tune_cell(w, &robot, spec, risk)?);
        }
    }
    let make = plant_maker(SweepPlant::FullBody, robot.clone(), Default::default());
    let jobs: Vec<Cell> = cells
        .iter()
        .map(|c| Cell {
            world: c,
            planner: &MilpPlanner,
            make_plant: &make,
            seed: spec.seed,
        })
        .collect();
    let settings = a.episode.settings();
    let header = Header {
        format: FORMAT.to_string(),
        command: "tune".to_string(),
        config: serde_json::json!({
            "version": env!("CARGO_PKG_VERSION"),
            "worlds": worlds.iter().map(|w| w.spec()).collect::<Vec<_>>(),
            "robot": robot_digest(&robot),
            "tune": spec,
            "episode": settings,
            "no_timing": a.batch.no_timing,
        }),
        cells: cells
            .iter()
            .map(|c| CellInfo {
                world: c.name.clone(),
                planner: "milp".to_string(),
                plant: "full-body".to_string(),
                config: c.planner.clone(),
            })
            .collect(),
        runs: spec.runs,
        shard: parse_shard(&a.batch)?,
    };
    let driven = drive(&header, &jobs, &a.batch, None, &settings, false, &|_, _| {})?;
    if header.shard != Shard::WHOLE {
        reportln!(
            "shard {}: {} episodes in {}; `sim merge` of all shards gives the tune result",
            header.shard,
            driven.finished.len(),
            a.batch
                .stream
                .as_ref()
                .or(a.batch.resume.as_ref())
                .map_or(String::new(), |p| p.display().to_string())
        );
    } else if !driven.interrupted {
        let runs: Vec<Vec<RunOutcome>> = (0..cells.len()).map(|c| driven.cell_runs(c)).collect();
        print_tune(&tune_from_grid(&header, &runs)?, a.json.as_deref())?;
    }
    if driven.interrupted {
        return Err(interrupted_error(&header, &driven.finished, &a.batch));
    }
    Ok(())
}

/// The tune results of a whole grid (cells: worlds × sorted candidates, in order).
pub fn tune_from_grid(header: &Header, runs: &[Vec<RunOutcome>]) -> Result<Vec<TuneResult>> {
    let spec: TuneSpec = serde_json::from_value(header.config["tune"].clone()).context("the header's tune settings")?;
    let mut worlds: Vec<&str> = Vec::new();
    for c in &header.cells {
        if !worlds.contains(&c.world.as_str()) {
            worlds.push(&c.world);
        }
    }
    worlds
        .iter()
        .map(|&w| {
            tune_with(w, &spec, |risk| {
                let c = header
                    .cells
                    .iter()
                    .position(|c| c.world == w && c.config.risk == risk)
                    .with_context(|| format!("no cell for {w} at Δc {risk}"))?;
                let info = &header.cells[c];
                Ok::<_, anyhow::Error>(bliss_sim::Summary::new(
                    &info.world,
                    &info.planner,
                    &info.plant,
                    &info.config,
                    &runs[c],
                ))
            })
        })
        .collect()
}

/// Prints each world's evaluated points and choice; writes them as JSON if asked.
pub fn print_tune(results: &[TuneResult], json: Option<&Path>) -> Result<()> {
    for r in results {
        let spec = &r.spec;
        reportln!(
            "{}: target collision rate ≤ {:.1} % at {:.0} % confidence, {} semantics, {} runs per Δc",
            r.world,
            100.0 * spec.target,
            100.0 * spec.confidence,
            spec.semantics,
            spec.runs
        );
        reportln!("     Δc  collisions % [95% CI]  pred %  upper bound %  meets            ET [s]");
        for p in &r.points {
            reportln!(
                "{:>7} {:>22} {:>7.2} {:>14.1}  {:<5} {:>17.1}",
                p.risk,
                p.summary.collision_rate.to_string(),
                100.0 * p.summary.predicted_rate,
                100.0 * p.upper_bound,
                if p.meets_target { "yes" } else { "no" },
                p.summary.execution_time
            );
        }
        match r.chosen {
            Some(c) => reportln!(
                "=> use Δc = {c} on {} (the least ET among the candidates that meet the target; the largest that meets it is {})",
                r.world,
                r.largest_meeting.expect("a choice implies a largest")
            ),
            None => reportln!(
                "=> no candidate meets the target on {} with {} runs",
                r.world,
                spec.runs
            ),
        }
    }
    if let Some(p) = json {
        crate::output::write_output(p, &serde_json::to_string_pretty(results)?)?;
    }
    Ok(())
}

/// `sim calibrate --grounds`.
fn calibrate_grounds_command(a: &CalibrateArgs, robot: &Arc<Robot>) -> Result<()> {
    use bliss_sim::experiments::calibrate::grounds::{calibrate_grounds, GroundGrid};
    let grid = GroundGrid {
        frictions: a.frictions.clone(),
        tractions: a.tractions.clone(),
        gravities: a.gravities.clone(),
    };
    let spec = leg_spec(a);
    // The axes are checked as the robot file's would be, before any leg is driven.
    bliss_sim::robot::ground_drift::GroundDrift::validate_axes(&grid.frictions, &grid.tractions, &grid.gravities)?;
    let n = grid.frictions.len() * grid.tractions.len() * grid.gravities.len();
    eprintln!(
        "calibrating {} on {n} grounds: {} blind legs of {} s each (the robot's own ground keeps its values)",
        robot.name, spec.legs, spec.leg_time
    );
    let fit = a.fit;
    let line = move |c: &bliss_sim::experiments::calibrate::Calibration| match fit {
        CalibrationFit::Envelope => (c.envelope_sigma_scan, c.envelope_sigma_rate),
        CalibrationFit::Tail => (c.tail_sigma_scan, c.tail_sigma_rate),
        CalibrationFit::Rms => (c.sigma_scan, c.sigma_rate),
    };
    let header = format!(
        "{:>8} {:>8} {:>7} {:>12} {:>10} {:>14} {:>9} {:>7} {:>12} {:>12}  {}\n",
        "friction",
        "traction",
        "g",
        "speed factor",
        "load slip",
        "curvature slip",
        "crab",
        "lag s",
        "σ_rate m/s",
        "σ_start m",
        "source"
    );
    report!("{header}");
    let (table, results) = calibrate_grounds(robot, &spec, &grid, &line, &mut |r| {
        let e = &r.entry;
        let source = if r.own {
            "the robot file's own".to_string()
        } else {
            let unbiased = r.calibration.as_ref().and_then(|c| c.slip.as_ref()).is_some_and(|s| s.unbiased);
            format!("fitted{}", if unbiased { "" } else { " (legs still biased)" })
        };
        report!(
            "{:>8} {:>8} {:>7} {:>12.5} {:>10.5} {:>14.5} {:>9.5} {:>7.3} {:>12.5} {:>12.5}  {}\n",
            r.friction,
            r.traction,
            r.gravity,
            e.speed_factor,
            e.load_slip,
            e.curvature_slip,
            e.crab,
            e.lag,
            e.sigma_rate,
            e.sigma_start,
            source
        );
    })?;
    if let Some(p) = &a.json {
        crate::output::write_output(p, &serde_json::to_string_pretty(&results)?)?;
    }
    if a.write {
        let Some(file) = a.robot.as_deref() else {
            unreachable!("--write without --robot was refused above");
        };
        bliss_sim::experiments::calibrate::write_ground_drift(file, &table)?;
        reportln!("wrote the table into [ground_drift] of {}", file.display());
    }
    Ok(())
}
