//! What the end-to-end tests of the `tal-agent` binary share: running it, and a fresh folder for
//! a test's run. Each test file uses the part it needs, so the rest is dead code there.
#![allow(dead_code)]

use std::ffi::OsStr;
use std::path::PathBuf;
use std::process::{Command, Output};

/// The `tal-agent` binary with `args`, not started: for a test that kills it, pipes it or sets
/// its environment.
pub fn agent_command<S: AsRef<OsStr>>(args: &[S]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_tal-agent"));
    command.args(args);
    command
}

/// Runs `tal-agent` with `args` to its end, whatever its exit status.
pub fn agent_output<S: AsRef<OsStr>>(args: &[S]) -> Output {
    agent_command(args).output().expect("starting tal-agent")
}

/// Runs `tal-agent` with `args`, failing the test (with its stderr) unless it succeeds.
pub fn agent<S: AsRef<OsStr>>(args: &[S]) -> Output {
    let out = agent_output(args);
    assert!(
        out.status.success(),
        "{:?}: {}",
        args.iter().map(|a| a.as_ref()).collect::<Vec<_>>(),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// An empty folder `tal-test-PID-NAME` in the temporary folder (whatever an earlier test
/// process of the same id left there is removed). Not created: commands make their run folder.
pub fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tal-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}
