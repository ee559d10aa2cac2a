//! `tal-server`: serves many instances of the house over gRPC (`tal.v1.House`, plus health and
//! reflection). With `--addr 127.0.0.1:0` it picks a free port; the bound address is always the
//! first line on stdout, so scripts and tests can find it. Logs go to stderr.

mod bench;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, Parser, Subcommand};
use tal_server::scene::snapshot::SnapshotKey;
use tal_server::service::memory::CountingAlloc;
use tal_server::service::{Limits, RunningServer, ServerConfig, Shutdown, StartError, TlsIdentity};

/// mimalloc rather than glibc's allocator (see the workspace Cargo.toml), counted for the
/// memory budget (`--max-memory-mib`).
#[global_allocator]
static ALLOCATOR: CountingAlloc<mimalloc::MiMalloc> = CountingAlloc(mimalloc::MiMalloc);

#[derive(Parser)]
#[command(
    version,
    about = "Serves the TAL house over gRPC (tal.v1.House, grpc.health.v1, server reflection)"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    serve: ServeArgs,
}

#[derive(Subcommand)]
enum Command {
    /// Measures unary step latency over loopback against in-process, and batch-step throughput
    /// over 64 instances against one core in-process; prints the figures.
    Bench(bench::BenchArgs),
}

#[derive(Args)]
struct ServeArgs {
    /// Address to listen on. Port 0 picks a free port; the bound address is printed first on stdout.
    #[arg(long, default_value = "127.0.0.1:50051")]
    addr: SocketAddr,
    /// Most live instances; creating or cloning beyond it gets RESOURCE_EXHAUSTED.
    #[arg(long, default_value_t = Limits::default().max_instances)]
    max_instances: usize,
    /// Most server-side snapshots; snapshotting or importing beyond it gets RESOURCE_EXHAUSTED.
    #[arg(long, default_value_t = Limits::default().max_snapshots)]
    max_snapshots: usize,
    /// Instances and snapshots unused for this long are evicted: `90`, `90s`, `15m`, `2h`; `0` never evicts.
    #[arg(long, default_value = "30m", value_parser = parse_duration)]
    idle_ttl: Duration,
    /// Largest request or response message in bytes, both directions.
    #[arg(long, default_value_t = Limits::default().max_message_bytes)]
    max_message_bytes: usize,
    /// Most steps in one BatchStep.
    #[arg(long, default_value_t = Limits::default().max_batch)]
    max_batch: usize,
    /// Memory budget: while the server's heap is above this many MiB, new instances and
    /// snapshots get RESOURCE_EXHAUSTED (an instance is about 160 KiB, a snapshot as much); 0: none.
    #[arg(long, default_value_t = 4096)]
    max_memory_mib: usize,
    /// Most Session streams open at once; opening one beyond it gets RESOURCE_EXHAUSTED.
    #[arg(long, default_value_t = Limits::default().max_sessions)]
    max_sessions: usize,
    /// Most requests one connection may have in flight (also its HTTP/2 stream limit); beyond
    /// it, requests get RESOURCE_EXHAUSTED instead of a queue.
    #[arg(long, default_value_t = Limits::default().max_requests_per_connection as u32, value_parser = clap::value_parser!(u32).range(1..))]
    max_requests_per_connection: u32,
    /// Most connections one client address may hold open at once; a connection beyond it is
    /// closed as soon as it is accepted (the client sees UNAVAILABLE) and a warning names the
    /// address.
    #[arg(long, default_value_t = Limits::default().max_connections_per_ip as u32, value_parser = clap::value_parser!(u32).range(1..))]
    max_connections_per_ip: u32,
    /// A call that has not answered within this long gets DEADLINE_EXCEEDED (the steps it
    /// started still run to their end, so no instance is left half-stepped): `500ms`, `90`,
    /// `2m`; `0`: no deadline of the server's own (a client's own deadline still applies).
    #[arg(long, default_value = "120s", value_parser = parse_duration)]
    request_timeout: Duration,
    /// Threads that run physics; 0 means one per core.
    #[arg(long, default_value_t = 0)]
    physics_threads: usize,
    /// File holding the bearer token every call must carry (`authorization: Bearer <token>`).
    /// Without it, the TAL_TOKEN environment variable is used if set; with neither, no token is needed.
    #[arg(long)]
    token_file: Option<PathBuf>,
    /// File holding the secret (at least 32 characters, e.g. `openssl rand -hex 32`) that seals the
    /// snapshots this server exports; it accepts only snapshots sealed with it. Servers that
    /// share snapshots or knowledge graphs need the same file. Without it, a random key is made
    /// at start: snapshots then restore only on this server, until it stops.
    #[arg(long)]
    snapshot_key_file: Option<PathBuf>,
    /// PEM file of the certificate chain to serve TLS with (needs --tls-key); clients then use
    /// `https://`. Without it the server speaks plaintext HTTP/2, fit for loopback only.
    #[arg(long, requires = "tls_key")]
    tls_cert: Option<PathBuf>,
    /// PEM file of the private key of --tls-cert.
    #[arg(long, requires = "tls_cert")]
    tls_key: Option<PathBuf>,
    /// On SIGINT or SIGTERM, how long to wait for calls and streams in flight before closing them.
    #[arg(long, default_value = "10s", value_parser = parse_duration)]
    shutdown_grace: Duration,
    /// Log format on stderr: `text` or `json` (one object per line). Levels come from RUST_LOG (default `info`).
    #[arg(long, default_value = "text", value_parser = ["text", "json"])]
    log_format: String,
}

