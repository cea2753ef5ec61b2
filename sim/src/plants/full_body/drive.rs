//! Screw-drive model: the force each segment's screw puts into the ground.
//!
//! A segment in ground contact with thread speed `u` (m/s, = screw rate × lead / 2π) pushes
//! along its own axis `a` (projected into the ground's tangent plane, normal `up` from its
//! contacts) and resists sideways motion:
//!
//! ```text
//! F = k_axial · (η·ε·u − v·a) · a  −  k_lateral · (v·n) · n
//! ```
//!
//! `v` is the segment's velocity, `n` the in-plane normal to `a`, `η` the nominal efficiency
//! (the part of the thread speed the threads carry into ice) and `ε` the episode's terrain
//! factor (drawn around 1). The axial term is a slip law: the screw pulls until the segment
//! moves at the thread's ground speed; the lateral term is the threads' resistance to being
//! dragged sideways, which makes the body follow its head like a train on rails. Ground
//! Coulomb friction (the world's `ground_friction`) acts on top through rapier's contacts.
//!
//! The law is applied explicitly (forces from the velocities at the start of the step) with
//! the gains as given, so what it settles to against a load (F = k·slip) and the gains
//! themselves do not depend on the time step. It is free of overshoot only while
//! k·dt/m < 1, so a robot whose lightest segment is too light for its gains at its `dt` is
//! refused when it is loaded (`Robot::from_params`). (The exact one-step response,
//! (m/dt)·(1 − e^(−k·dt/m)), was tried twice and is worse: it weakens the gain under a
//! steady load by 5–30 % depending on dt (k·dt/m = 0.1–0.7 for 1.24 kg segments), and
//! the blind drift rate then changed by 35 % between dt = 0.02 and 0.005 s, where this law
//! changes it by under 2 %.)
//!
//! Handedness: a screw's thread is a helix of angle α, tan α = lead / (2π·r) (r the
//! segment's radius). The ground pushes on the thread normal to it, so besides the axial
//! pull F_a it pushes sideways by h·tan α·F_a towards the segment's right (h = +1 for a
//! right-handed thread, −1 for a left-handed one: a right-handed screw turning to drive
//! forward sweeps its underside to the left, and the ground pushes back). Counter-handed
//! neighbours cancel along the body. All of it acts at the centre of mass. Not modelled:
//! the roll torque of that push about the axis (h·F_a·lead/2π, the screw's reaction
//! torque), because the rigid segment is both chassis and screw and no way of applying it
//! tried so far behaves. Three attempts, each with the torque on the chassis:
//! - alone: the segment rolled like a wheel on its Coulomb contact, the wrong way (a
//!   right-handed snake went 0.23 m left in 8 s instead of right);
//! - with the contacts' tangent velocity set to the chassis's roll (so friction meets a
//!   screw that turns freely along its thread), a roll damping ("spin drag") and the roll
//!   fed back into the thread speed: nothing holds a straight snake's roll, it random-walks,
//!   and a default snake driving straight at Earth g rolled over after 18 s and thrashed;
//! - the same without the tangent velocity: stable on flat ground, but the right-handed
//!   snake drifted 1.5 cm left, and a head raise after 30 s rolled the body over (sensor
//!   0.10 → 0.01 m).
//!
//! Doing it properly needs the screw as its own body turning on the chassis (twice the
//! bodies) or anisotropic friction, which rapier 0.36 does not have.
//!
//! Traction: the threads grip only as hard as the segment presses on the ground. The
//! force's magnitude is capped at `traction · N`, N the segment's ground normal force (from
//! the contact impulses rapier's solver applied in the last step), so a segment that is
//! lifted, light (low gravity) or asked for more than its grip slips instead of pushing.

use rapier3d::prelude::*;

use crate::robot::params::DriveParams;

/// Thread speed (m/s) for a screw rate (rad/s).
pub fn thread_speed(params: &DriveParams, screw_rate: f64) -> f64 {
    screw_rate * params.lead / std::f64::consts::TAU
}

/// Largest thread speed the drive can produce, m/s.
pub fn max_thread_speed(params: &DriveParams) -> f64 {
    thread_speed(params, params.max_screw_rate)
}

/// What a segment's contacts with the ground say.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundContact {
    /// Normal force of the ground on the segment, N.
    pub normal_force: f32,
    /// Unit normal of the ground there (world frame, pointing up out of the ground).
    pub up: Vector,
}

