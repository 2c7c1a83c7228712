from tpmddn.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class NoPathReason(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    NO_PATH_REASON_UNSPECIFIED: _ClassVar[NoPathReason]
    NO_PATH_REASON_NO_MAP: _ClassVar[NoPathReason]
    NO_PATH_REASON_START_NOT_NAVIGABLE: _ClassVar[NoPathReason]
    NO_PATH_REASON_TARGET_OUTSIDE_MAP: _ClassVar[NoPathReason]
    NO_PATH_REASON_NO_AFFORDANCE: _ClassVar[NoPathReason]
    NO_PATH_REASON_UNREACHABLE: _ClassVar[NoPathReason]

class Correction(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    CORRECTION_UNSPECIFIED: _ClassVar[Correction]
    CORRECTION_BLOCK_CORRECT: _ClassVar[Correction]
    CORRECTION_BEYOND_CORRECT: _ClassVar[Correction]
    CORRECTION_DISABLED: _ClassVar[Correction]
NO_PATH_REASON_UNSPECIFIED: NoPathReason
NO_PATH_REASON_NO_MAP: NoPathReason
NO_PATH_REASON_START_NOT_NAVIGABLE: NoPathReason
NO_PATH_REASON_TARGET_OUTSIDE_MAP: NoPathReason
NO_PATH_REASON_NO_AFFORDANCE: NoPathReason
NO_PATH_REASON_UNREACHABLE: NoPathReason
CORRECTION_UNSPECIFIED: Correction
CORRECTION_BLOCK_CORRECT: Correction
CORRECTION_BEYOND_CORRECT: Correction
CORRECTION_DISABLED: Correction

class PlannerSettings(_message.Message):
    __slots__ = ("tau_obs_m", "n_waypoint", "n_block", "block_segment_waypoints", "block_correct", "beyond_correct", "move_step_m", "rotate_step_deg", "agent_radius_m", "loop_radius_m", "loop_repeats", "goal_radius_m")
    TAU_OBS_M_FIELD_NUMBER: _ClassVar[int]
    N_WAYPOINT_FIELD_NUMBER: _ClassVar[int]
    N_BLOCK_FIELD_NUMBER: _ClassVar[int]
    BLOCK_SEGMENT_WAYPOINTS_FIELD_NUMBER: _ClassVar[int]
    BLOCK_CORRECT_FIELD_NUMBER: _ClassVar[int]
    BEYOND_CORRECT_FIELD_NUMBER: _ClassVar[int]
    MOVE_STEP_M_FIELD_NUMBER: _ClassVar[int]
    ROTATE_STEP_DEG_FIELD_NUMBER: _ClassVar[int]
    AGENT_RADIUS_M_FIELD_NUMBER: _ClassVar[int]
    LOOP_RADIUS_M_FIELD_NUMBER: _ClassVar[int]
    LOOP_REPEATS_FIELD_NUMBER: _ClassVar[int]
    GOAL_RADIUS_M_FIELD_NUMBER: _ClassVar[int]
    tau_obs_m: float
    n_waypoint: int
    n_block: int
    block_segment_waypoints: int
    block_correct: bool
    beyond_correct: bool
    move_step_m: float
    rotate_step_deg: float
    agent_radius_m: float
    loop_radius_m: float
    loop_repeats: int
    goal_radius_m: float
    def __init__(self, tau_obs_m: _Optional[float] = ..., n_waypoint: _Optional[int] = ..., n_block: _Optional[int] = ..., block_segment_waypoints: _Optional[int] = ..., block_correct: _Optional[bool] = ..., beyond_correct: _Optional[bool] = ..., move_step_m: _Optional[float] = ..., rotate_step_deg: _Optional[float] = ..., agent_radius_m: _Optional[float] = ..., loop_radius_m: _Optional[float] = ..., loop_repeats: _Optional[int] = ..., goal_radius_m: _Optional[float] = ...) -> None: ...

class PlanTarget(_message.Message):
    __slots__ = ("position", "object_bbox", "object_class")
    POSITION_FIELD_NUMBER: _ClassVar[int]
    OBJECT_BBOX_FIELD_NUMBER: _ClassVar[int]
    OBJECT_CLASS_FIELD_NUMBER: _ClassVar[int]
    position: _common_pb2.PointXZ
    object_bbox: _common_pb2.BoxXZ
    object_class: str
    def __init__(self, position: _Optional[_Union[_common_pb2.PointXZ, _Mapping]] = ..., object_bbox: _Optional[_Union[_common_pb2.BoxXZ, _Mapping]] = ..., object_class: _Optional[str] = ...) -> None: ...

class PlanRequest(_message.Message):
    __slots__ = ("episode_id", "start", "target", "settings", "grids", "include_affordance")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    START_FIELD_NUMBER: _ClassVar[int]
    TARGET_FIELD_NUMBER: _ClassVar[int]
    SETTINGS_FIELD_NUMBER: _ClassVar[int]
    GRIDS_FIELD_NUMBER: _ClassVar[int]
    INCLUDE_AFFORDANCE_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    start: _common_pb2.AgentPose
    target: PlanTarget
    settings: PlannerSettings
    grids: _containers.RepeatedCompositeFieldContainer[_common_pb2.Grid]
    include_affordance: bool
    def __init__(self, episode_id: _Optional[str] = ..., start: _Optional[_Union[_common_pb2.AgentPose, _Mapping]] = ..., target: _Optional[_Union[PlanTarget, _Mapping]] = ..., settings: _Optional[_Union[PlannerSettings, _Mapping]] = ..., grids: _Optional[_Iterable[_Union[_common_pb2.Grid, _Mapping]]] = ..., include_affordance: _Optional[bool] = ...) -> None: ...

class Plan(_message.Message):
    __slots__ = ("path", "waypoints", "actions", "waypoint_action_ends", "path_length_m", "goal", "affordance")
    PATH_FIELD_NUMBER: _ClassVar[int]
    WAYPOINTS_FIELD_NUMBER: _ClassVar[int]
    ACTIONS_FIELD_NUMBER: _ClassVar[int]
    WAYPOINT_ACTION_ENDS_FIELD_NUMBER: _ClassVar[int]
    PATH_LENGTH_M_FIELD_NUMBER: _ClassVar[int]
    GOAL_FIELD_NUMBER: _ClassVar[int]
    AFFORDANCE_FIELD_NUMBER: _ClassVar[int]
    path: _containers.RepeatedCompositeFieldContainer[_common_pb2.PointXZ]
    waypoints: _containers.RepeatedCompositeFieldContainer[_common_pb2.PointXZ]
    actions: _containers.RepeatedScalarFieldContainer[_common_pb2.Action]
    waypoint_action_ends: _containers.RepeatedScalarFieldContainer[int]
    path_length_m: float
    goal: _common_pb2.PointXZ
    affordance: _common_pb2.Grid
    def __init__(self, path: _Optional[_Iterable[_Union[_common_pb2.PointXZ, _Mapping]]] = ..., waypoints: _Optional[_Iterable[_Union[_common_pb2.PointXZ, _Mapping]]] = ..., actions: _Optional[_Iterable[_Union[_common_pb2.Action, str]]] = ..., waypoint_action_ends: _Optional[_Iterable[int]] = ..., path_length_m: _Optional[float] = ..., goal: _Optional[_Union[_common_pb2.PointXZ, _Mapping]] = ..., affordance: _Optional[_Union[_common_pb2.Grid, _Mapping]] = ...) -> None: ...

class NoPath(_message.Message):
    __slots__ = ("reason", "detail")
    REASON_FIELD_NUMBER: _ClassVar[int]
    DETAIL_FIELD_NUMBER: _ClassVar[int]
    reason: NoPathReason
    detail: str
    def __init__(self, reason: _Optional[_Union[NoPathReason, str]] = ..., detail: _Optional[str] = ...) -> None: ...

class PlanResponse(_message.Message):
    __slots__ = ("plan", "no_path")
    PLAN_FIELD_NUMBER: _ClassVar[int]
    NO_PATH_FIELD_NUMBER: _ClassVar[int]
    plan: Plan
    no_path: NoPath
    def __init__(self, plan: _Optional[_Union[Plan, _Mapping]] = ..., no_path: _Optional[_Union[NoPath, _Mapping]] = ...) -> None: ...

class FailureEvent(_message.Message):
    __slots__ = ("pose", "action", "feedback", "step")
    POSE_FIELD_NUMBER: _ClassVar[int]
    ACTION_FIELD_NUMBER: _ClassVar[int]
    FEEDBACK_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    pose: _common_pb2.AgentPose
    action: _common_pb2.Action
    feedback: _common_pb2.ActionFeedback
    step: int
    def __init__(self, pose: _Optional[_Union[_common_pb2.AgentPose, _Mapping]] = ..., action: _Optional[_Union[_common_pb2.Action, str]] = ..., feedback: _Optional[_Union[_common_pb2.ActionFeedback, str]] = ..., step: _Optional[int] = ...) -> None: ...

class CorrectRequest(_message.Message):
    __slots__ = ("episode_id", "pose", "failed_action", "feedback", "target", "settings", "history", "grids")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    POSE_FIELD_NUMBER: _ClassVar[int]
    FAILED_ACTION_FIELD_NUMBER: _ClassVar[int]
    FEEDBACK_FIELD_NUMBER: _ClassVar[int]
    TARGET_FIELD_NUMBER: _ClassVar[int]
    SETTINGS_FIELD_NUMBER: _ClassVar[int]
    HISTORY_FIELD_NUMBER: _ClassVar[int]
    GRIDS_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    pose: _common_pb2.AgentPose
    failed_action: _common_pb2.Action
    feedback: _common_pb2.ActionFeedback
    target: PlanTarget
    settings: PlannerSettings
    history: _containers.RepeatedCompositeFieldContainer[FailureEvent]
    grids: _containers.RepeatedCompositeFieldContainer[_common_pb2.Grid]
    def __init__(self, episode_id: _Optional[str] = ..., pose: _Optional[_Union[_common_pb2.AgentPose, _Mapping]] = ..., failed_action: _Optional[_Union[_common_pb2.Action, str]] = ..., feedback: _Optional[_Union[_common_pb2.ActionFeedback, str]] = ..., target: _Optional[_Union[PlanTarget, _Mapping]] = ..., settings: _Optional[_Union[PlannerSettings, _Mapping]] = ..., history: _Optional[_Iterable[_Union[FailureEvent, _Mapping]]] = ..., grids: _Optional[_Iterable[_Union[_common_pb2.Grid, _Mapping]]] = ...) -> None: ...

class LoopDetected(_message.Message):
    __slots__ = ("position", "repeats", "detail")
    POSITION_FIELD_NUMBER: _ClassVar[int]
    REPEATS_FIELD_NUMBER: _ClassVar[int]
    DETAIL_FIELD_NUMBER: _ClassVar[int]
    position: _common_pb2.PointXZ
    repeats: int
    detail: str
    def __init__(self, position: _Optional[_Union[_common_pb2.PointXZ, _Mapping]] = ..., repeats: _Optional[int] = ..., detail: _Optional[str] = ...) -> None: ...

class CorrectResponse(_message.Message):
    __slots__ = ("correction", "plan", "loop", "no_path")
    CORRECTION_FIELD_NUMBER: _ClassVar[int]
    PLAN_FIELD_NUMBER: _ClassVar[int]
    LOOP_FIELD_NUMBER: _ClassVar[int]
    NO_PATH_FIELD_NUMBER: _ClassVar[int]
    correction: Correction
    plan: Plan
    loop: LoopDetected
    no_path: NoPath
    def __init__(self, correction: _Optional[_Union[Correction, str]] = ..., plan: _Optional[_Union[Plan, _Mapping]] = ..., loop: _Optional[_Union[LoopDetected, _Mapping]] = ..., no_path: _Optional[_Union[NoPath, _Mapping]] = ...) -> None: ...

class ActRequest(_message.Message):
    __slots__ = ("episode_id", "frame", "subtask", "candidate_types", "step", "policy", "seed", "success_distance_m")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    FRAME_FIELD_NUMBER: _ClassVar[int]
    SUBTASK_FIELD_NUMBER: _ClassVar[int]
    CANDIDATE_TYPES_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    POLICY_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    SUCCESS_DISTANCE_M_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    frame: _common_pb2.Frame
    subtask: _common_pb2.Subtask
    candidate_types: _containers.RepeatedScalarFieldContainer[str]
    step: int
    policy: str
    seed: int
    success_distance_m: float
    def __init__(self, episode_id: _Optional[str] = ..., frame: _Optional[_Union[_common_pb2.Frame, _Mapping]] = ..., subtask: _Optional[_Union[_common_pb2.Subtask, _Mapping]] = ..., candidate_types: _Optional[_Iterable[str]] = ..., step: _Optional[int] = ..., policy: _Optional[str] = ..., seed: _Optional[int] = ..., success_distance_m: _Optional[float] = ...) -> None: ...

class ActResponse(_message.Message):
    __slots__ = ("action", "probabilities", "policy")
    ACTION_FIELD_NUMBER: _ClassVar[int]
    PROBABILITIES_FIELD_NUMBER: _ClassVar[int]
    POLICY_FIELD_NUMBER: _ClassVar[int]
    action: _common_pb2.Action
    probabilities: _containers.RepeatedScalarFieldContainer[float]
    policy: str
    def __init__(self, action: _Optional[_Union[_common_pb2.Action, str]] = ..., probabilities: _Optional[_Iterable[float]] = ..., policy: _Optional[str] = ...) -> None: ...
