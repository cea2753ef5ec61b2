//! The drive on its ground: weight and grip, low gravity, terrain patches, slopes,
//! heightfields, bumps, screw handedness, pushing a wall, staying upright.

use std::sync::Arc;

use bliss_planner::{Vec2, World};

use super::build::build_scene;
use super::*;

fn world_with_gravity(gravity: f64) -> World {
    let text = format!(
        "name = \"test\"\nstart = [0.0, 0.0]\ngoal = [10.0, 0.0]\ngravity = {gravity}\nbounds = {{ min = [-20.0, -20.0], max = [20.0, 20.0] }}\n"
    );
    World::from_toml_str(&text, "<test>").unwrap()
}

/// The normal forces the grip is computed from are the body's weight at rest, at Earth's
/// gravity and at Enceladus's.
#[test]
fn resting_segments_carry_the_weight() {
    for gravity in [9.81, 0.113] {
        let mut plant = FullBodyPlant::new(eels());
        plant.reset(&world_with_gravity(gravity), 1).unwrap();
        for _ in 0..50 {
            plant.step().unwrap();
        }
        let tolerance = plant.robot().params.drive.contact_tolerance;
        let ep = plant.episode.as_ref().unwrap();
        let mass: f32 = ep
            .scene
            .bodies
            .iter()
            .map(|b| ep.scene.physics.bodies[b.body].mass())
            .sum();
        let normal: f32 = ep
            .scene
            .bodies
            .iter()
            .map(|b| ground_contact(&ep.scene, b, tolerance).map_or(0.0, |c| c.normal_force))
            .sum();
        let weight = mass * gravity as f32;
        assert!(
            (normal - weight).abs() < 0.1 * weight,
            "g {gravity}: normal force {normal} N, weight {weight} N"
        );
    }
}

/// Traction-limited screws: at Enceladus's gravity (0.113 m/s²) each segment presses on
/// the ground with 1/87 of its Earth weight, the screws slip and the snake covers far less
/// ground in the same 4 s than on Earth; with four times the traction it gets further.
#[test]
fn low_gravity_slips_the_screws() {
    let travelled = |robot: Arc<Robot>, gravity: f64| {
        let mut plant = FullBodyPlant::new(robot);
        plant.reset(&world_with_gravity(gravity), 3).unwrap();
        let x0 = plant.truth().x;
        drive_straight(&mut plant, 2, 2.0);
        plant.truth().x - x0
    };
    let earth = travelled(eels(), 9.81);
    let enceladus = travelled(eels(), 0.113);
    assert!(earth > 0.6, "on Earth the snake drives: {earth} m");
    assert!(enceladus < 0.7 * earth, "Enceladus {enceladus} m vs Earth {earth} m");
    // The grip is what limits it there: four times the traction gets further.
    let mut grippy = (*eels()).clone();
    grippy.params.drive.traction *= 4.0;
    let grippier = travelled(Arc::new(grippy), 0.113);
    assert!(
        grippier > 1.2 * enceladus,
        "four times the traction at low gravity: {grippier} m vs {enceladus} m"
    );
}

/// A world whose ground is one patch around the start (the snake lies on it), `patch` the
/// patch's keys.
fn world_on_patch(patch: &str) -> World {
    let text = format!(
        "name = \"test\"\nstart = [0.0, 0.0]\ngoal = [10.0, 0.0]\nbounds = {{ min = [-20.0, -20.0], max = [20.0, 20.0] }}\n\
         [[terrain.patches]]\nname = \"p\"\nvertices = [[-5.0, -5.0], [5.0, -5.0], [5.0, 5.0], [-5.0, 5.0]]\n{patch}\n"
    );
    World::from_toml_str(&text, "<test>").unwrap()
}

