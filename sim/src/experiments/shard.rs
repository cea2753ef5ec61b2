//! Shards: a batch's episodes split across independent processes (a SLURM job array, a
//! Kubernetes Indexed Job, or hand-started machines). Shard K of N runs the episodes whose
//! index in the whole batch (cells in order, runs in order within a cell) is K mod N, with
//! the same per-episode seeds as a single run, so merging the shards' results gives the
//! single run's.

use std::fmt;

/// Shard `index` of `count` (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

/// Why a shard specification was not understood.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShardError {
    #[error("shard '{0}' is not K/N, slurm or k8s/N (e.g. --shard 0/4)")]
    Syntax(String),
    #[error("shard {index}/{count}: needs N >= 1 and 0 <= K < N")]
    Range { index: usize, count: usize },
    #[error("--shard {kind} needs the environment variable {variable} (set by {engine})")]
    MissingVariable {
        kind: &'static str,
        variable: &'static str,
        engine: &'static str,
    },
    #[error("environment variable {variable}='{value}' is not a whole number")]
    BadVariable { variable: &'static str, value: String },
}

impl Shard {
    /// The whole batch in one process.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    pub fn new(index: usize, count: usize) -> Result<Shard, ShardError> {
        if count == 0 || index >= count {
            return Err(ShardError::Range { index, count });
        }
        Ok(Shard { index, count })
    }

    /// Parses `K/N`; `slurm` (SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN of
    /// SLURM_ARRAY_TASK_COUNT); `k8s/N` (Kubernetes' JOB_COMPLETION_INDEX of N).
    /// `env` looks variables up (`std::env::var` in the binary).
    pub fn parse(text: &str, env: impl Fn(&str) -> Option<String>) -> Result<Shard, ShardError> {
        let var = |kind: &'static str, variable: &'static str, engine: &'static str| -> Result<usize, ShardError> {
            let value = env(variable).ok_or(ShardError::MissingVariable { kind, variable, engine })?;
            value
                .trim()
                .parse()
                .map_err(|_| ShardError::BadVariable { variable, value })
        };
        let number = |t: &str| {
            t.trim()
                .parse::<usize>()
                .map_err(|_| ShardError::Syntax(text.to_string()))
        };
        match text.trim() {
            "slurm" => {
                let id = var("slurm", "SLURM_ARRAY_TASK_ID", "sbatch --array")?;
                let count = var("slurm", "SLURM_ARRAY_TASK_COUNT", "sbatch --array")?;
                let min = match env("SLURM_ARRAY_TASK_MIN") {
                    Some(_) => var("slurm", "SLURM_ARRAY_TASK_MIN", "sbatch --array")?,
                    None => 0,
                };
                Shard::new(
                    id.checked_sub(min).ok_or(ShardError::Range { index: id, count })?,
                    count,
                )
            }
            t => {
                let (k, n) = t.split_once('/').ok_or_else(|| ShardError::Syntax(text.to_string()))?;
                let count = number(n)?;
                let index = if k.trim() == "k8s" {
                    var("k8s/N", "JOB_COMPLETION_INDEX", "a Kubernetes Indexed Job")?
                } else {
                    number(k)?
                };
                Shard::new(index, count)
            }
        }
    }

    /// Whether this shard runs the episode with index `global` in the whole batch.
    pub fn owns(&self, global: usize) -> bool {
        global % self.count == self.index
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string())
    }

    #[test]
    fn parses_every_form() {
        assert_eq!(Shard::parse("1/4", env(&[])), Ok(Shard { index: 1, count: 4 }));
        let slurm = [
            ("SLURM_ARRAY_TASK_ID", "7"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
            ("SLURM_ARRAY_TASK_MIN", "5"),
        ];
        assert_eq!(Shard::parse("slurm", env(&slurm)), Ok(Shard { index: 2, count: 3 }));
        let slurm0 = [("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "2")];
        assert_eq!(Shard::parse("slurm", env(&slurm0)), Ok(Shard { index: 1, count: 2 }));
        assert_eq!(
            Shard::parse("k8s/5", env(&[("JOB_COMPLETION_INDEX", "4")])),
            Ok(Shard { index: 4, count: 5 })
        );
    }

    #[test]
    fn rejects_bad_shards_with_a_reason() {
        assert!(matches!(Shard::parse("4/4", env(&[])), Err(ShardError::Range { .. })));
        assert!(matches!(Shard::parse("0/0", env(&[])), Err(ShardError::Range { .. })));
        assert!(matches!(Shard::parse("two", env(&[])), Err(ShardError::Syntax(_))));
        assert!(matches!(
            Shard::parse("slurm", env(&[])),
            Err(ShardError::MissingVariable { .. })
        ));
        let bad = [("JOB_COMPLETION_INDEX", "x")];
        assert!(matches!(
            Shard::parse("k8s/2", env(&bad)),
            Err(ShardError::BadVariable { .. })
        ));
        assert!(matches!(
            Shard::parse("k8s/2", env(&[("JOB_COMPLETION_INDEX", "2")])),
            Err(ShardError::Range { .. })
        ));
    }

    #[test]
    fn shards_partition_the_batch() {
        let shards: Vec<Shard> = (0..3).map(|k| Shard::new(k, 3).unwrap()).collect();
        for g in 0..100 {
            assert_eq!(shards.iter().filter(|s| s.owns(g)).count(), 1, "episode {g}");
        }
        assert!((0..10).all(|g| Shard::WHOLE.owns(g)));
    }
}
