//! Results files: one JSON Lines stream per process, one line per finished episode, flushed
//! as it finishes, so an interrupted, killed or sharded batch loses nothing that finished.
//!
//! Line 1 is the [`Header`]: the command, everything the results depend on (`config`), the
//! cells (world × planner × plant, with the planner settings each ran with), the runs per
//! cell and the shard. Every further line is a [`Record`]: cell index, run index and the
//! episode's [`RunOutcome`] (floats lossless, NaN and ∞ included, so files read back bit
//! for bit). Records are in the order episodes finished; readers sort them.
//!
//! `--resume FILE` reads a stream, runs what is missing and appends; `sim merge` reads the
//! shards' streams and rebuilds the single run's batches.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use bliss_planner::PlannerConfig;
use serde::{Deserialize, Serialize};

use crate::episode::RunOutcome;
use crate::experiments::shard::Shard;

/// Format tag of line 1.
pub const FORMAT: &str = "bliss-results/1";

/// One cell of a batch: a planner on a world with a plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellInfo {
    pub world: String,
    pub planner: String,
    pub plant: String,
    /// The planner settings the cell ran with (after every override).
    pub config: PlannerConfig,
}

/// Line 1 of a results file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub format: String,
    /// `eval` or `sweep`.
    pub command: String,
    /// Everything the episodes' results depend on (worlds, robot, plants, seeds, settings);
    /// files merge or resume only when it is equal.
    pub config: serde_json::Value,
    pub cells: Vec<CellInfo>,
    /// Episodes per cell in the whole batch (all shards).
    pub runs: usize,
    pub shard: Shard,
}

impl Header {
    /// Episodes of the whole batch, as (cell, run), that `shard` runs.
    pub fn episodes_of(&self, shard: Shard) -> Vec<(usize, usize)> {
        (0..self.cells.len())
            .flat_map(|c| (0..self.runs).map(move |r| (c, r)))
            .filter(|&(c, r)| shard.owns(c * self.runs + r))
            .collect()
    }

    /// Why `other` does not describe the same batch (ignoring the shard), if it does not.
    pub fn difference(&self, other: &Header) -> Option<String> {
        if self.command != other.command {
            return Some(format!("command: {} vs {}", self.command, other.command));
        }
        if self.runs != other.runs {
            return Some(format!("runs per cell: {} vs {}", self.runs, other.runs));
        }
        let a = serde_json::json!({"config": self.config, "cells": self.cells});
        let b = serde_json::json!({"config": other.config, "cells": other.cells});
        first_difference(&a, &b, String::new())
    }
}

/// Path and values of the first place where two JSON values differ.
fn first_difference(a: &serde_json::Value, b: &serde_json::Value, path: String) -> Option<String> {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for key in x.keys().chain(y.keys()) {
                let here = if path.is_empty() {
                    key.clone()
                } else {
                    format!("{path}.{key}")
                };
                match (x.get(key), y.get(key)) {
                    (Some(u), Some(v)) => {
                        if let Some(d) = first_difference(u, v, here) {
                            return Some(d);
                        }
                    }
                    (u, v) => return Some(format!("{here}: {} vs {}", show(u), show(v))),
                }
            }
            None
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (u, v))| first_difference(u, v, format!("{path}[{i}]"))),
        _ if a == b => None,
        _ => Some(format!("{path}: {} vs {}", show(Some(a)), show(Some(b)))),
    }
}

fn show(v: Option<&serde_json::Value>) -> String {
    match v {
        None => "(absent)".into(),
        Some(v) => {
            let s = v.to_string();
            if s.len() > 80 {
                format!("{}…", &s[..s.char_indices().nth(77).map_or(s.len(), |(i, _)| i)])
            } else {
                s
            }
        }
    }
}

/// One finished episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    pub cell: usize,
    pub run: usize,
    pub outcome: RunOutcome,
}

