//! The server's own deadline on every call: a unary call that has not answered within
//! `Limits::request_timeout` gets DEADLINE_EXCEEDED, so no client waits on this server without
//! bound and a connection's slots for calls in flight are given back. The work a call started is
//! not torn off: a step runs to its end on the physics thread (bounded by the tick caps), so the
//! instance is never left half-stepped, and Observe tells what it became. A stream (Session,
//! health's Watch) answers its headers at once, so the deadline does not cut streams; each
//! request inside a Session is bounded by the same tick caps.
//!
//! A layer of ours rather than tonic's `Server::timeout`, which answers CANCELLED ("Timeout
//! expired"): gRPC's code for a deadline that ran out is DEADLINE_EXCEEDED, and the message
//! should say which limit it was and what became of the work.

use std::future::Future;
use std::pin::Pin;
use std::task::{Context, Poll};
use std::time::Duration;

use tonic::Status;

/// Wraps every route with the deadline; `None` leaves them unbounded.
#[derive(Clone, Copy, Debug)]
pub struct DeadlineLayer {
    limit: Option<Duration>,
}

impl DeadlineLayer {
    /// A layer answering DEADLINE_EXCEEDED after `limit`.
    pub fn new(limit: Option<Duration>) -> DeadlineLayer {
        DeadlineLayer { limit }
    }
}

impl<S> tower_layer::Layer<S> for DeadlineLayer {
    type Service = Deadline<S>;
    fn layer(&self, inner: S) -> Deadline<S> {
        Deadline {
            inner,
            limit: self.limit,
        }
    }
}

/// A service whose calls answer DEADLINE_EXCEEDED when the inner one takes longer than `limit`.
#[derive(Clone, Debug)]
pub struct Deadline<S> {
    inner: S,
    limit: Option<Duration>,
}

type Answer<R, E> = Pin<Box<dyn Future<Output = Result<R, E>> + Send>>;

impl<S, Req, Body> tower_service::Service<http::Request<Req>> for Deadline<S>
where
    S: tower_service::Service<http::Request<Req>, Response = http::Response<Body>>,
    S::Future: Send + 'static,
    Body: Default + Send + 'static,
{
    type Response = http::Response<Body>;
    type Error = S::Error;
    type Future = Answer<Self::Response, Self::Error>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Self::Error>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, request: http::Request<Req>) -> Self::Future {
        let answer = self.inner.call(request);
        let Some(limit) = self.limit else {
            return Box::pin(answer);
        };
        Box::pin(async move {
            match tokio::time::timeout(limit, answer).await {
                Ok(answered) => answered,
                Err(_) => {
                    tracing::warn!(?limit, "a call ran past the server's request deadline");
                    Ok(Status::deadline_exceeded(format!(
                        "the call ran past this server's deadline of {limit:?} (tal-server \
                         --request-timeout); a step it started still runs to its end, so the \
                         instance is not half-stepped: Observe tells what it became"
                    ))
                    .into_http())
                }
            }
        })
    }
}
