//! The one interface the agent drives an environment through, with its two implementations:
//! a gRPC client of a running tal-server ([`RemoteEnv`]), and a tal-server started in-process
//! ([`EmbeddedEnv`], the default, so no command needs a server started by hand).
//!
//! The agent is synchronous (loops, rayon later); each implementation owns a small tokio
//! runtime and blocks on its calls. Calls fail with an [`EnvError`] that keeps the server's
//! gRPC code, so a caller can tell NOT_FOUND from RESOURCE_EXHAUSTED.

use tal_proto::client::{self, Client};
use tal_proto::v1 as pb;
use tal_server::scene::snapshot::SnapshotKey;
use tal_server::service::{RunningServer, ServerConfig};

use super::run_dir::RunDir;
use tal_vocab::ActionSpace;

/// Why a call to an environment failed.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// No server could be reached or started.
    #[error("{server}: {message}")]
    Connect {
        /// The server's URL, or `the embedded tal-server`.
        server: String,
        /// What went wrong.
        message: String,
    },
    /// The server refused or failed a call, with its gRPC status.
    #[error("{server}: {call}: {code:?}: {message}")]
    Status {
        /// The server's URL.
        server: String,
        /// The RPC.
        call: &'static str,
        /// The status code the server returned.
        code: tonic::Code,
        /// Its message.
        message: String,
    },
    /// The server answered something the contract does not allow.
    #[error("{server}: {call}: {message}")]
    Contract {
        /// The server's URL.
        server: String,
        /// The RPC.
        call: &'static str,
        /// What was wrong with the answer.
        message: String,
    },
    /// The environment cannot do what was asked (e.g. a second connection to a test double).
    #[error("{0}")]
    Unsupported(String),
}

impl EnvError {
    /// The gRPC code, when the server returned a status.
    pub fn code(&self) -> Option<tonic::Code> {
        match self {
            EnvError::Status { code, .. } => Some(*code),
            _ => None,
        }
    }
}

/// What an environment's calls return.
pub type Result<T, E = EnvError> = std::result::Result<T, E>;

/// One executable action of the environment's action space (its parts come from
/// `tal_vocab::ActionSpace::get(id)`).
#[derive(Clone, Debug, PartialEq)]
pub struct ActionEntry {
    /// Stable id.
    pub id: u32,
    /// Canonical text.
    pub text: String,
}

/// What one step did.
#[derive(Clone, Debug)]
pub struct StepResult {
    /// The action succeeded.
    pub ok: bool,
    /// The failure's reason code, empty when ok.
    pub failure: String,
    /// The observation after the step (unchanged world when it failed), as the wire message
    /// the knowledge graph stores; `graph_from_proto` gives the scene library's graph.
    pub observation: pb::SceneGraph,
    /// The goal check after the step, when the instance has a goal.
    pub goal: Option<GoalCheck>,
}

impl StepResult {
    /// Whether the step reached the instance's goal (never, without one).
    pub fn reached(&self) -> bool {
        self.goal.as_ref().is_some_and(|g| g.reached)
    }
}

/// What the server's goal check says of a state, after a step or on setting a goal.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GoalCheck {
    /// The goal is reached.
    pub reached: bool,
    /// How many things do not match.
    pub mismatches: usize,
    /// The objects those mismatches are of, each once, in the check's order.
    pub mismatched_objects: Vec<String>,
    /// For a fact goal, the facts that do not hold yet (canonical text).
    pub unmet_facts: Vec<String>,
    /// What each mismatch is, as the server says it (`glue: 0.68 m from its goal place ...`).
    pub messages: Vec<String>,
    /// (object, reference) for each place that differs: the check measures the object's place
    /// as its offset from the reference, so the place wanted now moves with the reference.
    pub measured_from: Vec<(String, String)>,
}

impl From<pb::GoalStatus> for GoalCheck {
    fn from(status: pb::GoalStatus) -> GoalCheck {
        let mut objects: Vec<String> = Vec::new();
        for m in &status.mismatches {
            if !objects.contains(&m.object) {
                objects.push(m.object.clone());
            }
        }
        GoalCheck {
            reached: status.reached,
            mismatches: status.mismatches.len(),
            mismatched_objects: objects,
            unmet_facts: status.unmet_facts,
            measured_from: status
                .mismatches
                .iter()
                .filter(|m| !m.reference.is_empty())
                .map(|m| (m.object.clone(), m.reference.clone()))
                .collect(),
            messages: status.mismatches.into_iter().map(|m| m.message).collect(),
        }
    }
}

