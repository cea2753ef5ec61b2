//! Physics convergence study: the same blind legs (and, optionally, the same closed-loop
//! episodes) rerun at several time steps and solver iteration counts. If the statistics that
//! decide the Δc check (odometry drift growth, collision rate) change with dt or the
//! iterations, the defaults are too coarse; if they do not, a coarser setting is faster.

use std::sync::Arc;

use bliss_planner::{MilpPlanner, World};
use serde::Serialize;

use crate::episode::EpisodeSettings;
use crate::experiments::batch::run_batch;
use crate::experiments::calibrate::{run_calibration, CalibrationSpec};
use crate::plants::full_body::FullBodyPlant;
use crate::plants::{Plant, PlantError};
use crate::report::summary::Summary;
use crate::robot::{Robot, RobotError};

/// What to rerun.
#[derive(Debug, Clone)]
pub struct ConvergenceSpec {
    /// Physics time steps, s.
    pub dts: Vec<f64>,
    /// Solver iterations per step.
    pub iterations: Vec<usize>,
    /// The blind legs (same seeds at every setting).
    pub legs: CalibrationSpec,
    /// Closed-loop full-body episodes per setting on this world (none without one).
    pub world: Option<World>,
    pub episodes: usize,
    pub seed: u64,
}

/// One physics setting's statistics.
#[derive(Debug, Clone, Serialize)]
pub struct ConvergenceRow {
    pub dt: f64,
    pub iterations: usize,
    /// Fitted drift model σ(t) = σ_scan + σ_rate·t over the legs.
    pub sigma_scan: f64,
    pub sigma_rate: f64,
    /// RMS along- and cross-track error at the end of the legs, m.
    pub along: f64,
    pub cross: f64,
    /// Physics steps stepped per simulated second in the legs (1/dt plus the untimed
    /// settling), and the legs' wall time per simulated second.
    pub steps_per_second: f64,
    /// Mean |roll| of the head after 30 s of straight driving on the legs' ground (4 seeds),
    /// rad. A straight snake of cylinders has no roll stiffness: the roll shows whether the
    /// integration is fine enough, which the drift statistics do not.
    pub roll: f64,
    /// Legs left out of the drift statistics because their physics went unstable.
    pub unstable_legs: usize,
    /// The closed-loop episodes, if a world was given.
    pub episodes: Option<Summary>,
}

