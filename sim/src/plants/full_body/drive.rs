//! Screw-drive model: the force each segment's screw puts into the ground.
//!
//! A segment in ground contact with thread speed `u` (m/s, = screw rate × lead / 2π) pushes
//! along its own axis `a` (projected into the ground's tangent plane, normal `up` from its
//! contacts) and resists sideways motion:
//!
//! ```text
//! F = F_max · J(i·L/K) · a  −  (k·v·n + k′·r·ω) · n,     J(x) = 1 − (1 − e^(−x)) / x
//! i = (η·ε·u − v·a) / max(η·ε·u, v_ref),                  F_max = traction · N
//! ```
//!
//! The axial term is the Janosi–Hanamoto shear law integrated over a contact patch of
//! length L at slip ratio i (Janosi & Hanamoto 1961; in this form Wong, *Theory of Ground
//! Vehicles*, ch. 2: thrust = (A·c + W·tan φ)·[1 − K/(iL)·(1 − e^(−iL/K))]), with the
//! cohesion c of ice taken as 0 (snow behaves as cohesionless, Diamond & Bader 1955) and
//! `traction` in the part of tan φ: the thrust rises from 0 with the slip and saturates at
//! the grip F_max, N being the segment's ground normal force (from the contact impulses
//! rapier's solver applied in the last step), so a segment that is lifted, light (low
//! gravity) or asked for more than its grip slips instead of pushing. `η` is the nominal
//! efficiency (the part of the thread speed the threads carry into ice), `ε` the ground's
//! factor under the segment (the episode's efficiency factor times the traction of the
//! patch and of the random ground field), `v` the segment's velocity, `n` the in-plane
//! normal to `a`, K the ground's shear deformation modulus (`drive.shear_modulus`) and L the
//! segment's screw length. The slip ratio's denominator is floored at `v_ref`
//! (`drive.slip_reference_speed`): at standstill a slip ratio is undefined (a braking
//! screw's i → −∞), and the floor bounds the law's stiffness, F_max·L/(2K·v_ref) per m/s.
//! The lateral term is the threads' resistance to being dragged sideways, which makes the
//! body follow its head like a train on rails. The thread meets the ground one radius r
//! below the axis, where a roll ω (about the axis) slides it sideways by r·ω: that part of
//! the resistance acts there, with its moment −k′·r²·ω about the axis (without it nothing
//! but the hulls' Coulomb friction damped a roll, and at Enceladus's gravity the snake rolled
//! over within 20 s of driving). It is stepped implicitly, k′ = k / (1 + k·c) with
//! c = dt·(1/m + r²/I_axis) the contact point's compliance over one step
//! ([`Screw::roll_compliance`]): explicit, k·c is 2.3 for the shipped robot and the roll
//! rings; backward Euler is stable at any step and resists a steady roll the same. The part
//! from the centre's velocity acts at the centre, explicit as before (k·dt/m = 0.73, checked
//! at load); its moment is not applied (see below).
//!
//! The law is applied explicitly (forces from the velocities at the start of the step), so
//! what it settles to against a load and the law itself do not depend on the time step.
//! It is free of overshoot only while its stiffness × dt/m < 1: a robot whose law is too
//! stiff at its `dt` is refused when it is loaded (`Robot::from_params`). (The exact
//! one-step response of a linear law was tried twice and is worse: it weakens the gain
//! under a steady load depending on dt, and the blind drift rate then changed by 35 %
//! between dt = 0.02 and 0.005 s, where the explicit law changes it by under 2 %.)
//!
//! Handedness: a screw's thread is a helix of angle α, tan α = lead / (2π·r) (r the
//! segment's radius). The ground pushes on the thread normal to it, so besides the axial
//! pull F_a it pushes sideways by h·tan α·F_a towards the segment's right (h = +1 for a
//! right-handed thread, −1 for a left-handed one: a right-handed screw turning to drive
//! forward sweeps its underside to the left, and the ground pushes back). Counter-handed
//! neighbours cancel along the body. The push acts where the thread meets the ground, one
//! radius r below the axis: at the centre of mass as a force, plus its moment about the axis,
//! −h·tan α·F_a·r = −h·F_a·lead/2π, the screw's roll reaction torque (the reaction of the
//! torque the motor turns the shell with). The shell turns on the chassis at the motor's
//! rate, so the chassis's own roll ω about its axis changes the thread's speed over the
//! ground by h·ω·lead/2π: a snake whose screws all have one hand turns against them like a
//! log until the shells nearly stand still on the ground. Alternating hands cancel only on
//! average (the pulls differ with the load and the ground), and a straight snake of
//! cylinders has no roll stiffness of its own, so a roll hold trims each screw's speed by
//! h·(gain·roll + damping·roll rate) from the segment's tilt sensor (`roll_hold_trim`;
//! without it the default snake rolled over within 20 s). Not applied:
//! - the pull's pitch moment (−r·F_a about the segment's left axis): it lifted the head's
//!   nose off the ground (a wheelie), and with the roll hold's trims the head pitched at
//!   0.5–1 rad/s and the body rolled over within 26 s;
//! - the moment of the resistance to the centre's sideways motion (−r·k·v·n about the
//!   axis): with it the contact point's explicit gain k·c is 2.3 and the body's roll blew up
//!   within 10 s at Earth's gravity (the roll's part, above, is the one a roll needs);
//! - the shells' kinetic friction as they turn on the ground (the hulls' Coulomb friction
//!   stays across the axis, as for a rigid cylinder).
//! Doing it fully needs the screw as its own body turning on the chassis (twice the bodies).
//!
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