/// What a task must reach, as the server checks it.
#[derive(Clone, Copy, Debug)]
pub enum GoalSpec<'a> {
    /// A goal state, as snapshot bytes (the paper's tasks: the task-related objects must match).
    Snapshot(&'a [u8]),
    /// Facts that must hold (`milk Inside fridge`; issue 19), and only they.
    Facts(&'a [String]),
}

/// An environment the agent can drive: instances of the house by id.
pub trait Environment {
    /// Every executable action, by ascending id.
    fn actions(&self) -> &[ActionEntry];
    /// A new instance reset with `seed`, and its first observation.
    fn create(&mut self, seed: u64) -> Result<(u64, pb::SceneGraph)>;
    /// Executes an action.
    fn step(&mut self, instance: u64, action_id: u32) -> Result<StepResult>;
    /// Executes one action in each of many distinct instances at once (the server runs them in parallel).
    fn batch_step(&mut self, steps: &[(u64, u32)]) -> Result<Vec<StepResult>>;
    /// A new instance with a copy of `instance`'s world and goal.
    fn clone_instance(&mut self, instance: u64) -> Result<u64>;
    /// The instance's whole state as bytes.
    fn snapshot(&mut self, instance: u64) -> Result<Vec<u8>>;
    /// Replaces the instance's world by snapshot bytes.
    fn restore(&mut self, instance: u64, bytes: &[u8]) -> Result<()>;
    /// The instance's current scene graph.
    fn observe(&mut self, instance: u64) -> Result<pb::SceneGraph>;
    /// Sets the instance's goal (a goal state's task starts from the current state), and
    /// checks the current state against it.
    fn set_goal(&mut self, instance: u64, goal: GoalSpec) -> Result<GoalCheck>;
    /// Frees an instance.
    fn destroy(&mut self, instance: u64) -> Result<()>;
    /// Where it runs, for logs and reports.
    fn describe(&self) -> String;
    /// The house's fingerprint as the server reports it (`GetServerInfo`), as 8 hex digits:
    /// artifacts made with one house are refused by another.
    fn scene_fingerprint(&self) -> String;
    /// The most instances the server hosts at once (`GetServerInfo`'s limits), shared by
    /// every connection to it.
    fn max_instances(&self) -> usize;
    /// Another connection to the same server, for driving it from another thread (instances
    /// are shared: an id made through one connection is valid through the other).
    fn connect_another(&self) -> Result<Box<dyn Environment + Send>>;
}

/// A running tal-server reached over gRPC.
pub struct RemoteEnv {
    runtime: tokio::runtime::Runtime,
    client: Client,
    actions: Vec<ActionEntry>,
    url: String,
    token: Option<String>,
    ca_pem: Option<Vec<u8>>,
    fingerprint: String,
    max_instances: usize,
}

impl RemoteEnv {
    /// Connects to `url` (`http://host:port`), sending `token` when given.
    pub fn connect(url: &str, token: Option<&str>, ca_pem: Option<&[u8]>) -> Result<RemoteEnv> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| EnvError::Connect {
                server: url.to_string(),
                message: format!("starting the client runtime: {e}"),
            })?;
        let client = runtime
            .block_on(client::connect_tls(url, token, ca_pem))
            .map_err(|e| EnvError::Connect {
                server: url.to_string(),
                message: e.to_string(),
            })?;
        let mut env = RemoteEnv {
            runtime,
            client,
            actions: Vec::new(),
            url: url.to_string(),
            token: token.map(str::to_string),
            ca_pem: ca_pem.map(<[u8]>::to_vec),
            fingerprint: String::new(),
            max_instances: usize::MAX,
        };
        let info = env.call("GetServerInfo", async |c| {
            c.get_server_info(pb::GetServerInfoRequest {}).await
        })?;
        env.fingerprint = format!("{:08x}", info.scene_fingerprint);
        // A server that reports no limits is taken to have none.
        env.max_instances = info.limits.map_or(usize::MAX, |l| l.max_instances as usize);
        let space = env.call("GetActionSpace", async |c| {
            c.get_action_space(pb::GetActionSpaceRequest { include_all: false })
                .await
        })?;
        env.actions = space
            .actions
            .into_iter()
            .map(|a| ActionEntry {
                id: a.id,
                text: a.text,
            })
            .collect();
        env.check_vocabulary()?;
        Ok(env)
    }

    fn check_vocabulary(&self) -> Result<()> {
        let theirs: Vec<(u32, String)> = self
            .actions
            .iter()
            .map(|a| (a.id, a.text.clone()))
            .collect();
        match vocabulary_difference(&theirs) {
            None => Ok(()),
            Some(why) => Err(self.contract("GetActionSpace", why)),
        }
    }

    fn contract(&self, call: &'static str, message: impl Into<String>) -> EnvError {
        EnvError::Contract {
            server: self.url.clone(),
            call,
            message: message.into(),
        }
    }

    fn call<T>(
        &mut self,
        call: &'static str,
        f: impl AsyncFnOnce(&mut Client) -> Result<tonic::Response<T>, tonic::Status>,
    ) -> Result<T> {
        let Self {
            runtime,
            client,
            url,
            ..
        } = self;
        runtime
            .block_on(f(client))
            .map(tonic::Response::into_inner)
            .map_err(|s| EnvError::Status {
                server: url.clone(),
                call,
                code: s.code(),
                message: s.message().to_string(),
            })
    }
}

