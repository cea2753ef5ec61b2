use super::*;
use crate::episode::EpisodeEnd;
use crate::experiments::batch::failed_run;

fn header(seed: u64, shard: Shard) -> Header {
    let cell = |world: &str| CellInfo {
        world: world.into(),
        planner: "milp".into(),
        plant: "point-mass".into(),
        config: PlannerConfig::default(),
    };
    Header {
        format: FORMAT.into(),
        command: "eval".into(),
        config: serde_json::json!({"seed": seed, "worlds": ["a", "b"]}),
        cells: vec![cell("a"), cell("b")],
        runs: 3,
        shard,
    }
}

/// An outcome with NaN and ∞ in it, told apart by `seed`.
fn outcome(seed: u64) -> RunOutcome {
    let mut o = failed_run(seed, "x".into());
    o.end = EpisodeEnd::Reached;
    o.min_clearance = f64::INFINITY;
    o.execution_time = 1.0 / (seed as f64 + 3.0);
    o
}

fn text(o: &RunOutcome) -> String {
    serde_json::to_string(o).unwrap()
}

fn write(dir: &Path, name: &str, h: &Header, episodes: &[(usize, usize)]) -> PathBuf {
    let path = dir.join(name);
    let mut w = ResultsWriter::create(&path, h).unwrap();
    for &(cell, run) in episodes {
        w.write(&Record {
            cell,
            run,
            outcome: outcome((cell * 10 + run) as u64),
        })
        .unwrap();
    }
    path
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bliss-results-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn records_read_back_bit_for_bit() {
    let d = tmp("roundtrip");
    let h = header(1, Shard::WHOLE);
    let p = write(&d, "r.jsonl", &h, &[(1, 2), (0, 0)]);
    let f = ResultsFile::read(&p).unwrap();
    assert_eq!(f.header, h);
    assert_eq!(f.records.len(), 2);
    assert_eq!((f.records[0].cell, f.records[0].run), (1, 2));
    assert_eq!(text(&f.records[0].outcome), text(&outcome(12)));
    assert!(f.records[1].outcome.min_clearance.is_infinite() && f.records[1].outcome.compute_time.is_nan());
}

#[test]
fn a_line_cut_short_is_left_out_and_overwritten_on_resume() {
    let d = tmp("cut");
    let h = header(1, Shard::WHOLE);
    let p = write(&d, "r.jsonl", &h, &[(0, 0), (0, 1)]);
    let full = std::fs::read_to_string(&p).unwrap();
    // Kill while writing the second record: half of its line is on disk.
    let cut = full.len() - full.lines().last().unwrap().len() / 2 - 1;
    std::fs::write(&p, &full[..cut]).unwrap();
    let f = ResultsFile::read(&p).unwrap();
    assert_eq!(f.finished().keys().copied().collect::<Vec<_>>(), vec![(0, 0)]);
    let mut w = ResultsWriter::append(&f).unwrap();
    w.write(&Record {
        cell: 1,
        run: 0,
        outcome: outcome(10),
    })
    .unwrap();
    drop(w);
    let again = ResultsFile::read(&p).unwrap();
    assert_eq!(
        again.finished().keys().copied().collect::<Vec<_>>(),
        vec![(0, 0), (1, 0)]
    );
    // A broken line in the middle is an error, with its line number.
    let mut broken = std::fs::read_to_string(&p).unwrap();
    broken.insert_str(broken.find('\n').unwrap() + 1, "{\"cell\": 0}\n");
    std::fs::write(&p, broken).unwrap();
    let e = ResultsFile::read(&p).unwrap_err();
    assert!(matches!(e, ResultsError::BadRecord { line: 2, .. }), "{e}");
    std::fs::write(&p, "cell,run\n").unwrap();
    assert!(matches!(ResultsFile::read(&p), Err(ResultsError::NotResults { .. })));
}

#[test]
fn shards_merge_into_the_whole_batch_in_run_order() {
    let d = tmp("merge");
    let whole = header(1, Shard::WHOLE);
    let shards: Vec<ResultsFile> = (0..2)
        .map(|k| {
            let s = Shard::new(k, 2).unwrap();
            let mut h = whole.clone();
            h.shard = s;
            // Each shard writes its episodes in reverse (finish order is arbitrary).
            let mut mine = h.episodes_of(s);
            mine.reverse();
            ResultsFile::read(&write(&d, &format!("s{k}.jsonl"), &h, &mine)).unwrap()
        })
        .collect();
    assert_eq!(shards[0].records.len() + shards[1].records.len(), 6);
    let m = merge(&[shards[1].clone(), shards[0].clone()], false).unwrap();
    assert_eq!(m.header, whole);
    assert_eq!(m.missing, 0);
    for (c, runs) in m.runs.iter().enumerate() {
        let got: Vec<String> = runs.iter().map(text).collect();
        let want: Vec<String> = (0..3).map(|r| text(&outcome((c * 10 + r) as u64))).collect();
        assert_eq!(got, want, "cell {c}");
    }
    // One shard alone: refused, then allowed.
    let e = merge(&shards[..1], false).unwrap_err();
    assert!(
        e.to_string().contains("3 of 6 episodes are missing") && e.to_string().contains("1/2"),
        "{e}"
    );
    assert!(e.to_string().contains("unfinished episodes: 0"), "{e}");
    assert_eq!(merge(&shards[..1], true).unwrap().missing, 3);
    // The same shard twice.
    assert!(matches!(
        merge(&[shards[0].clone(), shards[0].clone()], false),
        Err(ResultsError::SameShard(..))
    ));
}

#[test]
fn files_of_different_batches_are_refused_with_what_differs() {
    let d = tmp("mismatch");
    let mut a = header(1, Shard::new(0, 2).unwrap());
    let mut b = header(2, Shard::new(1, 2).unwrap());
    let fa = ResultsFile::read(&write(&d, "a.jsonl", &a, &[])).unwrap();
    let fb = ResultsFile::read(&write(&d, "b.jsonl", &b, &[])).unwrap();
    let e = merge(&[fa.clone(), fb], false).unwrap_err();
    assert!(e.to_string().contains("config.seed: 1 vs 2"), "{e}");
    b = header(1, Shard::new(1, 2).unwrap());
    b.cells[1].config.risk = 0.05;
    let fb = ResultsFile::read(&write(&d, "b.jsonl", &b, &[])).unwrap();
    let e = merge(&[fa.clone(), fb], false).unwrap_err();
    assert!(e.to_string().contains("cells[1].config.risk: 0.1 vs 0.05"), "{e}");
    a.shard = Shard::new(1, 3).unwrap();
    let fc = ResultsFile::read(&write(&d, "c.jsonl", &a, &[])).unwrap();
    assert!(matches!(merge(&[fa, fc], false), Err(ResultsError::ShardCount { .. })));
}
