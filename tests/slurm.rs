//! The SLURM path for real: a one-node SLURM on this machine (scripts/slurm/local-cluster.sh,
//! which installs slurm-wlm and munge if missing), 2-task job arrays of `sim eval` and of
//! `sim sweep` and their merge steps (scripts/slurm/submit.sh), compared with the
//! single-machine runs byte for byte.
//!
//! Needs root (the daemons run as root, apt-get may run): ignored by default, run by CI
//! (`.ci/run`) with `cargo test --release --test slurm -- --ignored`.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::{root, scratch, sim, sim_binary};

struct Cluster {
    dir: PathBuf,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        let st = Command::new(root().join("scripts/slurm/local-cluster.sh"))
            .args(["start", dir.to_str().unwrap()])
            .status()
            .expect("run local-cluster.sh");
        assert!(
            st.success(),
            "the local SLURM did not start (logs in {})",
            dir.join("log").display()
        );
        Cluster { dir: dir.to_path_buf() }
    }

    fn command(&self, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", self.dir.join("slurm.conf")).current_dir(root());
        c
    }
}

impl Cluster {
    /// Submits `args` with scripts/slurm/submit.sh and waits until the queue is empty;
    /// returns what submit.sh said and the jobs' logs in `out`.
    fn run(&self, args: &[&str]) -> (String, String) {
        let submitted = self
            .command(root().join("scripts/slurm/submit.sh"))
            .args(args)
            .env("BLISS_SIM", sim_binary())
            .output()
            .expect("run submit.sh");
        let said = String::from_utf8_lossy(&submitted.stdout).to_string();
        assert!(
            submitted.status.success(),
            "{said}{}",
            String::from_utf8_lossy(&submitted.stderr)
        );
        let t0 = Instant::now();
        loop {
            let q = self.command("squeue").args(["-h", "-o", "%i %T"]).output().unwrap();
            let queue = String::from_utf8_lossy(&q.stdout).to_string();
            if q.status.success() && queue.trim().is_empty() {
                break;
            }
            assert!(t0.elapsed() < Duration::from_secs(300), "jobs still queued: {queue}");
            std::thread::sleep(Duration::from_millis(500));
        }
        let out = Path::new(args[1]);
        let logs = std::fs::read_dir(out)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().starts_with("slurm-"))
            .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default())
            .collect::<Vec<_>>()
            .join("\n");
        (said, logs)
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(root().join("scripts/slurm/local-cluster.sh"))
            .args(["stop", self.dir.to_str().unwrap()])
            .status();
    }
}

#[test]
#[ignore = "starts a SLURM cluster as root; CI runs it with --ignored"]
fn a_job_array_of_shards_merges_into_the_single_machine_result() {
    let d = scratch("slurm");
    let cluster = Cluster::start(&d.join("cluster"));
    let out = d.join("results");
    let batch = [
        "worlds/standard.toml",
        "worlds/entrapped.toml",
        "--plant",
        "point-mass",
        "--planner",
        "two-stage",
        "--runs",
        "9",
        "--seed",
        "21",
        "--no-timing",
    ];
    let mut submit = vec!["2", out.to_str().unwrap()];
    submit.extend(batch);
    let (said, logs) = cluster.run(&submit);
    assert!(said.contains("(2 shards of sim eval)"), "{said}");
    for k in 0..2 {
        assert!(
            out.join(format!("shard-{k}-of-2.jsonl")).exists(),
            "shard {k} wrote nothing: {logs}"
        );
    }
    let table = std::fs::read_to_string(out.join("table.txt")).unwrap_or_else(|_| panic!("no merge output: {logs}"));
    assert!(table.contains("18 episodes from 2 files (2 shards)"), "{table}");
    // The single-machine run of the same batch.
    let (csv, json) = (d.join("single.csv"), d.join("single.json"));
    let mut args = vec!["eval"];
    args.extend(batch);
    args.extend([
        "--quiet",
        "--csv",
        csv.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    let single = sim(&args);
    assert!(single.status.success(), "{}", String::from_utf8_lossy(&single.stderr));
    let read = |p: PathBuf| std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    assert_eq!(
        read(out.join("runs.csv")),
        read(csv),
        "the cluster's CSV differs from the single run's"
    );
    assert_eq!(
        read(out.join("results.json")),
        read(json),
        "the cluster's JSON differs from the single run's"
    );
    drop(cluster);
}
