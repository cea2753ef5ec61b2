use super::*;

fn ctrl() -> TrackingController {
    TrackingController::new(ControllerParams::default(), 0.2, vec![0.6; 4], 0.3)
}

#[test]
fn steers_towards_a_waypoint_on_the_left() {
    let mut c = ctrl();
    c.set_target(Vec2::new(0.0, 0.0), Vec2::new(1.0, 1.0), 1.0);
    let cmd = c.command(Vec2::new(0.0, 0.0), 0.0, 2.0, BelievedMotion::at(0.0));
    assert!(cmd.bend[0] > 0.0, "{cmd:?}");
    let mut c = ctrl();
    c.set_target(Vec2::new(0.0, 0.0), Vec2::new(1.0, -1.0), 1.0);
    assert!(c.command(Vec2::new(0.0, 0.0), 0.0, 2.0, BelievedMotion::at(0.0)).bend[0] < 0.0);
}

#[test]
fn speed_keeps_the_schedule_and_stops_at_the_waypoint() {
    let mut c = ctrl();
    c.set_target(Vec2::new(0.0, 0.0), Vec2::new(0.2, 0.0), 1.0);
    let cmd = c.command(Vec2::new(0.0, 0.0), 0.0, 2.0, BelievedMotion::at(0.0));
    assert!((cmd.speed - 0.1).abs() < 1e-9);
    // Far behind schedule: capped at top speed.
    assert_eq!(c.command(Vec2::new(-5.0, 0.0), 0.0, 1.0, BelievedMotion::at(0.0)).speed, 0.3);
    assert_eq!(c.command(Vec2::new(0.2, 0.0), 0.0, 1.0, BelievedMotion::at(0.0)).speed, 0.0);
}

/// With a grip of a = 0.5 m/s² and commands every 0.1 s, the speed rises by 0.05 m/s
/// per command, holds on a tight arc at √(a/κ), and falls by 0.05 per command to a stop.
#[test]
fn speed_changes_no_faster_than_the_grip_allows() {
    let mut c = ctrl().with_grip(0.5, 0.1);
    c.set_target(Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0), 1.0);
    let speeds: Vec<f64> =
        (0..8).map(|_| c.command(Vec2::new(0.0, 0.0), 0.0, 2.0, BelievedMotion::at(0.0)).speed).collect();
    for (k, v) in speeds.iter().enumerate() {
        let expected = (0.05 * (k + 1) as f64).min(0.3);
        assert!((v - expected).abs() < 1e-12, "command {k}: {v}, expected {expected}");
    }
    let stops: Vec<f64> = (0..3).map(|_| c.hold(BelievedMotion::at(0.0)).speed).collect();
    assert!((stops[0] - 0.25).abs() < 1e-12 && (stops[2] - 0.15).abs() < 1e-12, "{stops:?}");
    // A waypoint 45° to the left at 0.4 m: the pursuit arc has κ = 2 sin 45° / 0.4 m.
    // (A = 0.1 m/s² and a 10 s command period, so that only the turn binds.)
    let mut c = ctrl().with_grip(0.1, 10.0);
    c.set_target(Vec2::new(0.0, 0.0), Vec2::new(2.0, 2.0), 1.0);
    let v = c.command(Vec2::new(0.0, 0.0), 0.0, 2.0, BelievedMotion::at(0.0)).speed;
    let kappa = 2.0 * std::f64::consts::FRAC_PI_4.sin() / 0.4;
    assert!((v - (0.1 / kappa).sqrt()).abs() < 1e-12, "{v} on κ = {kappa}");
    // Braking for the end of the known path: 0.2 m before it, at most √(2 a d).
    let mut c = ctrl().with_grip(0.1, 10.0);
    c.set_path(vec![Vec2::new(0.0, 0.0), Vec2::new(0.2, 0.0)]);
    c.set_target(Vec2::new(0.0, 0.0), Vec2::new(0.2, 0.0), 1.0);
    let v = c.command(Vec2::new(0.0, 0.0), 0.0, 0.1, BelievedMotion::at(0.0)).speed;
    assert!((v - (2.0f64 * 0.1 * 0.2).sqrt()).abs() < 1e-12, "{v}");
    // With another leg after the waypoint it may go faster (here: the top speed).
    let mut c = ctrl().with_grip(0.1, 10.0);
    c.set_path(vec![Vec2::new(0.0, 0.0), Vec2::new(0.2, 0.0), Vec2::new(1.2, 0.0)]);
    c.set_target(Vec2::new(0.0, 0.0), Vec2::new(0.2, 0.0), 1.0);
    assert_eq!(c.command(Vec2::new(0.0, 0.0), 0.0, 0.1, BelievedMotion::at(0.0)).speed, 0.3);
    // Without a grip limit the first command is the schedule's speed at once.
    let mut free = ctrl();
    free.set_target(Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0), 1.0);
    assert_eq!(free.command(Vec2::new(0.0, 0.0), 0.0, 2.0, BelievedMotion::at(0.0)).speed, 0.3);
}

