import datetime

from google.protobuf import timestamp_pb2 as _timestamp_pb2
from tpmddn.v1 import common_pb2 as _common_pb2
from tpmddn.v1 import planner_pb2 as _planner_pb2
from tpmddn.v1 import simulator_pb2 as _simulator_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class RunState(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    RUN_STATE_UNSPECIFIED: _ClassVar[RunState]
    RUN_STATE_QUEUED: _ClassVar[RunState]
    RUN_STATE_RUNNING: _ClassVar[RunState]
    RUN_STATE_SUCCEEDED: _ClassVar[RunState]
    RUN_STATE_FAILED: _ClassVar[RunState]
    RUN_STATE_CANCELLED: _ClassVar[RunState]
    RUN_STATE_DEGRADED: _ClassVar[RunState]

class StopReason(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    STOP_REASON_UNSPECIFIED: _ClassVar[StopReason]
    STOP_REASON_ALL_DONE: _ClassVar[StopReason]
    STOP_REASON_MAX_STEPS: _ClassVar[StopReason]
    STOP_REASON_GAVE_UP: _ClassVar[StopReason]
    STOP_REASON_ERROR: _ClassVar[StopReason]
    STOP_REASON_CANCELLED: _ClassVar[StopReason]
    STOP_REASON_TIMED_OUT: _ClassVar[StopReason]

class Tempo(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    TEMPO_UNSPECIFIED: _ClassVar[Tempo]
    TEMPO_SLOW: _ClassVar[Tempo]
    TEMPO_FAST: _ClassVar[Tempo]
RUN_STATE_UNSPECIFIED: RunState
RUN_STATE_QUEUED: RunState
RUN_STATE_RUNNING: RunState
RUN_STATE_SUCCEEDED: RunState
RUN_STATE_FAILED: RunState
RUN_STATE_CANCELLED: RunState
RUN_STATE_DEGRADED: RunState
STOP_REASON_UNSPECIFIED: StopReason
STOP_REASON_ALL_DONE: StopReason
STOP_REASON_MAX_STEPS: StopReason
STOP_REASON_GAVE_UP: StopReason
STOP_REASON_ERROR: StopReason
STOP_REASON_CANCELLED: StopReason
STOP_REASON_TIMED_OUT: StopReason
TEMPO_UNSPECIFIED: Tempo
TEMPO_SLOW: Tempo
TEMPO_FAST: Tempo

class DatasetSelection(_message.Message):
    __slots__ = ("split", "episode_ids", "limit")
    SPLIT_FIELD_NUMBER: _ClassVar[int]
    EPISODE_IDS_FIELD_NUMBER: _ClassVar[int]
    LIMIT_FIELD_NUMBER: _ClassVar[int]
    split: str
    episode_ids: _containers.RepeatedScalarFieldContainer[str]
    limit: int
    def __init__(self, split: _Optional[str] = ..., episode_ids: _Optional[_Iterable[str]] = ..., limit: _Optional[int] = ...) -> None: ...

class SubtaskGoal(_message.Message):
    __slots__ = ("text", "object_types")
    TEXT_FIELD_NUMBER: _ClassVar[int]
    OBJECT_TYPES_FIELD_NUMBER: _ClassVar[int]
    text: str
    object_types: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, text: _Optional[str] = ..., object_types: _Optional[_Iterable[str]] = ...) -> None: ...

class CustomEpisode(_message.Message):
    __slots__ = ("instruction", "scene", "start_pose", "start_seed", "goals")
    INSTRUCTION_FIELD_NUMBER: _ClassVar[int]
    SCENE_FIELD_NUMBER: _ClassVar[int]
    START_POSE_FIELD_NUMBER: _ClassVar[int]
    START_SEED_FIELD_NUMBER: _ClassVar[int]
    GOALS_FIELD_NUMBER: _ClassVar[int]
    instruction: str
    scene: _simulator_pb2.SceneSource
    start_pose: _common_pb2.AgentPose
    start_seed: int
    goals: _containers.RepeatedCompositeFieldContainer[SubtaskGoal]
    def __init__(self, instruction: _Optional[str] = ..., scene: _Optional[_Union[_simulator_pb2.SceneSource, _Mapping]] = ..., start_pose: _Optional[_Union[_common_pb2.AgentPose, _Mapping]] = ..., start_seed: _Optional[int] = ..., goals: _Optional[_Iterable[_Union[SubtaskGoal, _Mapping]]] = ...) -> None: ...

class AgentSpec(_message.Message):
    __slots__ = ("method", "reasoner", "segmenter", "planner", "body", "n_tolerance", "policy")
    METHOD_FIELD_NUMBER: _ClassVar[int]
    REASONER_FIELD_NUMBER: _ClassVar[int]
    SEGMENTER_FIELD_NUMBER: _ClassVar[int]
    PLANNER_FIELD_NUMBER: _ClassVar[int]
    BODY_FIELD_NUMBER: _ClassVar[int]
    N_TOLERANCE_FIELD_NUMBER: _ClassVar[int]
    POLICY_FIELD_NUMBER: _ClassVar[int]
    method: str
    reasoner: _common_pb2.ReasonerSpec
    segmenter: str
    planner: _planner_pb2.PlannerSettings
    body: _simulator_pb2.AgentConfig
    n_tolerance: int
    policy: str
    def __init__(self, method: _Optional[str] = ..., reasoner: _Optional[_Union[_common_pb2.ReasonerSpec, _Mapping]] = ..., segmenter: _Optional[str] = ..., planner: _Optional[_Union[_planner_pb2.PlannerSettings, _Mapping]] = ..., body: _Optional[_Union[_simulator_pb2.AgentConfig, _Mapping]] = ..., n_tolerance: _Optional[int] = ..., policy: _Optional[str] = ...) -> None: ...

class SubmitRunRequest(_message.Message):
    __slots__ = ("dataset", "custom", "agent", "max_steps", "success_distance_m", "repeats", "seed", "label", "request_id")
    DATASET_FIELD_NUMBER: _ClassVar[int]
    CUSTOM_FIELD_NUMBER: _ClassVar[int]
    AGENT_FIELD_NUMBER: _ClassVar[int]
    MAX_STEPS_FIELD_NUMBER: _ClassVar[int]
    SUCCESS_DISTANCE_M_FIELD_NUMBER: _ClassVar[int]
    REPEATS_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    LABEL_FIELD_NUMBER: _ClassVar[int]
    REQUEST_ID_FIELD_NUMBER: _ClassVar[int]
    dataset: DatasetSelection
    custom: CustomEpisode
    agent: AgentSpec
    max_steps: int
    success_distance_m: float
    repeats: int
    seed: int
    label: str
    request_id: str
    def __init__(self, dataset: _Optional[_Union[DatasetSelection, _Mapping]] = ..., custom: _Optional[_Union[CustomEpisode, _Mapping]] = ..., agent: _Optional[_Union[AgentSpec, _Mapping]] = ..., max_steps: _Optional[int] = ..., success_distance_m: _Optional[float] = ..., repeats: _Optional[int] = ..., seed: _Optional[int] = ..., label: _Optional[str] = ..., request_id: _Optional[str] = ...) -> None: ...

class Metrics(_message.Message):
    __slots__ = ("episodes", "sr", "isr", "ispl", "stl", "subtasks", "subtasks_found", "mean_episode_s", "usage")
    EPISODES_FIELD_NUMBER: _ClassVar[int]
    SR_FIELD_NUMBER: _ClassVar[int]
    ISR_FIELD_NUMBER: _ClassVar[int]
    ISPL_FIELD_NUMBER: _ClassVar[int]
    STL_FIELD_NUMBER: _ClassVar[int]
    SUBTASKS_FIELD_NUMBER: _ClassVar[int]
    SUBTASKS_FOUND_FIELD_NUMBER: _ClassVar[int]
    MEAN_EPISODE_S_FIELD_NUMBER: _ClassVar[int]
    USAGE_FIELD_NUMBER: _ClassVar[int]
    episodes: int
    sr: float
    isr: float
    ispl: float
    stl: float
    subtasks: int
    subtasks_found: int
    mean_episode_s: float
    usage: _common_pb2.ReasonerUsage
    def __init__(self, episodes: _Optional[int] = ..., sr: _Optional[float] = ..., isr: _Optional[float] = ..., ispl: _Optional[float] = ..., stl: _Optional[float] = ..., subtasks: _Optional[int] = ..., subtasks_found: _Optional[int] = ..., mean_episode_s: _Optional[float] = ..., usage: _Optional[_Union[_common_pb2.ReasonerUsage, _Mapping]] = ...) -> None: ...

class SubtaskResult(_message.Message):
    __slots__ = ("index", "text", "found", "found_step", "found_object", "shortest_path_m", "path_length_m", "spl")
    INDEX_FIELD_NUMBER: _ClassVar[int]
    TEXT_FIELD_NUMBER: _ClassVar[int]
    FOUND_FIELD_NUMBER: _ClassVar[int]
    FOUND_STEP_FIELD_NUMBER: _ClassVar[int]
    FOUND_OBJECT_FIELD_NUMBER: _ClassVar[int]
    SHORTEST_PATH_M_FIELD_NUMBER: _ClassVar[int]
    PATH_LENGTH_M_FIELD_NUMBER: _ClassVar[int]
    SPL_FIELD_NUMBER: _ClassVar[int]
    index: int
    text: str
    found: bool
    found_step: int
    found_object: str
    shortest_path_m: float
    path_length_m: float
    spl: float
    def __init__(self, index: _Optional[int] = ..., text: _Optional[str] = ..., found: _Optional[bool] = ..., found_step: _Optional[int] = ..., found_object: _Optional[str] = ..., shortest_path_m: _Optional[float] = ..., path_length_m: _Optional[float] = ..., spl: _Optional[float] = ...) -> None: ...

class EpisodeRecord(_message.Message):
    __slots__ = ("episode_id", "repeat", "house_id", "instruction", "stop_reason", "success", "steps", "path_length_m", "subtasks", "isr", "ispl", "wall_time_s", "slow_tempo_s", "fast_tempo_s", "usage", "error")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    REPEAT_FIELD_NUMBER: _ClassVar[int]
    HOUSE_ID_FIELD_NUMBER: _ClassVar[int]
    INSTRUCTION_FIELD_NUMBER: _ClassVar[int]
    STOP_REASON_FIELD_NUMBER: _ClassVar[int]
    SUCCESS_FIELD_NUMBER: _ClassVar[int]
    STEPS_FIELD_NUMBER: _ClassVar[int]
    PATH_LENGTH_M_FIELD_NUMBER: _ClassVar[int]
    SUBTASKS_FIELD_NUMBER: _ClassVar[int]
    ISR_FIELD_NUMBER: _ClassVar[int]
    ISPL_FIELD_NUMBER: _ClassVar[int]
    WALL_TIME_S_FIELD_NUMBER: _ClassVar[int]
    SLOW_TEMPO_S_FIELD_NUMBER: _ClassVar[int]
    FAST_TEMPO_S_FIELD_NUMBER: _ClassVar[int]
    USAGE_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    repeat: int
    house_id: str
    instruction: str
    stop_reason: StopReason
    success: bool
    steps: int
    path_length_m: float
    subtasks: _containers.RepeatedCompositeFieldContainer[SubtaskResult]
    isr: float
    ispl: float
    wall_time_s: float
    slow_tempo_s: float
    fast_tempo_s: float
    usage: _common_pb2.ReasonerUsage
    error: _common_pb2.ErrorDetail
    def __init__(self, episode_id: _Optional[str] = ..., repeat: _Optional[int] = ..., house_id: _Optional[str] = ..., instruction: _Optional[str] = ..., stop_reason: _Optional[_Union[StopReason, str]] = ..., success: _Optional[bool] = ..., steps: _Optional[int] = ..., path_length_m: _Optional[float] = ..., subtasks: _Optional[_Iterable[_Union[SubtaskResult, _Mapping]]] = ..., isr: _Optional[float] = ..., ispl: _Optional[float] = ..., wall_time_s: _Optional[float] = ..., slow_tempo_s: _Optional[float] = ..., fast_tempo_s: _Optional[float] = ..., usage: _Optional[_Union[_common_pb2.ReasonerUsage, _Mapping]] = ..., error: _Optional[_Union[_common_pb2.ErrorDetail, _Mapping]] = ...) -> None: ...

class Run(_message.Message):
    __slots__ = ("run_id", "state", "request", "episodes_total", "episodes_done", "metrics", "episodes", "created_at", "started_at", "finished_at", "error", "episodes_failed")
    RUN_ID_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    REQUEST_FIELD_NUMBER: _ClassVar[int]
    EPISODES_TOTAL_FIELD_NUMBER: _ClassVar[int]
    EPISODES_DONE_FIELD_NUMBER: _ClassVar[int]
    METRICS_FIELD_NUMBER: _ClassVar[int]
    EPISODES_FIELD_NUMBER: _ClassVar[int]
    CREATED_AT_FIELD_NUMBER: _ClassVar[int]
    STARTED_AT_FIELD_NUMBER: _ClassVar[int]
    FINISHED_AT_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    EPISODES_FAILED_FIELD_NUMBER: _ClassVar[int]
    run_id: str
    state: RunState
    request: SubmitRunRequest
    episodes_total: int
    episodes_done: int
    metrics: Metrics
    episodes: _containers.RepeatedCompositeFieldContainer[EpisodeRecord]
    created_at: _timestamp_pb2.Timestamp
    started_at: _timestamp_pb2.Timestamp
    finished_at: _timestamp_pb2.Timestamp
    error: _common_pb2.ErrorDetail
    episodes_failed: int
    def __init__(self, run_id: _Optional[str] = ..., state: _Optional[_Union[RunState, str]] = ..., request: _Optional[_Union[SubmitRunRequest, _Mapping]] = ..., episodes_total: _Optional[int] = ..., episodes_done: _Optional[int] = ..., metrics: _Optional[_Union[Metrics, _Mapping]] = ..., episodes: _Optional[_Iterable[_Union[EpisodeRecord, _Mapping]]] = ..., created_at: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., started_at: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., finished_at: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., error: _Optional[_Union[_common_pb2.ErrorDetail, _Mapping]] = ..., episodes_failed: _Optional[int] = ...) -> None: ...

class ListRunsRequest(_message.Message):
    __slots__ = ("states", "page_size", "page_token")
    STATES_FIELD_NUMBER: _ClassVar[int]
    PAGE_SIZE_FIELD_NUMBER: _ClassVar[int]
    PAGE_TOKEN_FIELD_NUMBER: _ClassVar[int]
    states: _containers.RepeatedScalarFieldContainer[RunState]
    page_size: int
    page_token: str
    def __init__(self, states: _Optional[_Iterable[_Union[RunState, str]]] = ..., page_size: _Optional[int] = ..., page_token: _Optional[str] = ...) -> None: ...

class ListRunsResponse(_message.Message):
    __slots__ = ("runs", "next_page_token")
    RUNS_FIELD_NUMBER: _ClassVar[int]
    NEXT_PAGE_TOKEN_FIELD_NUMBER: _ClassVar[int]
    runs: _containers.RepeatedCompositeFieldContainer[Run]
    next_page_token: str
    def __init__(self, runs: _Optional[_Iterable[_Union[Run, _Mapping]]] = ..., next_page_token: _Optional[str] = ...) -> None: ...

class GetRunRequest(_message.Message):
    __slots__ = ("run_id", "include_episodes")
    RUN_ID_FIELD_NUMBER: _ClassVar[int]
    INCLUDE_EPISODES_FIELD_NUMBER: _ClassVar[int]
    run_id: str
    include_episodes: bool
    def __init__(self, run_id: _Optional[str] = ..., include_episodes: _Optional[bool] = ...) -> None: ...

class WatchRunRequest(_message.Message):
    __slots__ = ("run_id", "include_steps")
    RUN_ID_FIELD_NUMBER: _ClassVar[int]
    INCLUDE_STEPS_FIELD_NUMBER: _ClassVar[int]
    run_id: str
    include_steps: bool
    def __init__(self, run_id: _Optional[str] = ..., include_steps: _Optional[bool] = ...) -> None: ...

class TrajectoryStep(_message.Message):
    __slots__ = ("step", "action", "feedback", "pose", "tempo", "subtask_index")
    STEP_FIELD_NUMBER: _ClassVar[int]
    ACTION_FIELD_NUMBER: _ClassVar[int]
    FEEDBACK_FIELD_NUMBER: _ClassVar[int]
    POSE_FIELD_NUMBER: _ClassVar[int]
    TEMPO_FIELD_NUMBER: _ClassVar[int]
    SUBTASK_INDEX_FIELD_NUMBER: _ClassVar[int]
    step: int
    action: _common_pb2.Action
    feedback: _common_pb2.ActionFeedback
    pose: _common_pb2.AgentPose
    tempo: Tempo
    subtask_index: int
    def __init__(self, step: _Optional[int] = ..., action: _Optional[_Union[_common_pb2.Action, str]] = ..., feedback: _Optional[_Union[_common_pb2.ActionFeedback, str]] = ..., pose: _Optional[_Union[_common_pb2.AgentPose, _Mapping]] = ..., tempo: _Optional[_Union[Tempo, str]] = ..., subtask_index: _Optional[int] = ...) -> None: ...

class StatusEvent(_message.Message):
    __slots__ = ("step", "completed_subtask", "reason", "status")
    STEP_FIELD_NUMBER: _ClassVar[int]
    COMPLETED_SUBTASK_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    step: int
    completed_subtask: int
    reason: str
    status: _containers.RepeatedScalarFieldContainer[bool]
    def __init__(self, step: _Optional[int] = ..., completed_subtask: _Optional[int] = ..., reason: _Optional[str] = ..., status: _Optional[_Iterable[bool]] = ...) -> None: ...

class EpisodeStarted(_message.Message):
    __slots__ = ("episode_id", "repeat", "subtasks")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    REPEAT_FIELD_NUMBER: _ClassVar[int]
    SUBTASKS_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    repeat: int
    subtasks: _containers.RepeatedCompositeFieldContainer[_common_pb2.Subtask]
    def __init__(self, episode_id: _Optional[str] = ..., repeat: _Optional[int] = ..., subtasks: _Optional[_Iterable[_Union[_common_pb2.Subtask, _Mapping]]] = ...) -> None: ...

class EpisodeStep(_message.Message):
    __slots__ = ("episode_id", "repeat", "step")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    REPEAT_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    repeat: int
    step: TrajectoryStep
    def __init__(self, episode_id: _Optional[str] = ..., repeat: _Optional[int] = ..., step: _Optional[_Union[TrajectoryStep, _Mapping]] = ...) -> None: ...

class RunEvent(_message.Message):
    __slots__ = ("run_id", "sequence", "at", "run", "episode_started", "episode_step", "status", "episode_finished")
    RUN_ID_FIELD_NUMBER: _ClassVar[int]
    SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    AT_FIELD_NUMBER: _ClassVar[int]
    RUN_FIELD_NUMBER: _ClassVar[int]
    EPISODE_STARTED_FIELD_NUMBER: _ClassVar[int]
    EPISODE_STEP_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    EPISODE_FINISHED_FIELD_NUMBER: _ClassVar[int]
    run_id: str
    sequence: int
    at: _timestamp_pb2.Timestamp
    run: Run
    episode_started: EpisodeStarted
    episode_step: EpisodeStep
    status: StatusEvent
    episode_finished: EpisodeRecord
    def __init__(self, run_id: _Optional[str] = ..., sequence: _Optional[int] = ..., at: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., run: _Optional[_Union[Run, _Mapping]] = ..., episode_started: _Optional[_Union[EpisodeStarted, _Mapping]] = ..., episode_step: _Optional[_Union[EpisodeStep, _Mapping]] = ..., status: _Optional[_Union[StatusEvent, _Mapping]] = ..., episode_finished: _Optional[_Union[EpisodeRecord, _Mapping]] = ...) -> None: ...

class CancelRunRequest(_message.Message):
    __slots__ = ("run_id",)
    RUN_ID_FIELD_NUMBER: _ClassVar[int]
    run_id: str
    def __init__(self, run_id: _Optional[str] = ...) -> None: ...

class GetTrajectoryRequest(_message.Message):
    __slots__ = ("run_id", "episode_id", "repeat")
    RUN_ID_FIELD_NUMBER: _ClassVar[int]
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    REPEAT_FIELD_NUMBER: _ClassVar[int]
    run_id: str
    episode_id: str
    repeat: int
    def __init__(self, run_id: _Optional[str] = ..., episode_id: _Optional[str] = ..., repeat: _Optional[int] = ...) -> None: ...

class Trajectory(_message.Message):
    __slots__ = ("run_id", "episode_id", "repeat", "house_id", "instruction", "subtasks", "start_pose", "steps", "targets", "status_events", "record")
    RUN_ID_FIELD_NUMBER: _ClassVar[int]
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    REPEAT_FIELD_NUMBER: _ClassVar[int]
    HOUSE_ID_FIELD_NUMBER: _ClassVar[int]
    INSTRUCTION_FIELD_NUMBER: _ClassVar[int]
    SUBTASKS_FIELD_NUMBER: _ClassVar[int]
    START_POSE_FIELD_NUMBER: _ClassVar[int]
    STEPS_FIELD_NUMBER: _ClassVar[int]
    TARGETS_FIELD_NUMBER: _ClassVar[int]
    STATUS_EVENTS_FIELD_NUMBER: _ClassVar[int]
    RECORD_FIELD_NUMBER: _ClassVar[int]
    run_id: str
    episode_id: str
    repeat: int
    house_id: str
    instruction: str
    subtasks: _containers.RepeatedCompositeFieldContainer[_common_pb2.Subtask]
    start_pose: _common_pb2.AgentPose
    steps: _containers.RepeatedCompositeFieldContainer[TrajectoryStep]
    targets: _containers.RepeatedCompositeFieldContainer[_common_pb2.TargetMemoryEntry]
    status_events: _containers.RepeatedCompositeFieldContainer[StatusEvent]
    record: EpisodeRecord
    def __init__(self, run_id: _Optional[str] = ..., episode_id: _Optional[str] = ..., repeat: _Optional[int] = ..., house_id: _Optional[str] = ..., instruction: _Optional[str] = ..., subtasks: _Optional[_Iterable[_Union[_common_pb2.Subtask, _Mapping]]] = ..., start_pose: _Optional[_Union[_common_pb2.AgentPose, _Mapping]] = ..., steps: _Optional[_Iterable[_Union[TrajectoryStep, _Mapping]]] = ..., targets: _Optional[_Iterable[_Union[_common_pb2.TargetMemoryEntry, _Mapping]]] = ..., status_events: _Optional[_Iterable[_Union[StatusEvent, _Mapping]]] = ..., record: _Optional[_Union[EpisodeRecord, _Mapping]] = ...) -> None: ...

class GetTopDownRequest(_message.Message):
    __slots__ = ("run_id", "episode_id", "repeat", "max_side_px")
    RUN_ID_FIELD_NUMBER: _ClassVar[int]
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    REPEAT_FIELD_NUMBER: _ClassVar[int]
    MAX_SIDE_PX_FIELD_NUMBER: _ClassVar[int]
    run_id: str
    episode_id: str
    repeat: int
    max_side_px: int
    def __init__(self, run_id: _Optional[str] = ..., episode_id: _Optional[str] = ..., repeat: _Optional[int] = ..., max_side_px: _Optional[int] = ...) -> None: ...

class TopDownImage(_message.Message):
    __slots__ = ("png", "width", "height", "metres_per_pixel", "left_x", "top_z")
    PNG_FIELD_NUMBER: _ClassVar[int]
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    METRES_PER_PIXEL_FIELD_NUMBER: _ClassVar[int]
    LEFT_X_FIELD_NUMBER: _ClassVar[int]
    TOP_Z_FIELD_NUMBER: _ClassVar[int]
    png: bytes
    width: int
    height: int
    metres_per_pixel: float
    left_x: float
    top_z: float
    def __init__(self, png: _Optional[bytes] = ..., width: _Optional[int] = ..., height: _Optional[int] = ..., metres_per_pixel: _Optional[float] = ..., left_x: _Optional[float] = ..., top_z: _Optional[float] = ...) -> None: ...

class GetCapabilitiesRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class MethodInfo(_message.Message):
    __slots__ = ("name", "description")
    NAME_FIELD_NUMBER: _ClassVar[int]
    DESCRIPTION_FIELD_NUMBER: _ClassVar[int]
    name: str
    description: str
    def __init__(self, name: _Optional[str] = ..., description: _Optional[str] = ...) -> None: ...

class Capabilities(_message.Message):
    __slots__ = ("methods", "reasoner_backends", "segmenters", "dataset_splits")
    class DatasetSplitsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: int
        def __init__(self, key: _Optional[str] = ..., value: _Optional[int] = ...) -> None: ...
    METHODS_FIELD_NUMBER: _ClassVar[int]
    REASONER_BACKENDS_FIELD_NUMBER: _ClassVar[int]
    SEGMENTERS_FIELD_NUMBER: _ClassVar[int]
    DATASET_SPLITS_FIELD_NUMBER: _ClassVar[int]
    methods: _containers.RepeatedCompositeFieldContainer[MethodInfo]
    reasoner_backends: _containers.RepeatedScalarFieldContainer[str]
    segmenters: _containers.RepeatedScalarFieldContainer[str]
    dataset_splits: _containers.ScalarMap[str, int]
    def __init__(self, methods: _Optional[_Iterable[_Union[MethodInfo, _Mapping]]] = ..., reasoner_backends: _Optional[_Iterable[str]] = ..., segmenters: _Optional[_Iterable[str]] = ..., dataset_splits: _Optional[_Mapping[str, int]] = ...) -> None: ...
