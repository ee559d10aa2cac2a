//! Printing to stdout for a reader that may leave early (`tal-agent eval … | head`). Rust
//! ignores SIGPIPE, so `println!` into a closed pipe panics; `outln!` takes a closed stdout as
//! the reader having seen enough and ends the process quietly with status 0, as ripgrep does.
//! Every command writes its files before it prints, so ending here loses nothing. (tal-scene
//! restores the default SIGPIPE instead; tal-agent does not, since it hosts an embedded gRPC
//! server whose sockets must never end the process.)

use std::fmt;
use std::io::{ErrorKind, Write};

/// `println!` that ends the process quietly when stdout's reader has gone.
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::commands::stdout::write_line(format_args!($($arg)*))
    };
}
pub(crate) use outln;

/// Writes one line to stdout; a closed pipe ends the process with status 0, any other write
/// error with status 2 and a message on stderr.
pub fn write_line(line: fmt::Arguments) {
    let mut out = std::io::stdout().lock();
    let written = out
        .write_fmt(line)
        .and_then(|()| out.write_all(b"\n"))
        .and_then(|()| out.flush());
    match written {
        Ok(()) => {}
        Err(e) if e.kind() == ErrorKind::BrokenPipe => std::process::exit(0),
        Err(e) => {
            eprintln!("tal-agent: cannot write to stdout: {e}");
            std::process::exit(2)
        }
    }
}
