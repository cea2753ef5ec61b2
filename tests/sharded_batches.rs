//! End to end: sharded batches merge into the single run bit for bit, thread counts do not
//! change results, interrupted batches resume to the uninterrupted result, and an
//! interrupted episode leaves a readable MCAP.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{root, scratch, sim, sim_binary, world_path};

fn ok(o: &std::process::Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "sim failed ({:?}): {err}", o.status);
    String::from_utf8_lossy(&o.stdout).to_string()
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A fast batch: two worlds, the two-stage planner on the point mass.
fn batch_args(dir: &Path) -> Vec<String> {
    let _ = dir;
    [
        s(&world_path("standard")).to_string(),
        s(&world_path("entrapped")).to_string(),
        "--plant".into(),
        "point-mass".into(),
        "--planner".into(),
        "two-stage".into(),
        "--runs".into(),
        "7".into(),
        "--seed".into(),
        "11".into(),
        "--no-timing".into(),
        "--quiet".into(),
    ]
    .to_vec()
}

fn eval(dir: &Path, extra: &[&str]) -> String {
    let mut args: Vec<String> = vec!["eval".into()];
    args.extend(batch_args(dir));
    args.extend(extra.iter().map(|a| a.to_string()));
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    ok(&sim(&refs))
}

#[test]
fn shards_merge_into_the_single_run_bit_for_bit_whatever_the_threads() {
    let d = scratch("shards");
    let (csv, json) = (d.join("single.csv"), d.join("single.json"));
    let single = eval(&d, &["--jobs", "2", "--csv", s(&csv), "--json", s(&json)]);
    // One thread: the same files.
    let (csv1, json1) = (d.join("one.csv"), d.join("one.json"));
    eval(&d, &["--jobs", "1", "--csv", s(&csv1), "--json", s(&json1)]);
    assert_eq!(bytes(&csv), bytes(&csv1), "1 vs 2 threads: CSV differs");
    assert_eq!(bytes(&json), bytes(&json1), "1 vs 2 threads: JSON differs");
    // Three shards (14 episodes: 5 + 5 + 4), one of them on one thread, merged in any order.
    let shard = |k: usize| d.join(format!("shard-{k}.jsonl"));
    for k in 0..3 {
        let spec = format!("{k}/3");
        let jobs = if k == 1 { "1" } else { "2" };
        eval(&d, &["--shard", &spec, "--stream", s(&shard(k)), "--jobs", jobs]);
    }
    let records = |k: usize| String::from_utf8(bytes(&shard(k))).unwrap().lines().count() - 1;
    assert_eq!((records(0), records(1), records(2)), (5, 5, 4));
    let (mcsv, mjson) = (d.join("merged.csv"), d.join("merged.json"));
    let merged = ok(&sim(&[
        "merge",
        s(&shard(2)),
        s(&shard(0)),
        s(&shard(1)),
        "--csv",
        s(&mcsv),
        "--json",
        s(&mjson),
    ]));
    assert_eq!(bytes(&csv), bytes(&mcsv), "merged CSV differs from the single run's");
    assert_eq!(bytes(&json), bytes(&mjson), "merged JSON differs from the single run's");
    // The same table (the single run adds its throughput line).
    let table = |t: &str| t.lines().take(3).collect::<Vec<_>>().join("\n");
    assert_eq!(table(&single), table(&merged));
    // The slurm form reads the array variables.
    let o = Command::new(sim_binary())
        .current_dir(root())
        .args(["eval"])
        .args(batch_args(&d))
        .args(["--shard", "slurm", "--stream", s(&d.join("slurm.jsonl"))])
        .env("SLURM_ARRAY_TASK_ID", "2")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .output()
        .unwrap();
    ok(&o);
    // Records are in the order episodes finished: compare them sorted.
    let sorted = |p: &Path| {
        let mut l: Vec<String> = String::from_utf8(bytes(p)).unwrap().lines().map(String::from).collect();
        l.sort();
        l
    };
    assert_eq!(
        sorted(&d.join("slurm.jsonl")),
        sorted(&shard(2)),
        "--shard slurm is not shard 2/3"
    );
}