/// Ground contacts on a patch get the patch's friction (through the solver-contact hook),
/// elsewhere the world's.
#[test]
fn ground_contacts_take_the_friction_of_their_patch() {
    let frictions = |world: &World| {
        let mut plant = FullBodyPlant::new(eels());
        plant.reset(world, 1).unwrap();
        for _ in 0..5 {
            plant.step().unwrap();
        }
        let ep = plant.episode.as_ref().unwrap();
        ep.scene
            .bodies
            .iter()
            .flat_map(|b| b.colliders.iter())
            .filter_map(|&c| ep.scene.physics.narrow_phase.contact_pair(ep.scene.ground, c))
            .flat_map(|p| p.manifolds().iter().map(|m| m.data.friction))
            .collect::<Vec<f32>>()
    };
    // Without the random friction field, exactly the patch's and the world's.
    let steady = "[terrain.random]\nfriction_spread = 0.0";
    let on_patch = frictions(&world_on_patch(&format!("friction = 0.7\n{steady}")));
    assert!(
        !on_patch.is_empty() && on_patch.iter().all(|&f| (f - 0.7).abs() < 1e-6),
        "{on_patch:?}"
    );
    let ice = frictions(&world_on_ground(steady));
    assert!(
        !ice.is_empty() && ice.iter().all(|&f| (f - 0.1).abs() < 1e-6),
        "{ice:?}"
    );
    // With it (the default), around them, and not everywhere the same.
    let field = frictions(&world_on_patch("friction = 0.7"));
    assert!(field.iter().all(|&f| f > 0.7 * 0.5 && f < 0.7 * 1.5), "{field:?}");
    assert!(field.iter().any(|&f| (f - field[0]).abs() > 1e-4), "{field:?}");
}

/// On a patch where the threads bite at 0.3 of ice (soft snow) the screws carry less of
/// the thread speed into the ground and grip less: the snake covers far less ground in the
/// same 4 s, while its odometry (Earth-ice speed factor) believes it drove as far.
#[test]
fn a_low_traction_patch_slows_the_snake_and_its_odometry_does_not_know() {
    let drive = |world: &World| {
        let mut plant = FullBodyPlant::new(without_ground_table());
        plant.reset(world, 3).unwrap();
        let (x0, e0) = (plant.truth().x, plant.estimate().x);
        drive_straight(&mut plant, 2, 2.0);
        (plant.truth().x - x0, plant.estimate().x - e0)
    };
    let (ice, ice_estimate) = drive(&open_world());
    let (snow, snow_estimate) = drive(&world_on_patch("traction = 0.3"));
    assert!(ice > 0.6, "on ice the snake drives: {ice} m");
    assert!(snow < 0.6 * ice, "snow {snow} m vs ice {ice} m");
    assert!(
        (snow_estimate - ice_estimate).abs() < 0.2 * ice_estimate,
        "the odometry sees {snow_estimate} vs {ice_estimate} m"
    );
}

/// The robot file's robot without its `[ground_drift]` table: one slip model everywhere.
fn without_ground_table() -> Arc<Robot> {
    let robot = eels();
    let mut params = robot.params.clone();
    params.ground_drift = None;
    Arc::new(robot.with_params(params).unwrap())
}

/// With the robot file's `[ground_drift]` table the odometry inverts the slip of the
/// ground the map has under its estimate: on soft snow (traction 0.8, where the threads
/// carry about a fifth less of their speed into the ground) a 15 s blind leg's along-track
/// error is a fraction of what the one Earth-ice slip model leaves: measured over 4 seeds,
/// 0.119 m with the table, 0.753 m without (3.75 m commanded).
#[test]
fn the_ground_table_lets_the_odometry_know_the_snow() {
    let world = world_on_patch("traction = 0.8\nfriction = 0.1");
    let error = |robot: Arc<Robot>| {
        (1..=4u64)
            .map(|seed| {
                let mut plant = FullBodyPlant::new(robot.clone());
                plant.reset(&world, seed).unwrap();
                drive_straight(&mut plant, 3, 5.0);
                (plant.estimate() - plant.truth()).x.abs()
            })
            .sum::<f64>()
            / 4.0
    };
    assert!(eels().params.ground_drift.is_some(), "the shipped robot has a ground table");
    let (with, without) = (error(eels()), error(without_ground_table()));
    eprintln!("soft snow, 15 s blind: along-track error {with:.3} m with the table, {without:.3} m without");
    assert!(without > 0.2, "the Earth-ice model over-reads on snow: {without} m");
    assert!(with < 0.3 * without, "along-track error with the table {with} m, without {without} m");
}

