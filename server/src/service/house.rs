//! The service's operations, independent of the transport: the unary RPCs (`grpc.rs`) and the
//! Session stream (`session.rs`) both call these, so each operation exists once.
//!
//! Concurrency: an instance is a `tokio::sync::Mutex`, so one request at a time works on it
//! (waiting requests queue in arrival order without holding a thread), and independent
//! instances run in parallel on the physics pool (a batch too: one job per instance). Every refusal happens before the instance
//! is touched, and every change is made whole or not at all, so a refused request leaves the
//! instance as it was.

use std::collections::HashMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use tal_proto::v1 as pb;
use tokio::sync::{Mutex, OwnedMutexGuard};

use super::config::{Limits, ServerConfig};
use super::convert::{
    action_from_proto, action_info, goal_facts_from_proto, goal_status, graph_from_proto,
    graph_to_proto, outcome_to_proto,
};
use super::error::ServiceError;
use super::memory;
use super::pool::{PhysicsPool, panic_message};
use super::registry::Registry;
use crate::scene::snapshot::{FORMAT_VERSION, SCENE_FINGERPRINT, SnapshotKey};
use crate::scene::{
    Action, ActionKind, ActionSpace, Goal, ObjectId, ROBOT_NAME, STATE_NAMES, Scene, SceneGraph,
    TaskGoal,
};

/// One hosted instance: its world and, once set, its goal.
#[derive(Clone)]
pub struct Instance {
    scene: Scene,
    goal: Option<ActiveGoal>,
    /// Why the instance is lost, once a step failed inside the server (a panic in the scene)
    /// and may have left its world half-stepped: it is refused from then on, until a Reset or
    /// a Restore gives it a whole world again.
    lost: Option<String>,
}

#[derive(Clone)]
struct ActiveGoal {
    goal: TaskGoal,
    task_objects: Vec<String>,
}

impl ActiveGoal {
    fn new(goal: TaskGoal) -> ActiveGoal {
        let task_objects = goal.task_objects();
        ActiveGoal { goal, task_objects }
    }

    fn status(&self, current: &SceneGraph) -> pb::GoalStatus {
        goal_status(&self.goal.check(current), &self.task_objects)
    }
}

/// A SetGoal's goal, validated before the instance is locked.
enum GoalSource {
    State(SceneGraph),
    Facts(Vec<tal_vocab::Fact>),
}

type InstanceCell = Mutex<Instance>;
type Locked = OwnedMutexGuard<Instance>;

/// The hosted instances and snapshots, and the operations on them.
pub struct HouseCore {
    instances: Registry<InstanceCell>,
    snapshots: Registry<Scene>,
    space: Arc<ActionSpace>,
    pool: PhysicsPool,
    limits: Limits,
    auth_required: bool,
    snapshot_key: SnapshotKey,
    sessions: Arc<AtomicUsize>,
}

/// One open Session stream, counted against `--max-sessions` until dropped.
pub struct SessionSeat(Arc<AtomicUsize>);

impl Drop for SessionSeat {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

fn observation(scene: &Scene, omit: bool) -> Option<pb::SceneGraph> {
    (!omit).then(|| graph_to_proto(&scene.observe()))
}

impl HouseCore {
    /// The service state for a configuration.
    pub fn new(config: &ServerConfig) -> std::io::Result<HouseCore> {
        Ok(HouseCore {
            instances: Registry::new(config.limits.max_instances),
            snapshots: Registry::new(config.limits.max_snapshots),
            space: Arc::new(ActionSpace::new()),
            pool: PhysicsPool::new(config.physics_threads)?,
            limits: config.limits.clone(),
            auth_required: config.token.is_some(),
            snapshot_key: config.snapshot_key.clone(),
            sessions: Arc::new(AtomicUsize::new(0)),
        })
    }

    /// Live instances.
    pub fn live_instances(&self) -> usize {
        self.instances.len()
    }

