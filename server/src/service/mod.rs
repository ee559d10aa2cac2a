//! The gRPC service of design.md §4: many instances of the house behind the `tal.v1.House`
//! contract (proto/tal/v1), plus the standard health and reflection services. It knows the
//! scene only through its public API.
//!
//! - [`ServerConfig`] (`config.rs`): address, limits, token, threads.
//! - [`HouseCore`] (`house.rs`): every operation, independent of the transport.
//! - `grpc.rs`: the unary RPCs, thin over the core; `session.rs`: the pipelined stream.
//! - [`ServiceError`] (`error.rs`): every refusal, and its one conversion to a gRPC status.
//! - `registry.rs`: instances and snapshots by id, with limits and idle eviction.
//! - `pool.rs`: the threads physics runs on; `convert.rs`: scene types to messages and back.
//! - `connections.rs`: connections per client address;
//! - `auth.rs`: the bearer token; `deadline.rs`: the server's own deadline on every call;
//!   [`RunningServer`] (`serve.rs`): start and graceful stop.
//! - [`memory`]: the live heap as the binary's allocator counts it, for the memory budget.
//!
//! ```no_run
//! # async fn run() -> Result<(), Box<dyn std::error::Error>> {
//! use tal_server::service::{RunningServer, ServerConfig};
//! let server = RunningServer::start(ServerConfig::local()).await?;
//! println!("listening on {}", server.url());
//! server.shutdown().await;
//! # Ok(()) }
//! ```

mod auth;
mod config;
mod connections;
pub mod convert;
mod deadline;
mod error;
mod grpc;
mod house;
pub mod memory;
mod pool;
mod registry;
mod serve;
mod session;

pub use config::{Limits, ServerConfig, TlsIdentity};
pub use error::ServiceError;
pub use house::HouseCore;
pub use serve::{RunningServer, Shutdown, StartError};
