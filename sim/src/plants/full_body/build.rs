//! Builds the rapier3d scene of one episode: ground, obstacles extruded from the world
//! file, and the snake from its [`RobotModel`] (one rigid body per segment, one impulse
//! joint per junction with its yaw and pitch rotations free). Z-up; gravity the world's (default 9.81 m/s²) along −z.

use std::f32::consts::FRAC_PI_2;

use bliss_planner::{Vec2, World};
use rapier3d::prelude::*;

use crate::robot::{Robot, ShapeKind};

/// What a collider belongs to, stored in its `user_data`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColliderTag {
    Ground,
    /// A robot body, by index (head = 0).
    Robot(usize),
    /// A world obstacle, by index.
    Obstacle(usize),
}

impl ColliderTag {
    pub fn encode(self) -> u128 {
        match self {
            ColliderTag::Ground => 1 << 64,
            ColliderTag::Robot(i) => (2 << 64) | i as u128,
            ColliderTag::Obstacle(i) => (3 << 64) | i as u128,
        }
    }
    pub fn decode(v: u128) -> Option<ColliderTag> {
        let i = (v & 0xffff_ffff_ffff_ffff) as usize;
        match v >> 64 {
            1 => Some(ColliderTag::Ground),
            2 => Some(ColliderTag::Robot(i)),
            3 => Some(ColliderTag::Obstacle(i)),
            _ => None,
        }
    }
}

/// Handles of one snake body.
#[derive(Debug, Clone)]
pub struct BodyHandles {
    pub body: RigidBodyHandle,
    pub colliders: Vec<ColliderHandle>,
}

/// The physics scene of one episode.
pub struct Scene {
    pub physics: PhysicsWorld,
    pub ground: ColliderHandle,
    pub obstacles: Vec<ColliderHandle>,
    pub bodies: Vec<BodyHandles>,
    pub junctions: Vec<ImpulseJointHandle>,
    /// Gives ground contacts their terrain patch's friction (pass to every step).
    pub hooks: super::terrain::TerrainHooks,
}

/// Friction between the robot and obstacles (rock or ice walls), dimensionless.
pub const OBSTACLE_FRICTION: f32 = 0.3;

/// How far the heightfield extends beyond the map bounds on every side, m (a robot that
/// leaves it falls, and `check_sane` reports it as sunk).
pub const GROUND_MARGIN: f64 = 4.0;
/// How far an obstacle on uneven ground reaches below the lowest ground under it, m.
const BURIED_DEPTH: f64 = 0.5;

/// The extent of the ground heightfield: the map bounds grown by `GROUND_MARGIN`.
pub fn ground_extent(world: &World) -> (Vec2, Vec2) {
    let m = Vec2::new(GROUND_MARGIN, GROUND_MARGIN);
    (world.bounds.lo() - m, world.bounds.hi() + m)
}

/// The heightfield collider of the ground. parry's heightfield is y-up, centred on its
/// origin, rows along its z: it is turned +90° about x (its y onto the world's z, its z
/// onto −y), so row 0 lies at the north edge.
fn heightfield_ground(world: &World, field: &bliss_planner::heightfield::Heightfield) -> ColliderBuilder {
    let (lo, hi) = ground_extent(world);
    let (columns, rows, heights) = field.samples(lo, hi);
    let mut grid = rapier3d::parry::utils::Array2::zeros(rows, columns);
    for r in 0..rows {
        for c in 0..columns {
            // Sample row r counts from the south; parry's row i from the north.
            grid[(rows - 1 - r, c)] = heights[r * columns + c] as f32;
        }
    }
    let scale = Vector::new((hi.x - lo.x) as f32, 1.0, (hi.y - lo.y) as f32);
    let centre = (lo + hi) * 0.5;
    // FIX_INTERNAL_EDGES: a segment sliding across a triangle edge inside the field would
    // otherwise meet that edge's own normal and be knocked sideways, so a flat field drifted
    // 27–79 % more than the half-space (more with more solver iterations).
    ColliderBuilder::heightfield_with_flags(grid, scale, HeightFieldFlags::FIX_INTERNAL_EDGES).position(
        Pose::from_parts(
            Vector::new(centre.x as f32, centre.y as f32, 0.0),
            Rotation::from_rotation_x(FRAC_PI_2),
        ),
    )
}

