//! The subcommands of `tal-agent`, one file per stage of the method; `main.rs` parses the
//! command line and dispatches here.

pub mod bench;
pub mod evaluate;
pub mod explore;
pub mod learn;
pub mod pipeline;
pub mod progress;
pub mod solve;
pub mod stdout;
