//! Service tests, one binary: each test starts its own server on a free loopback port and
//! drives it with the generated Rust client.
//! - `basics`: create / step / observe, the action space, server info, goals.
//! - `determinism`: clone and restore give bit-identical continuations; a batch equals the
//!   same steps one by one; concurrent clients get correct, independent results.
//! - `errors`: every bad input gets its code and a useful message and changes nothing.
//! - `operations`: health, reflection, the token, limits, idle eviction, graceful shutdown,
//!   the Session stream.
//! - `binary`: the `tal-server` command (address on stdout, token file, SIGTERM).
//! - `soak`: a minute of random valid and invalid requests with churn.

mod basics;
mod binary;
mod determinism;
mod errors;
mod operations;
mod soak;

use tal_proto::client::{self, Client};
use tal_proto::v1 as pb;
use tal_server::scene::SceneGraph;
use tal_server::scene::snapshot::SnapshotKey;
use tal_server::service::convert::graph_from_proto;
use tal_server::service::{Limits, RunningServer, ServerConfig};
use tonic::Code;

/// The snapshot key of the tests' servers, so a test can seal or check bytes in-process.
pub fn key() -> SnapshotKey {
    SnapshotKey::new(b"the service tests' snapshot key, 32+ bytes").expect("long enough")
}

/// The tests' configuration: the default limits on a free loopback port, sealed with [`key`].
pub fn local() -> ServerConfig {
    ServerConfig {
        snapshot_key: key(),
        ..ServerConfig::local()
    }
}

/// A server with the default limits and a client connected to it.
pub async fn start() -> (RunningServer, Client) {
    start_with(local()).await
}

/// A server with this configuration and a client (without a token) connected to it.
pub async fn start_with(config: ServerConfig) -> (RunningServer, Client) {
    let server = RunningServer::start(config).await.expect("server starts");
    let client = client::connect(&server.url(), None)
        .await
        .expect("client connects");
    (server, client)
}

/// Creates an instance and returns its id.
pub async fn create(c: &mut Client, seed: u64) -> u64 {
    c.create_instance(pb::CreateInstanceRequest {
        seed,
        omit_observation: true,
    })
    .await
    .unwrap()
    .into_inner()
    .instance_id
}

/// Clones an instance and returns the copy's id.
pub async fn clone_of(c: &mut Client, instance_id: u64) -> u64 {
    c.clone_instance(pb::CloneInstanceRequest { instance_id })
        .await
        .unwrap()
        .into_inner()
        .instance_id
}

/// A server with these limits, a client connected to it, and the limits the server reports.
pub async fn start_with_limits(limits: Limits) -> (RunningServer, Client, pb::Limits) {
    let (server, mut c) = start_with(ServerConfig { limits, ..local() }).await;
    let reported = c
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap()
        .into_inner()
        .limits
        .expect("the server reports its limits");
    (server, c, reported)
}

/// A step request naming the action by text.
pub fn by_text(instance_id: u64, text: &str) -> pb::StepRequest {
    pb::StepRequest {
        instance_id,
        action: Some(pb::ActionRef {
            action: Some(pb::action_ref::Action::Text(text.into())),
        }),
        omit_observation: false,
    }
}

/// A step request naming the action by id.
pub fn by_id(instance_id: u64, id: u32) -> pb::StepRequest {
    pb::StepRequest {
        instance_id,
        action: Some(pb::ActionRef {
            action: Some(pb::action_ref::Action::Id(id)),
        }),
        omit_observation: false,
    }
}

/// Steps by text and returns the response.
pub async fn step(c: &mut Client, instance_id: u64, text: &str) -> pb::StepResponse {
    c.step(by_text(instance_id, text))
        .await
        .unwrap_or_else(|s| panic!("{text}: {s}"))
        .into_inner()
}

/// Restores an instance from a snapshot id or bytes, without asking for the observation.
pub async fn restore(
    c: &mut Client,
    instance_id: u64,
    source: pb::restore_request::Source,
) -> Result<(), tonic::Status> {
    c.restore(pb::RestoreRequest {
        instance_id,
        source: Some(source),
        omit_observation: true,
    })
    .await
    .map(|_| ())
}

/// The instance's whole state as snapshot bytes (through a temporary server-side snapshot).
pub async fn bytes_of(c: &mut Client, instance_id: u64) -> Vec<u8> {
    let snapshot_id = c
        .create_snapshot(pb::CreateSnapshotRequest { instance_id })
        .await
        .unwrap()
        .into_inner()
        .snapshot_id;
    let data = c
        .export_snapshot(pb::ExportSnapshotRequest { snapshot_id })
        .await
        .unwrap()
        .into_inner()
        .data;
    c.delete_snapshot(pb::DeleteSnapshotRequest { snapshot_id })
        .await
        .unwrap();
    data.to_vec()
}

/// The observation as the scene library's graph.
pub fn graph(observation: Option<&pb::SceneGraph>) -> SceneGraph {
    graph_from_proto("observation", observation.expect("an observation"))
        .expect("a graph of the house")
}

/// Asserts that a call failed with `code` and a message containing every one of `words`.
#[track_caller]
pub fn assert_refused<T: std::fmt::Debug>(
    result: Result<T, tonic::Status>,
    code: Code,
    words: &[&str],
) {
    let status = result.expect_err("the call should be refused");
    assert_eq!(status.code(), code, "{status:?}");
    for word in words {
        assert!(
            status.message().contains(word),
            "{:?} should mention {word:?}",
            status.message()
        );
    }
}

/// `n` seeded random executable action ids.
pub fn random_actions(seed: u64, n: usize) -> Vec<u32> {
    let space = tal_server::scene::ActionSpace::new();
    let mut rng = tal_server::scene::rng::SceneRng::new(seed);
    (0..n)
        .map(|_| space.executable()[rng.below(space.executable().len())])
        .collect()
}
