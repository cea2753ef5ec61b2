//! The full-body plant: an articulated snake from URDF in rapier3d, driven by its screws,
//! steered by a tracking controller that sees only its own odometry, scanning by raising
//! its head, with every body–obstacle contact recorded.
//!
//! Drake-style separation: [`build`] makes the plant (scene), [`controller`] is the
//! short-range controller, [`odometry`] the estimator, [`drive`] the actuator model and
//! [`monitor`] the observer; [`FullBodyPlant`] wires them into the episode loop's
//! [`Plant`] interface. Frame: world z up, robot x forward.

pub mod build;
pub mod controller;
pub mod drive;
pub mod monitor;
pub mod mpc;
pub mod noise;
pub mod odometry;
pub mod outline;
mod plant;
pub mod terrain;

use std::sync::Arc;
use std::time::Instant;

use bliss_planner::{Vec2, World};
use rapier3d::prelude::*;

use self::build::Scene;
use self::controller::{Command, TrackingController};
use self::monitor::{check_sane, ContactMonitor};
use self::odometry::Odometry;
use crate::episode::recording::McapLog;
use crate::plants::{Collision, PhysicsStats, Plant, PlantError};
use crate::robot::{Robot, ShapeKind};

/// One physics snapshot of the robot for loggers: true poses of all bodies.
pub struct BodySnapshot<'a> {
    pub names: &'a [String],
    pub poses: Vec<Pose>,
}

/// The episode state of a full-body plant (everything `reset` rebuilds).
struct Episode {
    world: World,
    /// The odometry's parameters on each ground of the map (`Robot::odometry_by_ground`),
    /// and the ground it believes it is on.
    odometry_by_ground: Vec<crate::robot::params::OdometryParams>,
    ground: usize,
    scene: Scene,
    odometry: Odometry,
    controller: TrackingController,
    monitor: ContactMonitor,
    /// Every random input of the episode.
    noise: noise::EpisodeNoise,
    /// Episode time, s.
    time: f64,
    /// Current pitch of each junction for the scan pose, rad (robot convention: + lifts).
    lift: Vec<f64>,
    /// Last command.
    command: Command,
    /// The servos' current targets (yaw, pitch) per junction, rad: they follow the wanted
    /// angles at no more than each joint's velocity limit.
    servo_targets: Vec<[f32; 2]>,
    steps_since_clearance: usize,
    next_log_time: f64,
    /// Contacts made outside a Move (settling, scanning), reported with the next Move.
    pending: Vec<Collision>,
}

/// The full-body snake plant.
pub struct FullBodyPlant {
    robot: Arc<Robot>,
    link_names: Vec<String>,
    /// Junction spacing along the body, m.
    spacing: f64,
    /// Each body's screw: its largest round shape's radius, `BodyModel::screw_length`, and
    /// the contact point's sideways compliance at the physics step.
    screws: Vec<drive::Screw>,
    episode: Option<Episode>,
    stats: PhysicsStats,
    log: Option<McapLog>,
    /// The collision rule (`Plant::set_collision_distance`), m.
    collision_distance: f64,
    /// The random inputs switched on (all, but in an ablation).
    noise_mask: noise::NoiseMask,
    /// The importance-sampling tilt of the random inputs (none by default).
    noise_tilt: noise::NoiseTilt,
    /// What the screws were asked and what the head really covered since the last
    /// [`FullBodyPlant::take_drive_tally`] (the slip calibration's data; `None` until
    /// asked for).
    tally: Option<DriveTally>,
}

/// The drive's record over some steps: the data `sim calibrate` fits the odometry's slip
/// model and lag to (`OdometryParams`: v = (speed_factor − curvature_slip·|κ|)·u − load_slip,
/// through the lag).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DriveTally {
    /// Every physics step's command, in order: thread speed u (m/s, 0 standing) and |κ| of
    /// the commanded curvature (1/m).
    pub commands: Vec<[f64; 2]>,
    /// The physics step, s.
    pub dt: f64,
    /// The distance the head truly covered over the ground, m (coasting with the screws
    /// stopped included).
    pub true_distance: f64,
    /// Of the distance covered while the screws turned, the part to the left of the head's
    /// true heading, m (a crab: the body sliding sideways as it drives, which the
    /// odometry's heading does not see).
    pub true_lateral: f64,
}

impl DriveTally {
    /// Time the screws turned (u > 0), s.
    pub fn driving_time(&self) -> f64 {
        self.commands.iter().filter(|c| c[0] > 0.0).count() as f64 * self.dt
    }

