from . import scene_pb2 as _scene_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class CreateInstanceRequest(_message.Message):
    __slots__ = ("seed", "omit_observation")
    SEED_FIELD_NUMBER: _ClassVar[int]
    OMIT_OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    seed: int
    omit_observation: bool
    def __init__(self, seed: _Optional[int] = ..., omit_observation: _Optional[bool] = ...) -> None: ...

class CreateInstanceResponse(_message.Message):
    __slots__ = ("instance_id", "observation")
    INSTANCE_ID_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    instance_id: int
    observation: _scene_pb2.SceneGraph
    def __init__(self, instance_id: _Optional[int] = ..., observation: _Optional[_Union[_scene_pb2.SceneGraph, _Mapping]] = ...) -> None: ...

class CloneInstanceRequest(_message.Message):
    __slots__ = ("instance_id",)
    INSTANCE_ID_FIELD_NUMBER: _ClassVar[int]
    instance_id: int
    def __init__(self, instance_id: _Optional[int] = ...) -> None: ...

class CloneInstanceResponse(_message.Message):
    __slots__ = ("instance_id",)
    INSTANCE_ID_FIELD_NUMBER: _ClassVar[int]
    instance_id: int
    def __init__(self, instance_id: _Optional[int] = ...) -> None: ...

class DestroyInstanceRequest(_message.Message):
    __slots__ = ("instance_id",)
    INSTANCE_ID_FIELD_NUMBER: _ClassVar[int]
    instance_id: int
    def __init__(self, instance_id: _Optional[int] = ...) -> None: ...