impl GroundContact {
    /// Flat ground (normal +z) pressing with `normal_force` N.
    pub fn flat(normal_force: f32) -> Self {
        Self {
            normal_force,
            up: Vector::Z,
        }
    }
}

/// The drive force on one segment, N (world frame, in the ground's tangent plane), at
/// most `traction · contact.normal_force` in magnitude.
/// (`Screw::NONE` for a segment without a screw radius: no sideways push, no torque.)
#[allow(clippy::too_many_arguments)]
pub fn screw_force(
    params: &DriveParams,
    terrain: f64,
    thread_speed: f64,
    axis: Vector,
    velocity: Vector,
    contact: GroundContact,
    screw: Screw,
) -> Vector {
    let up = contact.up;
    let a = axis - up * axis.dot(up);
    let len = a.length();
    if len < 1e-3 {
        // Standing on end: the screw does not bite.
        return Vector::ZERO;
    }
    let a = a / len;
    let n = up.cross(a);
    let k_axial = params.axial_gain as f32;
    let k_lateral = params.lateral_gain as f32;
    let ground_speed = (params.efficiency * terrain * thread_speed) as f32;
    let pull = k_axial * (ground_speed - velocity.dot(a));
    let tan_helix = if screw.radius > 0.0 {
        (params.lead / std::f64::consts::TAU) as f32 / screw.radius
    } else {
        0.0
    };
    // n is the segment's left: the thread's push goes to the right for h > 0.
    let f = a * pull - n * (screw.hand * tan_helix * pull) - n * (k_lateral * velocity.dot(n));
    let grip = params.traction as f32 * contact.normal_force.max(0.0);
    let magnitude = f.length();
    if magnitude > grip {
        f * (grip / magnitude)
    } else {
        f
    }
}

/// A segment's screw: handedness sign h (+1 right-handed) and radius (m; 0 for none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Screw {
    pub hand: f32,
    pub radius: f32,
}

impl Screw {
    pub const NONE: Screw = Screw { hand: 0.0, radius: 0.0 };