    /// ∫ u dt: thread distance commanded, m.
    pub fn thread_distance(&self) -> f64 {
        self.commands.iter().map(|c| c[0]).sum::<f64>() * self.dt
    }

    /// The slip model's three columns through a first-order lag of time constant `lag` (s;
    /// 0: none), as the odometry integrates them: Σ dt · lagged (u, 1[u > 0], |κ|·u), the
    /// lagged values starting from `state` and left there for the next window of the leg.
    /// The distance the odometry believes is speed_factor·[0] − load_slip·[1] −
    /// curvature_slip·[2] (the slip model is linear in its terms, the lag too).
    pub fn lagged_columns(&self, lag: f64, state: &mut [f64; 3]) -> [f64; 3] {
        let share = if lag > 0.0 { 1.0 - (-self.dt / lag).exp() } else { 1.0 };
        let mut sums = [0.0; 3];
        for &[u, kappa] in &self.commands {
            let steady = [u, if u > 0.0 { 1.0 } else { 0.0 }, kappa * u];
            for i in 0..3 {
                state[i] += (steady[i] - state[i]) * share;
                sums[i] += state[i] * self.dt;
            }
        }
        sums
    }
}

/// The body's ground contact after the last step: the normal force (N) over its contact
/// points within `tolerance` (m, signed distance), from the normal impulses the solver
/// applied, and the ground's normal there (+z on flat ground; on a heightfield the
/// impulse-weighted mean of the touching manifolds' normals); `None` when no point is that
/// close (rapier also keeps speculative points up to its prediction distance, about 2 cm,
/// above the ground).
fn ground_contact(scene: &Scene, body: &build::BodyHandles, tolerance: f64) -> Option<drive::GroundContact> {
    let tolerance = tolerance as f32;
    let dt = scene.physics.integration_parameters.dt;
    let uneven = scene.hooks.terrain.heightfield.is_some();
    let mut touching = false;
    let mut impulse = 0.0;
    let mut normal_sum = Vector::ZERO;
    for &c in &body.colliders {
        let Some(pair) = scene.physics.narrow_phase.contact_pair(scene.ground, c) else {
            continue;
        };
        // Manifold normals point from collider 1 to collider 2: up when the ground is 1.
        let sign = if pair.collider1 == scene.ground { 1.0 } else { -1.0 };
        // The solver writes impulses into the manifolds it solved: contact clusters when
        // rapier clustered the pair, the plain manifolds otherwise.
        for m in pair.solver_manifolds() {
            for pt in m.points.iter().filter(|pt| pt.dist <= tolerance) {
                touching = true;
                let j = pt.data.impulse.abs();
                impulse += j;
                normal_sum += m.data.normal * (sign * j.max(1e-9));
            }
        }
    }
    let up = if uneven && normal_sum.length() > 0.0 {
        normal_sum.normalize()
    } else {
        Vector::Z
    };
    touching.then_some(drive::GroundContact {
        normal_force: impulse / dt,
        up,
    })
}

/// A junction frame's yaw axis (z), pitch axis (y) and the level left direction of its
/// forward (x) axis, all in the world.
fn junction_axes(frame: &Pose) -> (Vector, Vector, Vector) {
    let fwd = frame.rotation * Vector::X;
    let level = Vector::new(fwd.x, fwd.y, 0.0);
    let level = if level.length() > 1e-6 {
        level.normalize()
    } else {
        Vector::X
    };
    let left = Vector::Z.cross(level);
    (frame.rotation * Vector::Z, frame.rotation * Vector::Y, left)
}