    /// A seat for a new Session stream, or RESOURCE_EXHAUSTED when `max_sessions` are open.
    pub fn open_session(&self) -> Result<SessionSeat, ServiceError> {
        let max = self.limits.max_sessions;
        self.sessions
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                (n < max).then_some(n + 1)
            })
            .map_err(|_| ServiceError::TooManySessions { max })?;
        Ok(SessionSeat(self.sessions.clone()))
    }

    /// Session streams open now.
    pub fn open_sessions(&self) -> usize {
        self.sessions.load(Ordering::Acquire)
    }

    /// Live server-side snapshots.
    pub fn live_snapshots(&self) -> usize {
        self.snapshots.len()
    }

    /// Physics jobs queued or running now (steps, resets, observations, encodings).
    pub fn physics_jobs_in_flight(&self) -> usize {
        self.pool.in_flight()
    }

    /// Evicts instances and snapshots idle for longer than the TTL; returns how many of each.
    pub fn evict_idle(&self) -> (usize, usize) {
        let Some(ttl) = self.limits.idle_ttl else {
            return (0, 0);
        };
        let (instances, snapshots) = (
            self.instances.evict_idle(ttl),
            self.snapshots.evict_idle(ttl),
        );
        if !instances.is_empty() || !snapshots.is_empty() {
            tracing::info!(
                ?instances,
                ?snapshots,
                ttl_secs = ttl.as_secs_f64(),
                "evicted idle"
            );
        }
        (instances.len(), snapshots.len())
    }

    fn cell(&self, id: u64) -> Result<Arc<InstanceCell>, ServiceError> {
        self.instances
            .get(id)
            .ok_or(ServiceError::UnknownInstance(id))
    }

    /// The instance, locked; a lost one is refused.
    async fn lock(&self, id: u64) -> Result<Locked, ServiceError> {
        let instance = self.lock_even_lost(id).await?;
        match &instance.lost {
            Some(reason) => Err(ServiceError::LostInstance {
                id,
                reason: reason.clone(),
            }),
            None => Ok(instance),
        }
    }

    /// The instance, locked, lost or not: for Reset and Restore, which give it a whole world.
    async fn lock_even_lost(&self, id: u64) -> Result<Locked, ServiceError> {
        Ok(self.cell(id)?.lock_owned().await)
    }

    fn snapshot(&self, id: u64) -> Result<Arc<Scene>, ServiceError> {
        self.snapshots
            .get(id)
            .ok_or(ServiceError::UnknownSnapshot(id))
    }

    fn add_instance(&self, instance: Instance) -> Result<u64, ServiceError> {
        self.instances
            .insert(Mutex::new(instance))
            .map_err(|_| ServiceError::TooManyInstances {
                max: self.instances.limit(),
            })
    }

    fn add_snapshot(&self, scene: Scene) -> Result<u64, ServiceError> {
        self.snapshots
            .insert(scene)
            .map_err(|_| ServiceError::TooManySnapshots {
                max: self.snapshots.limit(),
            })
    }

    /// Refuses new state while the heap is over the memory budget.
    fn check_memory(&self) -> Result<(), ServiceError> {
        match (self.limits.max_memory_bytes, memory::live_heap_bytes()) {
            (Some(max), Some(used)) if used >= max => Err(ServiceError::OverMemoryBudget {
                used_mib: used >> 20,
                max_mib: max >> 20,
            }),
            _ => Ok(()),
        }
    }

    fn check_instance_room(&self) -> Result<(), ServiceError> {
        self.check_memory()?;
        if self.instances.len() >= self.instances.limit() {
            return Err(ServiceError::TooManyInstances {
                max: self.instances.limit(),
            });
        }
        Ok(())
    }

    /// CreateInstance.
    pub async fn create_instance(
        &self,
        req: pb::CreateInstanceRequest,
    ) -> Result<pb::CreateInstanceResponse, ServiceError> {
        self.check_instance_room()?;
        let (scene, observation) = self
            .pool
            .run(move || {
                let scene = Scene::new(req.seed);
                let observation = observation(&scene, req.omit_observation);
                (scene, observation)
            })
            .await?;
        let instance_id = self.add_instance(Instance {
            scene,
            goal: None,
            lost: None,
        })?;
        tracing::info!(instance_id, seed = req.seed, "created instance");
        Ok(pb::CreateInstanceResponse {
            instance_id,
            observation,
        })
    }

    /// CloneInstance.
    pub async fn clone_instance(
        &self,
        req: pb::CloneInstanceRequest,
    ) -> Result<pb::CloneInstanceResponse, ServiceError> {
        let source = self.lock(req.instance_id).await?;
        self.check_instance_room()?;
        let copy = source.clone();
        drop(source);
        let instance_id = self.add_instance(copy)?;
        tracing::debug!(instance_id, source = req.instance_id, "cloned instance");
        Ok(pb::CloneInstanceResponse { instance_id })
    }

    /// DestroyInstance.
    pub async fn destroy_instance(
        &self,
        req: pb::DestroyInstanceRequest,
    ) -> Result<pb::DestroyInstanceResponse, ServiceError> {
        if !self.instances.remove(req.instance_id) {
            return Err(ServiceError::UnknownInstance(req.instance_id));
        }
        tracing::info!(instance_id = req.instance_id, "destroyed instance");
        Ok(pb::DestroyInstanceResponse {})
    }

    /// Reset.
    pub async fn reset(&self, req: pb::ResetRequest) -> Result<pb::ResetResponse, ServiceError> {
        let mut instance = self.lock_even_lost(req.instance_id).await?;
        self.pool
            .run(move || {
                let settle_ticks = instance.scene.reset(req.seed);
                instance.goal = None;
                instance.lost = None;
                pb::ResetResponse {
                    observation: observation(&instance.scene, req.omit_observation),
                    settle_ticks,
                }
            })
            .await
    }

    /// Step.
    pub async fn step(&self, req: pb::StepRequest) -> Result<pb::StepResponse, ServiceError> {
        let action = action_from_proto(&self.space, req.action.as_ref())?;
        let mut instance = self.lock(req.instance_id).await?;
        let space = self.space.clone();
        let id = req.instance_id;
        self.pool
            .run(move || step_instance(&space, id, &mut instance, &action, req.omit_observation))
            .await?
    }

    /// BatchStep: every item is validated and every instance locked (in id order, so two
    /// batches never wait on each other in a cycle) before any step runs.
    pub async fn batch_step(
        &self,
        req: pb::BatchStepRequest,
    ) -> Result<pb::BatchStepResponse, ServiceError> {
        if req.steps.len() > self.limits.max_batch {
            return Err(ServiceError::BatchTooLarge {
                len: req.steps.len(),
                max: self.limits.max_batch,
            });
        }
        let mut first_item: HashMap<u64, usize> = HashMap::new();
        let mut items = Vec::with_capacity(req.steps.len());
        for (index, step) in req.steps.iter().enumerate() {
            let item = |error| ServiceError::BatchItem {
                index,
                error: Box::new(error),
            };
            if let Some(&first) = first_item.get(&step.instance_id) {
                return Err(ServiceError::DuplicateInBatch {
                    instance: step.instance_id,
                    first,
                    second: index,
                });
            }
            first_item.insert(step.instance_id, index);
            let action = action_from_proto(&self.space, step.action.as_ref()).map_err(item)?;
            let cell = self.cell(step.instance_id).map_err(item)?;
            items.push((index, step.instance_id, cell, action, step.omit_observation));
        }
        items.sort_by_key(|&(_, id, ..)| id);
        let mut locked = Vec::with_capacity(items.len());
        for (index, id, cell, action, omit) in items {
            let instance = cell.lock_owned().await;
            if let Some(reason) = &instance.lost {
                return Err(ServiceError::BatchItem {
                    index,
                    error: Box::new(ServiceError::LostInstance {
                        id,
                        reason: reason.clone(),
                    }),
                });
            }
            locked.push((index, id, instance, action, omit));
        }
        // The pushes are the long steps: start them first so the short ones fill in around them.
        locked.sort_by_key(|(_, _, _, action, _)| action.kind != ActionKind::PushTo);
        let jobs = locked
            .into_iter()
            .map(|(index, id, mut instance, action, omit)| {
                let space = self.space.clone();
                move || {
                    (
                        index,
                        step_instance(&space, id, &mut instance, &action, omit),
                    )
                }
            })
            .collect();
        let mut results = self.pool.run_all(jobs).await?;
        results.sort_by_key(|&(index, _)| index);
        let mut responses = Vec::with_capacity(results.len());
        for (index, stepped) in results {
            match stepped {
                Ok(response) => responses.push(response),
                // The other items did step: the client learns which instance is lost, and
                // observes the others to see where they are.
                Err(error) => {
                    return Err(ServiceError::BatchItem {
                        index,
                        error: Box::new(error),
                    });
                }
            }
        }
        Ok(pb::BatchStepResponse { results: responses })
    }

    /// Observe.
    pub async fn observe(
        &self,
        req: pb::ObserveRequest,
    ) -> Result<pb::ObserveResponse, ServiceError> {
        let instance = self.lock(req.instance_id).await?;
        self.pool
            .run(move || {
                let s = instance.scene.state();
                pb::ObserveResponse {
                    observation: observation(&instance.scene, false),
                    actions: s.actions,
                    ticks: s.ticks,
                    seed: s.seed,
                }
            })
            .await
    }

    /// CreateSnapshot: an in-memory copy; bytes are made only on export.
    pub async fn create_snapshot(
        &self,
        req: pb::CreateSnapshotRequest,
    ) -> Result<pb::CreateSnapshotResponse, ServiceError> {
        self.check_memory()?;
        let instance = self.lock(req.instance_id).await?;
        let scene = instance.scene.clone();
        drop(instance);
        Ok(pb::CreateSnapshotResponse {
            snapshot_id: self.add_snapshot(scene)?,
        })
    }

    /// ExportSnapshot.
    pub async fn export_snapshot(
        &self,
        req: pb::ExportSnapshotRequest,
    ) -> Result<pb::ExportSnapshotResponse, ServiceError> {
        let scene = self.snapshot(req.snapshot_id)?;
        let key = self.snapshot_key.clone();
        let data = self.pool.run(move || scene.snapshot(&key)).await?;
        Ok(pb::ExportSnapshotResponse { data: data.into() })
    }

    /// ImportSnapshot.
    pub async fn import_snapshot(
        &self,
        req: pb::ImportSnapshotRequest,
    ) -> Result<pb::ImportSnapshotResponse, ServiceError> {
        // Refuse before decoding: a full server should not spend 100 µs on bytes it cannot keep.
        self.check_memory()?;
        if self.snapshots.len() >= self.snapshots.limit() {
            return Err(ServiceError::TooManySnapshots {
                max: self.snapshots.limit(),
            });
        }
        let key = self.snapshot_key.clone();
        let scene = self
            .pool
            .run(move || Scene::from_snapshot(&req.data, &key))
            .await??;
        Ok(pb::ImportSnapshotResponse {
            snapshot_id: self.add_snapshot(scene)?,
        })
    }

    /// DeleteSnapshot.
    pub async fn delete_snapshot(
        &self,
        req: pb::DeleteSnapshotRequest,
    ) -> Result<pb::DeleteSnapshotResponse, ServiceError> {
        if !self.snapshots.remove(req.snapshot_id) {
            return Err(ServiceError::UnknownSnapshot(req.snapshot_id));
        }
        Ok(pb::DeleteSnapshotResponse {})
    }

    /// Restore: the instance's world is replaced only once the source has been found and decoded.
    pub async fn restore(
        &self,
        req: pb::RestoreRequest,
    ) -> Result<pb::RestoreResponse, ServiceError> {
        use pb::restore_request::Source;
        let omit = req.omit_observation;
        match req.source {
            None => Err(ServiceError::MissingField("source (a snapshot_id or data)")),
            Some(Source::SnapshotId(snapshot_id)) => {
                let scene = self.snapshot(snapshot_id)?;
                let mut instance = self.lock_even_lost(req.instance_id).await?;
                instance.scene = (*scene).clone();
                instance.lost = None;
                Ok(pb::RestoreResponse {
                    observation: self
                        .pool
                        .run(move || observation(&instance.scene, omit))
                        .await?,
                })
            }
            Some(Source::Data(data)) => {
                let mut instance = self.lock_even_lost(req.instance_id).await?;
                let key = self.snapshot_key.clone();
                self.pool
                    .run(move || {
                        instance.scene.restore(&data, &key)?;
                        instance.lost = None;
                        Ok(pb::RestoreResponse {
                            observation: observation(&instance.scene, omit),
                        })
                    })
                    .await?
            }
        }
    }

    /// The goal of a SetGoal: its facts, or the scene graph of a goal state given by snapshot
    /// id, bytes or observation.
    async fn goal_source(
        &self,
        goal: Option<pb::set_goal_request::Goal>,
    ) -> Result<GoalSource, ServiceError> {
        use pb::set_goal_request::Goal as Source;
        let graph = match goal {
            Some(Source::GoalFacts(facts)) => {
                return Ok(GoalSource::Facts(goal_facts_from_proto(&facts)?));
            }
            other => self.goal_graph(other).await?,
        };
        Ok(GoalSource::State(graph))
    }

    /// The scene graph of a goal state given by snapshot id, bytes or observation.
    async fn goal_graph(
        &self,
        goal: Option<pb::set_goal_request::Goal>,
    ) -> Result<SceneGraph, ServiceError> {
        use pb::set_goal_request::Goal as Source;
        match goal {
            None | Some(Source::GoalFacts(_)) => Err(ServiceError::MissingField(
                "goal (a goal_snapshot_id, goal_snapshot_data, goal_observation or goal_facts)",
            )),
            Some(Source::GoalSnapshotId(id)) => {
                let scene = self.snapshot(id)?;
                self.pool.run(move || scene.observe()).await
            }
            Some(Source::GoalSnapshotData(data)) => {
                let key = self.snapshot_key.clone();
                self.pool
                    .run(move || Scene::from_snapshot(&data, &key).map(|s| s.observe()))
                    .await?
                    .map_err(Into::into)
            }
            Some(Source::GoalObservation(graph)) => graph_from_proto("goal_observation", &graph),
        }
    }

    /// SetGoal.
    pub async fn set_goal(
        &self,
        req: pb::SetGoalRequest,
    ) -> Result<pb::SetGoalResponse, ServiceError> {
        // Validate everything before waiting for the instance.
        self.cell(req.instance_id)?;
        let goal = self.goal_source(req.goal).await?;
        let start = req
            .start_observation
            .as_ref()
            .map(|g| graph_from_proto("start_observation", g))
            .transpose()?;
        let mut instance = self.lock(req.instance_id).await?;
        self.pool
            .run(move || {
                let current = instance.scene.observe();
                let active = ActiveGoal::new(match goal {
                    GoalSource::Facts(facts) => TaskGoal::Facts(facts),
                    GoalSource::State(goal) => {
                        TaskGoal::State(Goal::new(start.as_ref().unwrap_or(&current), &goal))
                    }
                });
                let status = active.status(&current);
                instance.goal = Some(active);
                pb::SetGoalResponse {
                    status: Some(status),
                }
            })
            .await
    }

    /// CheckGoal.
    pub async fn check_goal(
        &self,
        req: pb::CheckGoalRequest,
    ) -> Result<pb::CheckGoalResponse, ServiceError> {
        let instance = self.lock(req.instance_id).await?;
        if instance.goal.is_none() {
            return Err(ServiceError::NoGoal(req.instance_id));
        }
        self.pool
            .run(move || {
                let status = instance
                    .goal
                    .as_ref()
                    .map(|g| g.status(&instance.scene.observe()));
                pb::CheckGoalResponse { status }
            })
            .await
    }

    /// ClearGoal.
    pub async fn clear_goal(
        &self,
        req: pb::ClearGoalRequest,
    ) -> Result<pb::ClearGoalResponse, ServiceError> {
        self.lock(req.instance_id).await?.goal = None;
        Ok(pb::ClearGoalResponse {})
    }

    /// GetActionSpace.
    pub fn action_space(&self, req: pb::GetActionSpaceRequest) -> pb::GetActionSpaceResponse {
        let ids: Vec<u32> = if req.include_all {
            (0..self.space.enumerated() as u32).collect()
        } else {
            self.space.executable().to_vec()
        };
        pb::GetActionSpaceResponse {
            enumerated: self.space.enumerated() as u32,
            executable: self.space.executable().len() as u32,
            actions: ids
                .into_iter()
                .map(|id| action_info(&self.space, id))
                .collect(),
        }
    }

    /// GetServerInfo.
    pub fn server_info(&self) -> pb::GetServerInfoResponse {
        let l = &self.limits;
        pb::GetServerInfoResponse {
            server_version: env!("CARGO_PKG_VERSION").to_string(),
            protocol: "tal.v1".to_string(),
            snapshot_format_version: FORMAT_VERSION as u32,
            scene_fingerprint: *SCENE_FINGERPRINT,
            limits: Some(pb::Limits {
                max_instances: l.max_instances as u32,
                max_snapshots: l.max_snapshots as u32,
                idle_ttl_secs: l.idle_ttl.map_or(0, |t| t.as_secs()),
                max_message_bytes: l.max_message_bytes as u64,
                physics_threads: self.pool.threads() as u32,
                max_batch: l.max_batch as u32,
                max_sessions: l.max_sessions as u32,
                max_requests_per_connection: l.max_requests_per_connection as u32,
                max_memory_bytes: l.max_memory_bytes.unwrap_or(0) as u64,
                max_connections_per_ip: l.max_connections_per_ip as u32,
                request_timeout_ms: l.request_timeout.map_or(0, |t| t.as_millis() as u64),
            }),
            heap_bytes: memory::live_heap_bytes().unwrap_or(0) as u64,
            live_instances: self.instances.len() as u32,
            live_snapshots: self.snapshots.len() as u32,
            node_names: ObjectId::all()
                .map(|o| o.name().to_string())
                .chain([ROBOT_NAME.to_string()])
                .collect(),
            state_names: STATE_NAMES.iter().map(|s| s.to_string()).collect(),
            action_names: ActionKind::ALL
                .iter()
                .map(|k| k.name().to_string())
                .collect(),
            auth_required: self.auth_required,
        }
    }

    /// One Session request, answered by the same operation as its unary RPC.
    pub async fn dispatch(
        &self,
        request: pb::session_request::Request,
    ) -> Result<pb::session_response::Response, ServiceError> {
        use pb::session_request::Request as Q;
        use pb::session_response::Response as A;
        Ok(match request {
            Q::CreateInstance(r) => A::CreateInstance(self.create_instance(r).await?),
            Q::CloneInstance(r) => A::CloneInstance(self.clone_instance(r).await?),
            Q::DestroyInstance(r) => A::DestroyInstance(self.destroy_instance(r).await?),
            Q::Reset(r) => A::Reset(self.reset(r).await?),
            Q::Step(r) => A::Step(self.step(r).await?),
            Q::BatchStep(r) => A::BatchStep(self.batch_step(r).await?),
            Q::Observe(r) => A::Observe(self.observe(r).await?),
            Q::CreateSnapshot(r) => A::CreateSnapshot(self.create_snapshot(r).await?),
            Q::ExportSnapshot(r) => A::ExportSnapshot(self.export_snapshot(r).await?),
            Q::ImportSnapshot(r) => A::ImportSnapshot(self.import_snapshot(r).await?),
            Q::DeleteSnapshot(r) => A::DeleteSnapshot(self.delete_snapshot(r).await?),
            Q::Restore(r) => A::Restore(self.restore(r).await?),
            Q::SetGoal(r) => A::SetGoal(self.set_goal(r).await?),
            Q::CheckGoal(r) => A::CheckGoal(self.check_goal(r).await?),
            Q::ClearGoal(r) => A::ClearGoal(self.clear_goal(r).await?),
        })
    }
}

