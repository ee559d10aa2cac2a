//! Connecting a `House` client: one channel (TLS for `https://` URLs), the bearer token on every
//! call, and message limits large enough for batches. Used by the tests, the benchmarks and the
//! agent.

use std::time::Duration;

use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::Interceptor;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint};
use tonic::{Request, Status};

use crate::v1::house_client::HouseClient;

/// Largest message a client sends or accepts (the server's default limit).
pub const MAX_MESSAGE_BYTES: usize = 64 << 20;

/// A `House` client whose calls carry the token.
pub type Client = HouseClient<InterceptedService<Channel, Bearer>>;

/// Adds `authorization: Bearer <token>` to every call (nothing when there is no token).
#[derive(Clone, Debug, Default)]
pub struct Bearer(Option<MetadataValue<Ascii>>);

impl Bearer {
    /// The interceptor for a token; fails when the token cannot be sent as metadata.
    pub fn new(token: Option<&str>) -> Result<Bearer, ConnectError> {
        token
            .map(|t| {
                format!("Bearer {t}")
                    .parse()
                    .map_err(|_| ConnectError::BadToken)
            })
            .transpose()
            .map(Bearer)
    }
}

impl Interceptor for Bearer {
    fn call(&mut self, mut request: Request<()>) -> Result<Request<()>, Status> {
        if let Some(value) = &self.0 {
            request
                .metadata_mut()
                .insert("authorization", value.clone());
        }
        Ok(request)
    }
}

/// Why a client could not connect.
#[derive(Debug)]
pub enum ConnectError {
    /// The URL does not parse.
    BadUrl(String),
    /// The token has characters that cannot go in metadata.
    BadToken,
    /// The TLS settings were refused (e.g. a CA that is not PEM).
    Tls(tonic::transport::Error),
    /// No server answered at the address in time.
    Unreachable(String, tonic::transport::Error),
}

impl std::fmt::Display for ConnectError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ConnectError::BadUrl(url) => write!(
                f,
                "{url:?} is not a server URL (expected e.g. http://127.0.0.1:50051)"
            ),
            ConnectError::BadToken => write!(
                f,
                "the token has characters that cannot be sent as gRPC metadata"
            ),
            ConnectError::Tls(e) => write!(f, "TLS settings refused: {e}"),
            ConnectError::Unreachable(url, e) => {
                write!(f, "no tal-server answers at {url}: {e}")?;
                match std::error::Error::source(e) {
                    Some(why) => write!(f, " ({why})"),
                    None => Ok(()),
                }
            }
        }
    }
}

impl std::error::Error for ConnectError {}

/// A channel to `url` (`http://host:port`, or `https://host:port` trusting `ca_pem`, else the
/// system's roots), connected within `timeout`.
pub async fn channel(
    url: &str,
    ca_pem: Option<&[u8]>,
    timeout: Duration,
) -> Result<Channel, ConnectError> {
    let mut endpoint = Endpoint::from_shared(url.to_string())
        .map_err(|_| ConnectError::BadUrl(url.to_string()))?;
    if url.starts_with("https://") {
        let tls = match ca_pem {
            Some(pem) => ClientTlsConfig::new().ca_certificate(Certificate::from_pem(pem)),
            None => ClientTlsConfig::new().with_native_roots(),
        };
        endpoint = endpoint.tls_config(tls).map_err(ConnectError::Tls)?;
    }
    endpoint
        .connect_timeout(timeout)
        .tcp_nodelay(true)
        .connect()
        .await
        .map_err(|e| ConnectError::Unreachable(url.to_string(), e))
}

/// A `House` client for the server at `url`, sending `token` when given; `https://` URLs trust
/// the system's roots.
pub async fn connect(url: &str, token: Option<&str>) -> Result<Client, ConnectError> {
    connect_tls(url, token, None).await
}

/// A `House` client as [`connect`], whose `https://` connections trust `ca_pem` (a PEM
/// certificate) when given.
pub async fn connect_tls(
    url: &str,
    token: Option<&str>,
    ca_pem: Option<&[u8]>,
) -> Result<Client, ConnectError> {
    let bearer = Bearer::new(token)?;
    let channel = channel(url, ca_pem, Duration::from_secs(5)).await?;
    Ok(HouseClient::with_interceptor(channel, bearer)
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES))
}