fn parse_duration(text: &str) -> Result<Duration, String> {
    let (number, unit) = text
        .find(|c: char| !c.is_ascii_digit())
        .map_or((text, ""), |i| text.split_at(i));
    let n: u64 = number.parse().map_err(|_| {
        format!(
            "{text:?} is not a duration: use seconds (`90`) or a unit (`500ms`, `90s`, `15m`, `2h`)"
        )
    })?;
    Ok(match unit {
        "ms" => Duration::from_millis(n),
        "" | "s" => Duration::from_secs(n),
        "m" => Duration::from_secs(n * 60),
        "h" => Duration::from_secs(n * 3600),
        _ => {
            return Err(format!(
                "{text:?}: unknown unit {unit:?}; use ms, s, m or h"
            ));
        }
    })
}

fn init_logs(format: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let logs = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        // Colours only for a person at a terminal: a log kept in a file stays plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()));
    if format == "json" {
        logs.json().init()
    } else {
        logs.init()
    }
}

fn read_token(args: &ServeArgs) -> Result<Option<String>, String> {
    let token = match &args.token_file {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("--token-file {}: {e}", path.display()))?;
            Some((
                text.trim().to_string(),
                format!("--token-file {}", path.display()),
            ))
        }
        None => std::env::var("TAL_TOKEN")
            .ok()
            .map(|t| (t.trim().to_string(), "TAL_TOKEN".to_string())),
    };
    match token {
        Some((t, from)) if t.is_empty() => Err(format!(
            "{from} is empty: give a token, or neither --token-file nor TAL_TOKEN"
        )),
        Some((t, from)) if t.chars().any(|c| c.is_whitespace() || c.is_control()) => Err(format!(
            "{from}: the token must be one word of visible characters"
        )),
        Some((t, _)) => Ok(Some(t)),
        None => Ok(None),
    }
}

fn read_tls(args: &ServeArgs) -> Result<Option<TlsIdentity>, String> {
    let (Some(cert), Some(key)) = (&args.tls_cert, &args.tls_key) else {
        return Ok(None);
    };
    let read = |flag: &str, path: &PathBuf| {
        std::fs::read(path).map_err(|e| format!("{flag} {}: {e}", path.display()))
    };
    Ok(Some(TlsIdentity {
        cert_pem: read("--tls-cert", cert)?,
        key_pem: read("--tls-key", key)?,
    }))
}