/// What can go wrong with results files.
#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    #[error("{path}: {message}")]
    Io { path: PathBuf, message: String },
    #[error("{path}: not a bliss results file (line 1 is not a {FORMAT} header: {message})")]
    NotResults { path: PathBuf, message: String },
    #[error("{path}:{line}: {message}")]
    BadRecord {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{path} is from a different batch than {first} (theirs vs its): {difference}")]
    Mismatch {
        path: PathBuf,
        first: PathBuf,
        difference: String,
    },
    #[error("{path} is shard {shard} but {first} is of {count} shards")]
    ShardCount {
        path: PathBuf,
        first: PathBuf,
        shard: Shard,
        count: usize,
    },
    #[error("{0} and {1} are the same shard")]
    SameShard(PathBuf, PathBuf),
    #[error("{missing} of {total} episodes are missing (shards not given: {shards}; unfinished episodes: {unfinished}); finish them with --resume, or merge with --allow-missing")]
    Missing {
        missing: usize,
        total: usize,
        shards: String,
        unfinished: usize,
    },
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> ResultsError + '_ {
    move |e| ResultsError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// A results file as read.
#[derive(Debug, Clone)]
pub struct ResultsFile {
    pub path: PathBuf,
    pub header: Header,
    pub records: Vec<Record>,
    /// Bytes of complete lines; a last line cut short (the process was killed while
    /// writing it) is left out, and a resumed run truncates the file here.
    pub complete_len: u64,
}

impl ResultsFile {
    pub fn read(path: &Path) -> Result<ResultsFile, ResultsError> {
        let text = std::fs::read(path).map_err(io(path))?;
        // Only complete lines count: a last line without its newline was cut short (the
        // process was killed while writing it) and is left out.
        let complete_len = text.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let text = String::from_utf8_lossy(&text[..complete_len]);
        let mut header: Option<Header> = None;
        let mut records = Vec::new();
        for (i, line) in text.lines().enumerate() {
            match &header {
                None => {
                    header = Some(serde_json::from_str(line).map_err(|e| ResultsError::NotResults {
                        path: path.into(),
                        message: e.to_string(),
                    })?)
                }
                Some(_) => records.push(
                    serde_json::from_str::<Record>(line).map_err(|e| ResultsError::BadRecord {
                        path: path.into(),
                        line: i + 1,
                        message: e.to_string(),
                    })?,
                ),
            }
        }
        let complete_len = complete_len as u64;
        let header = header.ok_or_else(|| ResultsError::NotResults {
            path: path.into(),
            message: "the file is empty".into(),
        })?;
        if header.format != FORMAT {
            return Err(ResultsError::NotResults {
                path: path.into(),
                message: format!("format '{}'", header.format),
            });
        }
        for (i, r) in records.iter().enumerate() {
            if r.cell >= header.cells.len() || r.run >= header.runs {
                return Err(ResultsError::BadRecord {
                    path: path.into(),
                    line: i + 2,
                    message: format!("episode (cell {}, run {}) is outside the batch", r.cell, r.run),
                });
            }
        }
        Ok(ResultsFile {
            path: path.into(),
            header,
            records,
            complete_len,
        })
    }

    /// The finished episodes, one per (cell, run) (the first when a file repeats one).
    pub fn finished(&self) -> BTreeMap<(usize, usize), &RunOutcome> {
        let mut m = BTreeMap::new();
        for r in &self.records {
            m.entry((r.cell, r.run)).or_insert(&r.outcome);
        }
        m
    }
}

/// Batches rebuilt from results files: per cell, the outcomes in run order.
#[derive(Debug, Clone)]
pub struct Merged {
    pub header: Header,
    pub runs: Vec<Vec<RunOutcome>>,
    /// Episodes of the batch not in any file.
    pub missing: usize,
}

/// Combines shard files (or one file) of one batch. Refuses files of different batches,
/// different shard counts or the same shard twice; with `allow_missing` false, also
/// refuses when an episode of the batch is in no file.
pub fn merge(files: &[ResultsFile], allow_missing: bool) -> Result<Merged, ResultsError> {
    let first = files.first().expect("at least one file");
    let count = first.header.shard.count;
    let mut seen: BTreeMap<usize, &Path> = BTreeMap::new();
    for f in files {
        if let Some(difference) = first.header.difference(&f.header) {
            return Err(ResultsError::Mismatch {
                path: f.path.clone(),
                first: first.path.clone(),
                difference,
            });
        }
        if f.header.shard.count != count {
            return Err(ResultsError::ShardCount {
                path: f.path.clone(),
                first: first.path.clone(),
                shard: f.header.shard,
                count,
            });
        }
        if let Some(other) = seen.insert(f.header.shard.index, &f.path) {
            return Err(ResultsError::SameShard(other.to_path_buf(), f.path.clone()));
        }
    }
    let h = &first.header;
    let mut slots: Vec<Vec<Option<RunOutcome>>> = vec![vec![None; h.runs]; h.cells.len()];
    for f in files {
        for ((c, r), outcome) in f.finished() {
            slots[c][r].get_or_insert_with(|| outcome.clone());
        }
    }
    let total = h.cells.len() * h.runs;
    let missing = slots.iter().flatten().filter(|s| s.is_none()).count();
    if missing > 0 && !allow_missing {
        let absent: Vec<usize> = (0..count).filter(|k| !seen.contains_key(k)).collect();
        let in_absent: usize = absent
            .iter()
            .map(|&k| h.episodes_of(Shard { index: k, count }).len())
            .sum();
        let absent: Vec<String> = absent.iter().map(|k| format!("{k}/{count}")).collect();
        return Err(ResultsError::Missing {
            missing,
            total,
            shards: if absent.is_empty() {
                "none".into()
            } else {
                absent.join(", ")
            },
            unfinished: missing.saturating_sub(in_absent),
        });
    }
    let mut header = h.clone();
    header.shard = Shard::WHOLE;
    Ok(Merged {
        header,
        runs: slots.into_iter().map(|c| c.into_iter().flatten().collect()).collect(),
        missing,
    })
}

/// Appends records to a results file, one flushed line each.
pub struct ResultsWriter {
    path: PathBuf,
    out: BufWriter<File>,
}

impl ResultsWriter {
    /// A new file with `header` as line 1 (an existing file is replaced).
    pub fn create(path: &Path, header: &Header) -> Result<ResultsWriter, ResultsError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io(path))?;
        }
        let file = File::create(path).map_err(io(path))?;
        let mut w = ResultsWriter {
            path: path.into(),
            out: BufWriter::new(file),
        };
        w.line(&serde_json::to_string(header).expect("headers serialise"))?;
        Ok(w)
    }

    /// Continues `file` after its last complete line.
    pub fn append(file: &ResultsFile) -> Result<ResultsWriter, ResultsError> {
        let path = &file.path;
        let mut f = OpenOptions::new().write(true).open(path).map_err(io(path))?;
        f.set_len(file.complete_len).map_err(io(path))?;
        f.seek(std::io::SeekFrom::End(0)).map_err(io(path))?;
        Ok(ResultsWriter {
            path: path.clone(),
            out: BufWriter::new(f),
        })
    }

    pub fn write(&mut self, record: &Record) -> Result<(), ResultsError> {
        self.line(&serde_json::to_string(record).expect("records serialise"))
    }

    fn line(&mut self, text: &str) -> Result<(), ResultsError> {
        let path = self.path.clone();
        self.out.write_all(text.as_bytes()).map_err(io(&path))?;
        self.out.write_all(b"\n").map_err(io(&path))?;
        self.out.flush().map_err(io(&path))
    }
}

#[cfg(test)]
mod tests;
