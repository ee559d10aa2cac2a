//! What a server is started with: its address, limits, token and threads. The `tal-server`
//! binary fills this from flags; in-process users (tests, the agent's embedded server) build
//! it directly, usually from `ServerConfig::default()`.

use std::net::SocketAddr;
use std::time::Duration;

use crate::scene::snapshot::SnapshotKey;

/// The server's limits.
#[derive(Clone, Debug)]
pub struct Limits {
    /// Most live instances.
    pub max_instances: usize,
    /// Most server-side snapshots.
    pub max_snapshots: usize,
    /// Instances and snapshots unused for this long are evicted; `None`: never.
    pub idle_ttl: Option<Duration>,
    /// Largest request or response message, bytes.
    pub max_message_bytes: usize,
    /// Most steps in one BatchStep.
    pub max_batch: usize,
    /// Most Session streams open at once, over all connections.
    pub max_sessions: usize,
    /// New instances and snapshots are refused while the live heap is above this many bytes
    /// (counted only where the process installs [`super::memory::CountingAlloc`], as the
    /// `tal-server` binary does); `None`: no budget.
    pub max_memory_bytes: Option<usize>,
    /// Most requests one connection has in flight (also its HTTP/2 stream limit); beyond it,
    /// requests get RESOURCE_EXHAUSTED rather than a queue.
    pub max_requests_per_connection: usize,
    /// Most connections one client address holds open at once; beyond it, new connections are
    /// closed as soon as they are accepted (`connections.rs`).
    pub max_connections_per_ip: usize,
    /// A unary call that has not answered within this long gets DEADLINE_EXCEEDED (the work
    /// it started still finishes; `deadline.rs`); `None`: no deadline of the server's own.
    pub request_timeout: Option<Duration>,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_instances: 1024,
            max_snapshots: 16384,
            idle_ttl: Some(Duration::from_secs(30 * 60)),
            max_message_bytes: 64 << 20,
            max_batch: 4096,
            max_sessions: 256,
            max_memory_bytes: None,
            max_requests_per_connection: 256,
            max_connections_per_ip: 64,
            request_timeout: Some(Duration::from_secs(120)),
        }
    }
}

/// The server's TLS certificate chain and private key, PEM.
#[derive(Clone)]
pub struct TlsIdentity {
    /// The certificate chain, leaf first.
    pub cert_pem: Vec<u8>,
    /// The private key.
    pub key_pem: Vec<u8>,
}

impl std::fmt::Debug for TlsIdentity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("TlsIdentity(..)")
    }
}

/// Everything a server is started with.
#[derive(Clone, Debug)]
pub struct ServerConfig {
    /// Where to listen; port 0 picks a free port (the bound address is then in `RunningServer::addr`).
    pub addr: SocketAddr,
    /// The limits.
    pub limits: Limits,
    /// When set, every call must carry `authorization: Bearer <token>`.
    pub token: Option<String>,
    /// Threads that run physics (0: one per core).
    pub physics_threads: usize,
    /// How long a shutdown waits for open calls and streams before it closes them.
    pub shutdown_grace: Duration,
    /// When set, the server speaks TLS only (clients use `https://`).
    pub tls: Option<TlsIdentity>,
    /// Seals the snapshots this server exports and checks those it is given; the default is a
    /// random key, so only this process accepts its snapshots.
    pub snapshot_key: SnapshotKey,
}

impl Default for ServerConfig {
    fn default() -> Self {
        ServerConfig {
            addr: SocketAddr::from(([127, 0, 0, 1], 50051)),
            limits: Limits::default(),
            token: None,
            physics_threads: 0,
            shutdown_grace: Duration::from_secs(10),
            tls: None,
            snapshot_key: SnapshotKey::random(),
        }
    }
}

impl ServerConfig {
    /// The default configuration on a free loopback port: what tests and embedded servers use.
    pub fn local() -> ServerConfig {
        ServerConfig {
            addr: SocketAddr::from(([127, 0, 0, 1], 0)),
            ..ServerConfig::default()
        }
    }
}