/// The roll hold's trim of a screw's thread speed, m/s: h·(gain·roll + damping·roll
/// rate) within ± the limit (`DriveParams::roll_hold_*`). `roll` is the segment's roll
/// off upright on the ground under it, rad, and `roll_rate` its angular velocity about
/// its axis, rad/s. A right-handed screw (h = +1) turning faster pulls harder and turns
/// the body the other way about the axis (its reaction torque is −h·F_a·lead/2π), so a
/// positive roll is met by speeding up the right-handed screws and slowing the left.
pub fn roll_hold_trim(params: &DriveParams, hand: f32, roll: f64, roll_rate: f64) -> f64 {
    let trim = params.roll_hold_gain * roll + params.roll_hold_damping * roll_rate;
    hand as f64 * trim.clamp(-params.roll_hold_limit, params.roll_hold_limit)
}

/// The thread's speed over the ground, m/s: the motor turns the shell on the chassis at
/// `thread_speed`, and the chassis's own roll about the axis (`roll_rate`, rad/s) adds to
/// a right-handed shell's turn (h·roll rate·lead/2π).
pub fn thread_ground_speed(params: &DriveParams, hand: f32, thread_speed: f64, roll_rate: f64) -> f64 {
    thread_speed + hand as f64 * roll_rate * params.lead / std::f64::consts::TAU
}

/// What the screw puts into one segment: a force at the centre of mass and a moment
/// about it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScrewDrive {
    /// N, world frame, in the ground's tangent plane, at most `traction · normal_force`.
    pub force: Vector,
    /// The roll reaction torque about the segment's axis, N m (positive by the right-hand
    /// rule about the axis): the moment about the centre of the thread's sideways push,
    /// which acts where the thread meets the ground, one radius below the axis:
    /// −h·tan α·F_a·r = −h·F_a·lead/2π, the reaction of the torque the motor turns the
    /// shell with. (The pull's pitch moment and the sideways resistance's moment are not
    /// applied; see the module notes.)
    pub roll_torque: f32,
}

/// A segment's motion as the drive sees it: its centre's velocity and its roll rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentMotion {
    /// Velocity of the centre of mass, m/s, world frame.
    pub velocity: Vector,
    /// Angular velocity about the segment's axis, rad/s (right-hand rule about the axis).
    pub roll_rate: f32,
}

impl From<Vector> for SegmentMotion {
    /// Moving at `velocity` without rolling.
    fn from(velocity: Vector) -> Self {
        Self { velocity, roll_rate: 0.0 }
    }
}

