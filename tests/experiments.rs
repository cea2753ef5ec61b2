//! `sim eval` (with the collision-rate gate), `sim sweep` (table, CSV, JSON, plots),
//! `sim calibrate` and `sim tune`, end to end through the binary.

mod common;

use std::path::Path;

use common::{root, scratch, sim};

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A copy of the shipped robot with one parameter line replaced.
fn robot_variant(dir: &Path, name: &str, from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(root().join("robots/eels.toml")).unwrap();
    assert!(text.contains(from), "robots/eels.toml has `{from}`");
    let urdf = root().join("robots/eels.urdf");
    let text = text
        .replace(from, to)
        .replace("urdf = \"eels.urdf\"", &format!("urdf = \"{}\"", urdf.display()));
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn eval_prints_collision_rates_with_intervals_and_throughput() {
    let dir = scratch("eval");
    let json = dir.join("eval.json");
    let o = sim(&[
        "eval",
        "worlds/standard.toml",
        "--plant",
        "point-mass",
        "--runs",
        "4",
        "--quiet",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("collision % [95% CI]") && out.contains("episodes/s"),
        "{out}"
    );
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let c = &v["summaries"][0]["collision_rate"];
    assert_eq!(c["trials"], 4);
    let (lo, rate, hi) = (
        c["lower"].as_f64().unwrap(),
        c["rate"].as_f64().unwrap(),
        c["upper"].as_f64().unwrap(),
    );
    assert!(lo <= rate && rate <= hi && hi > 0.3, "a 4-run interval is wide: {c}");
    // Every run's seed is recorded, so any run can be replayed alone.
    let seeds: Vec<u64> = v["batches"][0]["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["seed"].as_u64().unwrap())
        .collect();
    assert_eq!(seeds.len(), 4);
    let replay = sim(&[
        "worlds/standard.toml",
        "--plant",
        "point-mass",
        "--replay",
        &seeds[2].to_string(),
    ]);
    let again = stdout(&replay);
    assert!(again.contains(&format!("seed           {}", seeds[2])), "{again}");
    let et = v["batches"][0]["runs"][2]["execution_time"].as_f64().unwrap();
    if et.is_finite() {
        assert!(
            again.contains(&format!("ET             {et:.2} s")),
            "same episode: {again}"
        );
    }
}

#[test]
fn gate_passes_the_shipped_robot_and_trips_on_a_broken_odometry() {
    let args = |robot: &str| {
        vec![
            "eval".to_string(),
            "worlds/standard.toml".into(),
            "--runs".into(),
            "8".into(),
            "--risk".into(),
            "0.1".into(),
            "--risk-semantics".into(),
            "episode".into(),
            "--gate".into(),
            "--quiet".into(),
            "--robot".into(),
            robot.into(),
        ]
    };
    let run = |a: Vec<String>| sim(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let ok = run(args("robots/eels.toml"));
    assert!(ok.status.success(), "{}{}", stdout(&ok), stderr(&ok));
    assert!(stdout(&ok).contains("gate pass"), "{}", stdout(&ok));
    // The odometry believes 40 % more speed than the screws give: the estimate runs ahead
    // of the body, which turns too early into the block.
    let dir = scratch("gate");
    let shipped = std::fs::read_to_string(root().join("robots/eels.toml")).unwrap();
    let line = shipped
        .lines()
        .find(|l| l.starts_with("speed_factor = "))
        .expect("a speed factor");
    let factor: f64 = line["speed_factor = ".len()..].trim().parse().unwrap();
    let broken = robot_variant(&dir, "broken.toml", line, &format!("speed_factor = {}", 1.4 * factor));
    let bad = run(args(&broken));
    assert_eq!(bad.status.code(), Some(3), "a failed check: {}", stdout(&bad));
    assert!(stdout(&bad).contains("gate FAIL"), "{}", stdout(&bad));
    assert!(
        stderr(&bad).contains("significantly above the target"),
        "{}",
        stderr(&bad)
    );
}

#[test]
fn sweep_writes_table_csv_json_and_plots() {
    let dir = scratch("sweep");
    let o = sim(&[
        "sweep",
        "worlds/standard.toml",
        "--risks",
        "0.05,0.3",
        "--runs",
        "2",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    for col in ["collision % [95% CI]", "point-mass", "full-body", "per-step", "episode"] {
        assert!(out.contains(col), "{out}");
    }
    let csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + 2 * 2 * 2,
        "header + Δc × plants × semantics:\n{csv}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(json.as_array().unwrap().len(), 8);
    for stem in ["collision-rate", "execution-time", "scans", "compute-time"] {
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.contains("Δc"), "{stem}.svg");
        let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png is a PNG");
    }
    // The reliability diagram: a table of predicted-rate bins and its plot.
    let table = std::fs::read_to_string(dir.join("reliability.txt")).unwrap();
    assert!(table.starts_with("predicted bin") && table.lines().count() >= 2, "{table}");
    let svg = std::fs::read_to_string(dir.join("reliability.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("predicted"), "reliability.svg");
    assert_eq!(&std::fs::read(dir.join("reliability.png")).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn calibrate_fits_and_writes_the_model_the_planner_then_uses() {
    let dir = scratch("calibrate");
    // Whatever σ_rate the shipped robot was calibrated to (the line `sigma_rate = …`).
    let shipped = std::fs::read_to_string(root().join("robots/eels.toml")).unwrap();
    let line = shipped
        .lines()
        .find(|l| l.starts_with("sigma_rate = "))
        .expect("robots/eels.toml has sigma_rate");
    let robot = robot_variant(&dir, "r.toml", line, "sigma_rate = 0.5");
    let o = sim(&[
        "calibrate",
        "--robot",
        &robot,
        "--legs",
        "4",
        "--leg-time",
        "20",
        "--write",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("fit: σ(t) =") && out.contains("tail fit") && out.contains("wrote the envelope fit"),
        "{out}"
    );
    let params = bliss_sim::robot::Robot::load(&robot).unwrap().params;
    // The envelope fit (the default) is what was written.
    let tail = out
        .lines()
        .find(|l| l.starts_with("envelope fit"))
        .expect("the envelope fit is printed");
    let rate: f64 = tail
        .split(" + ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|r| r.parse().ok())
        .expect(tail);
    assert!(
        (params.planner.sigma_rate - rate).abs() < 1e-5,
        "{tail} vs {:?}",
        params.planner
    );
    // The odometry drifts centimetres per second, not the 0.5 m/s written before.
    assert!(
        params.planner.sigma_rate > 0.001 && params.planner.sigma_rate < 0.1,
        "{:?}",
        params.planner
    );
    let text = std::fs::read_to_string(&robot).unwrap();
    assert!(text.contains("# EELS-class screw snake"), "comments kept");
}

#[test]
fn tune_reports_every_evaluated_candidate_and_its_choice() {
    let o = sim(&[
        "tune",
        "worlds/standard.toml",
        "--target",
        "0.5",
        "--confidence",
        "0.6",
        "--runs",
        "3",
        "--candidates",
        "0.05,0.2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("upper bound %") && out.contains("=> "), "{out}");
    let bad = sim(&["tune", "worlds/standard.toml", "--target", "1.5"]);
    assert_eq!(bad.status.code(), Some(1));
    assert!(stderr(&bad).contains("--target must be in (0, 1)"));
}

#[test]
fn gate_options_out_of_range_are_errors_not_panics() {
    for (flag, arg) in [("--confidence", "--confidence=1.5"), ("--target", "--target=-0.2")] {
        let o = sim(&[
            "eval",
            "worlds/standard.toml",
            "--plant",
            "point-mass",
            "--runs",
            "1",
            "--gate",
            arg,
        ]);
        assert_eq!(o.status.code(), Some(1), "{arg}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(flag) && !stderr(&o).contains("panicked"),
            "{}",
            stderr(&o)
        );
    }
}
