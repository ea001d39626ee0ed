//! What the binary's integration tests share: the binary, paths in the repository, and the
//! check that a run succeeded.
#![allow(dead_code)] // each test file uses its own part

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `urbanhuro` binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_urbanhuro"))
}

/// `p` relative to the repository root.
pub fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)
}

/// The tiny experiment, `experiments/tiny.toml`.
pub fn tiny() -> PathBuf {
    repo("experiments/tiny.toml")
}

/// Asserts that `out` exited successfully, showing its stderr otherwise.
pub fn assert_ok(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