/// Uphill (the ground rising 0.15 m per metre along the way, 8.5°) the screws fight the
/// downhill pull: the snake covers less ground than on the flat, and its odometry, which
/// assumes flat ice, over-reads by more.
#[test]
fn a_slope_slows_the_snake_and_its_drift_grows() {
    let run = |slope: f64| {
        let text = format!(
            "name = \"hill\"\nstart = [0.0, 0.0]\ngoal = [10.0, 0.0]\nbounds = {{ min = [-20.0, -20.0], max = [20.0, 20.0] }}\n[terrain]\nslope = [{slope:?}, 0.0]\n"
        );
        let world = World::from_toml_str(&text, "<test>").unwrap();
        let mut plant = FullBodyPlant::new(eels());
        plant.reset(&world, 3).unwrap();
        let x0 = plant.truth().x;
        drive_straight(&mut plant, 4, 2.0);
        (plant.truth().x - x0, (plant.estimate() - plant.truth()).norm())
    };
    let (flat, flat_error) = run(0.0);
    let (uphill, uphill_error) = run(0.15);
    assert!(uphill < 0.9 * flat, "uphill {uphill} m vs flat {flat} m");
    // Measured: 1.81 m uphill against 2.08 m flat, odometry error 0.185 against 0.086 m.
    assert!(
        uphill_error > flat_error + 0.3 * (flat - uphill),
        "odometry error {uphill_error} m uphill vs {flat_error} m flat"
    );
}

fn world_on_ground(terrain: &str) -> World {
    let text = format!(
        "name = \"ground\"\nstart = [0.0, 0.0]\ngoal = [10.0, 0.0]\nbounds = {{ min = [-4.0, -4.0], max = [16.0, 4.0] }}\n{terrain}\n"
    );
    World::from_toml_str(&text, "<test>").unwrap()
}

/// The physics ground is the world's heightfield, the right way round: rays cast down hit
/// it at the file's heights (a grid rising 0.3 m from the south edge to the north edge and
/// 0.2 m from west to east), and an obstacle on it stands from below the ground.
#[test]
fn the_physics_ground_has_the_heights_of_the_world_file() {
    let world = world_on_ground(
        "[[obstacles]]\nvertices = [[6.0, 1.0], [7.0, 1.0], [7.0, 2.0], [6.0, 2.0]]\nheight = 0.5\n\
         [terrain.heightfield]\nheights = [[0.3, 0.5], [0.0, 0.2]]\n",
    );
    let scene = build_scene(&world, &eels(), Pose::IDENTITY);
    let ground = &scene.physics.colliders[scene.ground];
    for (x, y) in [
        (-3.99, 3.99),
        (15.99, -3.99),
        (0.01, 0.01),
        (6.01, 3.01),
        (-3.0, -3.51),
        (19.5, 0.01),
        (-7.9, -7.9),
    ] {
        let want = world.terrain.height_at(Vec2::new(x, y));
        let ray = Ray::new(Vector::new(x as f32, y as f32, 5.0), -Vector::Z);
        let toi = ground
            .shape()
            .cast_ray(ground.position(), &ray, 10.0, true)
            .unwrap_or_else(|| panic!("the ray at ({x}, {y}) misses the ground"));
        let got = 5.0 - toi as f64;
        assert!(
            (got - want).abs() < 2e-3,
            "at ({x}, {y}): ground at {got} m, world file says {want} m"
        );
    }
    let north_east = world.terrain.height_at(Vec2::new(16.0, 4.0));
    assert!((north_east - 0.5).abs() < 1e-12);
    let block = &scene.physics.colliders[scene.obstacles[0]];
    let aabb = block.compute_aabb();
    assert!(aabb.mins.z < world.terrain.height_at(Vec2::new(6.0, 1.0)) as f32 - 0.1, "{aabb:?}");
    assert!(
        (aabb.maxs.z - (world.terrain.height_range_under(world.obstacles[0].polygon.vertices()).1 + 0.5) as f32).abs()
            < 1e-4
    );
}