/// One step of one locked instance: the action, the observation, the goal status. A step that
/// panics inside the scene (a bug, or a world no check caught) may leave the world half-done:
/// the instance is then marked lost (refused until a Reset or Restore) and the step is an
/// internal error that says so. Keeping a copy to put back instead measured 16 % of BatchStep's
/// throughput and 20 µs per unary step, for an event that should never happen.
fn step_instance(
    space: &ActionSpace,
    id: u64,
    instance: &mut Instance,
    action: &Action,
    omit_observation: bool,
) -> Result<pb::StepResponse, ServiceError> {
    catch_unwind(AssertUnwindSafe(|| {
        step_response(space, instance, action, omit_observation)
    }))
    .map_err(|panic| {
        let reason = panic_message(panic.as_ref());
        tracing::error!(id, %action, %reason, "a step panicked; the instance is lost");
        let error = ServiceError::Internal(format!(
            "{action} failed inside the server ({reason}); instance {id} is lost: Reset it, Restore a snapshot into it, or destroy it"
        ));
        instance.lost = Some(format!("{action} failed inside the server ({reason})"));
        error
    })
}

fn step_response(
    space: &ActionSpace,
    instance: &mut Instance,
    action: &Action,
    omit_observation: bool,
) -> pb::StepResponse {
    let outcome = instance.scene.step(action);
    let graph = (!omit_observation || instance.goal.is_some()).then(|| instance.scene.observe());
    let goal = instance
        .goal
        .as_ref()
        .zip(graph.as_ref())
        .map(|(g, current)| g.status(current));
    pb::StepResponse {
        outcome: Some(outcome_to_proto(space, &outcome)),
        observation: graph
            .filter(|_| !omit_observation)
            .map(|g| graph_to_proto(&g)),
        goal,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::service::ServerConfig;
    use rapier3d::prelude::RigidBodyHandle;
    use tonic::Code;

    fn step(id: u64, text: &str) -> pb::StepRequest {
        pb::StepRequest {
            instance_id: id,
            action: Some(pb::ActionRef {
                action: Some(pb::action_ref::Action::Text(text.into())),
            }),
            omit_observation: true,
        }
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_step_that_panics_loses_the_instance_until_a_reset_or_restore() {
        let core = HouseCore::new(&ServerConfig::local()).unwrap();
        let create = pb::CreateInstanceRequest {
            seed: 0,
            omit_observation: true,
        };
        let id = core.create_instance(create).await.unwrap().instance_id;
        // A world no check caught, as a tampered snapshot could make: the book's body handle
        // points at nothing, so stepping the book panics inside Rapier's arena.
        {
            let mut instance = core.lock(id).await.unwrap();
            let book = crate::scene::catalog::id("book").index();
            instance.scene.bodies[book].main = Some(RigidBodyHandle::from_raw_parts(9999, 0));
        }
        let failed = core.step(step(id, "pick(book)")).await.unwrap_err();
        assert_eq!(failed.code(), Code::Internal);
        assert!(
            failed
                .to_string()
                .contains(&format!("instance {id} is lost")),
            "{failed}"
        );
        // Refused from then on, by name, whatever the request.
        let refused = core.step(step(id, "moveTo(table)")).await.unwrap_err();
        assert_eq!(refused.code(), Code::FailedPrecondition);
        assert!(
            refused
                .to_string()
                .contains("pick(book) failed inside the server"),
            "{refused}"
        );
        let observe = pb::ObserveRequest { instance_id: id };
        assert_eq!(
            core.observe(observe).await.unwrap_err().code(),
            Code::FailedPrecondition
        );
        let batch = pb::BatchStepRequest {
            steps: vec![step(id, "moveTo(table)")],
        };
        assert_eq!(
            core.batch_step(batch).await.unwrap_err().code(),
            Code::FailedPrecondition
        );
        // A Restore gives it a whole world again.
        let restore = pb::RestoreRequest {
            instance_id: id,
            source: Some(pb::restore_request::Source::Data(
                Scene::new(0).snapshot(&core.snapshot_key).into(),
            )),
            omit_observation: true,
        };
        core.restore(restore).await.unwrap();
        core.step(step(id, "moveTo(table)")).await.unwrap();
    }
}