/// An angle wrapped into [−π, π), rad.
fn wrap_angle(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// A world point's ground-plane position.
fn planar(p: Vector) -> Vec2 {
    Vec2::new(p.x as f64, p.y as f64)
}

fn yaw_of(rot: Rotation) -> f64 {
    let x = rot * Vector::X;
    (x.y as f64).atan2(x.x as f64)
}

/// The smallest turning radius of `robot` with junctions `spacing` apart, m (None
/// without a junction that can yaw).
pub fn turning_radius(robot: &Robot, spacing: f64) -> Option<f64> {
    robot
        .model
        .junctions
        .iter()
        .filter_map(|j| j.yaw.map(|a| a.limits[0].abs().min(a.limits[1].abs()) as f64))
        .filter(|&limit| limit > 0.0)
        .reduce(f64::min)
        .map(|limit| spacing / limit)
}

impl FullBodyPlant {
    pub fn new(robot: Arc<Robot>) -> Self {
        let link_names = robot.model.bodies.iter().map(|b| b.name.clone()).collect();
        let m = &robot.model;
        // Mean distance between neighbouring junctions (the head's length if only one).
        let anchors: Vec<Vector> = m
            .junctions
            .iter()
            .map(|j| (m.bodies[j.parent].pose * j.frame_in_parent).translation)
            .collect();
        let spacing = if anchors.len() > 1 {
            anchors.windows(2).map(|w| (w[1] - w[0]).length() as f64).sum::<f64>() / (anchors.len() - 1) as f64
        } else {
            (anchors[0] - m.bodies[0].pose.translation).length() as f64 * 2.0
        };
        // A segment's screw radius: its largest round shape (0 without one: no sideways
        // push, force at the centre of mass).
        let dt = robot.params.physics.dt as f32;
        let screws = m
            .bodies
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let radius = b
                    .shapes
                    .iter()
                    .map(|s| match s.kind {
                        ShapeKind::Cylinder { radius, .. } | ShapeKind::Capsule { radius, .. } => radius,
                        ShapeKind::Sphere { radius } => radius,
                        ShapeKind::Box { .. } => 0.0,
                    })
                    .fold(0.0f32, f32::max);
                drive::Screw::of(&robot.params.drive, i, radius, b.screw_length()).stepped(&b.mass, dt)
            })
            .collect();
        Self {
            robot,
            link_names,
            screws,
            spacing,
            episode: None,
            stats: PhysicsStats::default(),
            log: None,
            collision_distance: 0.0,
            noise_mask: noise::NoiseMask::ALL_ON,
            noise_tilt: noise::NoiseTilt::none(),
            tally: None,
        }
    }

    /// The drive's record since the last call (empty at the first), and a new one started:
    /// the plant records the drive only after a first call (the calibration's legs).
    pub fn take_drive_tally(&mut self) -> DriveTally {
        self.tally.replace(DriveTally::default()).unwrap_or_default()
    }

    /// Only the random inputs `mask` leaves on (an ablation).
    pub fn with_noise(mut self, mask: noise::NoiseMask) -> Self {
        self.noise_mask = mask;
        self
    }

    /// Records the next episodes into an MCAP log.
    pub fn with_log(mut self, log: McapLog) -> Self {
        self.log = Some(log);
        self
    }

    /// Takes the log (to finish it).
    pub fn take_log(&mut self) -> Option<McapLog> {
        self.log.take()
    }

    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    fn ep(&self) -> &Episode {
        self.episode.as_ref().expect("FullBodyPlant used before reset")
    }

    /// True poses of all bodies.
    pub fn snapshot(&self) -> BodySnapshot<'_> {
        let ep = self.ep();
        BodySnapshot {
            names: &self.link_names,
            poses: ep
                .scene
                .bodies
                .iter()
                .map(|b| *ep.scene.physics.bodies[b.body].position())
                .collect(),
        }
    }

    /// True heading of the head, rad.
    pub fn true_heading(&self) -> f64 {
        let ep = self.ep();
        yaw_of(*ep.scene.physics.bodies[ep.scene.bodies[0].body].rotation())
    }

    /// The head's roll about its own axis (x, forward), rad: 0 upright, positive by the
    /// right-hand rule about x (its left side going up).
    pub fn head_roll(&self) -> f64 {
        let ep = self.ep();
        let rotation = *ep.scene.physics.bodies[ep.scene.bodies[0].body].rotation();
        let (y, z) = (rotation * Vector::Y, rotation * Vector::Z);
        (y.z as f64).atan2(z.z as f64)
    }

    /// Estimated heading of the head, rad.
    pub fn estimated_heading(&self) -> f64 {
        self.ep().odometry.heading
    }

    /// Height of the scan sensor above the ground under it, m.
    pub fn sensor_height(&self) -> f64 {
        let ep = self.ep();
        let (b, local) = self.robot.model.sensor;
        let p = (ep.scene.physics.bodies[ep.scene.bodies[b].body].position() * local).translation;
        p.z as f64 - ep.world.terrain.height_at(Vec2::new(p.x as f64, p.y as f64))
    }

    /// Current junction angles read by the encoders, (bend, lift) per junction, rad, in the
    /// controller's convention (bend + turns the front left, lift + raises the front).
    pub fn encoders(&self) -> Vec<(f64, f64)> {
        let ep = self.ep();
        let bodies = &ep.scene.physics.bodies;
        self.robot
            .model
            .junctions
            .iter()
            .map(|j| {
                let fp = bodies[ep.scene.bodies[j.parent].body].position() * j.frame_in_parent;
                let fc = bodies[ep.scene.bodies[j.child].body].position() * j.frame_in_child;
                // Child frame's x axis in the parent junction frame: the joint angles.
                let x = (fp.rotation.inverse() * fc.rotation) * Vector::X;
                let q_yaw = (x.y as f64).atan2(x.x as f64);
                let q_pitch = (-(x.z as f64)).atan2(((x.x * x.x + x.y * x.y) as f64).sqrt());
                let (z_axis, y_axis, left) = junction_axes(&fp);
                // The rotation vector in the world, back to bend (about up) and lift.
                let w = z_axis * q_yaw as f32 + y_axis * q_pitch as f32;
                (-(w.z as f64), w.dot(left) as f64)
            })
            .collect()
    }

    fn top_odometry_speed(robot: &Robot) -> f64 {
        robot
            .params
            .odometry
            .ground_speed(drive::max_thread_speed(&robot.params.drive), 0.0)
    }

    /// One physics step under `command`.
    fn step(&mut self) -> Result<Vec<Collision>, PlantError> {
        let t0 = Instant::now();
        let robot = &self.robot;
        let ep = self.episode.as_mut().expect("reset first");
        let dt = robot.params.physics.dt;
        let drive_params = &robot.params.drive;
        // The slip model of the ground the map has at the estimate.
        let ground = plant::ground_index(&ep.world, ep.odometry.position);
        if ground != ep.ground {
            ep.ground = ground;
            ep.odometry.set_params(ep.odometry_by_ground[ground].clone());
        }
        let odometry_params = &ep.odometry_by_ground[ground];
        let curvature = ep.command.curvature;
        let u = odometry_params
            .thread_speed_for(ep.command.speed, curvature)
            .clamp(0.0, drive::max_thread_speed(drive_params));
        // Joint servos.
        for (k, (j, &h)) in robot.model.junctions.iter().zip(&ep.scene.junctions).enumerate() {
            let joint = ep.scene.physics.impulse_joints.get_mut(h, false).expect("joint exists");
            // Bend (about the world's up) and lift (about the level left axis) as a rotation
            // vector, projected on the joint's axes: correct whatever the body's roll (a
            // snake on ice rolls; each segment's accelerometer gives the gravity direction).
            let fp = ep.scene.physics.bodies[ep.scene.bodies[j.parent].body].position() * j.frame_in_parent;
            let (z_axis, y_axis, left) = junction_axes(&fp);
            let w = Vector::Z * (-ep.command.bend[k] as f32) + left * ep.lift[k] as f32;
            let targets = [
                (JointAxis::AngZ, j.yaw, w.dot(z_axis)),
                (JointAxis::AngY, j.pitch, w.dot(y_axis)),
            ];
            for (i, (axis, model, angle)) in targets.into_iter().enumerate() {
                if let Some(a) = model {
                    let wanted = angle.clamp(a.limits[0], a.limits[1]);
                    let last = &mut ep.servo_targets[k][i];
                    let reach = a.velocity * dt as f32;
                    let q = *last + (wanted - *last).clamp(-reach, reach);
                    *last = q;
                    let (stiffness, damping) = build::servo_gains(robot, a.effort);
                    joint.data.set_motor_position(axis, q, stiffness, damping);
                }
            }
        }
        // Screw drive on every segment touching the ground: a contact point within
        // `drive.contact_tolerance` (rapier also keeps speculative points up to its
        // prediction distance, about 2 cm, above the ground: those do not push).
        // The grip is traction × the normal force of the last step.
        for (i, b) in ep.scene.bodies.iter().enumerate() {
            let contact = ground_contact(&ep.scene, b, drive_params.contact_tolerance);
            let rb = &mut ep.scene.physics.bodies[b.body];
            rb.reset_forces(false);
            if let Some(contact) = contact {
                let axis = rb.rotation() * Vector::X;
                // The patch under the segment scales the grip and the efficiency (at most
                // the whole thread speed reaches the ground).
                let bite =
                    ep.scene.hooks.traction_at(rb.translation()) * ep.noise.traction.factor(planar(rb.translation()));
                let terrain = ep.noise.efficiency_factor * bite.min(1.0 / drive_params.efficiency);
                let grip = drive::GroundContact {
                    normal_force: contact.normal_force * bite as f32,
                    ..contact
                };
                let screw = self.screws[i];
                // The roll hold trims the motor; the chassis's own roll turns the shell too.
                let (y, z) = (rb.rotation() * Vector::Y, rb.rotation() * Vector::Z);
                let roll = (y.dot(contact.up) as f64).atan2(z.dot(contact.up) as f64);
                let roll_rate = rb.angvel().dot(axis) as f64;
                let top = drive::max_thread_speed(drive_params);
                let motor = (u + drive::roll_hold_trim(drive_params, screw.hand, roll, roll_rate)).clamp(-top, top);
                let over_ground = drive::thread_ground_speed(drive_params, screw.hand, motor, roll_rate);
                let motion = drive::SegmentMotion { velocity: rb.linvel(), roll_rate: roll_rate as f32 };
                let d = drive::screw_drive(drive_params, terrain, over_ground, axis, motion, grip, screw);
                rb.add_force(d.force, true);
                rb.add_torque(axis * d.roll_torque, true);
            }
        }
        let head_before = *ep.scene.physics.bodies[ep.scene.bodies[0].body].position();
        let head_yaw_before = yaw_of(head_before.rotation);
        ep.scene.physics.step_with_events(&ep.scene.hooks, &());
        let head_after = *ep.scene.physics.bodies[ep.scene.bodies[0].body].position();
        let head_yaw_after = yaw_of(head_after.rotation);
        let turned = wrap_angle(head_yaw_after - head_yaw_before);
        if let Some(tally) = &mut self.tally {
            let moved = planar(head_after.translation) - planar(head_before.translation);
            tally.commands.push([u, curvature.abs()]);
            tally.dt = dt;
            tally.true_distance += moved.norm();
            if u > 0.0 {
                let mid = head_yaw_before + 0.5 * turned;
                tally.true_lateral += moved.y * mid.cos() - moved.x * mid.sin();
            }
        }
        // Proprioception. The gyro senses the head's actual rotation over the step (the
        // solver's position corrections included, which its end-of-step velocity misses).
        let yaw_rate = turned / dt;
        let speed = ep
            .odometry
            .speed_reading(u, curvature, ep.scene.bodies.len(), &mut ep.noise);
        ep.odometry.step(dt, yaw_rate, speed, u, &mut ep.noise);
        ep.time += dt;
        // Observers.
        let collisions = ep.monitor.new_contacts(&ep.scene, &ep.world, &self.link_names, ep.time);
        ep.steps_since_clearance += 1;
        if ep.steps_since_clearance >= robot.params.physics.clearance_every {
            ep.steps_since_clearance = 0;
            ep.monitor.measure_clearance(&ep.scene);
        }
        check_sane(&ep.scene, ep.time, 0.0)?;
        self.stats.steps += 1;
        self.stats.stepped_time += dt;
        self.stats.wall_time += t0.elapsed().as_secs_f64();
        if !collisions.is_empty() {
            if let Some(log) = &mut self.log {
                for c in &collisions {
                    log.collision(c);
                }
            }
        }
        self.log_tick(false);
        Ok(collisions)
    }

    fn log_tick(&mut self, force: bool) {
        let Some(mut log) = self.log.take() else {
            return;
        };
        let ep = self.ep();
        let time = ep.time;
        if force || time + 1e-9 >= ep.next_log_time {
            log.robot(time, &self.robot, &self.link_names, &self.snapshot().poses);
            log.estimate(
                time,
                self.estimate(),
                self.estimated_heading(),
                self.truth(),
                self.sensor_height(),
            );
            let next = time + 1.0 / self.robot.params.physics.log_rate;
            self.episode.as_mut().unwrap().next_log_time = next;
        }
        self.log = Some(log);
    }

    /// Steps `n` times with pitch targets ramped from `from` to `to`, speed zero.
    fn ramp_lift(&mut self, n: usize, from: &[f64], to: &[f64]) -> Result<Vec<Collision>, PlantError> {
        let mut hits = Vec::new();
        for k in 1..=n {
            let s = k as f64 / n as f64;
            let ep = self.episode.as_mut().unwrap();
            for (i, l) in ep.lift.iter_mut().enumerate() {
                let a = from.get(i).copied().unwrap_or(0.0);
                let b = to.get(i).copied().unwrap_or(0.0);
                *l = a + (b - a) * s;
            }
            let motion = ep.odometry.motion();
            ep.command = ep.controller.hold(motion);
            hits.extend(self.step()?);
        }
        Ok(hits)
    }
}

#[cfg(test)]
pub(crate) mod tests;