/// Rotation taking rapier's cylinder/capsule axis (y) onto URDF's (z).
fn y_to_z() -> Pose {
    Pose::from_rotation(Rotation::from_rotation_x(FRAC_PI_2))
}

/// The pose of the head frame when the head's reference point is at `head` (ground plane)
/// with heading `yaw`, lifted so the lowest shape rests on flat ground; on uneven ground
/// lifted further by the highest ground under the body's links (it then settles).
pub fn placement_on(world: &World, robot: &Robot, head: Vec2, yaw: f64) -> Pose {
    let flat = placement(robot, head, yaw);
    if world.terrain.heightfield.is_none() {
        return flat;
    }
    let highest = robot
        .model
        .bodies
        .iter()
        .map(|b| {
            let p = (flat * b.pose).translation;
            world.terrain.height_at(Vec2::new(p.x as f64, p.y as f64))
        })
        .fold(f64::NEG_INFINITY, f64::max);
    Pose::from_parts(flat.translation + Vector::new(0.0, 0.0, highest as f32), flat.rotation)
}

/// The pose of the head frame when the head's reference point is at `head` (ground plane)
/// with heading `yaw`, lifted so the lowest shape rests on the ground z = 0.
pub fn placement(robot: &Robot, head: Vec2, yaw: f64) -> Pose {
    let m = &robot.model;
    let mut lowest = f32::INFINITY;
    for b in &m.bodies {
        for s in &b.shapes {
            let pose = b.pose * s.origin;
            let c = pose.translation.z;
            let down = match s.kind {
                ShapeKind::Cylinder { radius, half_length } | ShapeKind::Capsule { radius, half_length } => {
                    let axis = pose.rotation * Vector::Z;
                    half_length * axis.z.abs() + radius * (1.0 - axis.z * axis.z).max(0.0).sqrt()
                }
                ShapeKind::Box { half_extents } => {
                    let r = Matrix::from_quat(pose.rotation);
                    (r.row(2).abs() * half_extents).element_sum()
                }
                ShapeKind::Sphere { radius } => radius,
            };
            lowest = lowest.min(c - down);
        }
    }
    let lift = if lowest.is_finite() { -lowest } else { 0.0 } + 1e-3;
    Pose::from_parts(
        Vector::new(head.x as f32, head.y as f32, lift),
        Rotation::from_rotation_z(yaw as f32),
    )
}

/// Servo stiffness (N m/rad) and damping (N m s/rad) of a joint with `effort` (N m).
pub fn servo_gains(robot: &Robot, effort: f32) -> (f32, f32) {
    let m = &robot.params.motors;
    let k = effort / m.saturation_angle as f32;
    (k, k * m.damping_time as f32)
}