/// The drive on one segment: the force at the centre (see [`ScrewDrive`]) and its moment.
/// (`Screw::plain` for a segment without a screw radius: no sideways push, no moment.)
#[allow(clippy::too_many_arguments)]
pub fn screw_drive(
    params: &DriveParams,
    terrain: f64,
    thread_speed: f64,
    axis: Vector,
    motion: impl Into<SegmentMotion>,
    contact: GroundContact,
    screw: Screw,
) -> ScrewDrive {
    let SegmentMotion { velocity, roll_rate } = motion.into();
    let up = contact.up;
    let a = axis - up * axis.dot(up);
    let len = a.length();
    if len < 1e-3 {
        // Standing on end: the screw does not bite.
        return ScrewDrive {
            force: Vector::ZERO,
            roll_torque: 0.0,
        };
    }
    let a = a / len;
    let n = up.cross(a);
    let k_lateral = params.lateral_gain as f32;
    let grip = params.traction as f32 * contact.normal_force.max(0.0);
    let ground_speed = (params.efficiency * terrain * thread_speed) as f32;
    let slip_ratio = (ground_speed - velocity.dot(a)) / ground_speed.max(params.slip_reference_speed as f32);
    let pull = grip * shear_thrust(slip_ratio * screw.length / params.shear_modulus as f32);
    let tan_helix = if screw.radius > 0.0 {
        (params.lead / std::f64::consts::TAU) as f32 / screw.radius
    } else {
        0.0
    };
    // n is the segment's left: the thread's push goes to the right for h > 0.
    let push = screw.hand * tan_helix * pull;
    // Sideways: the thread's push and its resistance to the roll act where it meets the
    // ground (their moment about the axis), the resistance to the centre's motion at the
    // centre (see the module notes).
    let rolling = k_lateral / (1.0 + k_lateral * screw.roll_compliance) * screw.radius * roll_rate;
    let at_contact = -push - rolling;
    let f = a * pull + n * (at_contact - k_lateral * velocity.dot(n));
    let magnitude = f.length();
    let scale = if magnitude > grip { grip / magnitude } else { 1.0 };
    ScrewDrive {
        force: f * scale,
        roll_torque: at_contact * scale * screw.radius,
    }
}

/// The drive force on one segment, N: [`screw_drive`]'s force at the centre.
#[allow(clippy::too_many_arguments)]
pub fn screw_force(
    params: &DriveParams,
    terrain: f64,
    thread_speed: f64,
    axis: Vector,
    motion: impl Into<SegmentMotion>,
    contact: GroundContact,
    screw: Screw,
) -> Vector {
    screw_drive(params, terrain, thread_speed, axis, motion, contact, screw).force
}

/// The Janosi–Hanamoto thrust over a contact patch as a fraction of the grip, signed:
/// J(x) = 1 − (1 − e^(−|x|))/|x| with the sign of x, x = i·L/K (J'(0) = ½; the series for
/// small x keeps it exact near 0).
pub fn shear_thrust(x: f32) -> f32 {
    let a = x.abs();
    let j = if a < 1e-3 {
        a / 2.0 - a * a / 6.0
    } else {
        1.0 - (1.0 - (-a).exp()) / a
    };
    j.copysign(x)
}

/// A segment's screw: handedness sign h (+1 right-handed), radius (m; 0 for none), length
/// along the axis (the contact patch's, m) and its roll's compliance over one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Screw {
    pub hand: f32,
    pub radius: f32,
    pub length: f32,
    /// How far one step's sideways impulse at the contact point moves it, per unit
    /// impulse: dt·(1/m + r²/I_axis), s/kg (0: the roll's resistance stepped explicitly).
    pub roll_compliance: f32,
}

impl Screw {
    /// A thread without handedness or radius (no sideways push) of `length` m.
    pub fn plain(length: f32) -> Screw {
        Screw {
            hand: 0.0,
            radius: 0.0,
            length,
            roll_compliance: 0.0,
        }
    }

