from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Relation(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    RELATION_UNSPECIFIED: _ClassVar[Relation]
    RELATION_CLOSE: _ClassVar[Relation]
    RELATION_INSIDE: _ClassVar[Relation]
    RELATION_ON: _ClassVar[Relation]
    RELATION_STUCK: _ClassVar[Relation]

class TargetState(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    TARGET_STATE_UNSPECIFIED: _ClassVar[TargetState]
    TARGET_STATE_OPEN: _ClassVar[TargetState]
    TARGET_STATE_CLOSE: _ClassVar[TargetState]
    TARGET_STATE_ON: _ClassVar[TargetState]
    TARGET_STATE_OFF: _ClassVar[TargetState]

class FailureReason(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    FAILURE_REASON_UNSPECIFIED: _ClassVar[FailureReason]
    FAILURE_REASON_NOT_MOVABLE: _ClassVar[FailureReason]
    FAILURE_REASON_NOT_A_SURFACE: _ClassVar[FailureReason]
    FAILURE_REASON_UNEVEN_TOP: _ClassVar[FailureReason]
    FAILURE_REASON_SAME_OBJECT: _ClassVar[FailureReason]
    FAILURE_REASON_INVALID_STATE: _ClassVar[FailureReason]
    FAILURE_REASON_NOT_CLIMBABLE: _ClassVar[FailureReason]
    FAILURE_REASON_NOT_CLEANABLE: _ClassVar[FailureReason]
    FAILURE_REASON_NOT_APPLICABLE: _ClassVar[FailureReason]
    FAILURE_REASON_NOT_STICKABLE: _ClassVar[FailureReason]
    FAILURE_REASON_NOT_A_WALL: _ClassVar[FailureReason]
    FAILURE_REASON_NO_PUSH_TARGET: _ClassVar[FailureReason]
    FAILURE_REASON_HAND_FULL: _ClassVar[FailureReason]
    FAILURE_REASON_NOT_HELD: _ClassVar[FailureReason]
    FAILURE_REASON_ALREADY_HELD: _ClassVar[FailureReason]
    FAILURE_REASON_TOO_FAR: _ClassVar[FailureReason]
    FAILURE_REASON_TOO_HIGH: _ClassVar[FailureReason]
    FAILURE_REASON_TOO_LOW: _ClassVar[FailureReason]
    FAILURE_REASON_ON_STOOL: _ClassVar[FailureReason]
    FAILURE_REASON_STANDING_ON_IT: _ClassVar[FailureReason]
    FAILURE_REASON_NOT_ON_STOOL: _ClassVar[FailureReason]
    FAILURE_REASON_ALREADY_ON_STOOL: _ClassVar[FailureReason]
    FAILURE_REASON_STOOL_NOT_ON_FLOOR: _ClassVar[FailureReason]
    FAILURE_REASON_CONTAINER_CLOSED: _ClassVar[FailureReason]
    FAILURE_REASON_DOOR_CLOSED: _ClassVar[FailureReason]
    FAILURE_REASON_TARGET_TOO_SMALL: _ClassVar[FailureReason]
    FAILURE_REASON_NO_FREE_SPOT: _ClassVar[FailureReason]
    FAILURE_REASON_NO_ROOM_TO_DROP: _ClassVar[FailureReason]
    FAILURE_REASON_TARGET_RESTS_ON_OBJECT: _ClassVar[FailureReason]
    FAILURE_REASON_ALREADY_IN_STATE: _ClassVar[FailureReason]
    FAILURE_REASON_NO_CLEANER: _ClassVar[FailureReason]
    FAILURE_REASON_ALREADY_CLEAN: _ClassVar[FailureReason]
    FAILURE_REASON_ALREADY_STICKY: _ClassVar[FailureReason]
    FAILURE_REASON_NOT_STICKY: _ClassVar[FailureReason]
    FAILURE_REASON_ALREADY_STUCK: _ClassVar[FailureReason]
    FAILURE_REASON_BLOCKED: _ClassVar[FailureReason]
RELATION_UNSPECIFIED: Relation
RELATION_CLOSE: Relation
RELATION_INSIDE: Relation
RELATION_ON: Relation
RELATION_STUCK: Relation
TARGET_STATE_UNSPECIFIED: TargetState
TARGET_STATE_OPEN: TargetState
TARGET_STATE_CLOSE: TargetState
TARGET_STATE_ON: TargetState
TARGET_STATE_OFF: TargetState
FAILURE_REASON_UNSPECIFIED: FailureReason
FAILURE_REASON_NOT_MOVABLE: FailureReason
FAILURE_REASON_NOT_A_SURFACE: FailureReason
FAILURE_REASON_UNEVEN_TOP: FailureReason
FAILURE_REASON_SAME_OBJECT: FailureReason
FAILURE_REASON_INVALID_STATE: FailureReason
FAILURE_REASON_NOT_CLIMBABLE: FailureReason
FAILURE_REASON_NOT_CLEANABLE: FailureReason
FAILURE_REASON_NOT_APPLICABLE: FailureReason
FAILURE_REASON_NOT_STICKABLE: FailureReason
FAILURE_REASON_NOT_A_WALL: FailureReason
FAILURE_REASON_NO_PUSH_TARGET: FailureReason
FAILURE_REASON_HAND_FULL: FailureReason
FAILURE_REASON_NOT_HELD: FailureReason
FAILURE_REASON_ALREADY_HELD: FailureReason
FAILURE_REASON_TOO_FAR: FailureReason
FAILURE_REASON_TOO_HIGH: FailureReason
FAILURE_REASON_TOO_LOW: FailureReason
FAILURE_REASON_ON_STOOL: FailureReason
FAILURE_REASON_STANDING_ON_IT: FailureReason
FAILURE_REASON_NOT_ON_STOOL: FailureReason
FAILURE_REASON_ALREADY_ON_STOOL: FailureReason
FAILURE_REASON_STOOL_NOT_ON_FLOOR: FailureReason
FAILURE_REASON_CONTAINER_CLOSED: FailureReason
FAILURE_REASON_DOOR_CLOSED: FailureReason
FAILURE_REASON_TARGET_TOO_SMALL: FailureReason
FAILURE_REASON_NO_FREE_SPOT: FailureReason
FAILURE_REASON_NO_ROOM_TO_DROP: FailureReason
FAILURE_REASON_TARGET_RESTS_ON_OBJECT: FailureReason
FAILURE_REASON_ALREADY_IN_STATE: FailureReason
FAILURE_REASON_NO_CLEANER: FailureReason
FAILURE_REASON_ALREADY_CLEAN: FailureReason
FAILURE_REASON_ALREADY_STICKY: FailureReason
FAILURE_REASON_NOT_STICKY: FailureReason
FAILURE_REASON_ALREADY_STUCK: FailureReason
FAILURE_REASON_BLOCKED: FailureReason

class SceneGraph(_message.Message):
    __slots__ = ("state_bits", "sizes", "positions", "orientations", "edge_from", "edge_to", "edge_relation")
    STATE_BITS_FIELD_NUMBER: _ClassVar[int]
    SIZES_FIELD_NUMBER: _ClassVar[int]
    POSITIONS_FIELD_NUMBER: _ClassVar[int]
    ORIENTATIONS_FIELD_NUMBER: _ClassVar[int]
    EDGE_FROM_FIELD_NUMBER: _ClassVar[int]
    EDGE_TO_FIELD_NUMBER: _ClassVar[int]
    EDGE_RELATION_FIELD_NUMBER: _ClassVar[int]
    state_bits: _containers.RepeatedScalarFieldContainer[int]
    sizes: _containers.RepeatedScalarFieldContainer[float]
    positions: _containers.RepeatedScalarFieldContainer[float]
    orientations: _containers.RepeatedScalarFieldContainer[float]
    edge_from: _containers.RepeatedScalarFieldContainer[int]
    edge_to: _containers.RepeatedScalarFieldContainer[int]
    edge_relation: _containers.RepeatedScalarFieldContainer[Relation]
    def __init__(self, state_bits: _Optional[_Iterable[int]] = ..., sizes: _Optional[_Iterable[float]] = ..., positions: _Optional[_Iterable[float]] = ..., orientations: _Optional[_Iterable[float]] = ..., edge_from: _Optional[_Iterable[int]] = ..., edge_to: _Optional[_Iterable[int]] = ..., edge_relation: _Optional[_Iterable[_Union[Relation, str]]] = ...) -> None: ...

class ActionRef(_message.Message):
    __slots__ = ("id", "text")
    ID_FIELD_NUMBER: _ClassVar[int]
    TEXT_FIELD_NUMBER: _ClassVar[int]
    id: int
    text: str
    def __init__(self, id: _Optional[int] = ..., text: _Optional[str] = ...) -> None: ...

class ActionInfo(_message.Message):
    __slots__ = ("id", "name", "object", "target", "state", "text")
    ID_FIELD_NUMBER: _ClassVar[int]
    NAME_FIELD_NUMBER: _ClassVar[int]
    OBJECT_FIELD_NUMBER: _ClassVar[int]
    TARGET_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    TEXT_FIELD_NUMBER: _ClassVar[int]
    id: int
    name: str
    object: str
    target: str
    state: TargetState
    text: str
    def __init__(self, id: _Optional[int] = ..., name: _Optional[str] = ..., object: _Optional[str] = ..., target: _Optional[str] = ..., state: _Optional[_Union[TargetState, str]] = ..., text: _Optional[str] = ...) -> None: ...

class Outcome(_message.Message):
    __slots__ = ("action_id", "action_text", "ok", "failure", "failure_code", "failure_message", "settle_ticks", "still", "escaped")
    ACTION_ID_FIELD_NUMBER: _ClassVar[int]
    ACTION_TEXT_FIELD_NUMBER: _ClassVar[int]
    OK_FIELD_NUMBER: _ClassVar[int]
    FAILURE_FIELD_NUMBER: _ClassVar[int]
    FAILURE_CODE_FIELD_NUMBER: _ClassVar[int]
    FAILURE_MESSAGE_FIELD_NUMBER: _ClassVar[int]
    SETTLE_TICKS_FIELD_NUMBER: _ClassVar[int]
    STILL_FIELD_NUMBER: _ClassVar[int]
    ESCAPED_FIELD_NUMBER: _ClassVar[int]
    action_id: int
    action_text: str
    ok: bool
    failure: FailureReason
    failure_code: str
    failure_message: str
    settle_ticks: int
    still: bool
    escaped: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, action_id: _Optional[int] = ..., action_text: _Optional[str] = ..., ok: _Optional[bool] = ..., failure: _Optional[_Union[FailureReason, str]] = ..., failure_code: _Optional[str] = ..., failure_message: _Optional[str] = ..., settle_ticks: _Optional[int] = ..., still: _Optional[bool] = ..., escaped: _Optional[_Iterable[str]] = ...) -> None: ...

class Mismatch(_message.Message):
    __slots__ = ("object", "message", "reference")
    OBJECT_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    REFERENCE_FIELD_NUMBER: _ClassVar[int]
    object: str
    message: str
    reference: str
    def __init__(self, object: _Optional[str] = ..., message: _Optional[str] = ..., reference: _Optional[str] = ...) -> None: ...

class GoalStatus(_message.Message):
    __slots__ = ("reached", "mismatches", "task_objects", "unmet_facts")
    REACHED_FIELD_NUMBER: _ClassVar[int]
    MISMATCHES_FIELD_NUMBER: _ClassVar[int]
    TASK_OBJECTS_FIELD_NUMBER: _ClassVar[int]
    UNMET_FACTS_FIELD_NUMBER: _ClassVar[int]
    reached: bool
    mismatches: _containers.RepeatedCompositeFieldContainer[Mismatch]
    task_objects: _containers.RepeatedScalarFieldContainer[str]
    unmet_facts: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, reached: _Optional[bool] = ..., mismatches: _Optional[_Iterable[_Union[Mismatch, _Mapping]]] = ..., task_objects: _Optional[_Iterable[str]] = ..., unmet_facts: _Optional[_Iterable[str]] = ...) -> None: ...
