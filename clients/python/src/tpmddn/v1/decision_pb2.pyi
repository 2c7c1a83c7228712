from tpmddn.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class EpisodeContext(_message.Message):
    __slots__ = ("instruction", "subtasks", "status", "target_memory", "object_memory", "pose", "step", "max_steps")
    INSTRUCTION_FIELD_NUMBER: _ClassVar[int]
    SUBTASKS_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    TARGET_MEMORY_FIELD_NUMBER: _ClassVar[int]
    OBJECT_MEMORY_FIELD_NUMBER: _ClassVar[int]
    POSE_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    MAX_STEPS_FIELD_NUMBER: _ClassVar[int]
    instruction: str
    subtasks: _containers.RepeatedCompositeFieldContainer[_common_pb2.Subtask]
    status: _containers.RepeatedScalarFieldContainer[bool]
    target_memory: _containers.RepeatedCompositeFieldContainer[_common_pb2.TargetMemoryEntry]
    object_memory: _containers.RepeatedCompositeFieldContainer[_common_pb2.ObjectMemoryEntry]
    pose: _common_pb2.AgentPose
    step: int
    max_steps: int
    def __init__(self, instruction: _Optional[str] = ..., subtasks: _Optional[_Iterable[_Union[_common_pb2.Subtask, _Mapping]]] = ..., status: _Optional[_Iterable[bool]] = ..., target_memory: _Optional[_Iterable[_Union[_common_pb2.TargetMemoryEntry, _Mapping]]] = ..., object_memory: _Optional[_Iterable[_Union[_common_pb2.ObjectMemoryEntry, _Mapping]]] = ..., pose: _Optional[_Union[_common_pb2.AgentPose, _Mapping]] = ..., step: _Optional[int] = ..., max_steps: _Optional[int] = ...) -> None: ...

class BreakRequest(_message.Message):
    __slots__ = ("episode_id", "instruction", "reasoner")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    INSTRUCTION_FIELD_NUMBER: _ClassVar[int]
    REASONER_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    instruction: str
    reasoner: _common_pb2.ReasonerSpec
    def __init__(self, episode_id: _Optional[str] = ..., instruction: _Optional[str] = ..., reasoner: _Optional[_Union[_common_pb2.ReasonerSpec, _Mapping]] = ...) -> None: ...

class BreakResponse(_message.Message):
    __slots__ = ("subtasks", "status", "usage")
    SUBTASKS_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    USAGE_FIELD_NUMBER: _ClassVar[int]
    subtasks: _containers.RepeatedCompositeFieldContainer[_common_pb2.Subtask]
    status: _containers.RepeatedScalarFieldContainer[bool]
    usage: _common_pb2.ReasonerUsage
    def __init__(self, subtasks: _Optional[_Iterable[_Union[_common_pb2.Subtask, _Mapping]]] = ..., status: _Optional[_Iterable[bool]] = ..., usage: _Optional[_Union[_common_pb2.ReasonerUsage, _Mapping]] = ...) -> None: ...

class Exclusion(_message.Message):
    __slots__ = ("object_class", "object_id", "position", "radius_m", "failures")
    OBJECT_CLASS_FIELD_NUMBER: _ClassVar[int]
    OBJECT_ID_FIELD_NUMBER: _ClassVar[int]
    POSITION_FIELD_NUMBER: _ClassVar[int]
    RADIUS_M_FIELD_NUMBER: _ClassVar[int]
    FAILURES_FIELD_NUMBER: _ClassVar[int]
    object_class: str
    object_id: int
    position: _common_pb2.PointXZ
    radius_m: float
    failures: int
    def __init__(self, object_class: _Optional[str] = ..., object_id: _Optional[int] = ..., position: _Optional[_Union[_common_pb2.PointXZ, _Mapping]] = ..., radius_m: _Optional[float] = ..., failures: _Optional[int] = ...) -> None: ...