impl Environment for RemoteEnv {
    fn actions(&self) -> &[ActionEntry] {
        &self.actions
    }

    fn create(&mut self, seed: u64) -> Result<(u64, pb::SceneGraph)> {
        let r = self.call("CreateInstance", async |c| {
            c.create_instance(pb::CreateInstanceRequest {
                seed,
                omit_observation: false,
            })
            .await
        })?;
        let observation = r
            .observation
            .ok_or_else(|| self.contract("CreateInstance", "no observation"))?;
        Ok((r.instance_id, observation))
    }

    fn step(&mut self, instance_id: u64, action_id: u32) -> Result<StepResult> {
        let r = self.call("Step", async |c| {
            c.step(step_request(instance_id, action_id)).await
        })?;
        step_result(r).map_err(|m| self.contract("Step", m))
    }

    fn batch_step(&mut self, steps: &[(u64, u32)]) -> Result<Vec<StepResult>> {
        let request = pb::BatchStepRequest {
            steps: steps.iter().map(|&(i, a)| step_request(i, a)).collect(),
        };
        let r = self.call("BatchStep", async |c| c.batch_step(request).await)?;
        if r.results.len() != steps.len() {
            return Err(self.contract(
                "BatchStep",
                format!("{} results for {} steps", r.results.len(), steps.len()),
            ));
        }
        r.results
            .into_iter()
            .map(step_result)
            .collect::<Result<_, String>>()
            .map_err(|m| self.contract("BatchStep", m))
    }

    fn clone_instance(&mut self, instance_id: u64) -> Result<u64> {
        Ok(self
            .call("CloneInstance", async |c| {
                c.clone_instance(pb::CloneInstanceRequest { instance_id })
                    .await
            })?
            .instance_id)
    }

    fn snapshot(&mut self, instance_id: u64) -> Result<Vec<u8>> {
        let id = self
            .call("CreateSnapshot", async |c| {
                c.create_snapshot(pb::CreateSnapshotRequest { instance_id })
                    .await
            })?
            .snapshot_id;
        let data = self
            .call("ExportSnapshot", async |c| {
                c.export_snapshot(pb::ExportSnapshotRequest { snapshot_id: id })
                    .await
            })?
            .data;
        self.call("DeleteSnapshot", async |c| {
            c.delete_snapshot(pb::DeleteSnapshotRequest { snapshot_id: id })
                .await
        })?;
        Ok(data.to_vec())
    }

    fn restore(&mut self, instance_id: u64, bytes: &[u8]) -> Result<()> {
        let source = Some(pb::restore_request::Source::Data(bytes.to_vec().into()));
        self.call("Restore", async |c| {
            c.restore(pb::RestoreRequest {
                instance_id,
                source,
                omit_observation: true,
            })
            .await
        })?;
        Ok(())
    }

    fn observe(&mut self, instance_id: u64) -> Result<pb::SceneGraph> {
        self.call("Observe", async |c| {
            c.observe(pb::ObserveRequest { instance_id }).await
        })?
        .observation
        .ok_or_else(|| self.contract("Observe", "no observation"))
    }