#[test]
fn merge_refuses_other_batches_and_missing_shards() {
    let d = scratch("refuse");
    let a = d.join("a.jsonl");
    let b = d.join("b.jsonl");
    eval(&d, &["--shard", "0/2", "--stream", s(&a)]);
    let mut args: Vec<String> = vec!["eval".into()];
    args.extend(
        batch_args(&d)
            .into_iter()
            .map(|x| if x == "11" { "12".into() } else { x }),
    );
    args.extend(["--shard", "1/2", "--stream", s(&b)].map(String::from));
    ok(&sim(&args.iter().map(String::as_str).collect::<Vec<_>>()));
    let o = sim(&["merge", s(&a), s(&b)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("different batch") && err.contains("seed: 11 vs 12"),
        "{err}"
    );
    let o = sim(&["merge", s(&a)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("7 of 14 episodes are missing") && err.contains("1/2"),
        "{err}"
    );
    assert!(sim(&["merge", s(&a), "--allow-missing"]).status.success());
    let o = sim(&["merge", s(&a), "--allow-missing", "--gate", "--confidence", "1.5"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--confidence must be in (0, 1)"));
    let o = sim(&["merge", s(&d.join("absent.jsonl"))]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("absent.jsonl"));
    // A shard without a results file is refused up front.
    let o = sim(&[
        "eval",
        s(&world_path("standard")),
        "--plant",
        "point-mass",
        "--shard",
        "0/2",
    ]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("needs --stream"));
}

fn spawn(args: &[&str]) -> Child {
    Command::new(sim_binary())
        .args(args)
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn sim")
}

fn signal(child: &Child, sig: &str) {
    let st = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success(), "kill {sig} failed");
}

/// Waits until `ready` holds (polling), or panics after `limit`.
fn wait_for(limit: Duration, what: &str, ready: impl Fn() -> bool) {
    let t0 = Instant::now();
    while !ready() {
        assert!(t0.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn lines(p: &PathBuf) -> usize {
    std::fs::read_to_string(p).map_or(0, |t| t.lines().count())
}

#[test]
fn an_interrupted_batch_keeps_what_finished_and_resumes_to_the_uninterrupted_result() {
    let d = scratch("resume");
    let w = world_path("standard");
    // The scan-staged MILP on the point mass: about a second per episode, so the
    // interrupt lands mid-batch (the default `reach` search finishes all ten first).
    let base = [
        "eval",
        s(&w),
        "--plant",
        "point-mass",
        "--runs",
        "10",
        "--seed",
        "4",
        "--no-timing",
        "--quiet",
        "--algorithm",
        "scan-staged",
    ];
    let (stream, csv, json) = (d.join("part.jsonl"), d.join("part.csv"), d.join("part.json"));
    let mut args = base.to_vec();
    args.extend([
        "--stream",
        s(&stream),
        "--csv",
        s(&csv),
        "--json",
        s(&json),
        "--jobs",
        "1",
    ]);
    let child = spawn(&args);
    // Interrupt once two episodes are on disk.
    wait_for(Duration::from_secs(120), "two streamed episodes", || {
        lines(&stream) >= 3
    });
    signal(&child, "-INT");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("--resume"), "{err}");
    let kept = lines(&stream) - 1;
    assert!((2..10).contains(&kept), "{kept} episodes kept");
    // The CSV and JSON hold the finished episodes.
    assert_eq!(lines(&csv) - 1, kept);
    let doc: serde_json::Value = serde_json::from_slice(&bytes(&json)).unwrap();
    assert_eq!(doc["batches"][0]["runs"].as_array().unwrap().len(), kept);
    // Resume, then compare with one uninterrupted run.
    let mut args = base.to_vec();
    args.extend(["--resume", s(&stream), "--csv", s(&csv), "--json", s(&json)]);
    let err = String::from_utf8_lossy(&sim(&args).stderr).to_string();
    assert!(err.contains(&format!("{kept} of 10 episodes finished")), "{err}");
    let (fcsv, fjson) = (d.join("full.csv"), d.join("full.json"));
    let mut args = base.to_vec();
    args.extend(["--csv", s(&fcsv), "--json", s(&fjson)]);
    ok(&sim(&args));
    assert_eq!(
        bytes(&csv),
        bytes(&fcsv),
        "resumed CSV differs from the uninterrupted run's"
    );
    assert_eq!(
        bytes(&json),
        bytes(&fjson),
        "resumed JSON differs from the uninterrupted run's"
    );
    // Resuming another batch is refused.
    let o = sim(&[
        "eval",
        s(&w),
        "--plant",
        "point-mass",
        "--runs",
        "11",
        "--seed",
        "4",
        "--no-timing",
        "--resume",
        s(&stream),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("(command line vs file): runs per cell: 11 vs 10"),
        "{err}"
    );
}

#[test]
fn an_interrupted_episode_leaves_a_readable_mcap() {
    let d = scratch("mcap");
    let path = d.join("episode.mcap");
    let child = spawn(&[s(&world_path("random-10")), "--mcap", s(&path)]);
    // Interrupt once the robot is moving (the log grows).
    wait_for(Duration::from_secs(120), "the MCAP log to grow", || {
        std::fs::metadata(&path).is_ok_and(|m| m.len() > 200_000)
    });
    signal(&child, "-TERM");
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(130), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("outcome        Interrupted"), "{stdout}");
    let data = bytes(&path);
    let summary = mcap::read::Summary::read(&data).expect("an MCAP with a summary section");
    assert!(summary.is_some(), "the MCAP has no summary: not finalised");
    let messages = mcap::MessageStream::new(&data)
        .unwrap()
        .collect::<Result<Vec<_>, _>>()
        .unwrap()
        .len();
    assert!(messages > 100, "{messages} messages");
}

#[test]
fn sweep_shards_merge_into_the_single_sweep_with_its_plots() {
    let d = scratch("sweep");
    let robot = root().join("robots/eels.toml");
    let w = world_path("standard");
    let base = [
        "sweep",
        s(&w),
        "--robot",
        s(&robot),
        "--risks",
        "0.05,0.2",
        "--plants",
        "point-mass",
        "--semantics",
        "per-step",
        "--runs",
        "2",
        "--seed",
        "2",
        "--no-timing",
    ];
    let single = d.join("single");
    let mut args = base.to_vec();
    args.extend(["--out", s(&single)]);
    ok(&sim(&args));
    let mut shards = Vec::new();
    let unused = d.join("unused");
    for k in 0..2 {
        let file = d.join(format!("shard-{k}.jsonl"));
        let spec = format!("{k}/2");
        let mut args = base.to_vec();
        args.extend(["--shard", &spec, "--stream", s(&file), "--out", s(&unused)]);
        ok(&sim(&args));
        shards.push(file);
    }
    assert!(!unused.exists(), "a shard wrote the sweep's files");
    let merged = d.join("merged");
    ok(&sim(&["merge", s(&shards[1]), s(&shards[0]), "--out", s(&merged)]));
    let mut names: Vec<_> = std::fs::read_dir(&single)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    assert!(names.len() >= 4, "{names:?}");
    for n in names {
        assert_eq!(bytes(&single.join(&n)), bytes(&merged.join(&n)), "{n:?} differs");
    }
}

/// Wall-clock fields of a tune result (planning time) set to null: the rest must agree.
fn without_timing(mut v: serde_json::Value) -> serde_json::Value {
    for r in v.as_array_mut().unwrap() {
        for p in r["points"].as_array_mut().unwrap() {
            p["summary"]["compute_time"] = serde_json::Value::Null;
        }
    }
    v
}

#[test]
fn a_sharded_tune_merges_into_the_sequential_bisection_result() {
    let d = scratch("tune");
    let base = [
        "tune",
        "worlds/standard.toml",
        "--candidates",
        "0.02,0.05,0.2",
        "--runs",
        "2",
        "--target",
        "0.5",
        "--seed",
        "3",
    ];
    let seq = d.join("sequential.json");
    let mut args = base.to_vec();
    args.extend(["--json", s(&seq)]);
    let sequential = ok(&sim(&args));
    let shards: Vec<PathBuf> = (0..2).map(|k| d.join(format!("tune-{k}.jsonl"))).collect();
    for (k, file) in shards.iter().enumerate() {
        let spec = format!("{k}/2");
        let mut args = base.to_vec();
        args.extend(["--shard", &spec, "--stream", s(file), "--no-timing"]);
        ok(&sim(&args));
    }
    let merged_json = d.join("merged.json");
    let merged = ok(&sim(&[
        "merge",
        s(&shards[0]),
        s(&shards[1]),
        "--json",
        s(&merged_json),
    ]));
    let read = |p: &Path| without_timing(serde_json::from_slice(&bytes(p)).unwrap());
    assert_eq!(
        read(&seq),
        read(&merged_json),
        "the merged grid's bisection differs from the sequential one"
    );
    let choice = |t: &str| t.lines().find(|l| l.starts_with("=>")).map(String::from);
    assert_eq!(choice(&sequential), choice(&merged));
    // Every candidate meets the loose target: the choice is the one of least ET among
    // them (read from the table's rows), and the largest that meets it is reported beside it.
    let rows: Vec<(String, f64)> = merged
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            let meets = f.iter().position(|&w| w == "yes")?;
            Some((f[0].to_string(), f.get(meets + 1)?.parse().ok()?))
        })
        .collect();
    assert!(rows.len() >= 2, "{merged}");
    let fastest = rows.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    let largest = rows.iter().map(|r| r.0.parse::<f64>().unwrap()).fold(f64::NEG_INFINITY, f64::max);
    assert!(
        choice(&merged).is_some_and(|c| c.contains(&format!("Δc = {} ", fastest.0)) && c.contains(&format!("largest that meets it is {largest}"))),
        "{merged}"
    );
}