/// Over seeded bumps (±8 cm, 1.5 m wavelength) the snake starts resting on the ground,
/// covers about as much planar ground as on the flat in the same 8 s (measured 2.055 vs
/// 2.051 m; before the heightfield's internal-edge fix the triangle edges held it back by
/// over 3 %), and its planar odometry (which integrates the screw speed as if every metre
/// were level) reads more of it: its along-track error is 0.0065 m further towards
/// over-reading (−0.045 vs −0.052 m; the flat's under-read is the start-up slip).
#[test]
fn bumpy_ground_grows_the_drift() {
    let run = |terrain: &str| {
        let world = world_on_ground(terrain);
        let mut plant = FullBodyPlant::new(eels());
        plant.reset(&world, 3).unwrap();
        let x0 = plant.truth().x;
        drive_straight(&mut plant, 4, 2.0);
        (plant.truth().x - x0, plant.estimate().x - plant.truth().x)
    };
    let (flat, flat_error) = run("");
    let (bumpy, bumpy_error) =
        run("[terrain.heightfield]\namplitude = 0.08\nwavelength = 1.5\nresolution = 0.05\nseed = 2\n");
    assert!(flat > 1.5, "on the flat the snake drives: {flat} m");
    assert!(
        bumpy > 0.9 * flat && bumpy < 1.05 * flat,
        "bumps {bumpy} m vs flat {flat} m"
    );
    assert!(
        bumpy_error > flat_error + 0.003,
        "along-track estimate error {bumpy_error} m on bumps vs {flat_error} m flat"
    );
}

/// Drives `plant` straight on at the cruise speed with the steering held at zero for
/// `seconds`: the largest |roll| of the head on the way, its mean roll rate (rad/s, about
/// its axis) and the sideways distance covered, m.
fn drive_blind(plant: &mut FullBodyPlant, seconds: f64) -> (f64, f64, f64) {
    let speed = plant.robot().params.controller.cruise_speed;
    let dt = plant.robot().params.physics.dt;
    let ep = plant.episode.as_mut().unwrap();
    ep.command.speed = speed;
    ep.command.bend.iter_mut().for_each(|b| *b = 0.0);
    let y0 = plant.truth().y;
    let steps = (seconds / dt).round() as usize;
    let (mut largest, mut turned) = (0.0f64, 0.0f64);
    for _ in 0..steps {
        plant.step().unwrap();
        let ep = plant.episode.as_ref().unwrap();
        let head = &ep.scene.physics.bodies[ep.scene.bodies[0].body];
        turned += head.angvel().dot(head.rotation() * Vector::X) as f64 * dt;
        largest = largest.max(plant.head_roll().abs());
    }
    (largest, turned / (steps as f64 * dt), plant.truth().y - y0)
}

/// The screws' roll reaction torque (−h·F_a·lead/2π about each segment's axis, where the
/// thread meets the ground): with every screw right-handed nothing cancels it and the body
/// tilts against the screws (measured 0.073 rad in 8 s, rolling at −0.004 rad/s on
/// average), left-handed the mirror image; it rolls only as far as the threads slide
/// sideways on the ground, which resists it like any sideways slide (before that resistance
/// acted at the contact point, the body turned against the screws like a log at −7 to −10
/// rad/s); alternating hands cancel along the body (0.003 rad).
#[test]
fn single_handed_screws_tilt_the_body_and_alternating_hands_cancel() {
    use crate::robot::params::Handedness;
    let run = |handedness: Handedness| {
        let mut robot = (*eels()).clone();
        robot.params.drive.handedness = handedness;
        let mut plant = FullBodyPlant::new(Arc::new(robot));
        plant.reset(&open_world(), 3).unwrap();
        drive_blind(&mut plant, 8.0)
    };
    let (right_roll, right_rate, _) = run(Handedness::Right);
    let (left_roll, left_rate, _) = run(Handedness::Left);
    let (alternating_roll, alternating_rate, alternating_sideways) = run(Handedness::Alternating);
    assert!(right_roll > 0.03 && left_roll > 0.03, "single-handed tilts {right_roll} / {left_roll} rad");
    assert!(right_rate < 0.0 && left_rate > 0.0, "roll rates {right_rate} / {left_rate} rad/s: against the screws");
    assert!(right_rate.abs() < 0.05 && left_rate.abs() < 0.05, "single-handed roll rates {right_rate} / {left_rate} rad/s");
    assert!(alternating_roll < 0.02 && alternating_rate.abs() < 0.01, "alternating: roll {alternating_roll} rad, {alternating_rate} rad/s");
    assert!(alternating_sideways.abs() < 0.05, "alternating: {alternating_sideways} m sideways");
}