/// Builds the scene with the robot's head frame at `place`.
pub fn build_scene(world: &World, robot: &Robot, place: Pose) -> Scene {
    let params = &robot.params.physics;
    let mut physics = PhysicsWorld::new();
    // A slope is the flat ground under tilted gravity (`Terrain::gravity_along_ground`).
    let [gx, gy, gz] = world.terrain.gravity_along_ground(world.gravity);
    physics.gravity = Vector::new(gx as f32, gy as f32, gz as f32);
    physics.integration_parameters.dt = params.dt as f32;
    physics.integration_parameters.num_solver_iterations = params.solver_iterations;
    let friction = world.ground_friction as f32;

    // Ground: the half-space z ≤ 0, or the heightfield over the map and a margin around it.
    let shape = match &world.terrain.heightfield {
        None => ColliderBuilder::new(SharedShape::halfspace(Vector::Z)),
        Some(field) => heightfield_ground(world, field),
    };
    let ground = physics.colliders.insert(
        shape
            .friction(friction)
            .friction_combine_rule(CoefficientCombineRule::Min)
            .user_data(ColliderTag::Ground.encode())
            // Screw hulls' friction acts across their axis only; patches set theirs.
            .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
            .build(),
    );
    let hooks = super::terrain::TerrainHooks {
        terrain: world.terrain.clone(),
        ground_friction: world.ground_friction,
        ground,
        friction_field: super::noise::GaussianField::zero(),
        dt: params.dt as f32,
        gravity: physics.gravity,
    };
    let obstacles = world
        .obstacles
        .iter()
        .enumerate()
        .map(|(i, o)| {
            // On uneven ground a prism from below the lowest ground under it to its height
            // above the highest.
            let (bottom, top) = match &world.terrain.heightfield {
                None => (0.0, o.height),
                Some(_) => {
                    let (low, high) = world.terrain.height_range_under(o.polygon.vertices());
                    (low - BURIED_DEPTH, high + o.height)
                }
            };
            let mut pts = Vec::new();
            for v in o.polygon.vertices() {
                pts.push(Vector::new(v.x as f32, v.y as f32, bottom as f32));
                pts.push(Vector::new(v.x as f32, v.y as f32, top as f32));
            }
            let collider = ColliderBuilder::convex_hull(&pts)
                .expect("a validated convex polygon with positive height has a hull")
                .friction(OBSTACLE_FRICTION)
                .user_data(ColliderTag::Obstacle(i).encode())
                .build();
            physics.colliders.insert(collider)
        })
        .collect();

    let mut bodies = Vec::with_capacity(robot.model.bodies.len());
    for (i, b) in robot.model.bodies.iter().enumerate() {
        let rb = RigidBodyBuilder::dynamic()
            .pose(place * b.pose)
            .additional_mass_properties(b.mass)
            .build();
        let handle = physics.bodies.insert(rb);
        let mut colliders = Vec::new();
        for s in &b.shapes {
            let (shape, fix) = match s.kind {
                ShapeKind::Cylinder { radius, half_length } => (SharedShape::cylinder(half_length, radius), y_to_z()),
                ShapeKind::Capsule { radius, half_length } => (SharedShape::capsule_y(half_length, radius), y_to_z()),
                ShapeKind::Box { half_extents } => (
                    SharedShape::cuboid(half_extents.x, half_extents.y, half_extents.z),
                    Pose::IDENTITY,
                ),
                ShapeKind::Sphere { radius } => (SharedShape::ball(radius), Pose::IDENTITY),
            };
            let c = ColliderBuilder::new(shape)
                .position(s.origin * fix)
                .density(0.0)
                .friction(friction)
                .user_data(ColliderTag::Robot(i).encode())
                .build();
            colliders.push(physics.colliders.insert_with_parent(c, handle, &mut physics.bodies));
        }
        bodies.push(BodyHandles {
            body: handle,
            colliders,
        });
    }

    let junctions = robot
        .model
        .junctions
        .iter()
        .map(|j| {
            let mut locked = JointAxesMask::LIN_AXES | JointAxesMask::ANG_X;
            if j.yaw.is_none() {
                locked |= JointAxesMask::ANG_Z;
            }
            if j.pitch.is_none() {
                locked |= JointAxesMask::ANG_Y;
            }
            let mut joint = GenericJointBuilder::new(locked)
                .local_frame1(j.frame_in_parent)
                .local_frame2(j.frame_in_child)
                .contacts_enabled(false)
                .build();
            for (axis, model) in [(JointAxis::AngZ, j.yaw), (JointAxis::AngY, j.pitch)] {
                if let Some(m) = model {
                    let (stiffness, damping) = servo_gains(robot, m.effort);
                    joint.set_limits(axis, m.limits);
                    joint.set_motor_model(axis, MotorModel::ForceBased);
                    joint.set_motor_position(axis, 0.0, stiffness, damping);
                    joint.set_motor_max_force(axis, m.effort);
                }
            }
            physics
                .impulse_joints
                .insert(bodies[j.parent].body, bodies[j.child].body, joint, true)
        })
        .collect();

    Scene {
        physics,
        ground,
        obstacles,
        bodies,
        junctions,
        hooks,
    }
}
