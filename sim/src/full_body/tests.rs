use std::path::Path;
use std::sync::Arc;

use bliss_planner::{Vec2, World};

use super::*;

pub(crate) fn eels() -> Arc<Robot> {
    let p = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/eels.toml"));
    Arc::new(Robot::load(p).unwrap())
}

pub(crate) fn open_world(start: [f64; 2], goal: [f64; 2]) -> World {
    let text = format!(
        "name = \"open\"\nstart = {start:?}\ngoal = {goal:?}\nbounds = {{ min = [-20.0, -20.0], max = [20.0, 20.0] }}\n"
    );
    World::from_toml_str(&text, "<test>").unwrap()
}

#[test]
fn drives_straight_at_about_the_cruise_speed() {
    let robot = eels();
    let mut plant = FullBodyPlant::new(robot.clone());
    let world = open_world([0.0, 0.0], [10.0, 0.0]);
    plant.reset(&world, 1).unwrap();
    let t = 2.0;
    let v = robot.params.controller.cruise_speed;
    let mut moved = 0.0;
    for k in 1..=10 {
        let to = Vec2::new(v * t * k as f64, 0.0);
        plant.execute_move(to, t).unwrap();
        moved = plant.truth().x;
        eprintln!(
            "t {:>4.1} truth ({:.3}, {:.3}) est ({:.3}, {:.3}) heading {:.3} z_sensor {:.3}",
            t * k as f64,
            plant.truth().x,
            plant.truth().y,
            plant.estimate().x,
            plant.estimate().y,
            plant.true_heading(),
            plant.sensor_height()
        );
    }
    let speed = moved / (10.0 * t);
    assert!(speed > 0.8 * v && speed < 1.2 * v, "speed {speed}");
    let s = plant.physics_stats().unwrap();
    eprintln!("steps {} rtf {:.0}", s.steps, s.real_time_factor());
}
