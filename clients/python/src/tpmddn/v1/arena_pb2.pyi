from tpmddn.v1 import common_pb2 as _common_pb2
from tpmddn.v1 import episodes_pb2 as _episodes_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class EvaluationState(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    EVALUATION_STATE_UNSPECIFIED: _ClassVar[EvaluationState]
    EVALUATION_STATE_RUNNING: _ClassVar[EvaluationState]
    EVALUATION_STATE_DONE: _ClassVar[EvaluationState]
EVALUATION_STATE_UNSPECIFIED: EvaluationState
EVALUATION_STATE_RUNNING: EvaluationState
EVALUATION_STATE_DONE: EvaluationState

class CancelEvaluationRequest(_message.Message):
    __slots__ = ("evaluation_id",)
    EVALUATION_ID_FIELD_NUMBER: _ClassVar[int]
    evaluation_id: str
    def __init__(self, evaluation_id: _Optional[str] = ...) -> None: ...

class StartEvaluationRequest(_message.Message):
    __slots__ = ("phase", "split", "episode_ids", "agent_name", "concurrency", "run_length")
    PHASE_FIELD_NUMBER: _ClassVar[int]
    SPLIT_FIELD_NUMBER: _ClassVar[int]
    EPISODE_IDS_FIELD_NUMBER: _ClassVar[int]
    AGENT_NAME_FIELD_NUMBER: _ClassVar[int]
    CONCURRENCY_FIELD_NUMBER: _ClassVar[int]
    RUN_LENGTH_FIELD_NUMBER: _ClassVar[int]
    phase: str
    split: str
    episode_ids: _containers.RepeatedScalarFieldContainer[str]
    agent_name: str
    concurrency: int
    run_length: bool
    def __init__(self, phase: _Optional[str] = ..., split: _Optional[str] = ..., episode_ids: _Optional[_Iterable[str]] = ..., agent_name: _Optional[str] = ..., concurrency: _Optional[int] = ..., run_length: _Optional[bool] = ...) -> None: ...

class Evaluation(_message.Message):
    __slots__ = ("evaluation_id", "participant", "agent_name", "phase", "split", "state", "episodes_total", "episodes_done", "metrics", "sensors")
    EVALUATION_ID_FIELD_NUMBER: _ClassVar[int]
    PARTICIPANT_FIELD_NUMBER: _ClassVar[int]
    AGENT_NAME_FIELD_NUMBER: _ClassVar[int]
    PHASE_FIELD_NUMBER: _ClassVar[int]
    SPLIT_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    EPISODES_TOTAL_FIELD_NUMBER: _ClassVar[int]
    EPISODES_DONE_FIELD_NUMBER: _ClassVar[int]
    METRICS_FIELD_NUMBER: _ClassVar[int]
    SENSORS_FIELD_NUMBER: _ClassVar[int]
    evaluation_id: str
    participant: str
    agent_name: str
    phase: str
    split: str
    state: EvaluationState
    episodes_total: int
    episodes_done: int
    metrics: _episodes_pb2.Metrics
    sensors: SensorSpec
    def __init__(self, evaluation_id: _Optional[str] = ..., participant: _Optional[str] = ..., agent_name: _Optional[str] = ..., phase: _Optional[str] = ..., split: _Optional[str] = ..., state: _Optional[_Union[EvaluationState, str]] = ..., episodes_total: _Optional[int] = ..., episodes_done: _Optional[int] = ..., metrics: _Optional[_Union[_episodes_pb2.Metrics, _Mapping]] = ..., sensors: _Optional[_Union[SensorSpec, _Mapping]] = ...) -> None: ...

class GetEvaluationRequest(_message.Message):
    __slots__ = ("evaluation_id",)
    EVALUATION_ID_FIELD_NUMBER: _ClassVar[int]
    evaluation_id: str
    def __init__(self, evaluation_id: _Optional[str] = ...) -> None: ...

class SensorSpec(_message.Message):
    __slots__ = ("width", "height", "intrinsics", "camera_height_m", "radius_m", "move_step_m", "rotate_step_deg", "look_step_deg", "min_horizon_deg", "max_horizon_deg", "panorama_views", "semantic", "step_deadline_ms", "resume_grace_ms", "success_distance_m", "max_message_bytes", "hfov_deg", "run_length")
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    INTRINSICS_FIELD_NUMBER: _ClassVar[int]
    CAMERA_HEIGHT_M_FIELD_NUMBER: _ClassVar[int]
    RADIUS_M_FIELD_NUMBER: _ClassVar[int]
    MOVE_STEP_M_FIELD_NUMBER: _ClassVar[int]
    ROTATE_STEP_DEG_FIELD_NUMBER: _ClassVar[int]
    LOOK_STEP_DEG_FIELD_NUMBER: _ClassVar[int]
    MIN_HORIZON_DEG_FIELD_NUMBER: _ClassVar[int]
    MAX_HORIZON_DEG_FIELD_NUMBER: _ClassVar[int]
    PANORAMA_VIEWS_FIELD_NUMBER: _ClassVar[int]
    SEMANTIC_FIELD_NUMBER: _ClassVar[int]
    STEP_DEADLINE_MS_FIELD_NUMBER: _ClassVar[int]
    RESUME_GRACE_MS_FIELD_NUMBER: _ClassVar[int]
    SUCCESS_DISTANCE_M_FIELD_NUMBER: _ClassVar[int]
    MAX_MESSAGE_BYTES_FIELD_NUMBER: _ClassVar[int]
    HFOV_DEG_FIELD_NUMBER: _ClassVar[int]
    RUN_LENGTH_FIELD_NUMBER: _ClassVar[int]
    width: int
    height: int
    intrinsics: _common_pb2.Intrinsics
    camera_height_m: float
    radius_m: float
    move_step_m: float
    rotate_step_deg: float
    look_step_deg: float
    min_horizon_deg: float
    max_horizon_deg: float
    panorama_views: int
    semantic: bool
    step_deadline_ms: int
    resume_grace_ms: int
    success_distance_m: float
    max_message_bytes: int
    hfov_deg: float
    run_length: bool
    def __init__(self, width: _Optional[int] = ..., height: _Optional[int] = ..., intrinsics: _Optional[_Union[_common_pb2.Intrinsics, _Mapping]] = ..., camera_height_m: _Optional[float] = ..., radius_m: _Optional[float] = ..., move_step_m: _Optional[float] = ..., rotate_step_deg: _Optional[float] = ..., look_step_deg: _Optional[float] = ..., min_horizon_deg: _Optional[float] = ..., max_horizon_deg: _Optional[float] = ..., panorama_views: _Optional[int] = ..., semantic: _Optional[bool] = ..., step_deadline_ms: _Optional[int] = ..., resume_grace_ms: _Optional[int] = ..., success_distance_m: _Optional[float] = ..., max_message_bytes: _Optional[int] = ..., hfov_deg: _Optional[float] = ..., run_length: _Optional[bool] = ...) -> None: ...

class ArenaPose(_message.Message):
    __slots__ = ("x", "z", "yaw_deg", "horizon_deg")
    X_FIELD_NUMBER: _ClassVar[int]
    Z_FIELD_NUMBER: _ClassVar[int]
    YAW_DEG_FIELD_NUMBER: _ClassVar[int]
    HORIZON_DEG_FIELD_NUMBER: _ClassVar[int]
    x: float
    z: float
    yaw_deg: float
    horizon_deg: float
    def __init__(self, x: _Optional[float] = ..., z: _Optional[float] = ..., yaw_deg: _Optional[float] = ..., horizon_deg: _Optional[float] = ...) -> None: ...

class View(_message.Message):
    __slots__ = ("rgb", "depth_m", "instance", "instance_types", "start_from_camera", "pose", "rgb_runs", "depth_runs", "instance_runs")
    class InstanceTypesEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: int
        value: str
        def __init__(self, key: _Optional[int] = ..., value: _Optional[str] = ...) -> None: ...
    RGB_FIELD_NUMBER: _ClassVar[int]
    DEPTH_M_FIELD_NUMBER: _ClassVar[int]
    INSTANCE_FIELD_NUMBER: _ClassVar[int]
    INSTANCE_TYPES_FIELD_NUMBER: _ClassVar[int]
    START_FROM_CAMERA_FIELD_NUMBER: _ClassVar[int]
    POSE_FIELD_NUMBER: _ClassVar[int]
    RGB_RUNS_FIELD_NUMBER: _ClassVar[int]
    DEPTH_RUNS_FIELD_NUMBER: _ClassVar[int]
    INSTANCE_RUNS_FIELD_NUMBER: _ClassVar[int]
    rgb: bytes
    depth_m: bytes
    instance: bytes
    instance_types: _containers.ScalarMap[int, str]
    start_from_camera: _containers.RepeatedScalarFieldContainer[float]
    pose: ArenaPose
    rgb_runs: bytes
    depth_runs: bytes
    instance_runs: bytes
    def __init__(self, rgb: _Optional[bytes] = ..., depth_m: _Optional[bytes] = ..., instance: _Optional[bytes] = ..., instance_types: _Optional[_Mapping[int, str]] = ..., start_from_camera: _Optional[_Iterable[float]] = ..., pose: _Optional[_Union[ArenaPose, _Mapping]] = ..., rgb_runs: _Optional[bytes] = ..., depth_runs: _Optional[bytes] = ..., instance_runs: _Optional[bytes] = ...) -> None: ...

class EpisodeBegin(_message.Message):
    __slots__ = ("episode_id", "index", "instruction", "max_steps")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    INDEX_FIELD_NUMBER: _ClassVar[int]
    INSTRUCTION_FIELD_NUMBER: _ClassVar[int]
    MAX_STEPS_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    index: int
    instruction: str
    max_steps: int
    def __init__(self, episode_id: _Optional[str] = ..., index: _Optional[int] = ..., instruction: _Optional[str] = ..., max_steps: _Optional[int] = ...) -> None: ...

class Observation(_message.Message):
    __slots__ = ("episode_id", "step", "view", "last_action", "last_feedback")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    VIEW_FIELD_NUMBER: _ClassVar[int]
    LAST_ACTION_FIELD_NUMBER: _ClassVar[int]
    LAST_FEEDBACK_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    step: int
    view: View
    last_action: _common_pb2.Action
    last_feedback: _common_pb2.ActionFeedback
    def __init__(self, episode_id: _Optional[str] = ..., step: _Optional[int] = ..., view: _Optional[_Union[View, _Mapping]] = ..., last_action: _Optional[_Union[_common_pb2.Action, str]] = ..., last_feedback: _Optional[_Union[_common_pb2.ActionFeedback, str]] = ...) -> None: ...

class Panorama(_message.Message):
    __slots__ = ("episode_id", "step", "views")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    VIEWS_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    step: int
    views: _containers.RepeatedCompositeFieldContainer[View]
    def __init__(self, episode_id: _Optional[str] = ..., step: _Optional[int] = ..., views: _Optional[_Iterable[_Union[View, _Mapping]]] = ...) -> None: ...

class EpisodeEnd(_message.Message):
    __slots__ = ("episode_id", "record")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    RECORD_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    record: _episodes_pb2.EpisodeRecord
    def __init__(self, episode_id: _Optional[str] = ..., record: _Optional[_Union[_episodes_pb2.EpisodeRecord, _Mapping]] = ...) -> None: ...

class EvaluationEnd(_message.Message):
    __slots__ = ("evaluation",)
    EVALUATION_FIELD_NUMBER: _ClassVar[int]
    evaluation: Evaluation
    def __init__(self, evaluation: _Optional[_Union[Evaluation, _Mapping]] = ...) -> None: ...

class ArenaMessage(_message.Message):
    __slots__ = ("begin", "observation", "panorama", "end", "evaluation_end")
    BEGIN_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    PANORAMA_FIELD_NUMBER: _ClassVar[int]
    END_FIELD_NUMBER: _ClassVar[int]
    EVALUATION_END_FIELD_NUMBER: _ClassVar[int]
    begin: EpisodeBegin
    observation: Observation
    panorama: Panorama
    end: EpisodeEnd
    evaluation_end: EvaluationEnd
    def __init__(self, begin: _Optional[_Union[EpisodeBegin, _Mapping]] = ..., observation: _Optional[_Union[Observation, _Mapping]] = ..., panorama: _Optional[_Union[Panorama, _Mapping]] = ..., end: _Optional[_Union[EpisodeEnd, _Mapping]] = ..., evaluation_end: _Optional[_Union[EvaluationEnd, _Mapping]] = ...) -> None: ...

class Attach(_message.Message):
    __slots__ = ("evaluation_id",)
    EVALUATION_ID_FIELD_NUMBER: _ClassVar[int]
    evaluation_id: str
    def __init__(self, evaluation_id: _Optional[str] = ...) -> None: ...

class AgentAction(_message.Message):
    __slots__ = ("episode_id", "step", "action", "subtask_index", "give_up")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    ACTION_FIELD_NUMBER: _ClassVar[int]
    SUBTASK_INDEX_FIELD_NUMBER: _ClassVar[int]
    GIVE_UP_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    step: int
    action: _common_pb2.Action
    subtask_index: int
    give_up: bool
    def __init__(self, episode_id: _Optional[str] = ..., step: _Optional[int] = ..., action: _Optional[_Union[_common_pb2.Action, str]] = ..., subtask_index: _Optional[int] = ..., give_up: _Optional[bool] = ...) -> None: ...

class LookAround(_message.Message):
    __slots__ = ("episode_id", "step")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    step: int
    def __init__(self, episode_id: _Optional[str] = ..., step: _Optional[int] = ...) -> None: ...

class AgentMessage(_message.Message):
    __slots__ = ("attach", "action", "look_around")
    ATTACH_FIELD_NUMBER: _ClassVar[int]
    ACTION_FIELD_NUMBER: _ClassVar[int]
    LOOK_AROUND_FIELD_NUMBER: _ClassVar[int]
    attach: Attach
    action: AgentAction
    look_around: LookAround
    def __init__(self, attach: _Optional[_Union[Attach, _Mapping]] = ..., action: _Optional[_Union[AgentAction, _Mapping]] = ..., look_around: _Optional[_Union[LookAround, _Mapping]] = ...) -> None: ...