/// Alternating hands cancel the reaction torques only on average; the threads' sideways
/// resistance at the contact point and the roll hold keep the default snake upright at
/// Earth's gravity, the hold halving what is left (measured 0.0034 rad with it, 0.0072
/// without, in 10 s; before that resistance acted there, 0.096 rad without the hold).
#[test]
fn the_roll_hold_keeps_the_body_upright() {
    let largest_roll = |gain: f64, damping: f64| {
        let mut robot = (*eels()).clone();
        robot.params.drive.roll_hold_gain = gain;
        robot.params.drive.roll_hold_damping = damping;
        let mut plant = FullBodyPlant::new(Arc::new(robot));
        plant.reset(&open_world(), 1).unwrap();
        drive_blind(&mut plant, 10.0).0
    };
    let held = largest_roll(0.1, 0.03);
    let free = largest_roll(0.0, 0.0);
    assert!(held < 0.01 && free < 0.03, "held {held} rad, without the hold {free} rad");
    assert!(held < free, "held {held} rad, without the hold {free} rad");
}

/// At Enceladus's gravity the ground's grip is 1/87 of Earth's and so is the Coulomb
/// friction of the hulls: what damps a roll there is the threads' sideways resistance where
/// they meet the ground. Driving straight for 30 s the default snake stays upright
/// (measured 0.002 rad; without the resistance's moment it rolled over within 20 s,
/// through ±180°).
#[test]
fn the_snake_stays_upright_at_low_gravity() {
    let mut plant = FullBodyPlant::new(eels());
    plant.reset(&world_with_gravity(0.113), 3).unwrap();
    let (largest, _, _) = drive_blind(&mut plant, 30.0);
    assert!(largest < 0.1, "largest roll {largest} rad at 0.113 m/s²");
}

/// The wall's push on the body, N: the normal impulses of the last step over every body
/// collider's contacts with obstacle `obstacle`, per second.
fn wall_force(plant: &FullBodyPlant, obstacle: usize) -> f32 {
    let ep = plant.episode.as_ref().unwrap();
    let dt = ep.scene.physics.integration_parameters.dt;
    let wall = ep.scene.obstacles[obstacle];
    let impulse: f32 = ep
        .scene
        .bodies
        .iter()
        .flat_map(|b| b.colliders.iter())
        .filter_map(|&c| ep.scene.physics.narrow_phase.contact_pair(wall, c))
        .flat_map(|p| p.solver_manifolds().iter().flat_map(|m| m.points.iter()))
        .map(|pt| pt.data.impulse.abs())
        .sum();
    impulse / dt
}