#[test]
fn body_follows_the_head_with_a_delay_of_one_spacing_per_junction() {
    let mut c = ctrl();
    c.set_target(Vec2::new(0.0, 0.0), Vec2::new(10.0, 3.0), 1.0);
    let first = c.command(Vec2::new(0.0, 0.0), 0.0, 10.0, BelievedMotion::at(0.0));
    assert!(first.bend[0] > 0.0);
    assert_eq!(first.bend[1], 0.0, "the next junction has not reached the bend yet");
    // Straight afterwards (the carrot dead ahead).
    let heading = 3.0f64.atan2(10.0);
    for k in 1..=30 {
        let s = k as f64 * 0.01;
        let cmd = c.command(Vec2::new(s * heading.cos(), s * heading.sin()), heading, 10.0, BelievedMotion::at(s));
        assert!(cmd.bend[0].abs() < 0.5 * first.bend[0], "the head straightens");
    }
    // After one spacing (0.2 m) the second junction bends as the head did at s = 0,
    // after two the third.
    assert!((c.bends(0.2)[1] - first.bend[0]).abs() < 1e-9);
    assert!((c.bends(0.4)[2] - first.bend[0]).abs() < 1e-9);
    assert_eq!(c.bends(0.3)[1], c.bend_at(0.1));
}

#[test]
fn known_path_is_followed_waypoint_by_waypoint() {
    let mut c = ctrl();
    let pts = vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0)];
    c.set_path(pts.clone());
    c.set_target(pts[0], pts[1], 1.0);
    assert_eq!(c.target, 1);
    // Near the corner, the carrot already turns up the next leg.
    let (point, leg) = c.nearest_on_path(Vec2::new(0.9, 0.0));
    let carrot = c.carrot(point, leg, 0.0);
    assert!(carrot.y > 0.0 && (carrot.x - 1.0).abs() < 1e-9, "{carrot:?}");
    c.set_target(pts[1], pts[2], 1.0);
    assert_eq!(c.target, 2);
}

#[test]
fn cross_track_error_is_the_distance_to_the_legs_around_the_waypoint() {
    let mut c = ctrl();
    assert_eq!(c.cross_track(Vec2::new(5.0, 5.0)), 0.0, "no path, no error");
    let pts = vec![
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(5.0, 1.0),
    ];
    c.set_path(pts.clone());
    c.set_target(pts[0], pts[1], 1.0);
    assert!((c.cross_track(Vec2::new(0.5, 0.1)) - 0.1).abs() < 1e-12);
    // Cutting the corner: nearer the next leg than the current one.
    assert!((c.cross_track(Vec2::new(0.95, 0.3)) - 0.05).abs() < 1e-12);
    // Beyond the start of the path, the distance to its first point.
    assert!((c.cross_track(Vec2::new(-0.3, -0.4)) - 0.5).abs() < 1e-12);
    // The legs far ahead do not count.
    assert!(c.cross_track(Vec2::new(4.0, 1.0)) > 2.9);
    c.set_target(pts[2], pts[3], 1.0);
    assert!(c.cross_track(Vec2::new(4.0, 1.0)) < 1e-12);
}