class DestroyInstanceResponse(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class ResetRequest(_message.Message):
    __slots__ = ("instance_id", "seed", "omit_observation")
    INSTANCE_ID_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    OMIT_OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    instance_id: int
    seed: int
    omit_observation: bool
    def __init__(self, instance_id: _Optional[int] = ..., seed: _Optional[int] = ..., omit_observation: _Optional[bool] = ...) -> None: ...

class ResetResponse(_message.Message):
    __slots__ = ("observation", "settle_ticks")
    OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    SETTLE_TICKS_FIELD_NUMBER: _ClassVar[int]
    observation: _scene_pb2.SceneGraph
    settle_ticks: int
    def __init__(self, observation: _Optional[_Union[_scene_pb2.SceneGraph, _Mapping]] = ..., settle_ticks: _Optional[int] = ...) -> None: ...

class StepRequest(_message.Message):
    __slots__ = ("instance_id", "action", "omit_observation")
    INSTANCE_ID_FIELD_NUMBER: _ClassVar[int]
    ACTION_FIELD_NUMBER: _ClassVar[int]
    OMIT_OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    instance_id: int
    action: _scene_pb2.ActionRef
    omit_observation: bool
    def __init__(self, instance_id: _Optional[int] = ..., action: _Optional[_Union[_scene_pb2.ActionRef, _Mapping]] = ..., omit_observation: _Optional[bool] = ...) -> None: ...

class StepResponse(_message.Message):
    __slots__ = ("outcome", "observation", "goal")
    OUTCOME_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    GOAL_FIELD_NUMBER: _ClassVar[int]
    outcome: _scene_pb2.Outcome
    observation: _scene_pb2.SceneGraph
    goal: _scene_pb2.GoalStatus
    def __init__(self, outcome: _Optional[_Union[_scene_pb2.Outcome, _Mapping]] = ..., observation: _Optional[_Union[_scene_pb2.SceneGraph, _Mapping]] = ..., goal: _Optional[_Union[_scene_pb2.GoalStatus, _Mapping]] = ...) -> None: ...

class BatchStepRequest(_message.Message):
    __slots__ = ("steps",)
    STEPS_FIELD_NUMBER: _ClassVar[int]
    steps: _containers.RepeatedCompositeFieldContainer[StepRequest]
    def __init__(self, steps: _Optional[_Iterable[_Union[StepRequest, _Mapping]]] = ...) -> None: ...

class BatchStepResponse(_message.Message):
    __slots__ = ("results",)
    RESULTS_FIELD_NUMBER: _ClassVar[int]
    results: _containers.RepeatedCompositeFieldContainer[StepResponse]
    def __init__(self, results: _Optional[_Iterable[_Union[StepResponse, _Mapping]]] = ...) -> None: ...

class ObserveRequest(_message.Message):
    __slots__ = ("instance_id",)
    INSTANCE_ID_FIELD_NUMBER: _ClassVar[int]
    instance_id: int
    def __init__(self, instance_id: _Optional[int] = ...) -> None: ...

class ObserveResponse(_message.Message):
    __slots__ = ("observation", "actions", "ticks", "seed")
    OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    ACTIONS_FIELD_NUMBER: _ClassVar[int]
    TICKS_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    observation: _scene_pb2.SceneGraph
    actions: int
    ticks: int
    seed: int
    def __init__(self, observation: _Optional[_Union[_scene_pb2.SceneGraph, _Mapping]] = ..., actions: _Optional[int] = ..., ticks: _Optional[int] = ..., seed: _Optional[int] = ...) -> None: ...

class CreateSnapshotRequest(_message.Message):
    __slots__ = ("instance_id",)
    INSTANCE_ID_FIELD_NUMBER: _ClassVar[int]
    instance_id: int
    def __init__(self, instance_id: _Optional[int] = ...) -> None: ...

class CreateSnapshotResponse(_message.Message):
    __slots__ = ("snapshot_id",)
    SNAPSHOT_ID_FIELD_NUMBER: _ClassVar[int]
    snapshot_id: int
    def __init__(self, snapshot_id: _Optional[int] = ...) -> None: ...

class ExportSnapshotRequest(_message.Message):
    __slots__ = ("snapshot_id",)
    SNAPSHOT_ID_FIELD_NUMBER: _ClassVar[int]
    snapshot_id: int
    def __init__(self, snapshot_id: _Optional[int] = ...) -> None: ...

class ExportSnapshotResponse(_message.Message):
    __slots__ = ("data",)
    DATA_FIELD_NUMBER: _ClassVar[int]
    data: bytes
    def __init__(self, data: _Optional[bytes] = ...) -> None: ...

class ImportSnapshotRequest(_message.Message):
    __slots__ = ("data",)
    DATA_FIELD_NUMBER: _ClassVar[int]
    data: bytes
    def __init__(self, data: _Optional[bytes] = ...) -> None: ...

class ImportSnapshotResponse(_message.Message):
    __slots__ = ("snapshot_id",)
    SNAPSHOT_ID_FIELD_NUMBER: _ClassVar[int]
    snapshot_id: int
    def __init__(self, snapshot_id: _Optional[int] = ...) -> None: ...

class DeleteSnapshotRequest(_message.Message):
    __slots__ = ("snapshot_id",)
    SNAPSHOT_ID_FIELD_NUMBER: _ClassVar[int]
    snapshot_id: int
    def __init__(self, snapshot_id: _Optional[int] = ...) -> None: ...

class DeleteSnapshotResponse(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class RestoreRequest(_message.Message):
    __slots__ = ("instance_id", "snapshot_id", "data", "omit_observation")
    INSTANCE_ID_FIELD_NUMBER: _ClassVar[int]
    SNAPSHOT_ID_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    OMIT_OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    instance_id: int
    snapshot_id: int
    data: bytes
    omit_observation: bool
    def __init__(self, instance_id: _Optional[int] = ..., snapshot_id: _Optional[int] = ..., data: _Optional[bytes] = ..., omit_observation: _Optional[bool] = ...) -> None: ...

class RestoreResponse(_message.Message):
    __slots__ = ("observation",)
    OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    observation: _scene_pb2.SceneGraph
    def __init__(self, observation: _Optional[_Union[_scene_pb2.SceneGraph, _Mapping]] = ...) -> None: ...

class SetGoalRequest(_message.Message):
    __slots__ = ("instance_id", "goal_snapshot_id", "goal_snapshot_data", "goal_observation", "goal_facts", "start_observation")
    INSTANCE_ID_FIELD_NUMBER: _ClassVar[int]
    GOAL_SNAPSHOT_ID_FIELD_NUMBER: _ClassVar[int]
    GOAL_SNAPSHOT_DATA_FIELD_NUMBER: _ClassVar[int]
    GOAL_OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    GOAL_FACTS_FIELD_NUMBER: _ClassVar[int]
    START_OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    instance_id: int
    goal_snapshot_id: int
    goal_snapshot_data: bytes
    goal_observation: _scene_pb2.SceneGraph
    goal_facts: GoalFacts
    start_observation: _scene_pb2.SceneGraph
    def __init__(self, instance_id: _Optional[int] = ..., goal_snapshot_id: _Optional[int] = ..., goal_snapshot_data: _Optional[bytes] = ..., goal_observation: _Optional[_Union[_scene_pb2.SceneGraph, _Mapping]] = ..., goal_facts: _Optional[_Union[GoalFacts, _Mapping]] = ..., start_observation: _Optional[_Union[_scene_pb2.SceneGraph, _Mapping]] = ...) -> None: ...

class GoalFacts(_message.Message):
    __slots__ = ("facts",)
    FACTS_FIELD_NUMBER: _ClassVar[int]
    facts: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, facts: _Optional[_Iterable[str]] = ...) -> None: ...

class SetGoalResponse(_message.Message):
    __slots__ = ("status",)
    STATUS_FIELD_NUMBER: _ClassVar[int]
    status: _scene_pb2.GoalStatus
    def __init__(self, status: _Optional[_Union[_scene_pb2.GoalStatus, _Mapping]] = ...) -> None: ...

class CheckGoalRequest(_message.Message):
    __slots__ = ("instance_id",)
    INSTANCE_ID_FIELD_NUMBER: _ClassVar[int]
    instance_id: int
    def __init__(self, instance_id: _Optional[int] = ...) -> None: ...

class CheckGoalResponse(_message.Message):
    __slots__ = ("status",)
    STATUS_FIELD_NUMBER: _ClassVar[int]
    status: _scene_pb2.GoalStatus
    def __init__(self, status: _Optional[_Union[_scene_pb2.GoalStatus, _Mapping]] = ...) -> None: ...

class ClearGoalRequest(_message.Message):
    __slots__ = ("instance_id",)
    INSTANCE_ID_FIELD_NUMBER: _ClassVar[int]
    instance_id: int
    def __init__(self, instance_id: _Optional[int] = ...) -> None: ...

class ClearGoalResponse(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class GetActionSpaceRequest(_message.Message):
    __slots__ = ("include_all",)
    INCLUDE_ALL_FIELD_NUMBER: _ClassVar[int]
    include_all: bool
    def __init__(self, include_all: _Optional[bool] = ...) -> None: ...

class GetActionSpaceResponse(_message.Message):
    __slots__ = ("enumerated", "executable", "actions")
    ENUMERATED_FIELD_NUMBER: _ClassVar[int]
    EXECUTABLE_FIELD_NUMBER: _ClassVar[int]
    ACTIONS_FIELD_NUMBER: _ClassVar[int]
    enumerated: int
    executable: int
    actions: _containers.RepeatedCompositeFieldContainer[_scene_pb2.ActionInfo]
    def __init__(self, enumerated: _Optional[int] = ..., executable: _Optional[int] = ..., actions: _Optional[_Iterable[_Union[_scene_pb2.ActionInfo, _Mapping]]] = ...) -> None: ...

class GetServerInfoRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class Limits(_message.Message):
    __slots__ = ("max_instances", "max_snapshots", "idle_ttl_secs", "max_message_bytes", "physics_threads", "max_batch", "max_sessions", "max_requests_per_connection", "max_memory_bytes", "max_connections_per_ip", "request_timeout_ms")
    MAX_INSTANCES_FIELD_NUMBER: _ClassVar[int]
    MAX_SNAPSHOTS_FIELD_NUMBER: _ClassVar[int]
    IDLE_TTL_SECS_FIELD_NUMBER: _ClassVar[int]
    MAX_MESSAGE_BYTES_FIELD_NUMBER: _ClassVar[int]
    PHYSICS_THREADS_FIELD_NUMBER: _ClassVar[int]
    MAX_BATCH_FIELD_NUMBER: _ClassVar[int]
    MAX_SESSIONS_FIELD_NUMBER: _ClassVar[int]
    MAX_REQUESTS_PER_CONNECTION_FIELD_NUMBER: _ClassVar[int]
    MAX_MEMORY_BYTES_FIELD_NUMBER: _ClassVar[int]
    MAX_CONNECTIONS_PER_IP_FIELD_NUMBER: _ClassVar[int]
    REQUEST_TIMEOUT_MS_FIELD_NUMBER: _ClassVar[int]
    max_instances: int
    max_snapshots: int
    idle_ttl_secs: int
    max_message_bytes: int
    physics_threads: int
    max_batch: int
    max_sessions: int
    max_requests_per_connection: int
    max_memory_bytes: int
    max_connections_per_ip: int
    request_timeout_ms: int
    def __init__(self, max_instances: _Optional[int] = ..., max_snapshots: _Optional[int] = ..., idle_ttl_secs: _Optional[int] = ..., max_message_bytes: _Optional[int] = ..., physics_threads: _Optional[int] = ..., max_batch: _Optional[int] = ..., max_sessions: _Optional[int] = ..., max_requests_per_connection: _Optional[int] = ..., max_memory_bytes: _Optional[int] = ..., max_connections_per_ip: _Optional[int] = ..., request_timeout_ms: _Optional[int] = ...) -> None: ...

class GetServerInfoResponse(_message.Message):
    __slots__ = ("server_version", "protocol", "snapshot_format_version", "scene_fingerprint", "limits", "live_instances", "live_snapshots", "node_names", "state_names", "action_names", "auth_required", "heap_bytes")
    SERVER_VERSION_FIELD_NUMBER: _ClassVar[int]
    PROTOCOL_FIELD_NUMBER: _ClassVar[int]
    SNAPSHOT_FORMAT_VERSION_FIELD_NUMBER: _ClassVar[int]
    SCENE_FINGERPRINT_FIELD_NUMBER: _ClassVar[int]
    LIMITS_FIELD_NUMBER: _ClassVar[int]
    LIVE_INSTANCES_FIELD_NUMBER: _ClassVar[int]
    LIVE_SNAPSHOTS_FIELD_NUMBER: _ClassVar[int]
    NODE_NAMES_FIELD_NUMBER: _ClassVar[int]
    STATE_NAMES_FIELD_NUMBER: _ClassVar[int]
    ACTION_NAMES_FIELD_NUMBER: _ClassVar[int]
    AUTH_REQUIRED_FIELD_NUMBER: _ClassVar[int]
    HEAP_BYTES_FIELD_NUMBER: _ClassVar[int]
    server_version: str
    protocol: str
    snapshot_format_version: int
    scene_fingerprint: int
    limits: Limits
    live_instances: int
    live_snapshots: int
    node_names: _containers.RepeatedScalarFieldContainer[str]
    state_names: _containers.RepeatedScalarFieldContainer[str]
    action_names: _containers.RepeatedScalarFieldContainer[str]
    auth_required: bool
    heap_bytes: int
    def __init__(self, server_version: _Optional[str] = ..., protocol: _Optional[str] = ..., snapshot_format_version: _Optional[int] = ..., scene_fingerprint: _Optional[int] = ..., limits: _Optional[_Union[Limits, _Mapping]] = ..., live_instances: _Optional[int] = ..., live_snapshots: _Optional[int] = ..., node_names: _Optional[_Iterable[str]] = ..., state_names: _Optional[_Iterable[str]] = ..., action_names: _Optional[_Iterable[str]] = ..., auth_required: _Optional[bool] = ..., heap_bytes: _Optional[int] = ...) -> None: ...

class SessionRequest(_message.Message):
    __slots__ = ("tag", "create_instance", "clone_instance", "destroy_instance", "reset", "step", "batch_step", "observe", "create_snapshot", "export_snapshot", "import_snapshot", "delete_snapshot", "restore", "set_goal", "check_goal", "clear_goal")
    TAG_FIELD_NUMBER: _ClassVar[int]
    CREATE_INSTANCE_FIELD_NUMBER: _ClassVar[int]
    CLONE_INSTANCE_FIELD_NUMBER: _ClassVar[int]
    DESTROY_INSTANCE_FIELD_NUMBER: _ClassVar[int]
    RESET_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    BATCH_STEP_FIELD_NUMBER: _ClassVar[int]
    OBSERVE_FIELD_NUMBER: _ClassVar[int]
    CREATE_SNAPSHOT_FIELD_NUMBER: _ClassVar[int]
    EXPORT_SNAPSHOT_FIELD_NUMBER: _ClassVar[int]
    IMPORT_SNAPSHOT_FIELD_NUMBER: _ClassVar[int]
    DELETE_SNAPSHOT_FIELD_NUMBER: _ClassVar[int]
    RESTORE_FIELD_NUMBER: _ClassVar[int]
    SET_GOAL_FIELD_NUMBER: _ClassVar[int]
    CHECK_GOAL_FIELD_NUMBER: _ClassVar[int]
    CLEAR_GOAL_FIELD_NUMBER: _ClassVar[int]
    tag: int
    create_instance: CreateInstanceRequest
    clone_instance: CloneInstanceRequest
    destroy_instance: DestroyInstanceRequest
    reset: ResetRequest
    step: StepRequest
    batch_step: BatchStepRequest
    observe: ObserveRequest
    create_snapshot: CreateSnapshotRequest
    export_snapshot: ExportSnapshotRequest
    import_snapshot: ImportSnapshotRequest
    delete_snapshot: DeleteSnapshotRequest
    restore: RestoreRequest
    set_goal: SetGoalRequest
    check_goal: CheckGoalRequest
    clear_goal: ClearGoalRequest
    def __init__(self, tag: _Optional[int] = ..., create_instance: _Optional[_Union[CreateInstanceRequest, _Mapping]] = ..., clone_instance: _Optional[_Union[CloneInstanceRequest, _Mapping]] = ..., destroy_instance: _Optional[_Union[DestroyInstanceRequest, _Mapping]] = ..., reset: _Optional[_Union[ResetRequest, _Mapping]] = ..., step: _Optional[_Union[StepRequest, _Mapping]] = ..., batch_step: _Optional[_Union[BatchStepRequest, _Mapping]] = ..., observe: _Optional[_Union[ObserveRequest, _Mapping]] = ..., create_snapshot: _Optional[_Union[CreateSnapshotRequest, _Mapping]] = ..., export_snapshot: _Optional[_Union[ExportSnapshotRequest, _Mapping]] = ..., import_snapshot: _Optional[_Union[ImportSnapshotRequest, _Mapping]] = ..., delete_snapshot: _Optional[_Union[DeleteSnapshotRequest, _Mapping]] = ..., restore: _Optional[_Union[RestoreRequest, _Mapping]] = ..., set_goal: _Optional[_Union[SetGoalRequest, _Mapping]] = ..., check_goal: _Optional[_Union[CheckGoalRequest, _Mapping]] = ..., clear_goal: _Optional[_Union[ClearGoalRequest, _Mapping]] = ...) -> None: ...

class Status(_message.Message):
    __slots__ = ("code", "message")
    CODE_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    code: int
    message: str
    def __init__(self, code: _Optional[int] = ..., message: _Optional[str] = ...) -> None: ...

class SessionResponse(_message.Message):
    __slots__ = ("tag", "create_instance", "clone_instance", "destroy_instance", "reset", "step", "batch_step", "observe", "create_snapshot", "export_snapshot", "import_snapshot", "delete_snapshot", "restore", "set_goal", "check_goal", "clear_goal", "error")
    TAG_FIELD_NUMBER: _ClassVar[int]
    CREATE_INSTANCE_FIELD_NUMBER: _ClassVar[int]
    CLONE_INSTANCE_FIELD_NUMBER: _ClassVar[int]
    DESTROY_INSTANCE_FIELD_NUMBER: _ClassVar[int]
    RESET_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    BATCH_STEP_FIELD_NUMBER: _ClassVar[int]
    OBSERVE_FIELD_NUMBER: _ClassVar[int]
    CREATE_SNAPSHOT_FIELD_NUMBER: _ClassVar[int]
    EXPORT_SNAPSHOT_FIELD_NUMBER: _ClassVar[int]
    IMPORT_SNAPSHOT_FIELD_NUMBER: _ClassVar[int]
    DELETE_SNAPSHOT_FIELD_NUMBER: _ClassVar[int]
    RESTORE_FIELD_NUMBER: _ClassVar[int]
    SET_GOAL_FIELD_NUMBER: _ClassVar[int]
    CHECK_GOAL_FIELD_NUMBER: _ClassVar[int]
    CLEAR_GOAL_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    tag: int
    create_instance: CreateInstanceResponse
    clone_instance: CloneInstanceResponse
    destroy_instance: DestroyInstanceResponse
    reset: ResetResponse
    step: StepResponse
    batch_step: BatchStepResponse
    observe: ObserveResponse
    create_snapshot: CreateSnapshotResponse
    export_snapshot: ExportSnapshotResponse
    import_snapshot: ImportSnapshotResponse
    delete_snapshot: DeleteSnapshotResponse
    restore: RestoreResponse
    set_goal: SetGoalResponse
    check_goal: CheckGoalResponse
    clear_goal: ClearGoalResponse
    error: Status
    def __init__(self, tag: _Optional[int] = ..., create_instance: _Optional[_Union[CreateInstanceResponse, _Mapping]] = ..., clone_instance: _Optional[_Union[CloneInstanceResponse, _Mapping]] = ..., destroy_instance: _Optional[_Union[DestroyInstanceResponse, _Mapping]] = ..., reset: _Optional[_Union[ResetResponse, _Mapping]] = ..., step: _Optional[_Union[StepResponse, _Mapping]] = ..., batch_step: _Optional[_Union[BatchStepResponse, _Mapping]] = ..., observe: _Optional[_Union[ObserveResponse, _Mapping]] = ..., create_snapshot: _Optional[_Union[CreateSnapshotResponse, _Mapping]] = ..., export_snapshot: _Optional[_Union[ExportSnapshotResponse, _Mapping]] = ..., import_snapshot: _Optional[_Union[ImportSnapshotResponse, _Mapping]] = ..., delete_snapshot: _Optional[_Union[DeleteSnapshotResponse, _Mapping]] = ..., restore: _Optional[_Union[RestoreResponse, _Mapping]] = ..., set_goal: _Optional[_Union[SetGoalResponse, _Mapping]] = ..., check_goal: _Optional[_Union[CheckGoalResponse, _Mapping]] = ..., clear_goal: _Optional[_Union[ClearGoalResponse, _Mapping]] = ..., error: _Optional[_Union[Status, _Mapping]] = ...) -> None: ...