    /// The screw of body `index` (head = 0) with radius `radius` under `params`.
    pub fn of(params: &DriveParams, index: usize, radius: f32) -> Screw {
        Screw {
            hand: params.handedness.sign(index),
            radius,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pulls_to_the_thread_ground_speed_and_resists_sideways_motion() {
        let p = DriveParams::default();
        let u = 0.3;
        let axis = Vector::X;
        // At rest: forward pull.
        let f = screw_force(&p, 1.0, u, axis, Vector::ZERO, GroundContact::flat(1e6), Screw::NONE);
        assert!(f.x > 0.0 && f.y.abs() < 1e-6);
        // Moving at the ground speed: no axial force.
        let v = Vector::new((p.efficiency * u) as f32, 0.0, 0.0);
        assert!(screw_force(&p, 1.0, u, axis, v, GroundContact::flat(1e6), Screw::NONE).length() < 1e-5);
        // Sliding sideways: pushed back.
        let f = screw_force(
            &p,
            1.0,
            0.0,
            axis,
            Vector::new(0.0, 0.2, 0.0),
            GroundContact::flat(1e6),
            Screw::NONE,
        );
        assert!(f.y < 0.0 && (f.y + p.lateral_gain as f32 * 0.2).abs() < 1e-4);
        // Vertical axis: no drive.
        assert_eq!(
            screw_force(
                &p,
                1.0,
                u,
                Vector::Z,
                Vector::ZERO,
                GroundContact::flat(1e6),
                Screw::NONE
            ),
            Vector::ZERO
        );
    }

    /// Against a steady load (a constant force holding the segment back) the slip law
    /// settles to the same speed, ground speed − load/k, at every time step: the gains do
    /// not depend on dt.
    #[test]
    fn the_slip_under_a_load_is_the_same_whatever_the_time_step() {
        // k·dt/m up to 0.73: a cap at m/(2·dt) would bind at dt = 0.02.
        let p = DriveParams {
            axial_gain: 45.0,
            ..Default::default()
        };
        let (mass, u, load) = (1.24f32, 0.3, 3.0f32);
        let settled = (p.efficiency * u) as f32 - load / p.axial_gain as f32;
        for dt in [0.02f32, 0.01, 0.005] {
            let mut v = 0.0f32;
            for _ in 0..(2.0 / dt).round() as usize {
                let f = screw_force(
                    &p,
                    1.0,
                    u,
                    Vector::X,
                    Vector::new(v, 0.0, 0.0),
                    GroundContact::flat(1e9),
                    Screw::NONE,
                );
                v += (f.x - load) / mass * dt;
            }
            assert!((v - settled).abs() < 1e-4, "dt {dt}: {v} m/s, settles at {settled}");
        }
    }

    #[test]
    fn the_force_is_capped_by_traction_times_the_normal_force() {
        let p = DriveParams::default();
        let unloaded = screw_force(
            &p,
            1.0,
            0.4,
            Vector::X,
            Vector::ZERO,
            GroundContact::flat(1e6),
            Screw::NONE,
        );
        // A light load: the pull is cut to traction · N, in the same direction.
        let n = 2.0;
        let light = screw_force(
            &p,
            1.0,
            0.4,
            Vector::X,
            Vector::ZERO,
            GroundContact::flat(n),
            Screw::NONE,
        );
        let grip = p.traction as f32 * n;
        assert!(unloaded.length() > grip, "the test needs a pull above the grip");
        assert!((light.length() - grip).abs() < 1e-5, "{light:?}");
        assert!((light.normalize() - unloaded.normalize()).length() < 1e-6);
        // Lifted off the ground: nothing.
        assert_eq!(
            screw_force(
                &p,
                1.0,
                0.4,
                Vector::X,
                Vector::ZERO,
                GroundContact::flat(0.0),
                Screw::NONE
            ),
            Vector::ZERO
        );
        // Below the grip the slip law is unchanged.
        assert_eq!(
            screw_force(
                &p,
                1.0,
                0.4,
                Vector::X,
                Vector::ZERO,
                GroundContact::flat(1e3),
                Screw::NONE
            ),
            unloaded
        );
    }

    /// On ground tilted about y (normal leaning towards −x), a level axis is lifted into
    /// the ground's tangent plane: the pull runs along the surface, and sideways
    /// resistance stays level.
    #[test]
    fn the_pull_follows_the_ground_under_the_segment() {
        let p = DriveParams::default();
        let theta = 0.2f32;
        let up = Vector::new(-theta.sin(), 0.0, theta.cos());
        let contact = GroundContact { normal_force: 1e6, up };
        let f = screw_force(&p, 1.0, 0.4, Vector::X, Vector::ZERO, contact, Screw::NONE);
        assert!(f.dot(up).abs() < 1e-4, "in the tangent plane: {f:?}");
        assert!(
            (f.z / f.x - theta.tan()).abs() < 1e-5,
            "uphill along the surface: {f:?}"
        );
        let flat = screw_force(
            &p,
            1.0,
            0.4,
            Vector::X,
            Vector::ZERO,
            GroundContact::flat(1e6),
            Screw::NONE,
        );
        assert!((f.length() - flat.length()).abs() < 1e-3);
    }

    /// A right-handed thread driving forward is pushed to the right by tan α of its pull, a
    /// left-handed one to the left; `alternating` gives neighbours opposite hands.
    #[test]
    fn handedness_pushes_sideways_by_the_helix_tangent() {
        use crate::robot::params::Handedness;
        let p = DriveParams::default();
        let r = 0.055;
        assert_eq!(Screw::of(&p, 0, r).hand, 1.0);
        assert_eq!(
            Screw::of(&p, 1, r).hand,
            -1.0,
            "alternating: the second screw is left-handed"
        );
        let same = DriveParams {
            handedness: Handedness::Right,
            ..p.clone()
        };
        assert_eq!(Screw::of(&same, 1, r).hand, 1.0);
        let push = |screw: Screw| screw_force(&p, 1.0, 0.4, Vector::X, Vector::ZERO, GroundContact::flat(1e6), screw);
        let plain = push(Screw::NONE);
        let right = push(Screw::of(&p, 0, r));
        let tan_helix = (0.06 / (std::f64::consts::TAU * 0.055)) as f32;
        assert!((right.x - plain.x).abs() < 1e-5);
        assert!(
            right.y < 0.0 && (right.y + tan_helix * plain.x).abs() < 1e-3,
            "pushed right: {right:?}"
        );
        let left = push(Screw::of(&p, 1, r));
        assert!((left.y + right.y).abs() < 1e-5);
    }
}
