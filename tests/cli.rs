//! The `sim` binary: clear errors and non-zero exits on bad input, help, generators, export.

mod common;

use common::{scratch, sim, world_path};

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn unknown_flag_is_rejected() {
    let o = sim(&["worlds/standard.toml", "--no-such-flag"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--no-such-flag"), "{}", stderr(&o));
}

#[test]
fn bad_world_file_exits_non_zero_with_the_reason() {
    let dir = scratch("cli-bad");
    let f = dir.join("concave.toml");
    std::fs::write(
        &f,
        "name='c'\nstart=[0.0,0.0]\ngoal=[10.0,10.0]\nbounds={min=[-1.0,-1.0],max=[11.0,11.0]}\n\
         [[obstacles]]\nname='v'\nvertices=[[2.0,2.0],[5.0,2.0],[3.0,3.0],[5.0,5.0],[2.0,5.0]]\n",
    )
    .unwrap();
    let o = sim(&[f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("concave.toml") && e.contains("not convex"), "{e}");
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn risk_flag_out_of_range_is_rejected() {
    let o = sim(&[world_path("standard").to_str().unwrap(), "--risk", "1.2"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("(0, 1)"), "{}", stderr(&o));
}

#[test]
fn help_explains_every_flag() {
    let o = sim(&["--help"]);
    assert!(o.status.success());
    let h = String::from_utf8_lossy(&o.stdout);
    for flag in [
        "--planner",
        "--plant",
        "--runs",
        "--seed",
        "--risk",
        "--risk-semantics",
        "--horizon",
        "--time-limit",
        "--json",
        "--csv",
        "--export-model",
        "--jobs",
    ] {
        assert!(h.contains(flag), "--help lacks {flag}");
    }
}

#[test]
fn random_world_generator_is_deterministic_and_loadable() {
    let a = sim(&["world", "random", "--seed", "5", "--obstacles", "4"]);
    let b = sim(&["world", "random", "--seed", "5", "--obstacles", "4"]);
    assert!(a.status.success());
    assert_eq!(a.stdout, b.stdout);
    let text = String::from_utf8(a.stdout).unwrap();
    let w = bliss_planner::World::from_toml_str(&text, "generated").unwrap();
    assert_eq!(w.obstacles.len(), 4);
    let shipped = std::fs::read_to_string(world_path("random-03")).unwrap();
    let regenerated = sim(&[
        "world",
        "random",
        "--seed",
        "3",
        "--obstacles",
        "6",
        "--name",
        "random-03",
    ]);
    assert_eq!(
        String::from_utf8(regenerated.stdout).unwrap(),
        shipped,
        "worlds/random-03.toml is reproducible"
    );
}

#[test]
fn export_model_writes_an_lp_file() {
    let dir = scratch("cli-export");
    let f = dir.join("standard.lp");
    let o = sim(&[
        world_path("standard").to_str().unwrap(),
        "--export-model",
        f.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&f).unwrap();
    assert!(
        text.contains("cc_") && text.contains("s_0"),
        "named chance-constraint rows and scan binaries"
    );
}

#[test]
fn batch_prints_table_two_columns_and_writes_csv() {
    let dir = scratch("cli-batch");
    let csv = dir.join("runs.csv");
    let o = sim(&[
        world_path("standard").to_str().unwrap(),
        "--planner",
        "two-stage",
        "--runs",
        "3",
        "--quiet",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = String::from_utf8_lossy(&o.stdout);
    for col in ["SR %", "ET [s]", "CT [s]", "scans", "two-stage"] {
        assert!(table.contains(col), "{table}");
    }
    let lines = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(lines.lines().count(), 4, "header + one line per run");
}

#[test]
fn mcap_is_for_single_full_body_episodes() {
    let o = sim(&["worlds/standard.toml", "--runs", "2", "--mcap", "/tmp/x.mcap"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("--mcap logs a single full-body episode"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn robot_planner_gives_the_point_mass_the_full_body_plans() {
    let o = sim(&[
        "worlds/standard.toml",
        "--plant",
        "point-mass",
        "--robot-planner",
        "--seed",
        "4",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    // The robot's 0.25 m/s cruise speed makes every step 2 s: ET is a multiple of 2 s
    // plus 100 s per scan, and the run takes tens of steps, not the 0.5 s world steps.
    let et: f64 = out
        .lines()
        .find(|l| l.starts_with("ET"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap();
    assert!(et > 140.0 && (et % 2.0).abs() < 1e-9, "{out}");
}

#[test]
fn pomdp_planner_runs_from_the_command_line() {
    let o = sim(&[
        "worlds/entrapped.toml",
        "--plant",
        "point-mass",
        "--planner",
        "pomdp",
        "--seed",
        "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("search iterations") && out.contains("feasible"), "{out}");
    let help = sim(&["--help"]);
    assert!(String::from_utf8_lossy(&help.stdout).contains("pomdp"));
}

/// `sim` run where there is no checkout (a temporary folder): the built-in robot and the
/// built-in copy of a shipped world named on the command line make the main job run.
#[test]
fn runs_from_any_folder_with_the_built_in_robot_and_worlds() {
    let dir = scratch("cli-elsewhere");
    let o = std::process::Command::new(common::sim_binary())
        .args(["standard", "--seed", "3", "--mcap", "episode.mcap"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("outcome        Reached"), "{out}");
    assert!(stderr(&o).contains("built-in worlds/standard.toml"), "{}", stderr(&o));
    assert!(dir.join("episode.mcap").exists(), "the log is written where sim runs");
    // A robot file still comes from the file; a missing one is an error naming it.
    let o = std::process::Command::new(common::sim_binary())
        .args(["standard", "--robot", "robots/eels.toml"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("robots/eels.toml"), "{}", stderr(&o));
}

/// No world is a usage error (status 2) that shows the usage; so is an unknown flag.
#[test]
fn no_world_is_a_usage_error_with_the_usage() {
    let o = sim(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("Usage: sim"), "{}", stderr(&o));
    assert!(o.stdout.is_empty());
    assert_eq!(sim(&["standard", "--no-such-flag"]).status.code(), Some(2));
    let o = sim(&["eval", "--runs", "2"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("Usage: sim eval"), "{}", stderr(&o));
}

/// `--json -` and `--csv -` put only that on standard output: it parses as a whole, and the
/// table goes to standard error. Both on standard output is refused.
#[test]
fn results_on_standard_output_are_all_that_is_there() {
    let args = ["eval", "worlds/standard.toml", "--plant", "point-mass", "--runs", "2"];
    let o = sim(&[&args[..], &["--json", "-"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout is one JSON document");
    assert_eq!(doc["summaries"][0]["runs"], 2);
    assert!(
        stderr(&o).contains("collision %"),
        "the table went to stderr: {}",
        stderr(&o)
    );
    let o = sim(&[&args[..], &["--csv", "-"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 3, "header and two runs only: {csv}");
    assert!(lines[0].starts_with("world,planner,plant,seed"), "{csv}");
    let o = sim(&[&args[..], &["--csv", "-", "--json", "-"]].concat());
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("standard output"), "{}", stderr(&o));
}

#[test]
fn help_states_the_exit_statuses() {
    let o = sim(&["--help"]);
    let out = String::from_utf8_lossy(&o.stdout);
    for s in ["Exit status", "2 a usage error", "3 a check failed", "130"] {
        assert!(out.contains(s), "{s} missing from --help");
    }
}

/// `--plot` draws a single full-body episode with the body's outline; it is refused for a
/// batch and for a format it cannot write.
#[test]
fn plot_draws_a_single_episode() {
    let dir = scratch("cli-plot");
    let svg = dir.join("episode.svg");
    let o = sim(&[
        "worlds/standard.toml",
        "--seed",
        "3",
        "--no-mcap",
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.contains("body every 20 s") && text.contains("plan 1"),
        "no body or plan in the plot"
    );
    let o = sim(&["worlds/standard.toml", "--runs", "2", "--plot", svg.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("single episode"), "{}", stderr(&o));
    let o = sim(&["worlds/standard.toml", "--plot", dir.join("x.pdf").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
}