    /// The screw of body `index` (head = 0) with radius `radius` and length `length`
    /// under `params`.
    pub fn of(params: &DriveParams, index: usize, radius: f32, length: f32) -> Screw {
        Screw {
            hand: params.handedness.sign(index),
            radius,
            length,
            roll_compliance: 0.0,
        }
    }

    /// This screw on a segment of mass properties `mass` (axis along its local x, the
    /// contact one radius below it) stepped every `dt` seconds: the roll's resistance with
    /// the backward-Euler gain ([`Screw::roll_compliance`]).
    pub fn stepped(self, mass: &MassProperties, dt: f32) -> Screw {
        let axis_inverse_inertia = mass.reconstruct_inverse_inertia_matrix().x_axis.x;
        let compliance = dt * (mass.inv_mass + self.radius * self.radius * axis_inverse_inertia);
        Screw { roll_compliance: compliance, ..self }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A half-scale EELS segment's screw length, m.
    const L: f32 = 0.18;

    #[test]
    fn pulls_to_the_thread_ground_speed_and_resists_sideways_motion() {
        let p = DriveParams::default();
        let u = 0.3;
        let axis = Vector::X;
        // At rest: forward pull.
        let f = screw_force(
            &p,
            1.0,
            u,
            axis,
            Vector::ZERO,
            GroundContact::flat(1e6),
            Screw::plain(L),
        );
        assert!(f.x > 0.0 && f.y.abs() < 1e-6);
        // Moving at the ground speed: no axial force.
        let v = Vector::new((p.efficiency * u) as f32, 0.0, 0.0);
        assert!(screw_force(&p, 1.0, u, axis, v, GroundContact::flat(1e6), Screw::plain(L)).length() < 1e-5);
        // Sliding sideways: pushed back.
        let f = screw_force(
            &p,
            1.0,
            0.0,
            axis,
            Vector::new(0.0, 0.2, 0.0),
            GroundContact::flat(1e6),
            Screw::plain(L),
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
                Screw::plain(L)
            ),
            Vector::ZERO
        );
    }

