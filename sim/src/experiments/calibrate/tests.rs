use super::*;

/// For normal errors the tail σ is the RMS; for a heavy-tailed mixture (90 % N(0, 1),
/// 10 % N(0, 5²), RMS 1.84) its 99 % quantile puts it far above.
#[test]
fn the_tail_sigma_is_the_rms_for_normal_errors_and_larger_for_heavy_tails() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let normal: Vec<f64> = (0..20000).map(|_| 2.0 * rng.sample::<f64, _>(StandardNormal)).collect();
    let t = tail_sigma(&normal, &normal[..10000]);
    assert!((t - 2.0).abs() < 0.1, "normal σ 2: tail σ {t}");
    let mixed: Vec<f64> = (0..20000)
        .map(|i| if i % 10 == 0 { 5.0 } else { 1.0 } * rng.sample::<f64, _>(StandardNormal))
        .collect();
    let rms = (mixed.iter().map(|x| x * x).sum::<f64>() / mixed.len() as f64).sqrt();
    let t = tail_sigma(&mixed, &[]);
    assert!((rms - 1.84).abs() < 0.1 && t > 1.5 * rms, "RMS {rms}, tail σ {t}");
    assert!(tail_sigma(&[], &[]).is_nan());
    assert_eq!(quantile(&[1.0, 2.0, 3.0], 0.75), 2.5);
}

#[test]
fn an_unstable_leg_is_left_out_and_listed_and_other_errors_stop_the_calibration() {
    let unstable = || PlantError::Unstable {
        time: 3.0,
        what: "body 9 sank".into(),
    };
    let ok = |x: f64| Ok(vec![(0.0, x, 0.0)]);
    let (legs, bad) = sort_legs(vec![(0, 10, ok(1.0)), (1, 11, Err(unstable())), (2, 12, ok(2.0))]).unwrap();
    assert_eq!(legs.len(), 2);
    assert_eq!((legs[0][0].1, legs[1][0].1), (1.0, 2.0));
    assert_eq!((bad.len(), bad[0].leg, bad[0].seed), (1, 1, 11));
    assert!(bad[0].reason.contains("body 9 sank"), "{}", bad[0].reason);
    // Every leg unstable: nothing to fit.
    assert!(matches!(
        sort_legs::<LegSamples>(vec![(0, 10, Err(unstable()))]),
        Err(PlantError::Unstable { .. })
    ));
    // A bad start is the caller's error, not a leg to skip.
    let bad_start = sort_legs(vec![
        (0, 10, ok(1.0)),
        (1, 11, Err(PlantError::InvalidStart("inside".into()))),
    ]);
    assert!(matches!(bad_start, Err(PlantError::InvalidStart(_))));
}

#[test]
fn line_fit_recovers_a_line_and_keeps_the_intercept_non_negative() {
    let pts: Vec<(f64, f64)> = (0..10).map(|k| (k as f64, 0.02 + 0.01 * k as f64)).collect();
    let (a, b) = fit_line(&pts);
    assert!((a - 0.02).abs() < 1e-12 && (b - 0.01).abs() < 1e-12);
    let pts = [(1.0, 0.0), (2.0, 0.5), (3.0, 1.0)];
    let (a, b) = fit_line(&pts);
    assert_eq!(a, 0.0);
    assert!(b > 0.0);
}

/// The legs drive on the ground they are given. On Earth's ice, with the odometry's slip
/// model calibrated there, most of the blind error comes from the episode's random
/// inputs: switching every one off leaves under 60 % of it (measured, 6 legs of 60 s:
/// 0.083 of 0.173 m). At Enceladus's gravity the body presses on the ground with 1/87 of
/// its weight, the Earth-calibrated slip model is wrong there and the physics carries the
/// error (1.15 m with the random inputs, 1.18 m without). Fails if the legs ignore the
/// ground they are given or the noise mask.
#[test]
fn on_earth_the_random_inputs_carry_the_drift_and_at_low_gravity_the_physics() {
    use crate::plants::full_body::noise::NoiseSource;
    // The Earth-ice slip model everywhere (without the robot file's `[ground_drift]`).
    let robot = {
        let r = crate::plants::full_body::tests::eels();
        let mut params = r.params.clone();
        params.ground_drift = None;
        std::sync::Arc::new(r.with_params(params).unwrap())
    };
    let (all, quiet) = (NoiseMask::ALL_ON, NoiseMask::without(&NoiseSource::FULL_BODY));
    let along_at_end = |noise: NoiseMask, gravity: f64| {
        let spec = CalibrationSpec {
            legs: 6,
            leg_time: 60.0,
            seed: 4,
            gravity,
            noise,
            ..Default::default()
        };
        run_calibration(robot.clone(), &spec)
            .unwrap()
            .bins
            .last()
            .unwrap()
            .along
    };
    let (earth_on, earth_off) = (along_at_end(all, 9.81), along_at_end(quiet, 9.81));
    let (low_on, low_off) = (along_at_end(all, 0.113), along_at_end(quiet, 0.113));
    assert!(
        earth_off < 0.6 * earth_on,
        "Earth: {earth_off} m without the random inputs, {earth_on} m with"
    );
    assert!(
        low_on > 4.0 * earth_on,
        "blind error after 60 s: {low_on} m at g = 0.113, {earth_on} m on Earth"
    );
    assert!(
        (low_off - low_on).abs() < 0.2 * low_on,
        "the physics carries it at low gravity: {low_off} m without the random inputs, {low_on} m with"
    );
    assert!(open_ground(0.0, 0.1).is_err() && open_ground(0.113, 3.0).is_err());
    assert!(open_ground(f64::NAN, 0.1)
        .unwrap_err()
        .to_string()
        .contains("gravity NaN"));
}