/// Largest cross-track error of a kinematic head (its heading turns at the head bend
/// over the spacing) driven along a quarter circle of radius 0.6 m between straights.
fn largest_error_round_a_bend(steering: Steering) -> f64 {
    let params = ControllerParams {
        steering,
        ..ControllerParams::default()
    };
    let mut c = TrackingController::new(params, 0.2, vec![0.6; 4], 0.3);
    let mut pts = vec![Vec2::new(-1.0, 0.0)];
    pts.extend((0..=12).map(|k| {
        let a = k as f64 / 12.0 * std::f64::consts::FRAC_PI_2;
        Vec2::new(0.6 * a.sin(), 0.6 * (1.0 - a.cos()))
    }));
    pts.push(Vec2::new(0.6, 2.0));
    c.set_path(pts.clone());
    let (mut p, mut heading, mut s) = (Vec2::new(-1.0, 0.0), 0.0f64, 0.0);
    let mut leg = 1;
    c.set_target(pts[0], pts[1], 1.0);
    let mut worst: f64 = 0.0;
    for _ in 0..4000 {
        let (a, b) = (pts[leg - 1], pts[leg]);
        if (p - b).dot(b - a) >= 0.0 {
            if leg + 1 == pts.len() {
                break;
            }
            leg += 1;
            c.set_target(pts[leg - 1], pts[leg], 1.0);
        }
        let cmd = c.command(p, heading, 1.0, BelievedMotion::at(s));
        let ds = 0.005;
        p = p + Vec2::new(heading.cos(), heading.sin()) * ds;
        heading += cmd.bend[0] / 0.2 * ds;
        s += ds;
        worst = worst.max(c.cross_track(p));
    }
    assert!(p.y > 1.9, "it went round: {p:?}");
    worst
}

/// The MPC option earns its place: it keeps closer to a bend the body can follow than
/// the pure-pursuit arc to a point 0.4 m ahead, which cuts the corner.
#[test]
fn mpc_steering_stays_closer_to_a_bend_than_pure_pursuit() {
    let pursuit = largest_error_round_a_bend(Steering::PurePursuit);
    let mpc = largest_error_round_a_bend(Steering::Mpc);
    assert!(mpc < 0.8 * pursuit, "mpc {mpc} m, pure pursuit {pursuit} m");
}

/// A head that lags behind the schedule (its waypoint's leg starts ahead of it) gets
/// the MPC's reference from where it is on the path, not from the leg's start.
/// A head behind the schedule (its waypoint already round a corner it has not reached)
/// follows the legs it has not yet driven: the carrot, the MPC's reference and the distance
/// still to go start from its nearest point on the path, not from the current leg (the
/// chord to the waypoint, which cut the corner into an obstacle at low gravity).
#[test]
fn a_head_behind_the_schedule_follows_the_legs_it_has_not_driven() {
    let mut c = ctrl();
    let pts = vec![Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0), Vec2::new(2.0, 2.0)];
    c.set_path(pts.clone());
    c.set_target(pts[1], pts[2], 1.0);
    let behind = Vec2::new(1.0, 0.1);
    let (point, leg) = c.nearest_on_path(behind);
    assert_eq!((point, leg), (Vec2::new(1.0, 0.0), 1));
    assert!((c.to_target(behind, leg) - 3.0).abs() < 1e-12);
    let r = c.reference(point, leg, 0.0, 3, 0.1);
    for (k, q) in r.iter().enumerate() {
        let want = Vec2::new(1.0 + 0.1 * (k + 1) as f64, 0.0);
        assert!((*q - want).norm() < 1e-12, "point {k}: {q:?}, want {want:?}");
    }
    let lookahead = c.params.lookahead;
    assert!((c.carrot(point, leg, 0.0) - Vec2::new(1.0 + lookahead, 0.0)).norm() < 1e-12);
    // Near the corner the carrot turns with the path; once the head is on the current leg
    // it is tracked there (it does not go back to the leg before).
    let (point, leg) = c.nearest_on_path(Vec2::new(1.95, 0.0));
    let r = c.reference(point, leg, 0.0, 2, 0.1);
    assert!((r[0] - Vec2::new(2.0, 0.05)).norm() < 1e-12 && (r[1] - Vec2::new(2.0, 0.15)).norm() < 1e-12, "{r:?}");
    c.command(Vec2::new(2.05, 0.5), std::f64::consts::FRAC_PI_2, 1.0, BelievedMotion::at(0.0));
    assert_eq!(c.tracked, 2);
    assert_eq!(c.nearest_on_path(Vec2::new(1.9, 0.0)).1, 2);
}