#[derive(Debug, thiserror::Error)]
pub enum ConvergenceError {
    #[error(transparent)]
    Robot(#[from] RobotError),
    #[error(transparent)]
    Plant(#[from] PlantError),
}

/// `robot` with the physics time step and solver iterations replaced.
pub fn with_physics(robot: &Robot, dt: f64, iterations: usize) -> Result<Robot, RobotError> {
    let mut params = robot.params.clone();
    params.physics.dt = dt;
    params.physics.solver_iterations = iterations;
    robot.with_params(params)
}

/// Runs every (dt, iterations) pair in order; `on_row` sees each as it is done.
pub fn run_convergence(
    robot: &Robot,
    spec: &ConvergenceSpec,
    mut on_row: impl FnMut(&ConvergenceRow),
) -> Result<Vec<ConvergenceRow>, ConvergenceError> {
    let mut rows = Vec::new();
    for &dt in &spec.dts {
        for &iterations in &spec.iterations {
            let r = Arc::new(with_physics(robot, dt, iterations)?);
            let cal = run_calibration(r.clone(), &spec.legs)?;
            let last = cal.bins.last();
            let steps = probe_steps(&r)?;
            let roll = probe_roll(&r, &spec.legs)?;
            let episodes = spec.world.as_ref().map(|w| {
                let cfg = r.planner_config_for(w);
                let w = w.with_planner(cfg).expect("robot settings validated");
                let rc = r.clone();
                let make = move || -> Box<dyn Plant> { Box::new(FullBodyPlant::new(rc.clone())) };
                let runs = run_batch(
                    &w,
                    &MilpPlanner,
                    &make,
                    spec.episodes,
                    spec.seed,
                    &EpisodeSettings::default(),
                    None,
                );
                Summary::new(&w.name, "milp", "full-body", &w.planner, &runs)
            });
            let row = ConvergenceRow {
                dt,
                iterations,
                sigma_scan: cal.sigma_scan,
                sigma_rate: cal.sigma_rate,
                along: last.map_or(f64::NAN, |b| b.along),
                cross: last.map_or(f64::NAN, |b| b.cross),
                steps_per_second: steps,
                roll,
                unstable_legs: cal.unstable.len(),
                episodes,
            };
            on_row(&row);
            rows.push(row);
        }
    }
    Ok(rows)
}

/// Physics steps per simulated second of one 10 s move (counts what dt really is).
fn probe_steps(robot: &Arc<Robot>) -> Result<f64, PlantError> {
    let world = crate::experiments::calibrate::open_world();
    let mut plant = FullBodyPlant::new(robot.clone());
    plant.reset(&world, 0)?;
    let before = plant.physics_stats().map_or(0, |s| s.steps);
    plant.execute_move(bliss_planner::Vec2::new(2.0, 0.0), 10.0)?;
    let after = plant.physics_stats().map_or(0, |s| s.steps);
    Ok((after - before) as f64 / 10.0)
}

/// Mean |roll| of the head after 30 s of straight driving on the legs' ground (15 moves of
/// 2 s at the cruise speed straight ahead from its start, seeds 1–4), rad.
fn probe_roll(robot: &Arc<Robot>, legs: &CalibrationSpec) -> Result<f64, PlantError> {
    let world = crate::experiments::calibrate::leg_world(robot, legs)?;
    let speed = robot.params.controller.cruise_speed;
    const SEEDS: u64 = 4;
    let mut sum = 0.0;
    for seed in 1..=SEEDS {
        let mut plant = FullBodyPlant::new(robot.clone());
        plant.reset(&world, seed)?;
        // Straight on along the heading the robot starts with (towards the world's goal).
        let (p0, h) = (plant.estimate(), plant.estimated_heading());
        let ahead = bliss_planner::Vec2::new(h.cos(), h.sin()) * (speed * 2.0);
        for k in 1..=15 {
            plant.execute_move(p0 + ahead * k as f64, 2.0)?;
        }
        sum += plant.head_roll().abs();
    }
    Ok(sum / SEEDS as f64)
}

/// The table of a study.
pub fn convergence_table(rows: &[ConvergenceRow]) -> String {
    use std::fmt::Write as _;
    let mut s = String::from(
        "    dt  iters  steps/s   σ_scan [m]  σ_rate [m/s]  along [m]  cross [m]  roll [rad]  episodes: collision % [95% CI]  drift [m]\n",
    );
    for r in rows {
        let ep = r.episodes.as_ref().map_or_else(
            || "-".to_string(),
            |e| format!("{} ({} runs)   {:.2}", e.collision_rate, e.runs, e.max_drift.mean),
        );
        let _ = writeln!(
            s,
            "{:>6} {:>6} {:>8.0} {:>12.4} {:>13.5} {:>10.3} {:>10.3} {:>11.3}  {ep}",
            r.dt, r.iterations, r.steps_per_second, r.sigma_scan, r.sigma_rate, r.along, r.cross, r.roll
        );
        if r.unstable_legs > 0 {
            let _ = writeln!(
                s,
                "        ({} unstable legs left out of the drift columns)",
                r.unstable_legs
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The study at `dts` × `iterations` over `legs`, without episodes.
    fn legs_only(dts: Vec<f64>, iterations: Vec<usize>, legs: CalibrationSpec) -> ConvergenceSpec {
        ConvergenceSpec {
            dts,
            iterations,
            legs,
            world: None,
            episodes: 0,
            seed: 0,
        }
    }

    #[test]
    fn every_setting_runs_with_its_own_time_step_and_iterations() {
        let robot = crate::plants::full_body::tests::eels();
        let spec = legs_only(
            vec![0.02, 0.01],
            vec![2, 4],
            CalibrationSpec {
                legs: 2,
                leg_time: 4.0,
                seed: 3,
                ..Default::default()
            },
        );
        let rows = run_convergence(&robot, &spec, |_| {}).unwrap();
        assert_eq!(
            rows.iter().map(|r| (r.dt, r.iterations)).collect::<Vec<_>>(),
            [(0.02, 2), (0.02, 4), (0.01, 2), (0.01, 4)]
        );
        // The step really changes: 50 vs 100 physics steps per simulated second.
        assert_eq!(rows[0].steps_per_second, 50.0);
        assert_eq!(rows[2].steps_per_second, 100.0);
        // The iterations reach the solver: the same legs drift differently.
        assert_ne!(rows[2].along.to_bits(), rows[3].along.to_bits());
        // The roll hold keeps the straight snake upright at every setting (measured 0.020 rad
        // at 10 ms substeps, 0.0057 at 2.5 ms; without the hold and the roll torque the
        // integration error showed here first, 1.6 rad at 10 ms).
        assert!(
            rows[0].roll < 0.05 && rows[3].roll < 0.05,
            "roll {} at 10 ms substeps, {} at 2.5 ms",
            rows[0].roll,
            rows[3].roll
        );
        assert!(convergence_table(&rows).lines().count() == 5);
    }

    /// At Enceladus's gravity (0.113 m/s²) the light body's drift is the same at 5 ms and
    /// 2.5 ms solver substeps, because the controller asks the screws for no more than
    /// their grip. Asking for more (the controller before its grip limit) skids the body
    /// through the legs' turns, and these two settings then part: σ_rate 0.0025 against
    /// 0.0064 m/s in the 16-leg study, and here 0.0030 against 0.0022 m/s (checked with
    /// the limit taken out).
    #[test]
    fn at_low_gravity_the_drift_is_the_same_at_two_solver_substeps() {
        // The Earth-ice slip model everywhere (the study's), without the ground table.
        let robot = {
            let r = crate::plants::full_body::tests::eels();
            let mut params = r.params.clone();
            params.ground_drift = None;
            r.with_params(params).unwrap()
        };
        let legs = CalibrationSpec {
            legs: 8,
            leg_time: 40.0,
            gravity: 0.113,
            ..Default::default()
        };
        let spec = legs_only(vec![0.02], vec![4, 8], legs);
        let rows = run_convergence(&robot, &spec, |_| {}).unwrap();
        let (coarse, fine) = (&rows[0], &rows[1]);
        assert_eq!(
            (coarse.unstable_legs, fine.unstable_legs),
            (0, 0),
            "both rows over the same legs"
        );
        // Within 25 %: measured 0.0264 against 0.0329 m/s with the screws' roll torque
        // (within 12 % before it; 8 legs leave σ_rate a standard error of about 25 %).
        let close = |a: f64, b: f64| (a - b).abs() <= 0.25 * a.abs().max(b.abs());
        assert!(
            close(coarse.sigma_rate, fine.sigma_rate),
            "σ_rate {} vs {} m/s",
            coarse.sigma_rate,
            fine.sigma_rate
        );
        assert!(
            close(coarse.along, fine.along),
            "along-track {} vs {} m",
            coarse.along,
            fine.along
        );
        assert!(
            close(coarse.cross, fine.cross),
            "cross-track {} vs {} m",
            coarse.cross,
            fine.cross
        );
    }

    /// On flat ice the blind drift is the same at 2 and 32 solver iterations: the screw
    /// hulls' contacts move with the velocity the step's drive gives the hull, so the
    /// solver's friction does not drag on the acceleration by more the better it converges
    /// (measured: σ_rate 0.00432 / 0.00425 m/s at 2 / 32 iterations over 40 legs; with the
    /// start-of-step velocity 0.00433 / 0.00609, and over these 8 legs 0.00308 / 0.00675).
    #[test]
    fn on_flat_ice_the_drift_does_not_depend_on_the_solver_iterations() {
        let robot = crate::plants::full_body::tests::eels();
        let legs = CalibrationSpec {
            legs: 8,
            leg_time: 40.0,
            ..Default::default()
        };
        let rows = run_convergence(&robot, &legs_only(vec![0.02], vec![2, 32], legs), |_| {}).unwrap();
        let (coarse, fine) = (rows[0].sigma_rate, rows[1].sigma_rate);
        assert!(
            (coarse - fine).abs() < 0.08 * fine,
            "σ_rate {coarse} at 2 iterations vs {fine} m/s at 32"
        );
    }
}
