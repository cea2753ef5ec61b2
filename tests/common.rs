//! Shared helpers for the end-to-end tests.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// Repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A shipped world file.
pub fn world_path(name: &str) -> PathBuf {
    root().join("worlds").join(format!("{name}.toml"))
}

/// The `sim` binary of the same profile as this test (built by `make test`).
pub fn sim_binary() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe.parent().and_then(|d| d.parent()).expect("target/<profile>");
    let bin = dir.join(format!("sim{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.exists(),
        "{} not built: run `cargo build --release --workspace` first (make test does)",
        bin.display()
    );
    bin
}

/// Runs `sim` with `args`.
pub fn sim(args: &[&str]) -> Output {
    Command::new(sim_binary())
        .args(args)
        .current_dir(root())
        .output()
        .expect("run sim")
}

/// A scratch directory for this test process.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bliss-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}
