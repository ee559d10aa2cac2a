//! The Session stream (dm_env_rpc's shape): requests are answered one at a time in arrival
//! order, so a client may pipeline without waiting; each gets exactly one response with its
//! payload or an error status, and an error does not end the stream. On shutdown the request
//! in progress is finished and the stream then ends with UNAVAILABLE.

use std::pin::Pin;
use std::sync::Arc;

use tal_proto::v1 as pb;
use tokio::sync::{mpsc, watch};
use tokio_stream::Stream;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Status, Streaming};

use super::error::ServiceError;
use super::house::{HouseCore, SessionSeat};

/// Responses queued ahead of a slow reader before the session stops reading requests.
const QUEUE: usize = 64;

type Responses = Pin<Box<dyn Stream<Item = Result<pb::SessionResponse, Status>> + Send>>;

/// Starts answering one session's requests; the session holds its `seat` until it ends.
pub fn serve(
    core: Arc<HouseCore>,
    seat: SessionSeat,
    mut requests: Streaming<pb::SessionRequest>,
    mut shutting_down: watch::Receiver<bool>,
) -> Responses {
    let (responses, queue) = mpsc::channel(QUEUE);
    tokio::spawn(async move {
        let _seat = seat;
        loop {
            let next = tokio::select! {
                biased;
                _ = shutting_down.wait_for(|&closing| closing) => None,
                next = requests.message() => Some(next),
            };
            let Some(next) = next else {
                let _ = responses.send(Err(ServiceError::ShuttingDown.into())).await;
                break;
            };
            let request = match next {
                Ok(Some(request)) => request,
                Ok(None) => break,
                Err(status) => {
                    tracing::debug!(%status, "session request stream failed");
                    break;
                }
            };
            let response = match request.request {
                None => Err(ServiceError::MissingField("request")),
                Some(r) => core.dispatch(r).await,
            };
            let response = match response {
                Ok(payload) => payload,
                Err(e) => {
                    e.log();
                    pb::session_response::Response::Error(pb::Status {
                        code: e.code() as i32,
                        message: e.to_string(),
                    })
                }
            };
            if responses
                .send(Ok(pb::SessionResponse {
                    tag: request.tag,
                    response: Some(response),
                }))
                .await
                .is_err()
            {
                break;
            }
        }
    });
    Box::pin(ReceiverStream::new(queue))
}