#[test]
fn writing_the_model_keeps_comments_and_other_keys() {
    let dir = std::env::temp_dir().join(format!("bliss-calib-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("r.toml");
    std::fs::write(&p, "# my robot\nscale = 0.5\n\n[planner]\nsigma_scan = 0.1 # old\n").unwrap();
    let table = PathFrameTable {
        times: vec![0.0, 2.0, 4.0],
        along: vec![0.02, 0.031234567, 0.05],
        cross: vec![0.02, 0.021, 0.03],
    };
    write_planner_model(&p, 0.0312, 0.012346, Some("calibrated at g = 0.113 m/s²")).unwrap();
    write_path_frame(&p, &table).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.starts_with("# my robot\nscale = 0.5"), "{text}");
    let v: toml::Value = toml::from_str(&text).unwrap();
    assert_eq!(v["planner"]["sigma_scan"].as_float(), Some(0.0312));
    assert_eq!(v["planner"]["sigma_rate"].as_float(), Some(0.01235));
    assert!(
        text.contains("sigma_rate = 0.01235 # calibrated at g = 0.113 m/s²"),
        "{text}"
    );
    // The direction-aware table reads back as the robot file's own type.
    let planner: crate::robot::params::PlannerModel = v["planner"].clone().try_into().unwrap();
    let back = planner.path_frame.clone().expect("a path frame table");
    assert_eq!(back.along, vec![0.02, 0.03123, 0.05]);
    assert_eq!(back.times, table.times);
    let model = planner.path_frame_model().unwrap();
    assert_eq!(model.reference_rate, 0.01235);
    model.validate().unwrap();
    std::fs::remove_dir_all(&dir).ok();
}

/// Calibration on a world's ground: the legs drive from its start over its terrain
/// (its obstacles gone, its bounds grown so a leg stays on its heightfield), and over
/// bumps the odometry over-reads more than on flat ice with the same legs.
#[test]
fn calibration_drives_on_the_ground_of_a_given_world() {
    let robot = crate::plants::full_body::tests::eels();
    let dunes = World::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../worlds/dunes.toml")).unwrap();
    let base = CalibrationSpec {
        legs: 4,
        leg_time: 30.0,
        ..Default::default()
    };
    let on_dunes = base.clone().on_world(&dunes);
    let w = leg_world(&robot, &on_dunes).unwrap();
    assert!(w.obstacles.is_empty() && w.start == dunes.start && w.terrain == dunes.terrain);
    assert!(w.bounds.min[0] < dunes.bounds.min[0] - 10.0 && w.bounds.max[1] > dunes.bounds.max[1] + 10.0);
    let flat = run_calibration(robot.clone(), &base).unwrap();
    let bumpy = run_calibration(robot, &on_dunes).unwrap();
    // The planar odometry over-reads on every rise: the legs' mean along-track error at
    // 30 s is 0.043 m on the dunes against −0.002 m on the flat (measured), where the same
    // legs on the flat would give the same numbers exactly. (Their σ does not grow: 0.096
    // against 0.114 m over these 4 legs; 0.00507 against 0.00508 m/s over 40.)
    let (f, b) = (flat.bins.last().unwrap().mean_along, bumpy.bins.last().unwrap().mean_along);
    assert!(b > f + 0.02, "along-track bias after 30 s: {b} m on the dunes vs {f} m on flat ice");
}

/// A mis-set speed factor is found: a copy of the shipped robot whose odometry believes
/// 0.7 of the thread speed (the shipped calibration says 0.927) is calibrated back to
/// within 3 % of the shipped factor, and its legs' mean along-track error at the end falls
/// from most of the error to a fraction of it.
#[test]
fn calibration_finds_a_mis_set_speed_factor() {
    let shipped = crate::plants::full_body::tests::eels();
    let mut params = shipped.params.clone();
    params.odometry.speed_factor = 0.7;
    params.odometry.load_slip = 0.0;
    params.odometry.curvature_slip = 0.0;
    let wrong = std::sync::Arc::new(shipped.with_params(params).unwrap());
    let spec = CalibrationSpec {
        legs: 8,
        leg_time: 30.0,
        seed: 2,
        ..Default::default()
    };
    let before = run_calibration(wrong.clone(), &spec).unwrap();
    let (robot, after) = slip::calibrate_odometry(wrong, &spec).unwrap();
    let found = robot.params.odometry.speed_factor;
    let target = shipped.params.odometry.speed_factor;
    assert!(
        (found - target).abs() < 0.03 * target,
        "found {found}, shipped {target}"
    );
    let slip = after.slip.as_ref().expect("the passes are recorded");
    assert!(!slip.passes.is_empty() && slip.model.speed_factor == found);
    let end = |c: &Calibration| c.bins.last().map(|b| (b.mean_along.abs(), b.along)).unwrap();
    let ((bias_before, rms_before), (bias_after, rms_after)) = (end(&before), end(&after));
    assert!(
        bias_before > 0.8 * rms_before,
        "mis-set: bias {bias_before} of {rms_before} m"
    );
    assert!(
        bias_after < 0.5 * rms_after,
        "calibrated: bias {bias_after} of {rms_after} m"
    );
}

/// On a ground the robot's `[ground_drift]` table covers, the slip calibration drives its
/// legs with the model it fits, not with the table's entry for that ground: with an entry
/// that is far off (speed factor 0.5) the final legs are still unbiased.
#[test]
fn the_slip_calibration_drives_the_model_it_fits_not_the_ground_table() {
    use crate::robot::ground_drift::{GroundCalibration, GroundDrift};
    let shipped = crate::plants::full_body::tests::eels();
    let mut params = shipped.params.clone();
    let mut far_off = params.odometry.clone();
    far_off.speed_factor = 0.5;
    params.ground_drift = Some(GroundDrift {
        frictions: vec![0.5],
        tractions: vec![1.0],
        gravities: vec![9.81],
        grounds: vec![GroundCalibration::of(&far_off, 0.005, 0.0)],
    });
    let robot = std::sync::Arc::new(shipped.with_params(params).unwrap());
    let spec = CalibrationSpec {
        legs: 8,
        leg_time: 30.0,
        seed: 2,
        ..Default::default()
    }
    .on_world(&grounds::ground_world(0.5, 1.0, 9.81).unwrap());
    let (fitted, after) = slip::calibrate_odometry(robot, &spec).unwrap();
    let b = after.bins.last().unwrap();
    assert!(
        b.mean_along.abs() < 0.5 * b.along,
        "final legs: bias {} of {} m (speed factor {})",
        b.mean_along,
        b.along,
        fitted.params.odometry.speed_factor
    );
    assert!(fitted.params.ground_drift.is_none());
}

/// The power-law fit recovers an exact a·t^p, and the line fit an exact line.
#[test]
fn the_per_axis_fits_recover_known_growth() {
    let power: Vec<(f64, f64)> = (1..=40).map(|i| (2.0 * i as f64, 0.004 * (2.0 * i as f64).powf(1.5))).collect();
    let (a, p) = fit_power(&power);
    assert!((a - 0.004).abs() < 1e-12 && (p - 1.5).abs() < 1e-12, "{a} t^{p}");
    let line: Vec<(f64, f64)> = (0..=40).map(|i| (2.0 * i as f64, 0.02 + 0.003 * 2.0 * i as f64)).collect();
    let (s, r) = fit_line(&line);
    assert!((s - 0.02).abs() < 1e-12 && (r - 0.003).abs() < 1e-12);
    assert!(fit_power(&[(0.0, 1.0), (1.0, 0.0)]).0.is_nan());
}

/// Without a start turn the legs' waypoints are the heading random walk from the start
/// heading, drawing nothing more; with one the first waypoint's heading is off by the drawn
/// turn and the walk goes on from there.
#[test]
fn legs_start_straight_on_unless_a_start_turn_is_asked_for() {
    let start = Vec2::new(1.0, 2.0);
    let ahead = Vec2::new(0.3f64.cos(), 0.3f64.sin());
    let straight = CalibrationSpec { turn_sigma: 0.0, ..Default::default() };
    let first = leg_targets(start, 0.3, 0.5, 3, &straight, &mut ChaCha8Rng::seed_from_u64(7));
    assert!((first[0] - (start + ahead * 0.5)).norm() < 1e-12);
    assert!((first[2] - (start + ahead * 1.5)).norm() < 1e-12);
    let turning = CalibrationSpec { turn_sigma: 0.0, start_turn_sigma: 0.5, ..Default::default() };
    let turn: f64 = 0.5 * ChaCha8Rng::seed_from_u64(7).sample::<f64, _>(StandardNormal);
    let turned = leg_targets(start, 0.3, 0.5, 3, &turning, &mut ChaCha8Rng::seed_from_u64(7));
    let d = turned[0] - start;
    assert!(turn.abs() > 1e-3 && (d.y.atan2(d.x) - (0.3 + turn)).abs() < 1e-12, "{turned:?}, turn {turn}");
    assert!((turned[2] - (start + d * 3.0)).norm() < 1e-12);
    let walk = CalibrationSpec::default();
    let targets = leg_targets(start, 0.3, 0.5, 5, &walk, &mut ChaCha8Rng::seed_from_u64(9));
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (mut heading, mut p) = (0.3, start);
    for q in targets {
        heading += 0.1 * rng.sample::<f64, _>(StandardNormal);
        p = p + Vec2::new(heading.cos(), heading.sin()) * 0.5;
        assert!((q - p).norm() < 1e-12);
    }
}
