//! Starting and stopping a server in-process: the House service with its message limits and
//! token check, the standard health and reflection services, the idle sweeper, and a graceful
//! shutdown that finishes in-flight steps. The `tal-server` binary, the tests and the agent's
//! embedded server all start it through [`RunningServer::start`].

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tal_proto::v1 as pb;
use tokio::net::TcpListener;
use tokio::sync::watch;
use tokio::task::JoinHandle;
use tonic::service::InterceptorLayer;
use tonic::transport::server::TcpIncoming;
use tonic::transport::{Identity, Server, ServerTlsConfig};

use super::auth::TokenCheck;
use super::config::ServerConfig;
use super::connections::{self, ConnectionCounts};
use super::deadline::DeadlineLayer;
use super::grpc::HouseGrpc;
use super::house::HouseCore;

/// How a server could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The address could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// Threads or reflection could not be set up.
    #[error("cannot start the server: {0}")]
    Setup(String),
}

/// How a shutdown went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shutdown {
    /// Every call and stream finished within the grace period.
    Graceful,
    /// Some connections were still open at the end of the grace period and were closed.
    Forced,
}

/// A server running on the current tokio runtime.
pub struct RunningServer {
    addr: SocketAddr,
    core: Arc<HouseCore>,
    connections: ConnectionCounts,
    closing: watch::Sender<bool>,
    serving: JoinHandle<Result<(), tonic::transport::Error>>,
    health: tonic_health::server::HealthReporter,
    grace: Duration,
    tls: bool,
}

impl RunningServer {
    /// Binds `config.addr` and starts serving. Returns once the port is bound, so clients
    /// can connect right away.
    pub async fn start(config: ServerConfig) -> Result<RunningServer, StartError> {
        let listener = TcpListener::bind(config.addr)
            .await
            .map_err(|source| StartError::Bind {
                addr: config.addr,
                source,
            })?;
        let addr = listener.local_addr().map_err(|source| StartError::Bind {
            addr: config.addr,
            source,
        })?;
        if !addr.ip().is_loopback() {
            if config.token.is_none() {
                tracing::warn!(
                    %addr,
                    "serving on a non-loopback address without a token: anyone who reaches it can drive every instance (give --token-file or TAL_TOKEN, or bind 127.0.0.1)"
                );
            } else if config.tls.is_none() {
                tracing::warn!(
                    %addr,
                    "serving a token on a non-loopback address without TLS: the token crosses the network in clear (give --tls-cert and --tls-key)"
                );
            }
        }
        let core = Arc::new(HouseCore::new(&config).map_err(|e| StartError::Setup(e.to_string()))?);
        let (closing, shutting_down) = watch::channel(false);

        let (health, health_service) = tonic_health::server::health_reporter();
        health
            .set_serving::<pb::house_server::HouseServer<HouseGrpc>>()
            .await;
        let reflection = || {
            tonic_reflection::server::Builder::configure()
                .register_encoded_file_descriptor_set(pb::FILE_DESCRIPTOR_SET)
                .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        };
        let reflection_v1 = reflection()
            .build_v1()
            .map_err(|e| StartError::Setup(e.to_string()))?;
        let reflection_v1alpha = reflection()
            .build_v1alpha()
            .map_err(|e| StartError::Setup(e.to_string()))?;
        let limit = config.limits.max_message_bytes;
        let house = pb::house_server::HouseServer::new(HouseGrpc {
            core: core.clone(),
            shutting_down: shutting_down.clone(),
        })
        .max_decoding_message_size(limit)
        .max_encoding_message_size(limit);

        let per_connection = config.limits.max_requests_per_connection;
        let mut builder = Server::builder()
            .concurrency_limit_per_connection(per_connection)
            .load_shed(true)
            .max_concurrent_streams(u32::try_from(per_connection).unwrap_or(u32::MAX));
        if let Some(tls) = &config.tls {
            let identity = Identity::from_pem(&tls.cert_pem, &tls.key_pem);
            builder = builder
                .tls_config(ServerTlsConfig::new().identity(identity))
                .map_err(|e| StartError::Setup(format!("the TLS certificate or key: {e}")))?;
        }
        let router = builder
            .layer(InterceptorLayer::new(TokenCheck::new(config.token.clone())))
            .layer(DeadlineLayer::new(config.limits.request_timeout))
            .add_service(health_service)
            .add_service(reflection_v1)
            .add_service(reflection_v1alpha)
            .add_service(house);
        let connections = ConnectionCounts::default();
        let incoming = connections::bounded(
            TcpIncoming::from(listener).with_nodelay(Some(true)),
            config.limits.max_connections_per_ip,
            connections.clone(),
        );
        let mut signal = shutting_down.clone();
        let serving = tokio::spawn(router.serve_with_incoming_shutdown(incoming, async move {
            let _ = signal.wait_for(|&closing| closing).await;
        }));
        if let Some(ttl) = config.limits.idle_ttl {
            tokio::spawn(sweep_idle(core.clone(), ttl, shutting_down));
        }
        tracing::info!(%addr, physics_threads = core.server_info().limits.map_or(0, |l| l.physics_threads), auth = config.token.is_some(), tls = config.tls.is_some(), "serving tal.v1.House");
        Ok(RunningServer {
            addr,
            core,
            connections,
            closing,
            serving,
            health,
            grace: config.shutdown_grace,
            tls: config.tls.is_some(),
        })
    }

    /// The bound address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The address as a URL for tonic clients: `http://127.0.0.1:PORT`, or `https://` with TLS.
    pub fn url(&self) -> String {
        let scheme = if self.tls { "https" } else { "http" };
        format!("{scheme}://{}", self.addr)
    }

    /// The service state (live counts, for tests and logs).
    pub fn core(&self) -> &Arc<HouseCore> {
        &self.core
    }

    /// Connections open from `ip` (for tests and logs).
    pub fn connections_from(&self, ip: std::net::IpAddr) -> usize {
        self.connections.open_from(ip)
    }

    /// Stops accepting calls, lets the ones in flight finish (up to the grace period), and
    /// returns once the server has stopped.
    pub async fn shutdown(self) -> Shutdown {
        tracing::info!("shutting down: finishing calls in flight");
        self.health
            .set_not_serving::<pb::house_server::HouseServer<HouseGrpc>>()
            .await;
        let _ = self.closing.send(true);
        let mut serving = self.serving;
        match tokio::time::timeout(self.grace, &mut serving).await {
            Ok(result) => {
                if let Ok(Err(e)) = result {
                    tracing::warn!(error = %e, "server stopped with an error");
                }
                tracing::info!("shut down gracefully");
                Shutdown::Graceful
            }
            Err(_) => {
                serving.abort();
                tracing::warn!(
                    grace_secs = self.grace.as_secs_f64(),
                    "connections still open after the grace period were closed"
                );
                Shutdown::Forced
            }
        }
    }
}

/// Evicts idle instances and snapshots every quarter of the TTL (at most once a minute,
/// at least every 50 ms).
async fn sweep_idle(core: Arc<HouseCore>, ttl: Duration, mut shutting_down: watch::Receiver<bool>) {
    let period = (ttl / 4).clamp(Duration::from_millis(50), Duration::from_secs(60));
    let mut ticks = tokio::time::interval(period);
    loop {
        tokio::select! {
            _ = ticks.tick() => { core.evict_idle(); }
            _ = shutting_down.wait_for(|&closing| closing) => break,
        }
    }
}
