//! The `tal-scene` command line as a shell uses it.

use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};

#[test]
fn output_into_a_pipe_closed_early_ends_quietly() {
    // `tal-scene actions --all | head -1`: the reader goes away after one line of 5250 (more
    // than a pipe's buffer holds, so the writer meets the closed pipe).
    let mut child = Command::new(env!("CARGO_BIN_EXE_tal-scene"))
        .args(["actions", "--all"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("tal-scene starts");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .expect("a first line");
    assert!(line.starts_with("0\t"), "{line:?}");
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    let status = child.wait().unwrap();
    assert!(!stderr.contains("panicked"), "{stderr}");
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(status.signal(), Some(libc::SIGPIPE), "{status:?}");
    }
}