    fn set_goal(&mut self, instance_id: u64, goal: GoalSpec) -> Result<GoalCheck> {
        use pb::set_goal_request::Goal;
        let goal = Some(match goal {
            GoalSpec::Snapshot(bytes) => Goal::GoalSnapshotData(bytes.to_vec().into()),
            GoalSpec::Facts(facts) => Goal::GoalFacts(pb::GoalFacts {
                facts: facts.to_vec(),
            }),
        });
        let status = self
            .call("SetGoal", async |c| {
                c.set_goal(pb::SetGoalRequest {
                    instance_id,
                    goal,
                    start_observation: None,
                })
                .await
            })?
            .status
            .ok_or_else(|| self.contract("SetGoal", "no status"))?;
        Ok(status.into())
    }

    fn destroy(&mut self, instance_id: u64) -> Result<()> {
        self.call("DestroyInstance", async |c| {
            c.destroy_instance(pb::DestroyInstanceRequest { instance_id })
                .await
        })?;
        Ok(())
    }

    fn describe(&self) -> String {
        format!("tal-server at {}", self.url)
    }

    fn scene_fingerprint(&self) -> String {
        self.fingerprint.clone()
    }

    fn max_instances(&self) -> usize {
        self.max_instances
    }

    fn connect_another(&self) -> Result<Box<dyn Environment + Send>> {
        Ok(Box::new(RemoteEnv::connect(
            &self.url,
            self.token.as_deref(),
            self.ca_pem.as_deref(),
        )?))
    }
}

/// The agent reads actions with `tal-vocab`'s tables (their parts are the networks' one-hot
/// blocks): how a server's executable actions (id, text) differ from them, if they do. A
/// server of another build is refused with this rather than misread.
fn vocabulary_difference(theirs: &[(u32, String)]) -> Option<String> {
    let ours = ActionSpace::new();
    let expected: Vec<(u32, String)> = ours
        .executable()
        .iter()
        .map(|&id| (id, ours.get(id).expect("an id of the space").text()))
        .collect();
    if theirs == expected {
        return None;
    }
    let first = expected
        .iter()
        .zip(theirs)
        .position(|(a, b)| a != b)
        .unwrap_or(expected.len().min(theirs.len()));
    let show = |v: &[(u32, String)]| {
        v.get(first)
            .map_or("nothing".to_string(), |(id, t)| format!("{id} {t}"))
    };
    Some(format!(
        "the server's {} executable actions are not this agent's {} (first difference at position {first}: the server has {}, the agent {}); use a tal-server of the same version as this tal-agent",
        theirs.len(),
        expected.len(),
        show(theirs),
        show(&expected)
    ))
}

fn step_request(instance_id: u64, action_id: u32) -> pb::StepRequest {
    pb::StepRequest {
        instance_id,
        action: Some(pb::ActionRef {
            action: Some(pb::action_ref::Action::Id(action_id)),
        }),
        omit_observation: false,
    }
}

fn step_result(r: pb::StepResponse) -> Result<StepResult, String> {
    let outcome = r.outcome.ok_or("no outcome")?;
    let observation = r.observation.ok_or("no observation")?;
    Ok(StepResult {
        ok: outcome.ok,
        failure: outcome.failure_code,
        observation,
        goal: r.goal.map(GoalCheck::from),
    })
}

/// A tal-server started in this process on a free loopback port, driven over gRPC like a
/// remote one (so both paths run the same code), and stopped when dropped.
pub struct EmbeddedEnv {
    remote: Option<RemoteEnv>,
    server: Option<RunningServer>,
    server_runtime: tokio::runtime::Runtime,
}

impl EmbeddedEnv {
    /// Starts the embedded server, sealing snapshots with `snapshot_key`, and connects to it.
    pub fn start(snapshot_key: SnapshotKey) -> Result<EmbeddedEnv> {
        let failed = |e: &dyn std::fmt::Display| EnvError::Connect {
            server: "the embedded tal-server".into(),
            message: format!("cannot start: {e}"),
        };
        let server_runtime = tokio::runtime::Runtime::new().map_err(|e| failed(&e))?;
        let server = server_runtime
            .block_on(RunningServer::start({
                let mut config = ServerConfig::local();
                config.snapshot_key = snapshot_key;
                // Its one client is this process: a deadline could only cut a large batch on a
                // busy machine, and what it guards against (a client waiting without bound on
                // a shared server) cannot happen here.
                config.limits.request_timeout = None;
                config
            }))
            .map_err(|e| failed(&e))?;
        let remote = RemoteEnv::connect(&server.url(), None, None)?;
        tracing::info!(addr = %server.addr(), "embedded tal-server started");
        Ok(EmbeddedEnv {
            remote: Some(remote),
            server: Some(server),
            server_runtime,
        })
    }