class LocateRequest(_message.Message):
    __slots__ = ("episode_id", "reasoner", "context", "do_not_select")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    REASONER_FIELD_NUMBER: _ClassVar[int]
    CONTEXT_FIELD_NUMBER: _ClassVar[int]
    DO_NOT_SELECT_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    reasoner: _common_pb2.ReasonerSpec
    context: EpisodeContext
    do_not_select: _containers.RepeatedCompositeFieldContainer[Exclusion]
    def __init__(self, episode_id: _Optional[str] = ..., reasoner: _Optional[_Union[_common_pb2.ReasonerSpec, _Mapping]] = ..., context: _Optional[_Union[EpisodeContext, _Mapping]] = ..., do_not_select: _Optional[_Iterable[_Union[Exclusion, _Mapping]]] = ...) -> None: ...

class LocateTarget(_message.Message):
    __slots__ = ("object_class", "object_id", "position")
    OBJECT_CLASS_FIELD_NUMBER: _ClassVar[int]
    OBJECT_ID_FIELD_NUMBER: _ClassVar[int]
    POSITION_FIELD_NUMBER: _ClassVar[int]
    object_class: str
    object_id: int
    position: _common_pb2.PointXZ
    def __init__(self, object_class: _Optional[str] = ..., object_id: _Optional[int] = ..., position: _Optional[_Union[_common_pb2.PointXZ, _Mapping]] = ...) -> None: ...

class ExploreDirection(_message.Message):
    __slots__ = ("yaw_deg", "position")
    YAW_DEG_FIELD_NUMBER: _ClassVar[int]
    POSITION_FIELD_NUMBER: _ClassVar[int]
    yaw_deg: float
    position: _common_pb2.PointXZ
    def __init__(self, yaw_deg: _Optional[float] = ..., position: _Optional[_Union[_common_pb2.PointXZ, _Mapping]] = ...) -> None: ...

class LocateResponse(_message.Message):
    __slots__ = ("subtask_index", "target", "explore", "reason", "usage")
    SUBTASK_INDEX_FIELD_NUMBER: _ClassVar[int]
    TARGET_FIELD_NUMBER: _ClassVar[int]
    EXPLORE_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    USAGE_FIELD_NUMBER: _ClassVar[int]
    subtask_index: int
    target: LocateTarget
    explore: ExploreDirection
    reason: str
    usage: _common_pb2.ReasonerUsage
    def __init__(self, subtask_index: _Optional[int] = ..., target: _Optional[_Union[LocateTarget, _Mapping]] = ..., explore: _Optional[_Union[ExploreDirection, _Mapping]] = ..., reason: _Optional[str] = ..., usage: _Optional[_Union[_common_pb2.ReasonerUsage, _Mapping]] = ...) -> None: ...

class StatusRequest(_message.Message):
    __slots__ = ("episode_id", "reasoner", "context", "frame", "success_distance_m")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    REASONER_FIELD_NUMBER: _ClassVar[int]
    CONTEXT_FIELD_NUMBER: _ClassVar[int]
    FRAME_FIELD_NUMBER: _ClassVar[int]
    SUCCESS_DISTANCE_M_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    reasoner: _common_pb2.ReasonerSpec
    context: EpisodeContext
    frame: _common_pb2.Frame
    success_distance_m: float
    def __init__(self, episode_id: _Optional[str] = ..., reasoner: _Optional[_Union[_common_pb2.ReasonerSpec, _Mapping]] = ..., context: _Optional[_Union[EpisodeContext, _Mapping]] = ..., frame: _Optional[_Union[_common_pb2.Frame, _Mapping]] = ..., success_distance_m: _Optional[float] = ...) -> None: ...

class StatusResponse(_message.Message):
    __slots__ = ("completed_subtask", "reason", "status", "usage")
    COMPLETED_SUBTASK_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    USAGE_FIELD_NUMBER: _ClassVar[int]
    completed_subtask: int
    reason: str
    status: _containers.RepeatedScalarFieldContainer[bool]
    usage: _common_pb2.ReasonerUsage
    def __init__(self, completed_subtask: _Optional[int] = ..., reason: _Optional[str] = ..., status: _Optional[_Iterable[bool]] = ..., usage: _Optional[_Union[_common_pb2.ReasonerUsage, _Mapping]] = ...) -> None: ...