/// With a lag the commands stay within grip × lag of the believed speed (a body coasting at
/// 0.3 m/s is not asked to stop dead) and the brake for the path's end starts earlier by the
/// distance it coasts.
#[test]
fn with_a_lag_the_commands_follow_the_body_and_brake_earlier() {
    let coasting = BelievedMotion { distance: 0.0, speed: 0.3, lag: 2.0 };
    let mut c = ctrl().with_grip(0.05, 0.02);
    // Standing: the body still moves, so the threads come down to within 0.05 × 2 of it.
    let stops: Vec<f64> = (0..100).map(|_| c.hold(coasting).speed).collect();
    assert!(stops.iter().all(|&v| v >= 0.2 - 1e-12), "{:?}", &stops[..5]);
    assert!((stops[99] - 0.2).abs() < 1e-12);
    // Braking: 1 m before the path's end the command at 0.3 m/s already falls once the
    // coast (0.6 m) is counted, and not without a lag.
    let brake = |motion: BelievedMotion| {
        // Commands 10 s apart: the step's ramp does not bind.
        let mut c = ctrl().with_grip(0.05, 10.0);
        c.set_path(vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0)]);
        c.set_target(Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), 1.0);
        c.command(Vec2::new(0.0, 0.0), 0.0, 4.0, motion).speed
    };
    let lagged = brake(coasting);
    let prompt = brake(BelievedMotion { lag: 0.0, ..coasting });
    assert!((prompt - 0.25).abs() < 1e-12, "the schedule's 1 m in 4 s: {prompt}");
    assert!((lagged - (2.0f64 * 0.05 * 0.4).sqrt()).abs() < 1e-12, "braking for 0.4 m: {lagged}");
}

/// A body whose speed follows the commands through a lag of `lag` seconds, driven from
/// rest along 60 one-second legs of 0.15 m (top speed 0.3 m/s, grip 0.05 m/s²), then
/// held for 20 s: the lateness behind the schedule after each leg, m, where it comes to
/// rest (m before the path's end), and the commands.
fn lagged_body_on_a_schedule(lag: f64) -> (Vec<f64>, f64, Vec<f64>) {
    let dt = 0.02;
    let mut c = ctrl().with_grip(0.05, dt);
    let pts: Vec<Vec2> = (0..=60).map(|k| Vec2::new(0.15 * k as f64, 0.0)).collect();
    c.set_path(pts.clone());
    let (mut s, mut v) = (0.0f64, 0.0f64);
    let (mut lateness, mut commands) = (Vec::new(), Vec::new());
    let mut body = |cmd: f64, s: &mut f64, v: &mut f64| {
        *v += (cmd - *v) * (1.0 - (-dt / lag).exp());
        *s += *v * dt;
    };
    for leg in 1..pts.len() {
        c.set_target(pts[leg - 1], pts[leg], 1.0);
        for k in 0..50 {
            let time_left = (50 - k) as f64 * dt;
            let cmd = c.command(Vec2::new(s, 0.0), 0.0, time_left, BelievedMotion { distance: s, speed: v, lag });
            body(cmd.speed, &mut s, &mut v);
            commands.push(cmd.speed);
        }
        lateness.push(pts[leg].x - s);
    }
    for _ in 0..1000 {
        let cmd = c.hold(BelievedMotion { distance: s, speed: v, lag });
        body(cmd.speed, &mut s, &mut v);
    }
    (lateness, pts[60].x - s, commands)
}

/// Swings in a command series: the command falling by more than 0.03 m/s from a peak and
/// then rising again.
fn swings(commands: &[f64]) -> usize {
    let (mut peak, mut falling, mut n) = (0.0f64, false, 0);
    for w in commands.windows(2) {
        peak = peak.max(w[1]);
        if !falling && peak - w[1] > 0.03 {
            falling = true;
        } else if falling && w[1] > w[0] + 1e-9 {
            (falling, peak, n) = (false, w[1], n + 1);
        }
    }
    n
}

/// With a lag of 4 s (the body at Enceladus's gravity) the controller closes the start's
/// lateness without ringing (chasing each step's waypoint at once, a lagged body overshoots,
/// is stopped, and starts again): the lateness falls to a few centimetres and stays there,
/// the body never runs ahead of the schedule by more than 5 cm, the commands swing at most
/// once, and it comes to rest within 5 cm of the path's end.
#[test]
fn a_lagged_body_catches_up_with_the_schedule_without_ringing() {
    for lag in [1.0, 4.0] {
        let (lateness, rest, commands) = lagged_body_on_a_schedule(lag);
        let most = lateness.iter().cloned().fold(0.0, f64::max);
        assert!(most > 0.3, "lag {lag}: the start from rest leaves the body behind, {most} m");
        let settled = &lateness[35..55];
        assert!(settled.iter().all(|l| l.abs() < 0.05), "lag {lag}: lateness after 35 s {settled:?}");
        assert!(lateness[..55].iter().all(|&l| l > -0.05), "lag {lag}: ahead of the schedule {lateness:?}");
        assert!(swings(&commands) <= 1, "lag {lag}: {} swings", swings(&commands));
        assert!(rest.abs() < 0.05, "lag {lag}: at rest {rest} m before the path's end");
    }
}
