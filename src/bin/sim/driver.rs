//! The batch driver shared by `sim eval` and `sim sweep`: the shard's episodes minus those
//! already finished (`--resume`), run in parallel, each streamed to the results file and the
//! per-run CSV as it finishes; stops cleanly on an interrupt.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::sync::Mutex;

use anyhow::{bail, Context, Result};
use bliss_sim::experiments::batch::progress_bar;
use bliss_sim::experiments::results::{Header, Record, ResultsFile, ResultsWriter};
use bliss_sim::experiments::shard::Shard;
use bliss_sim::report::tables::{runs_csv, RUNS_CSV_HEADER};
use bliss_sim::{run_episodes, Cell, EpisodeSettings, RunOutcome};

use crate::args::BatchArgs;

/// The shard of `--shard` (the whole batch without it); a shard needs a results file.
pub fn parse_shard(batch: &BatchArgs) -> Result<Shard> {
    let shard = match &batch.shard {
        Some(text) => Shard::parse(text, |k| std::env::var(k).ok())?,
        None => Shard::WHOLE,
    };
    if shard != Shard::WHOLE && batch.stream.is_none() && batch.resume.is_none() {
        bail!("--shard {shard} needs --stream FILE (or --resume FILE): `sim merge` combines the shards' files");
    }
    Ok(shard)
}

/// What a driven batch ended with.
pub struct Driven {
    /// Every finished episode of the shard (resumed ones included), by (cell, run).
    pub finished: BTreeMap<(usize, usize), RunOutcome>,
    /// An interrupt stopped it before every episode finished.
    pub interrupted: bool,
}

impl Driven {
    /// The finished episodes of cell `cell`, in run order.
    pub fn cell_runs(&self, cell: usize) -> Vec<RunOutcome> {
        self.finished
            .range((cell, 0)..(cell + 1, 0))
            .map(|(_, o)| o.clone())
            .collect()
    }
}

/// Runs the episodes of `header.shard` that are not finished yet. `on_finished` sees every
/// new episode as it finishes (from a worker thread).
pub fn drive(
    header: &Header,
    cells: &[Cell],
    batch: &BatchArgs,
    csv: Option<&Path>,
    settings: &EpisodeSettings,
    quiet: bool,
    on_finished: &(dyn Fn(usize, &RunOutcome) + Sync),
) -> Result<Driven> {
    let shard = header.shard;
    // Episodes already finished (--resume) and the stream the new ones go to.
    let (mut finished, writer) = match (&batch.resume, &batch.stream) {
        (Some(path), _) => {
            let file = ResultsFile::read(path)?;
            if let Some(d) = header.difference(&file.header) {
                bail!(
                    "{} is from a different batch than this command line (command line vs file): {d}",
                    path.display()
                );
            }
            if file.header.shard != shard {
                bail!(
                    "{} is shard {}, this command runs shard {shard}",
                    path.display(),
                    file.header.shard
                );
            }
            let done: BTreeMap<(usize, usize), RunOutcome> =
                file.finished().into_iter().map(|(k, o)| (k, o.clone())).collect();
            (done, Some(ResultsWriter::append(&file)?))
        }
        (None, Some(path)) => (BTreeMap::new(), Some(ResultsWriter::create(path, header)?)),
        (None, None) => (BTreeMap::new(), None),
    };
    let mine = header.episodes_of(shard);
    let todo: Vec<(usize, usize)> = mine.iter().copied().filter(|k| !finished.contains_key(k)).collect();
    if batch.resume.is_some() {
        eprintln!(
            "resuming: {} of {} episodes finished, {} to run",
            finished.len(),
            mine.len(),
            todo.len()
        );
    }
    // The CSV starts with the episodes already finished, so it never holds less than the
    // results file.
    let csv_stream = match csv {
        Some(p) if p != Path::new("-") => {
            let mut f = CsvStream::create(p)?;
            for (&(c, _), o) in &finished {
                let info = &header.cells[c];
                f.write(&runs_csv(
                    &info.world,
                    &info.planner,
                    &info.plant,
                    std::slice::from_ref(o),
                ))?;
            }
            Some(f)
        }
        _ => None,
    };
    let sink = Mutex::new((writer, csv_stream, None::<anyhow::Error>));
    let no_timing = batch.no_timing;
    let on_done = |c: usize, r: usize, o: &RunOutcome| {
        let mut o = o.clone();
        if no_timing {
            o.strip_timing();
        }
        on_finished(c, &o);
        let mut guard = sink.lock().expect("no panics while writing");
        let (stream, csv, error) = &mut *guard;
        if error.is_some() {
            return;
        }
        let info = &header.cells[c];
        let mut written = Ok(());
        if let Some(w) = stream {
            written = w
                .write(&Record {
                    cell: c,
                    run: r,
                    outcome: o.clone(),
                })
                .map_err(anyhow::Error::from);
        }
        if let (Ok(()), Some(f)) = (&written, csv) {
            written = f.write(&runs_csv(
                &info.world,
                &info.planner,
                &info.plant,
                std::slice::from_ref(&o),
            ));
        }
        if let Err(e) = written {
            // Nothing more could be kept: stop the batch.
            crate::STOP.store(true, std::sync::atomic::Ordering::Relaxed);
            *error = Some(e);
        }
    };
    let label = match shard {
        Shard::WHOLE => format!("{} episodes", todo.len()),
        s => format!("shard {s}: {} episodes", todo.len()),
    };
    let bar = (!quiet).then(|| progress_bar(todo.len() as u64, &label));
    let new = run_episodes(cells, &todo, settings, &crate::STOP, bar.as_ref(), &on_done);
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let (_, _, write_error) = sink.into_inner().expect("no panics while writing");
    if let Some(e) = write_error {
        return Err(e.context("writing the results stream"));
    }
    for (c, r, mut o) in new {
        if no_timing {
            o.strip_timing();
        }
        finished.insert((c, r), o);
    }
    Ok(Driven {
        finished,
        interrupted: crate::STOP.load(std::sync::atomic::Ordering::Relaxed),
    })
}

/// The error an interrupted batch ends with (exit status 130): what finished, how to go on.
pub fn interrupted_error(
    header: &Header,
    finished: &BTreeMap<(usize, usize), RunOutcome>,
    batch: &BatchArgs,
) -> anyhow::Error {
    let mine = header.episodes_of(header.shard);
    let done = mine.iter().filter(|k| finished.contains_key(k)).count();
    let how = match batch.resume.as_ref().or(batch.stream.as_ref()) {
        Some(p) => format!("continue with the same command and --resume {}", p.display()),
        None => "run with --stream FILE to make a batch resumable".to_string(),
    };
    anyhow::Error::new(crate::Interrupted(format!(
        "{done} of {} episodes finished (the table and files above cover them); {how}",
        mine.len()
    )))
}

/// The per-run CSV, written line by line as episodes finish (rewritten in run order at
/// the end).
struct CsvStream {
    out: std::io::BufWriter<std::fs::File>,
}

impl CsvStream {
    fn create(path: &Path) -> Result<CsvStream> {
        let file = std::fs::File::create(path).with_context(|| format!("cannot write {}", path.display()))?;
        let mut s = CsvStream {
            out: std::io::BufWriter::new(file),
        };
        s.write(RUNS_CSV_HEADER)?;
        Ok(s)
    }

    fn write(&mut self, text: &str) -> Result<()> {
        self.out.write_all(text.as_bytes())?;
        self.out.flush()?;
        Ok(())
    }
}
