//! Physics benchmark: how many simulated seconds per wall second the full-body plant runs
//! on one core while the snake drives along the ground and pushes into a wall (contacts
//! with the ground and an obstacle on every step of the second half).

use std::sync::Arc;
use std::time::Instant;

use bliss_planner::World;
use serde::Serialize;

use crate::plants::full_body::FullBodyPlant;
use crate::plants::{Plant, PlantError};
use crate::robot::Robot;

/// One benchmark repeat.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PhysicsBenchRow {
    pub repeat: usize,
    pub simulated: f64,
    /// Wall time of the whole episode part (physics, drive, controller, odometry, monitor), s.
    pub wall: f64,
    pub steps: u64,
    /// Steps of the moves during which the body touched the wall (a move's steps count
    /// whole when it touched at any time).
    pub contact_steps: u64,
}

impl PhysicsBenchRow {
    pub fn real_time_factor(&self) -> f64 {
        self.simulated / self.wall
    }
    pub fn micros_per_step(&self) -> f64 {
        self.wall / self.steps as f64 * 1e6
    }
}

/// The ground the benchmark drives on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchGround {
    /// Flat ice (a half-space).
    Flat,
    /// Seeded bumps as in worlds/dunes.toml (±6 cm, 2.5 m wavelength, 0.25 m grid), a rapier
    /// heightfield.
    Bumps,
}

/// The benchmark world: open ground with a long wall 1.5 m ahead of the start, at an angle.
pub fn bench_world(ground: BenchGround) -> World {
    let bumps = "[terrain.heightfield]\namplitude = 0.06\nwavelength = 2.5\nresolution = 0.25\nseed = 3\n";
    let text = format!(
        "{}{}",
        BENCH_WORLD,
        if ground == BenchGround::Bumps { bumps } else { "" }
    );
    World::from_toml_str(&text, "<physics-bench>").expect("valid bench world")
}

const BENCH_WORLD: &str = r#"
name = "physics-bench"
description = "A wall across the path, hit at about 20° so the snake slides along it"
start = [0.0, 0.0]
goal = [8.0, 3.0]
bounds = { min = [-5.0, -10.0], max = [10.0, 10.0] }
[[obstacles]]
name = "wall"
vertices = [[1.5, -6.0], [1.8, -6.0], [1.8, 6.0], [1.5, 6.0]]
height = 0.5
"#;

/// Runs `repeats` episodes of `seconds` simulated time each.
pub fn run_physics_bench(
    robot: Arc<Robot>,
    ground: BenchGround,
    seconds: f64,
    repeats: usize,
) -> Result<Vec<PhysicsBenchRow>, PlantError> {
    let world = bench_world(ground);
    let step = 1.0;
    let mut rows = Vec::new();
    for repeat in 1..=repeats {
        let mut plant = FullBodyPlant::new(robot.clone());
        plant.reset(&world, repeat as u64)?;
        let start_steps = plant.physics_stats().map_or(0, |s| s.steps);
        let t0 = Instant::now();
        let mut contact_steps = 0;
        let n = (seconds / step).ceil() as usize;
        let v = robot.params.controller.cruise_speed;
        let dir = (world.goal - world.start) * (1.0 / (world.goal - world.start).norm());
        for k in 1..=n {
            // Waypoints run on towards the goal, through the wall: the controller keeps pushing.
            let to = world.start + dir * (v * step * k as f64);
            let r = plant.execute_move(to, step)?;
            if r.min_clearance <= 1e-3 {
                contact_steps += (step / robot.params.physics.dt) as u64;
            }
        }
        let wall = t0.elapsed().as_secs_f64();
        let steps = plant.physics_stats().map_or(0, |s| s.steps) - start_steps;
        rows.push(PhysicsBenchRow {
            repeat,
            simulated: steps as f64 * robot.params.physics.dt,
            wall,
            steps,
            contact_steps,
        });
    }
    Ok(rows)
}

/// The benchmark as a text table.
pub fn physics_bench_table(robot: &Robot, ground: BenchGround, rows: &[PhysicsBenchRow]) -> String {
    let mut s = format!(
        "full-body physics, {} ({} bodies, {} junctions), dt = {} s, 1 thread, {} ground\n",
        robot.name,
        robot.model.bodies.len(),
        robot.model.junctions.len(),
        robot.params.physics.dt,
        match ground {
            BenchGround::Flat => "flat",
            BenchGround::Bumps => "bumpy (heightfield)",
        }
    );
    s.push_str("repeat  simulated s    wall s   steps   µs/step  × real time  steps in moves touching the wall\n");
    for r in rows {
        s.push_str(&format!(
            "{:>6} {:>12.1} {:>9.3} {:>7} {:>9.1} {:>12.0} {:>32}\n",
            r.repeat,
            r.simulated,
            r.wall,
            r.steps,
            r.micros_per_step(),
            r.real_time_factor(),
            r.contact_steps
        ));
    }
    let mut f: Vec<f64> = rows.iter().map(|r| r.real_time_factor()).collect();
    f.sort_by(f64::total_cmp);
    if !f.is_empty() {
        s.push_str(&format!("median × real time: {:.0}\n", f[f.len() / 2]));
    }
    s
}
