//! Where output goes. Results written to `-` (`--json -`, `--csv -`) own standard output:
//! the tables and messages that would go there go to standard error instead, so
//! `sim … --json - | jq` reads only JSON. Progress bars and warnings always go to
//! standard error.

use std::io::Write as _;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{bail, Context, Result};

static REPORT_TO_STDERR: AtomicBool = AtomicBool::new(false);

/// True when standard output carries results, so reports go to standard error.
pub fn report_to_stderr() -> bool {
    REPORT_TO_STDERR.load(Ordering::Relaxed)
}

/// Called by a command with its output paths (`flag`, path): when one is `-` the reports
/// move to standard error; two on standard output would mix, so that is refused.
pub fn claim_stdout(outputs: &[(&str, Option<&Path>)]) -> Result<()> {
    let on_stdout: Vec<&str> = outputs
        .iter()
        .filter(|(_, p)| p.is_some_and(|p| p == Path::new("-")))
        .map(|(flag, _)| *flag)
        .collect();
    if on_stdout.len() > 1 {
        bail!(
            "{} both write to standard output ('-'): give one of them a file",
            on_stdout.join(" and ")
        );
    }
    if !on_stdout.is_empty() {
        REPORT_TO_STDERR.store(true, Ordering::Relaxed);
    }
    Ok(())
}

/// Writes `text` to `path` ('-': standard output), replacing the file in one step (a
/// temporary file renamed over it), so a reader never sees half of it.
pub fn write_output(path: &Path, text: &str) -> Result<()> {
    if path == Path::new("-") {
        let mut out = std::io::stdout().lock();
        out.write_all(text.as_bytes())?;
        out.flush()?;
        return Ok(());
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".partial");
    let tmp = std::path::PathBuf::from(tmp);
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

/// `print!` for reports: standard output, or standard error when results own it.
macro_rules! report {
    ($($arg:tt)*) => {
        if $crate::output::report_to_stderr() {
            eprint!($($arg)*)
        } else {
            print!($($arg)*)
        }
    };
}

/// `println!` for reports (see [`report!`]).
macro_rules! reportln {
    ($($arg:tt)*) => {
        if $crate::output::report_to_stderr() {
            eprintln!($($arg)*)
        } else {
            println!($($arg)*)
        }
    };
}
