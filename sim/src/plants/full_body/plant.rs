//! The full body as the episode loop sees it: [`Plant`] for [`FullBodyPlant`] (reset to
//! a world, execute a move or a scan, report truth, estimate and physics statistics).

use self::build::{build_scene, placement_on};
use self::controller::{Command, TrackingController};
use self::monitor::ContactMonitor;
use self::noise::{EpisodeNoise, NoiseLevels};
use self::odometry::Odometry;
use super::*;
use crate::plants::{MoveResult, PhysicsStats, Plant, PlantError, ScanResult};
use bliss_planner::{Plan, Step, Vec2, World};

impl Plant for FullBodyPlant {
    fn name(&self) -> &'static str {
        "full-body"
    }

    fn set_collision_distance(&mut self, distance: f64) {
        self.collision_distance = distance;
    }

    fn reset(&mut self, world: &World, seed: u64) -> Result<(), PlantError> {
        let robot = self.robot.clone();
        let to_goal = world.goal - world.start;
        let heading = to_goal.y.atan2(to_goal.x);
        let place = placement_on(world, &robot, world.start, heading);
        let noise = EpisodeNoise::new(
            seed,
            NoiseLevels {
                efficiency_spread: robot.params.drive.efficiency_spread,
                gyro_bias: robot.params.odometry.gyro_bias,
                ground: world.terrain.random,
            },
            self.noise_mask,
            &self.noise_tilt.for_episode(seed),
        );
        let mut scene = build_scene(world, &robot, place);
        scene.hooks.friction_field = noise.friction.clone();
        // The body must start clear of every obstacle (the world only checks the point).
        let mut monitor = ContactMonitor::new(self.collision_distance);
        monitor.measure_clearance(&scene);
        let clearance = monitor.take_clearance();
        if clearance <= 0.0 {
            return Err(PlantError::InvalidStart(format!(
                "the body laid out behind the start {:?} (heading {:.1}° towards the goal) overlaps an obstacle",
                [world.start.x, world.start.y],
                heading.to_degrees()
            )));
        }
        let odometry = Odometry::new(
            robot.odometry_by_ground(world)[ground_index(world, world.start)].clone(),
            world.start,
            heading,
            noise.gyro_bias,
        );
        let limits = robot
            .model
            .junctions
            .iter()
            .map(|j| j.yaw.map_or(0.0, |a| a.limits[0].abs().min(a.limits[1].abs()) as f64))
            .collect();
        // The grip: traction × the gravity pressing the body onto the ground.
        let pressing = world.terrain.gravity_along_ground(world.gravity)[2].abs();
        let grip = robot.params.controller.grip_use * robot.params.drive.traction * pressing;
        let controller = TrackingController::new(
            robot.params.controller.clone(),
            self.spacing,
            limits,
            Self::top_odometry_speed(&robot),
        )
        .with_grip(grip, robot.params.physics.dt);
        let n = robot.model.junctions.len();
        self.stats = PhysicsStats::default();
        self.tally = None;
        self.episode = Some(Episode {
            odometry_by_ground: robot.odometry_by_ground(world),
            ground: ground_index(world, world.start),
            world: world.clone(),
            scene,
            odometry,
            controller,
            monitor,
            noise,
            time: 0.0,
            lift: vec![0.0; n],
            command: Command {
                speed: 0.0,
                bend: vec![0.0; n],
                curvature: 0.0,
            },
            steps_since_clearance: 0,
            next_log_time: 0.0,
            pending: Vec::new(),
            servo_targets: vec![[0.0; 2]; n],
        });
        if let Some(log) = &mut self.log {
            log.world(world, seed);
        }
        // Let the body settle onto the ground before the first plan.
        let settle = (0.5 / robot.params.physics.dt).ceil() as usize;
        let zero = vec![0.0; n];
        let log = self.log.take();
        let settled = self.ramp_lift(settle, &zero, &zero);
        self.log = log;
        let hits = settled?;
        let ep = self.episode.as_mut().unwrap();
        ep.pending = hits;
        ep.time = 0.0;
        ep.next_log_time = 0.0;
        let truth = self.truth();
        let heading = self.true_heading();
        let ep = self.episode.as_mut().unwrap();
        ep.odometry.reset(truth, heading);
        ep.monitor.take_clearance();
        self.log_tick(true);
        Ok(())
    }

    fn observe_plan(&mut self, plan: &Plan, world: &World) {
        let ep = self.episode.as_mut().expect("reset first");
        let mut points = vec![plan.start.position];
        for s in &plan.steps {
            match s {
                Step::Move { to, .. } => points.push(*to),
                Step::Scan => break,
            }
        }
        ep.controller.set_path(points);
        let time = ep.time;
        if let Some(log) = &mut self.log {
            log.plan(time, plan, world);
        }
    }

    fn execute_move(&mut self, to: Vec2, duration: f64) -> Result<MoveResult, PlantError> {
        let dt = self.robot.params.physics.dt;
        let n = (duration / dt).round().max(1.0) as usize;
        {
            let ep = self.episode.as_mut().expect("reset first");
            let from = ep.odometry.position;
            ep.controller.set_target(from, to, duration);
        }
        let mut collisions = std::mem::take(&mut self.episode.as_mut().unwrap().pending);
        let mut tracking_error = 0.0f64;
        for k in 0..n {
            let ep = self.episode.as_mut().unwrap();
            let time_left = (n - k) as f64 * dt;
            let (p, h, motion) = (ep.odometry.position, ep.odometry.heading, ep.odometry.motion());
            ep.command = ep.controller.command(p, h, time_left, motion);
            collisions.extend(self.step()?);
            let ep = self.episode.as_mut().unwrap();
            tracking_error = tracking_error.max(ep.controller.cross_track(ep.odometry.position));
        }
        let ep = self.episode.as_mut().unwrap();
        ep.monitor.measure_clearance(&ep.scene);
        Ok(MoveResult {
            collisions,
            min_clearance: ep.monitor.take_clearance(),
            tracking_error,
        })
    }

    fn execute_scan(&mut self, duration: f64) -> Result<ScanResult, PlantError> {
        let robot = self.robot.clone();
        let dt = robot.params.physics.dt;
        let sp = &robot.params.scan;
        let raise = sp.raise_time.min(duration / 2.0);
        let n_raise = (raise / dt).round() as usize;
        let zero = vec![0.0; robot.model.junctions.len()];
        let up = sp.raise_angles.clone();
        // A body that the odometry believes still coasts (its lag) first comes to rest.
        let mut hits = Vec::new();
        let lag = self.ep().odometry.motion().lag;
        let most = (10.0 * lag / dt).ceil() as usize;
        for _ in 0..most {
            if self.ep().odometry.ground_speed <= sp.rest_speed {
                break;
            }
            hits.extend(self.ramp_lift(1, &zero, &zero)?);
        }
        hits.extend(self.ramp_lift(n_raise, &zero, &up)?);
        let hold = (duration - 2.0 * n_raise as f64 * dt).max(0.0);
        if sp.simulate_hold {
            let n_hold = (hold / dt).round() as usize;
            hits.extend(self.ramp_lift(n_hold, &up, &up)?);
        } else {
            let ep = self.episode.as_mut().unwrap();
            ep.odometry.coast(hold);
            ep.time += hold;
            ep.next_log_time = ep.time;
        }
        let ep = self.episode.as_mut().unwrap();
        let [nx, ny, nh] = ep.noise.scan_fix();
        hits.extend(self.ramp_lift(n_raise, &up, &zero)?);
        // The fix: truth plus scan noise, position and heading, of the pose after the head
        // is lowered (where the next move starts: the lowering's head motion is known from
        // the joints, so the fix is carried to it).
        let truth = self.truth();
        let heading = self.true_heading();
        let ep = self.episode.as_mut().unwrap();
        let measured = truth + Vec2::new(nx, ny) * sp.position_sigma;
        ep.odometry.reset(measured, heading + nh * sp.heading_sigma);
        ep.controller.clear_path();
        let time = ep.time;
        if let Some(log) = &mut self.log {
            log.scan(time, measured, truth);
        }
        let ep = self.episode.as_mut().unwrap();
        ep.monitor.measure_clearance(&ep.scene);
        Ok(ScanResult {
            measured: self.estimate(),
            collisions: hits,
            min_clearance: self.episode.as_mut().unwrap().monitor.take_clearance(),
        })
    }

    fn estimate(&self) -> Vec2 {
        self.ep().odometry.position
    }

    fn heading(&self) -> Option<f64> {
        self.episode.as_ref().map(|ep| ep.odometry.heading)
    }

    /// The controller bends the head junction by curvature × junction spacing, within the
    /// yaw limit, and the body follows: the tightest curve is spacing / the smallest yaw
    /// limit of the junctions that can yaw.
    fn turning_radius(&self) -> Option<f64> {
        turning_radius(&self.robot, self.spacing)
    }

    fn outline(&self) -> Vec<Vec<Vec2>> {
        self.episode
            .as_ref()
            .map_or_else(Vec::new, |ep| outline::footprint(&self.robot, &ep.scene))
    }

    fn truth(&self) -> Vec2 {
        let ep = self.ep();
        let p = ep.scene.physics.bodies[ep.scene.bodies[0].body].translation();
        Vec2::new(p.x as f64, p.y as f64)
    }

    fn noise(&self) -> Option<noise::NoiseRecord> {
        self.episode.as_ref().map(|ep| ep.noise.record())
    }

    fn physics_stats(&self) -> Option<PhysicsStats> {
        Some(self.stats)
    }

    fn set_noise_tilt(&mut self, tilt: &noise::NoiseTilt) -> bool {
        let own = |s: noise::NoiseSource| noise::NoiseSource::FULL_BODY.contains(&s);
        if tilt.validate().is_err() || !tilt.sources.iter().all(|(s, t)| own(*s) || t.is_zero()) {
            return false;
        }
        self.noise_tilt = tilt.clone();
        true
    }
}

/// Which ground the map has at `p`: 0 for the base ground, i + 1 for terrain patch i (the
/// first listed that holds it, as for friction).
pub(super) fn ground_index(world: &World, p: Vec2) -> usize {
    world.terrain.patch_index_at(p).map_or(0, |i| i + 1)
}