    /// Against a steady load (a constant force holding the segment back) the shear law
    /// settles to the same speed at every time step, the one where its thrust meets the
    /// load: the law does not depend on dt. (A half-scale segment on Earth's ice: 1.24 kg,
    /// N = 12.2 N.)
    #[test]
    fn the_slip_under_a_load_is_the_same_whatever_the_time_step() {
        let p = DriveParams::default();
        let (mass, u, load) = (1.24f32, 0.3f32, 3.0f32);
        let normal = mass * 9.81;
        let grip = p.traction as f32 * normal;
        // Where grip·J(i·L/K) = load, by bisection on the speed.
        let ground = p.efficiency as f32 * u;
        let thrust = |v: f32| {
            grip * shear_thrust((ground - v) / ground.max(p.slip_reference_speed as f32) * L / p.shear_modulus as f32)
        };
        let (mut lo, mut hi) = (0.0f32, ground);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if thrust(mid) > load {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let settled = 0.5 * (lo + hi);
        assert!(
            settled < ground - 0.01,
            "the load costs slip: {settled} of {ground} m/s"
        );
        for dt in [0.02f32, 0.01, 0.005] {
            let mut v = 0.0f32;
            for _ in 0..(3.0 / dt).round() as usize {
                let f = screw_force(
                    &p,
                    1.0,
                    u as f64,
                    Vector::X,
                    Vector::new(v, 0.0, 0.0),
                    GroundContact::flat(normal),
                    Screw::plain(L),
                );
                v += (f.x - load) / mass * dt;
            }
            assert!((v - settled).abs() < 1e-4, "dt {dt}: {v} m/s, settles at {settled}");
        }
    }

    /// The shear law rises from 0 with the slip (slope ½ at 0), saturates at the grip, and
    /// the grip is traction × the normal force: a lifted segment does not push, and the
    /// whole force (pull and sideways resistance) stays within the grip.
    #[test]
    fn the_thrust_saturates_at_traction_times_the_normal_force() {
        assert_eq!(shear_thrust(0.0), 0.0);
        assert!((shear_thrust(1e-4) - 0.5e-4).abs() < 1e-8);
        assert!((shear_thrust(-2.0) + shear_thrust(2.0)).abs() < 1e-7, "odd");
        assert!(shear_thrust(50.0) > 0.97 && shear_thrust(50.0) < 1.0);
        let mut last = 0.0;
        for k in 1..100 {
            let j = shear_thrust(0.1 * k as f32);
            assert!(j > last, "rises with the slip");
            last = j;
        }
        let p = DriveParams::default();
        let n = 12.0;
        let grip = p.traction as f32 * n;
        let push = |v: Vector, normal: f32| {
            screw_force(&p, 1.0, 0.4, Vector::X, v, GroundContact::flat(normal), Screw::plain(L))
        };
        let at_rest = push(Vector::ZERO, n);
        assert!(at_rest.x > 0.5 * grip && at_rest.x < grip, "{at_rest:?} of grip {grip}");
        assert!(
            (push(Vector::ZERO, 2.0 * n).x - 2.0 * at_rest.x).abs() < 1e-4,
            "proportional to N"
        );
        assert_eq!(push(Vector::ZERO, 0.0), Vector::ZERO, "lifted off the ground");
        let skidding = push(Vector::new(0.0, 1.0, 0.0), n);
        assert!((skidding.length() - grip).abs() < 1e-4, "within the grip: {skidding:?}");
        // Braking: a screw at rest under a moving segment holds it back.
        let braking = screw_force(
            &p,
            1.0,
            0.0,
            Vector::X,
            Vector::new(0.2, 0.0, 0.0),
            GroundContact::flat(n),
            Screw::plain(L),
        );
        assert!(braking.x < 0.0);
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
        let f = screw_force(&p, 1.0, 0.4, Vector::X, Vector::ZERO, contact, Screw::plain(L));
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
            Screw::plain(L),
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
        assert_eq!(Screw::of(&p, 0, r, L).hand, 1.0);
        assert_eq!(
            Screw::of(&p, 1, r, L).hand,
            -1.0,
            "alternating: the second screw is left-handed"
        );
        let same = DriveParams {
            handedness: Handedness::Right,
            ..p.clone()
        };
        assert_eq!(Screw::of(&same, 1, r, L).hand, 1.0);
        let push = |screw: Screw| screw_force(&p, 1.0, 0.4, Vector::X, Vector::ZERO, GroundContact::flat(1e6), screw);
        let plain = push(Screw::plain(L));
        let right = push(Screw::of(&p, 0, r, L));
        let tan_helix = (0.06 / (std::f64::consts::TAU * 0.055)) as f32;
        assert!((right.x - plain.x).abs() < 1e-5);
        assert!(
            right.y < 0.0 && (right.y + tan_helix * plain.x).abs() < 1e-3,
            "pushed right: {right:?}"
        );
        let left = push(Screw::of(&p, 1, r, L));
        assert!((left.y + right.y).abs() < 1e-5);
    }

    /// The sideways push acts where the thread meets the ground, one radius below the
    /// axis: its moment about the axis is the roll reaction torque −h·F_a·lead/2π, opposite
    /// for the two hands and none for a plain thread.
    #[test]
    fn the_reaction_torque_is_the_push_times_the_radius() {
        let p = DriveParams::default();
        let r = 0.055;
        let drive = |screw: Screw| screw_drive(&p, 1.0, 0.4, Vector::X, Vector::ZERO, GroundContact::flat(1e6), screw);
        let right = drive(Screw::of(&p, 0, r, L));
        let pull = right.force.x;
        let expected = -pull * (p.lead / std::f64::consts::TAU) as f32;
        assert!(pull > 0.0);
        assert!((right.roll_torque - expected).abs() < 1e-4 * pull, "{} vs {expected}", right.roll_torque);
        assert!((drive(Screw::of(&p, 1, r, L)).roll_torque + right.roll_torque).abs() < 1e-6);
        assert_eq!(drive(Screw::plain(L)).roll_torque, 0.0);
    }

    /// A positive roll speeds up the right-handed screws (whose reaction turns the body
    /// back) and slows the left-handed ones, within the limit; the chassis's roll adds to a
    /// right-handed shell's speed over the ground.
    #[test]
    fn the_roll_hold_trims_against_the_roll() {
        let p = DriveParams::default();
        let trim = roll_hold_trim(&p, 1.0, 0.1, 0.0);
        assert!((trim - p.roll_hold_gain * 0.1).abs() < 1e-12);
        assert_eq!(roll_hold_trim(&p, -1.0, 0.1, 0.0), -trim);
        assert!((roll_hold_trim(&p, 1.0, 0.0, 1.0) - p.roll_hold_damping).abs() < 1e-12);
        assert_eq!(roll_hold_trim(&p, 1.0, 10.0, 0.0), p.roll_hold_limit);
        let lead_over_tau = p.lead / std::f64::consts::TAU;
        assert!((thread_ground_speed(&p, 1.0, 0.3, 2.0) - (0.3 + 2.0 * lead_over_tau)).abs() < 1e-12);
        assert!((thread_ground_speed(&p, -1.0, 0.3, 2.0) - (0.3 - 2.0 * lead_over_tau)).abs() < 1e-12);
    }

    /// A rolling segment's threads slide sideways where they meet the ground: the ground
    /// resists that with the lateral gain, backward-Euler (k / (1 + k·c)), at the contact
    /// point one radius below the axis, so the moment opposes the roll and is −k′·r²·ω;
    /// at c = 0 it is the explicit −k·r²·ω. The resistance to the centre's own motion has no
    /// moment.
    #[test]
    fn a_roll_is_resisted_where_the_thread_meets_the_ground() {
        let p = DriveParams::default();
        let (r, k) = (0.055f32, p.lateral_gain as f32);
        let rolling = SegmentMotion { velocity: Vector::ZERO, roll_rate: 0.5 };
        let contact = GroundContact::flat(1e6);
        let screw = Screw { hand: 0.0, radius: r, length: L, roll_compliance: 0.0 };
        let explicit = screw_drive(&p, 1.0, 0.0, Vector::X, rolling, contact, screw);
        assert!((explicit.roll_torque + k * r * r * 0.5).abs() < 1e-6, "{explicit:?}");
        // The contact point moves sideways by r·ω to the left (+y): the ground pushes right.
        assert!((explicit.force.y + k * r * 0.5).abs() < 1e-5, "{explicit:?}");
        let c = 0.05f32;
        let implicit = screw_drive(&p, 1.0, 0.0, Vector::X, rolling, contact, Screw { roll_compliance: c, ..screw });
        let expected = -k / (1.0 + k * c) * r * r * 0.5;
        assert!((implicit.roll_torque - expected).abs() < 1e-6, "{implicit:?} vs {expected}");
        let sliding = SegmentMotion { velocity: Vector::new(0.0, 0.01, 0.0), roll_rate: 0.0 };
        let slid = screw_drive(&p, 1.0, 0.0, Vector::X, sliding, contact, screw);
        assert_eq!(slid.roll_torque, 0.0);
        assert!((slid.force.y + k * 0.01).abs() < 1e-5, "{slid:?}");
    }

    /// The roll's compliance is dt·(1/m + r²/I_axis), the axis being the segment's local x.
    #[test]
    fn the_roll_compliance_comes_from_the_mass_and_the_axis_inertia() {
        let mass = MassProperties::new(Vector::ZERO, 2.0, Vector::new(0.004, 0.01, 0.01));
        let screw = Screw::of(&DriveParams::default(), 0, 0.05, L).stepped(&mass, 0.02);
        let expected = 0.02 * (0.5 + 0.05 * 0.05 / 0.004);
        assert!((screw.roll_compliance - expected).abs() < 1e-6, "{} vs {expected}", screw.roll_compliance);
    }
}
