//! The service's one error type, and its one exhaustive conversion to a gRPC `Status`: every
//! way a request can be refused is a variant here, so the code and message a client sees are
//! decided in one place.

use tonic::{Code, Status};

use crate::scene::{ParseActionError, SnapshotError};

/// Why a request was refused. A refused request changes nothing.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// No live instance has this id.
    #[error(
        "instance {0} does not exist (it was never created, was destroyed, or was evicted after idling)"
    )]
    UnknownInstance(u64),
    /// No server-side snapshot has this id.
    #[error(
        "snapshot {0} does not exist (it was never created, was deleted, or was evicted after idling)"
    )]
    UnknownSnapshot(u64),
    /// A required field was not set.
    #[error("{0} is required")]
    MissingField(&'static str),
    /// An action id outside the enumerated space.
    #[error("action id {id} is out of range: ids run from 0 to {} (GetActionSpace lists them)", .enumerated - 1)]
    ActionIdOutOfRange {
        /// The id given.
        id: u32,
        /// How many actions are enumerated.
        enumerated: u32,
    },
    /// An instance whose world may be half-stepped, after a step failed inside the server.
    #[error(
        "instance {id} is lost: {reason}, which may have left its world half-done; Reset it, Restore a snapshot into it, or destroy it"
    )]
    LostInstance {
        /// The instance.
        id: u64,
        /// What failed.
        reason: String,
    },
    /// An action text longer than any action's, refused unread (and not echoed back).
    #[error(
        "action text of {bytes} bytes: action texts are at most {max} bytes (the longest action's is 40)"
    )]
    ActionTextTooLong {
        /// Its length.
        bytes: usize,
        /// The limit.
        max: usize,
    },
    /// An action text that does not parse.
    #[error("action text {text:?}: {error}")]
    BadActionText {
        /// The text given.
        text: String,
        /// What is wrong with it.
        error: ParseActionError,
    },
    /// Snapshot bytes that do not restore.
    #[error("snapshot bytes: {0}")]
    BadSnapshot(SnapshotError),
    /// A scene graph in a request that is not one of this house.
    #[error("{field}: {problem}")]
    BadObservation {
        /// Which field.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// A fact goal that does not parse or is too large.
    #[error("goal_facts: {problem}")]
    BadGoalFacts {
        /// What is wrong, naming the fact and the word.
        problem: String,
    },
    /// The same instance twice in one batch.
    #[error(
        "batch items {first} and {second} both step instance {instance}; a batch steps each instance at most once"
    )]
    DuplicateInBatch {
        /// The instance.
        instance: u64,
        /// The first item's index.
        first: usize,
        /// The second item's index.
        second: usize,
    },
    /// A batch item was refused; the batch did nothing.
    #[error("batch item {index}: {error}")]
    BatchItem {
        /// The item's index.
        index: usize,
        /// Why it was refused.
        error: Box<ServiceError>,
    },
    /// A batch larger than the server allows.
    #[error("the batch has {len} steps, more than this server's limit of {max}; split it")]
    BatchTooLarge {
        /// Steps given.
        len: usize,
        /// The limit.
        max: usize,
    },
    /// The instance limit is reached.
    #[error("the server already hosts {max} instances (--max-instances); destroy some first")]
    TooManyInstances {
        /// The limit.
        max: usize,
    },
    /// The snapshot limit is reached.
    #[error("the server already keeps {max} snapshots (--max-snapshots); delete some first")]
    TooManySnapshots {
        /// The limit.
        max: usize,
    },
    /// The heap is over the memory budget.
    #[error(
        "the server's memory is at {used_mib} MiB of its {max_mib} MiB budget (--max-memory-mib); destroy instances or delete snapshots first"
    )]
    OverMemoryBudget {
        /// Live heap, MiB.
        used_mib: usize,
        /// The budget, MiB.
        max_mib: usize,
    },
    /// The session limit is reached.
    #[error("the server already has {max} sessions open (--max-sessions); close one first")]
    TooManySessions {
        /// The limit.
        max: usize,
    },
    /// CheckGoal on an instance without a goal.
    #[error("instance {0} has no goal: call SetGoal first")]
    NoGoal(u64),
    /// The server is shutting down.
    #[error("the server is shutting down")]
    ShuttingDown,
    /// A bug: the physics worker panicked.
    #[error("internal error: {0}")]
    Internal(String),
}

impl ServiceError {
    /// The gRPC code of this error.
    pub fn code(&self) -> Code {
        match self {
            ServiceError::UnknownInstance(_) | ServiceError::UnknownSnapshot(_) => Code::NotFound,
            ServiceError::MissingField(_)
            | ServiceError::ActionIdOutOfRange { .. }
            | ServiceError::ActionTextTooLong { .. }
            | ServiceError::BadActionText { .. }
            | ServiceError::BadSnapshot(_)
            | ServiceError::BadObservation { .. }
            | ServiceError::BadGoalFacts { .. }
            | ServiceError::DuplicateInBatch { .. } => Code::InvalidArgument,
            ServiceError::BatchItem { error, .. } => error.code(),
            ServiceError::BatchTooLarge { .. }
            | ServiceError::TooManyInstances { .. }
            | ServiceError::TooManySnapshots { .. }
            | ServiceError::TooManySessions { .. }
            | ServiceError::OverMemoryBudget { .. } => Code::ResourceExhausted,
            ServiceError::NoGoal(_) | ServiceError::LostInstance { .. } => Code::FailedPrecondition,
            ServiceError::ShuttingDown => Code::Unavailable,
            ServiceError::Internal(_) => Code::Internal,
        }
    }

    /// Logs a refusal: client mistakes at debug level, server faults as errors.
    pub fn log(&self) {
        match self.code() {
            Code::Internal => tracing::error!(error = %self, "request failed"),
            code => tracing::debug!(?code, error = %self, "request refused"),
        }
    }
}

impl From<ServiceError> for Status {
    fn from(error: ServiceError) -> Status {
        error.log();
        Status::new(error.code(), error.to_string())
    }
}

impl From<SnapshotError> for ServiceError {
    fn from(error: SnapshotError) -> ServiceError {
        ServiceError::BadSnapshot(error)
    }
}