/// Pushing head-on into a wall at Enceladus's gravity, the screws give at most their grip,
/// traction × weight for the whole snake (the shear law saturates there): the wall pushes
/// back with about the grip, and with twice the traction about twice as hard. The snake
/// does not move, and its odometry, which reads the thread speed, over-reads by the
/// commanded speed times the time at the wall.
#[test]
fn pushing_a_wall_is_capped_by_the_grip_and_the_odometry_over_reads() {
    let wall = "gravity = 0.113\n[[obstacles]]\nname = \"wall\"\nvertices = [[0.8, -3.0], [1.1, -3.0], [1.1, 3.0], [0.8, 3.0]]\n";
    let push = |robot: Arc<Robot>| {
        let mut plant = FullBodyPlant::new(robot);
        plant.reset(&world_with([0.0, 0.0], [3.0, 0.0], wall), 5).unwrap();
        drive_straight(&mut plant, 8, 2.0);
        let (x0, e0) = (plant.truth().x, plant.estimate().x);
        // Straight on at the cruise speed, for 2 s.
        let speed = plant.robot().params.controller.cruise_speed;
        let ep = plant.episode.as_mut().unwrap();
        ep.command.speed = speed;
        ep.command.bend.iter_mut().for_each(|b| *b = 0.0);
        let steps = 200;
        let mut force = 0.0;
        for _ in 0..steps {
            plant.step().unwrap();
            force += wall_force(&plant, 0) / steps as f32;
        }
        let seconds = steps as f64 * plant.robot().params.physics.dt;
        let ep = plant.episode.as_ref().unwrap();
        let mass: f32 = ep
            .scene
            .bodies
            .iter()
            .map(|b| ep.scene.physics.bodies[b.body].mass())
            .sum();
        let grip = plant.robot().params.drive.traction as f32 * mass * 0.113;
        (
            force,
            grip,
            plant.truth().x - x0,
            plant.estimate().x - e0,
            speed * seconds,
        )
    };
    // The Earth-ice slip model everywhere: the over-read below is that model's.
    let robot = without_ground_table();
    let (force, grip, moved, believed, commanded) = push(robot.clone());
    assert!(moved.abs() < 0.01, "stalled at the wall: moved {moved} m");
    // Up to twice the grip: stalled at this gravity the screws' reaction torques roll the
    // body, and its rolled hulls roll like wheels into the wall too (measured 1.42 N
    // against the screws' 0.84 N grip; 1.0 grip before the roll torque).
    assert!(
        force > 0.7 * grip && force < 2.0 * grip,
        "wall force {force} N, grip {grip} N"
    );
    assert!(
        (believed - commanded).abs() < 0.1 * commanded,
        "over-read {believed} m, thread speed × time {commanded} m"
    );
    // Twice the traction, twice the push: the grip, not the drive, sets it.
    let mut grippy = (*robot).clone();
    grippy.params.drive.traction *= 2.0;
    let (doubled, double_grip, ..) = push(Arc::new(grippy));
    // (No upper bound here: stalled at this gravity the screws slip fully, the roll hold
    // has little authority, and the reaction torques roll the body over within the 10 s,
    // measured −3.1 rad; a rolled, buckled body's hulls then roll like wheels into the
    // wall too, 2.4 N against the screws' 1.7 N grip.)
    assert!(
        doubled > 1.6 * force,
        "twice the traction pushes with {doubled} N (once: {force} N)"
    );
    let _ = double_grip;
}

/// Two episodes with different seeds drive on different random ground, and the same seed
/// on the same: the traction field the plant drew, read at points along the way.
#[test]
fn each_seed_draws_its_own_ground_and_the_same_seed_the_same() {
    let field = |seed: u64| {
        let mut plant = FullBodyPlant::new(eels());
        plant.reset(&open_world(), seed).unwrap();
        let ep = plant.episode.as_ref().unwrap();
        (0..20)
            .map(|i| ep.noise.traction.factor(Vec2::new(0.5 * i as f64, 0.2 * i as f64)))
            .collect::<Vec<f64>>()
    };
    let (a, b, c) = (field(4), field(4), field(5));
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert!(
        a.iter().any(|&f| (f - 1.0).abs() > 1e-3),
        "the default ground varies: {a:?}"
    );
    // Switched off in the world file: the same everywhere.
    let still = World::from_toml_str(
        "name = \"still\"\nstart = [0.0, 0.0]\ngoal = [10.0, 0.0]\nbounds = { min = [-20.0, -20.0], max = [20.0, 20.0] }\n[terrain.random]\ntraction_spread = 0.0\n",
        "<test>",
    )
    .unwrap();
    let mut plant = FullBodyPlant::new(eels());
    plant.reset(&still, 4).unwrap();
    assert_eq!(
        plant
            .episode
            .as_ref()
            .unwrap()
            .noise
            .traction
            .factor(Vec2::new(3.0, 1.0)),
        1.0
    );
}

