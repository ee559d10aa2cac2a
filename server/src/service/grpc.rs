//! The tonic `House` service: each RPC hands its message to the operation of the same name in
//! `house.rs` and turns a refusal into its `Status`. Nothing else happens here.

use std::pin::Pin;
use std::sync::Arc;

use tal_proto::v1 as pb;
use tokio::sync::watch;
use tokio_stream::Stream;
use tonic::{Request, Response, Status, Streaming};

use super::house::HouseCore;
use super::session;

/// The gRPC face of [`HouseCore`].
pub struct HouseGrpc {
    pub(super) core: Arc<HouseCore>,
    pub(super) shutting_down: watch::Receiver<bool>,
}

type Reply<T> = Result<Response<T>, Status>;

fn reply<T>(result: Result<T, super::ServiceError>) -> Reply<T> {
    result.map(Response::new).map_err(Status::from)
}

#[tonic::async_trait]
impl pb::house_server::House for HouseGrpc {
    async fn create_instance(
        &self,
        r: Request<pb::CreateInstanceRequest>,
    ) -> Reply<pb::CreateInstanceResponse> {
        reply(self.core.create_instance(r.into_inner()).await)
    }
    async fn clone_instance(
        &self,
        r: Request<pb::CloneInstanceRequest>,
    ) -> Reply<pb::CloneInstanceResponse> {
        reply(self.core.clone_instance(r.into_inner()).await)
    }
    async fn destroy_instance(
        &self,
        r: Request<pb::DestroyInstanceRequest>,
    ) -> Reply<pb::DestroyInstanceResponse> {
        reply(self.core.destroy_instance(r.into_inner()).await)
    }
    async fn reset(&self, r: Request<pb::ResetRequest>) -> Reply<pb::ResetResponse> {
        reply(self.core.reset(r.into_inner()).await)
    }
    async fn step(&self, r: Request<pb::StepRequest>) -> Reply<pb::StepResponse> {
        reply(self.core.step(r.into_inner()).await)
    }
    async fn batch_step(&self, r: Request<pb::BatchStepRequest>) -> Reply<pb::BatchStepResponse> {
        reply(self.core.batch_step(r.into_inner()).await)
    }
    async fn observe(&self, r: Request<pb::ObserveRequest>) -> Reply<pb::ObserveResponse> {
        reply(self.core.observe(r.into_inner()).await)
    }
    async fn create_snapshot(
        &self,
        r: Request<pb::CreateSnapshotRequest>,
    ) -> Reply<pb::CreateSnapshotResponse> {
        reply(self.core.create_snapshot(r.into_inner()).await)
    }
    async fn export_snapshot(
        &self,
        r: Request<pb::ExportSnapshotRequest>,
    ) -> Reply<pb::ExportSnapshotResponse> {
        reply(self.core.export_snapshot(r.into_inner()).await)
    }
    async fn import_snapshot(
        &self,
        r: Request<pb::ImportSnapshotRequest>,
    ) -> Reply<pb::ImportSnapshotResponse> {
        reply(self.core.import_snapshot(r.into_inner()).await)
    }
    async fn delete_snapshot(
        &self,
        r: Request<pb::DeleteSnapshotRequest>,
    ) -> Reply<pb::DeleteSnapshotResponse> {
        reply(self.core.delete_snapshot(r.into_inner()).await)
    }
    async fn restore(&self, r: Request<pb::RestoreRequest>) -> Reply<pb::RestoreResponse> {
        reply(self.core.restore(r.into_inner()).await)
    }
    async fn set_goal(&self, r: Request<pb::SetGoalRequest>) -> Reply<pb::SetGoalResponse> {
        reply(self.core.set_goal(r.into_inner()).await)
    }
    async fn check_goal(&self, r: Request<pb::CheckGoalRequest>) -> Reply<pb::CheckGoalResponse> {
        reply(self.core.check_goal(r.into_inner()).await)
    }
    async fn clear_goal(&self, r: Request<pb::ClearGoalRequest>) -> Reply<pb::ClearGoalResponse> {
        reply(self.core.clear_goal(r.into_inner()).await)
    }
    async fn get_action_space(
        &self,
        r: Request<pb::GetActionSpaceRequest>,
    ) -> Reply<pb::GetActionSpaceResponse> {
        Ok(Response::new(self.core.action_space(r.into_inner())))
    }
    async fn get_server_info(
        &self,
        _: Request<pb::GetServerInfoRequest>,
    ) -> Reply<pb::GetServerInfoResponse> {
        Ok(Response::new(self.core.server_info()))
    }

    type SessionStream = Pin<Box<dyn Stream<Item = Result<pb::SessionResponse, Status>> + Send>>;

    async fn session(
        &self,
        r: Request<Streaming<pb::SessionRequest>>,
    ) -> Reply<Self::SessionStream> {
        let seat = self.core.open_session().map_err(Status::from)?;
        Ok(Response::new(session::serve(
            self.core.clone(),
            seat,
            r.into_inner(),
            self.shutting_down.clone(),
        )))
    }
}
