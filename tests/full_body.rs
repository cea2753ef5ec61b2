//! The full-body plant in closed loop with the MILP: episodes through the `sim` binary and
//! the library, the MCAP log read back, reproducibility, stability, and robot-file errors.

mod common;

use std::collections::BTreeMap;
use std::sync::Arc;

use bliss_planner::{MilpPlanner, World};
use bliss_sim::robot::Robot;
use bliss_sim::{run_batch, run_episode, EpisodeEnd, EpisodeSettings, FullBodyPlant, Plant, RunOutcome};

fn robot() -> Arc<Robot> {
    Arc::new(Robot::load(common::root().join("robots/eels.toml")).unwrap())
}

fn world_for(name: &str, robot: &Robot) -> World {
    let w = World::load(common::world_path(name)).unwrap();
    let cfg = robot.planner_config_for(&w);
    w.with_planner(cfg).unwrap()
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The outcome without wall-clock fields.
fn deterministic_part(r: &RunOutcome) -> String {
    let mut v = serde_json::to_value(r).unwrap();
    v["compute_time"] = serde_json::Value::Null;
    v["physics"]["wall_time"] = serde_json::Value::Null;
    for p in v["plan_log"].as_array_mut().unwrap() {
        p["stats"]["wall_time"] = serde_json::Value::Null;
    }
    v.to_string()
}

#[test]
fn full_body_episode_on_standard_reaches_the_goal_stably_and_reproducibly() {
    let robot = robot();
    let w = world_for("standard", &robot);
    let settings = EpisodeSettings {
        record_trace: true,
        ..Default::default()
    };
    let run = |seed| {
        let mut plant = FullBodyPlant::new(robot.clone());
        run_episode(&w, &MilpPlanner, &mut plant, seed, &settings)
    };
    let a = run(11);
    assert_eq!(a.end, EpisodeEnd::Reached, "{:?}", a.end);
    assert!(a.success && a.collisions.is_empty());
    assert!(
        a.final_goal_error < 1.0,
        "true head within a metre of the goal: {}",
        a.final_goal_error
    );
    let p = a.physics.expect("physics stats");
    assert!(p.steps > 1000 && p.stepped_time > 10.0 && p.wall_time > 0.0);
    // The estimate drifted from the truth while blind, and scans brought it back.
    assert!(a.max_drift > 0.02, "drift {}", a.max_drift);
    let scans: Vec<_> = a.trace.iter().filter(|t| t.scan && t.time > 0.0).collect();
    assert!(!scans.is_empty());
    for s in scans {
        assert!((s.truth - s.estimate).norm() < 0.2, "scan fix at t = {}", s.time);
    }
    // Same seed, same episode, bit for bit (trace included).
    let b = run(11);
    assert_eq!(deterministic_part(&a), deterministic_part(&b));
}

#[test]
fn full_body_batch_is_identical_with_one_and_two_threads() {
    let robot = robot();
    let w = world_for("entrapped", &robot);
    let r2 = robot.clone();
    let make = move || -> Box<dyn Plant> { Box::new(FullBodyPlant::new(r2.clone())) };
    let settings = EpisodeSettings::default();
    let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
    let one = pool(1).install(|| run_batch(&w, &MilpPlanner, &make, 2, 5, &settings, None));
    let two = pool(2).install(|| run_batch(&w, &MilpPlanner, &make, 2, 5, &settings, None));
    let strip = |v: &[RunOutcome]| v.iter().map(deterministic_part).collect::<Vec<_>>();
    assert_eq!(strip(&one), strip(&two));
}

#[test]
fn sim_runs_one_full_body_episode_by_default_and_its_mcap_reads_back() {
    let dir = common::scratch("fb-mcap");
    let path = dir.join("episode.mcap");
    let o = common::sim(&["worlds/standard.toml", "--seed", "2", "--mcap", path.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    for key in [
        "reached goal",
        "collisions",
        "ET ",
        "CT ",
        "max drift",
        "× real time",
        "MCAP log",
    ] {
        assert!(out.contains(key), "summary shows {key}: {out}");
    }
    // "ET 166.00 s (33 moves, 1 scans)" and "CT 0.712 s over 2 planning calls".
    let number_after = |line: &str, marker: &str| -> u64 {
        out.lines()
            .find(|l| l.starts_with(line))
            .and_then(|l| l.split(marker).nth(1))
            .and_then(|s| s.split_whitespace().next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no number after '{marker}' on the {line} line: {out}"))
    };
    let scans = number_after("ET", ", ");
    let plans = number_after("CT", "over ");

    let bytes = std::fs::read(&path).unwrap();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut schemas: BTreeMap<String, (String, String, String)> = BTreeMap::new();
    let mut last_time = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().expect("every channel has a schema");
        schemas.insert(
            m.channel.topic.clone(),
            (
                schema.name.clone(),
                schema.encoding.clone(),
                m.channel.message_encoding.clone(),
            ),
        );
        // Every message is JSON; its schema is JSON too.
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        serde_json::from_slice::<serde_json::Value>(&schema.data).unwrap();
        if m.channel.topic == "/tf" {
            assert_eq!(v["transforms"].as_array().unwrap().len(), 10, "one transform per link");
            assert!(m.log_time >= last_time, "poses in time order");
            last_time = m.log_time;
        }
        *counts.entry(m.channel.topic.clone()).or_default() += 1;
    }
    let expect = [
        ("/tf", "foxglove.FrameTransforms"),
        ("/robot", "foxglove.SceneUpdate"),
        ("/estimate", "foxglove.PoseInFrame"),
        ("/truth", "foxglove.PoseInFrame"),
        ("/drift", "bliss.Drift"),
        ("/world", "foxglove.SceneUpdate"),
        ("/plan", "foxglove.SceneUpdate"),
        ("/scans", "foxglove.SceneUpdate"),
        ("/log", "foxglove.Log"),
    ];
    for (topic, schema) in expect {
        let (name, enc, msg_enc) = &schemas[topic];
        assert_eq!(
            (name.as_str(), enc.as_str(), msg_enc.as_str()),
            (schema, "jsonschema", "json"),
            "{topic}"
        );
    }
    assert_eq!(counts["/world"], 1);
    assert_eq!(counts["/plan"], plans);
    assert_eq!(counts["/scans"], scans);
    assert_eq!(counts["/tf"], counts["/robot"]);
    assert_eq!(counts["/tf"], counts["/estimate"]);
    // 20 Hz over the stepped time of an episode of more than a minute of driving.
    assert!(counts["/tf"] > 20 * 50, "{counts:?}");
    assert_eq!(
        counts.get("/collisions").copied().unwrap_or(0),
        0,
        "a collision-free episode"
    );
}

/// The `/world` SceneUpdate of an MCAP file, as JSON.
fn world_scene(path: &std::path::Path) -> serde_json::Value {
    let bytes = std::fs::read(path).unwrap();
    let world = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .find(|m| m.channel.topic == "/world")
        .expect("a /world message");
    serde_json::from_slice(&world.data).unwrap()
}

/// Foxglove sees the terrain: the `/world` scene of a snowfield episode carries one entity
/// per patch, its polygon and a label with its numbers.
#[test]
fn the_mcap_world_scene_shows_the_terrain_patches() {
    let dir = common::scratch("fb-terrain-mcap");
    let path = dir.join("snow.mcap");
    let o = common::sim(&["worlds/snowfield.toml", "--mcap", path.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = world_scene(&path);
    let entities = v["entities"].as_array().unwrap();
    for (id, label) in [
        ("terrain/soft snow", "traction 0.8"),
        ("terrain/regolith", "traction 1.2"),
    ] {
        let e = entities
            .iter()
            .find(|e| e["id"] == id)
            .unwrap_or_else(|| panic!("no entity {id}"));
        assert_eq!(
            e["triangles"][0]["points"].as_array().unwrap().len(),
            3,
            "{id}: one triangle"
        );
        assert!(e["texts"][0]["text"].as_str().unwrap().contains(label), "{id}");
    }
}

/// Foxglove sees uneven ground: the `/world` scene of a dunes episode carries the ground
/// as an indexed triangle mesh with the world's heights (within ±6 cm, both signs), one
/// colour per vertex, and the block standing from below the lowest ground under it.
#[test]
fn the_mcap_world_scene_shows_the_uneven_ground() {
    let dir = common::scratch("fb-dunes-mcap");
    let path = dir.join("dunes.mcap");
    let o = common::sim(&["worlds/dunes.toml", "--mcap", path.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = world_scene(&path);
    let entities = v["entities"].as_array().unwrap();
    let ground = entities
        .iter()
        .find(|e| e["id"] == "terrain/ground")
        .expect("a ground mesh");
    let mesh = &ground["triangles"][0];
    let points = mesh["points"].as_array().unwrap();
    let indices = mesh["indices"].as_array().unwrap();
    assert!(points.len() > 1000, "{} vertices", points.len());
    assert_eq!(mesh["colors"].as_array().unwrap().len(), points.len());
    assert!(!indices.is_empty() && indices.len() % 3 == 0);
    assert!(indices.iter().all(|i| (i.as_u64().unwrap() as usize) < points.len()));
    let z: Vec<f64> = points.iter().map(|p| p["z"].as_f64().unwrap()).collect();
    let (low, high) = z
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &h| (a.min(h), b.max(h)));
    assert!(
        low < -0.01 && high > 0.01 && low >= -0.06 - 1e-9 && high <= 0.06 + 1e-9,
        "{low} .. {high}"
    );
    let block = entities.iter().find(|e| e["id"] == "obstacle/block").unwrap();
    let block_low = block["triangles"][0]["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["z"].as_f64().unwrap())
        .fold(f64::INFINITY, f64::min);
    assert!(block_low < 0.0, "the block stands from below the ground: {block_low}");
}

#[test]
fn stability_command_reports_each_episode() {
    let o = common::sim(&["stability", "worlds/entrapped.toml", "--episodes", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("1 episodes, 0 unstable"), "{out}");
}

#[test]
fn physics_bench_prints_its_table() {
    let o = common::sim(&["physics-bench", "--seconds", "5", "--repeats", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("× real time") && out.contains("median"), "{out}");
}

const SEGMENT: &str = r#"<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.2"/></geometry></collision>"#;

fn urdf(joint_type: &str, parent: &str, extra: &str) -> String {
    format!(
        r#"<robot name="t">
  <link name="a">{SEGMENT}</link>
  <link name="m"/>
  <link name="b">{SEGMENT}</link>
  <link name="scan_sensor"/>
  <joint name="yaw_1" type="{joint_type}"><parent link="{parent}"/><child link="m"/><origin xyz="-0.12 0 0"/><axis xyz="0 0 1"/><limit lower="-0.5" upper="0.5" effort="10" velocity="1"/></joint>
  <joint name="pitch_1" type="revolute"><parent link="m"/><child link="b"/><origin xyz="0 0 0"/><axis xyz="0 1 0"/><limit lower="-0.5" upper="0.5" effort="10" velocity="1"/></joint>
  <joint name="s" type="fixed"><parent link="a"/><child link="scan_sensor"/></joint>
  {extra}
</robot>"#
    )
}

#[test]
fn bad_robot_files_give_clear_errors_not_panics() {
    let dir = common::scratch("bad-robots");
    let good = urdf("revolute", "a", "");
    let massless = good.replacen(&format!(r#"<link name="b">{SEGMENT}</link>"#), r#"<link name="b"/>"#, 1);
    let cases: Vec<(&str, String, &str, &str)> = vec![
        (
            "missing-urdf",
            String::new(),
            "urdf = \"nowhere.urdf\"\nraise = 1\n",
            "unknown field",
        ),
        (
            "missing-file",
            String::new(),
            "urdf = \"nowhere.urdf\"\n",
            "cannot read file",
        ),
        ("broken-xml", "<robot name='x'><link".into(), "", "malformed URDF"),
        (
            "unknown-parent",
            urdf("revolute", "ghost", ""),
            "",
            "unknown parent link 'ghost'",
        ),
        (
            "cycle",
            urdf(
                "revolute",
                "a",
                r#"<joint name="loop" type="fixed"><parent link="b"/><child link="a"/></joint>"#,
            ),
            "",
            "cycle",
        ),
        ("unsupported-joint", urdf("prismatic", "a", ""), "", "type prismatic"),
        ("massless", massless, "", "link 'b' has no mass"),
        (
            "bad-param",
            good.clone(),
            "[drive]\nefficiency = 2.0\n",
            "drive.efficiency",
        ),
        // The default slip-law gains are far too stiff for these 1 kg links at half scale
        // (0.125 kg): refused at load instead of capped.
        ("too-stiff", good.clone(), "", "too stiff for the time step"),
    ];
    for (name, urdf_text, toml_extra, expected) in cases {
        let urdf_path = dir.join(format!("{name}.urdf"));
        if !urdf_text.is_empty() {
            std::fs::write(&urdf_path, &urdf_text).unwrap();
        }
        let toml_path = dir.join(format!("{name}.toml"));
        let toml_text = if toml_extra.starts_with("urdf") {
            toml_extra.to_string()
        } else {
            format!("urdf = \"{name}.urdf\"\nscan.raise_angles = [0.3]\n{toml_extra}")
        };
        std::fs::write(&toml_path, toml_text).unwrap();
        let o = common::sim(&[
            "worlds/standard.toml",
            "--no-mcap",
            "--robot",
            toml_path.to_str().unwrap(),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(err.contains(expected), "{name}: expected '{expected}' in: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
    // The good two-segment robot loads.
    std::fs::write(dir.join("good.urdf"), good).unwrap();
    std::fs::write(
        dir.join("good.toml"),
        "urdf = \"good.urdf\"\nscan.raise_angles = [0.3]\n[drive]\nshear_modulus = 3.0\nlateral_gain = 4.0\n",
    )
    .unwrap();
    assert!(Robot::load(dir.join("good.toml")).is_ok());
}

/// Across episodes the calibrated odometry's error is unbiased: over 60 full-body episodes
/// on standard (the shipped robot), the first scan's correction, along and across the
/// path, has a mean within half its standard deviation; and the episodes differ (their
/// corrections spread, as their random inputs do). Fails with the stale speed factor
/// (0.78: every episode over-reads by about 10 % of the distance, mean/sd ≈ 5).
#[test]
fn the_first_scans_correct_an_unbiased_error_over_sixty_episodes() {
    let robot = robot();
    let w = world_for("standard", &robot);
    let runs = run_batch(
        &w,
        &MilpPlanner,
        &|| Box::new(FullBodyPlant::new(robot.clone())) as Box<dyn Plant>,
        60,
        5,
        &EpisodeSettings::default(),
        None,
    );
    // Every run lists its random inputs: the seven sources, with the per-step ones drawn.
    for r in &runs {
        let noise = r.noise.as_ref().expect("the full body lists its random inputs");
        assert_eq!((noise.seed, noise.sources.len()), (r.seed, 7));
        assert!(noise.sources.iter().all(|s| s.on && s.draws > 0), "{noise:?}");
    }
    let first: Vec<_> = runs
        .iter()
        .filter_map(|r| r.scan_corrections.first().copied())
        .collect();
    assert!(first.len() >= 55, "{} of 60 episodes scanned", first.len());
    let stats = |x: Vec<f64>| {
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let sd = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        (mean, sd)
    };
    let (along, along_sd) = stats(first.iter().map(|c| c.along).collect());
    let (cross, cross_sd) = stats(first.iter().map(|c| c.cross).collect());
    assert!(
        along_sd > 0.01 && cross_sd > 0.005,
        "episodes differ: sd {along_sd}, {cross_sd} m"
    );
    assert!(along.abs() < 0.5 * along_sd, "along: mean {along} m, sd {along_sd} m");
    assert!(cross.abs() < 0.5 * cross_sd, "cross: mean {cross} m, sd {cross_sd} m");
}