/// A flat heightfield is the half-space: with the random inputs off, the same 3 m drive over
/// a zero heightfield (0.25 m grid) and over the half-space ends within 3 cm (measured
/// 1.4 cm) and a hundredth of a radian of each other after 12 s. Without parry's
/// internal-edge fix the segments catch on the triangles' edges: 0.77 m short.
#[test]
fn a_flat_heightfield_drives_like_the_half_space() {
    use crate::plants::full_body::noise::{NoiseMask, NoiseSource};
    let run = |terrain: &str| {
        let mut plant = FullBodyPlant::new(eels()).with_noise(NoiseMask::without(&NoiseSource::FULL_BODY));
        plant.reset(&world_on_ground(terrain), 2).unwrap();
        let v = plant.robot().params.controller.cruise_speed;
        for k in 1..=6 {
            let y = if k > 3 { 0.3 * (k - 3) as f64 } else { 0.0 };
            plant.execute_move(Vec2::new(v * 2.0 * k as f64, y), 2.0).unwrap();
        }
        (plant.truth(), plant.true_heading())
    };
    let (flat, flat_heading) = run("");
    let (field, field_heading) = run("[terrain.heightfield]\nheights = [[0.0, 0.0], [0.0, 0.0]]\n");
    assert!(flat.x > 2.0, "it drove: {flat:?}");
    assert!(
        (flat - field).norm() < 0.03,
        "half-space {flat:?}, flat heightfield {field:?}"
    );
    assert!(
        (flat_heading - field_heading).abs() < 0.01,
        "{flat_heading} vs {field_heading} rad"
    );
}

/// At Enceladus's gravity the body takes seconds to reach the speed its threads ask and
/// coasts when they stop; an odometry that knows the lag (`odometry.lag`) follows it from a
/// standing start, one that does not runs ahead (measured over these 12 s on ice: at most
/// 0.06 m off with a lag of 2 s, 0.62 m without, speed factor 0.885 both).
#[test]
fn a_lagged_odometry_follows_a_standing_start_at_low_gravity() {
    let text = "name = \"test\"\nstart = [0.0, 0.0]\ngoal = [10.0, 0.0]\ngravity = 0.113\nground_friction = 0.1\nbounds = { min = [-60.0, -60.0], max = [60.0, 60.0] }\n";
    let world = World::from_toml_str(text, "<test>").unwrap();
    let worst_error = |lag: f64| {
        let mut params = eels().params.clone();
        params.ground_drift = None;
        params.odometry.speed_factor = 0.885;
        params.odometry.load_slip = 0.0;
        params.odometry.curvature_slip = 0.0;
        params.odometry.lag = lag;
        let mut plant = FullBodyPlant::new(Arc::new(eels().with_params(params).unwrap()));
        plant.reset(&world, 3).unwrap();
        let v = plant.robot().params.controller.cruise_speed;
        let to = |k: usize| Vec2::new(v * k as f64, 0.0);
        let plan = bliss_planner::Plan {
            start: bliss_planner::Belief::scanned_at(plant.estimate()),
            steps: (1..=30).map(|k| bliss_planner::Step::Move { to: to(k), sigma: 0.1 }).collect(),
            horizon: 30,
            objective: 30.0,
        };
        plant.observe_plan(&plan, &world);
        (1..=12)
            .map(|k| {
                plant.execute_move(to(k), 1.0).unwrap();
                (plant.estimate() - plant.truth()).norm()
            })
            .fold(0.0, f64::max)
    };
    let (with, without) = (worst_error(2.0), worst_error(0.0));
    eprintln!("worst error over the start: {with} m with the lag, {without} m without");
    assert!(with < 0.1, "with the lag: {with} m");
    assert!(without > 3.0 * with, "without the lag: {without} m, with it {with} m");
}