fn read_snapshot_key(args: &ServeArgs) -> Result<SnapshotKey, String> {
    let Some(path) = &args.snapshot_key_file else {
        tracing::info!(
            "snapshots are sealed with a key made for this process: they restore only here, until it stops (give --snapshot-key-file to keep them)"
        );
        return Ok(SnapshotKey::random());
    };
    SnapshotKey::read(path).map_err(|e| format!("--snapshot-key-file: {e}"))
}

/// SIGINT and SIGTERM, their handlers installed now: before the address is printed, so that a
/// supervisor that signals as soon as it reads the address never meets the default action
/// (which would kill the server without a graceful stop).
struct ShutdownSignals {
    interrupt: tokio::signal::unix::Signal,
    terminate: tokio::signal::unix::Signal,
}

impl ShutdownSignals {
    fn install() -> Result<ShutdownSignals, String> {
        use tokio::signal::unix::{SignalKind, signal};
        let handler = |kind, name: &str| {
            signal(kind).map_err(|e| format!("installing the {name} handler: {e}"))
        };
        Ok(ShutdownSignals {
            interrupt: handler(SignalKind::interrupt(), "SIGINT")?,
            terminate: handler(SignalKind::terminate(), "SIGTERM")?,
        })
    }

    async fn received(mut self) {
        tokio::select! {
            _ = self.interrupt.recv() => tracing::info!("SIGINT received"),
            _ = self.terminate.recv() => tracing::info!("SIGTERM received"),
        }
    }
}

async fn serve(args: ServeArgs) -> Result<(), String> {
    let config = ServerConfig {
        addr: args.addr,
        limits: Limits {
            max_instances: args.max_instances,
            max_snapshots: args.max_snapshots,
            idle_ttl: (!args.idle_ttl.is_zero()).then_some(args.idle_ttl),
            max_message_bytes: args.max_message_bytes,
            max_batch: args.max_batch,
            max_sessions: args.max_sessions,
            max_memory_bytes: (args.max_memory_mib > 0).then_some(args.max_memory_mib << 20),
            max_requests_per_connection: args.max_requests_per_connection as usize,
            max_connections_per_ip: args.max_connections_per_ip as usize,
            request_timeout: (!args.request_timeout.is_zero()).then_some(args.request_timeout),
        },
        token: read_token(&args)?,
        physics_threads: args.physics_threads,
        shutdown_grace: args.shutdown_grace,
        snapshot_key: read_snapshot_key(&args)?,
        tls: read_tls(&args)?,
    };
    let server = RunningServer::start(config).await.map_err(|e| match e {
        StartError::Bind { .. } => format!("--addr {}: {e}", args.addr),
        StartError::Setup(_) => e.to_string(),
    })?;
    let signals = ShutdownSignals::install()?;
    println!("{}", server.addr());
    use std::io::Write;
    let _ = std::io::stdout().flush();
    signals.received().await;
    if server.shutdown().await == Shutdown::Forced {
        tracing::warn!("some connections did not close within --shutdown-grace");
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Bench(args)) => bench::run(args).map_err(|e| format!("{e:#}")),
        None => {
            init_logs(&cli.serve.log_format);
            tokio::runtime::Runtime::new()
                .map_err(|e| format!("cannot start the runtime: {e}"))
                .and_then(|rt| rt.block_on(serve(cli.serve)))
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("tal-server: {message}");
            ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::parse_duration;
    use std::time::Duration;

    #[test]
    fn durations_take_seconds_or_a_unit() {
        assert_eq!(parse_duration("90"), Ok(Duration::from_secs(90)));
        assert_eq!(parse_duration("90s"), Ok(Duration::from_secs(90)));
        assert_eq!(parse_duration("15m"), Ok(Duration::from_secs(900)));
        assert_eq!(parse_duration("2h"), Ok(Duration::from_secs(7200)));
        assert_eq!(parse_duration("0"), Ok(Duration::ZERO));
        assert!(parse_duration("5x").unwrap_err().contains("unknown unit"));
        assert!(parse_duration("m").unwrap_err().contains("not a duration"));
        assert!(parse_duration("").unwrap_err().contains("not a duration"));
    }
}