    fn remote(&mut self) -> &mut RemoteEnv {
        self.remote.as_mut().expect("connected until dropped")
    }
}

impl Drop for EmbeddedEnv {
    fn drop(&mut self) {
        self.remote = None;
        if let Some(server) = self.server.take() {
            self.server_runtime.block_on(server.shutdown());
        }
    }
}

impl Environment for EmbeddedEnv {
    fn actions(&self) -> &[ActionEntry] {
        self.remote
            .as_ref()
            .expect("connected until dropped")
            .actions()
    }
    fn create(&mut self, seed: u64) -> Result<(u64, pb::SceneGraph)> {
        self.remote().create(seed)
    }
    fn step(&mut self, instance: u64, action_id: u32) -> Result<StepResult> {
        self.remote().step(instance, action_id)
    }
    fn batch_step(&mut self, steps: &[(u64, u32)]) -> Result<Vec<StepResult>> {
        self.remote().batch_step(steps)
    }
    fn clone_instance(&mut self, instance: u64) -> Result<u64> {
        self.remote().clone_instance(instance)
    }
    fn snapshot(&mut self, instance: u64) -> Result<Vec<u8>> {
        self.remote().snapshot(instance)
    }
    fn restore(&mut self, instance: u64, bytes: &[u8]) -> Result<()> {
        self.remote().restore(instance, bytes)
    }
    fn observe(&mut self, instance: u64) -> Result<pb::SceneGraph> {
        self.remote().observe(instance)
    }
    fn set_goal(&mut self, instance: u64, goal: GoalSpec) -> Result<GoalCheck> {
        self.remote().set_goal(instance, goal)
    }
    fn destroy(&mut self, instance: u64) -> Result<()> {
        self.remote().destroy(instance)
    }
    fn describe(&self) -> String {
        "an embedded tal-server".to_string()
    }
    fn scene_fingerprint(&self) -> String {
        self.remote
            .as_ref()
            .expect("connected until dropped")
            .scene_fingerprint()
    }
    fn max_instances(&self) -> usize {
        self.remote
            .as_ref()
            .expect("connected until dropped")
            .max_instances()
    }
    fn connect_another(&self) -> Result<Box<dyn Environment + Send>> {
        self.remote
            .as_ref()
            .expect("connected until dropped")
            .connect_another()
    }
}

/// The environment a command asked for: `--server URL` (with `TAL_TOKEN`; for `https://`
/// URLs, `TAL_TLS_CA` names the CA certificate to trust, else the system's roots), or an
/// embedded server that seals snapshots with `run`'s key, so that every command on the run
/// restores what the others stored.
pub fn open(server: Option<&str>, run: &RunDir) -> anyhow::Result<Box<dyn Environment>> {
    match server {
        Some(url) => {
            let ca = match std::env::var_os("TAL_TLS_CA") {
                Some(path) => Some(std::fs::read(&path).map_err(|e| {
                    anyhow::anyhow!("TAL_TLS_CA={}: {e}", std::path::Path::new(&path).display())
                })?),
                None => None,
            };
            Ok(Box::new(RemoteEnv::connect(
                url,
                std::env::var("TAL_TOKEN").ok().as_deref(),
                ca.as_deref(),
            )?))
        }
        None => Ok(Box::new(EmbeddedEnv::start(run.snapshot_key()?)?)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_server_with_other_actions_is_told_apart() {
        let ours = ActionSpace::new();
        let mut theirs: Vec<(u32, String)> = ours
            .executable()
            .iter()
            .map(|&id| (id, ours.get(id).unwrap().text()))
            .collect();
        assert_eq!(vocabulary_difference(&theirs), None);
        theirs[3].1 = "pick(unicorn)".into();
        let why = vocabulary_difference(&theirs).unwrap();
        assert!(
            why.contains("position 3") && why.contains("pick(unicorn)"),
            "{why}"
        );
        theirs.truncate(10);
        assert!(
            vocabulary_difference(&theirs)
                .unwrap()
                .contains("server's 10 executable actions")
        );
    }
}
