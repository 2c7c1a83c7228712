from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Action(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    ACTION_UNSPECIFIED: _ClassVar[Action]
    ACTION_MOVE_AHEAD: _ClassVar[Action]
    ACTION_ROTATE_LEFT: _ClassVar[Action]
    ACTION_ROTATE_RIGHT: _ClassVar[Action]
    ACTION_LOOK_UP: _ClassVar[Action]
    ACTION_LOOK_DOWN: _ClassVar[Action]
    ACTION_DONE: _ClassVar[Action]

class ActionFeedback(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    ACTION_FEEDBACK_UNSPECIFIED: _ClassVar[ActionFeedback]
    ACTION_FEEDBACK_SUCCESS: _ClassVar[ActionFeedback]
    ACTION_FEEDBACK_OBSTRUCTED: _ClassVar[ActionFeedback]
    ACTION_FEEDBACK_OUT_OF_BOUNDS: _ClassVar[ActionFeedback]

class GridLayer(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    GRID_LAYER_UNSPECIFIED: _ClassVar[GridLayer]
    GRID_LAYER_NAVIGABLE: _ClassVar[GridLayer]
    GRID_LAYER_OBSTACLE: _ClassVar[GridLayer]
    GRID_LAYER_EXPLORED: _ClassVar[GridLayer]
    GRID_LAYER_SEMANTIC: _ClassVar[GridLayer]
    GRID_LAYER_AFFORDANCE: _ClassVar[GridLayer]

class GridCellType(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    GRID_CELL_TYPE_UNSPECIFIED: _ClassVar[GridCellType]
    GRID_CELL_TYPE_U8: _ClassVar[GridCellType]
    GRID_CELL_TYPE_U32: _ClassVar[GridCellType]
    GRID_CELL_TYPE_F32: _ClassVar[GridCellType]

class FeedbackType(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    FEEDBACK_TYPE_UNSPECIFIED: _ClassVar[FeedbackType]
    FEEDBACK_TYPE_SUCCESS: _ClassVar[FeedbackType]
    FEEDBACK_TYPE_OBSTRUCTED: _ClassVar[FeedbackType]
    FEEDBACK_TYPE_OUT_OF_BOUNDS: _ClassVar[FeedbackType]
    FEEDBACK_TYPE_OTHER_FAILURE: _ClassVar[FeedbackType]
ACTION_UNSPECIFIED: Action
ACTION_MOVE_AHEAD: Action
ACTION_ROTATE_LEFT: Action
ACTION_ROTATE_RIGHT: Action
ACTION_LOOK_UP: Action
ACTION_LOOK_DOWN: Action
ACTION_DONE: Action
ACTION_FEEDBACK_UNSPECIFIED: ActionFeedback
ACTION_FEEDBACK_SUCCESS: ActionFeedback
ACTION_FEEDBACK_OBSTRUCTED: ActionFeedback
ACTION_FEEDBACK_OUT_OF_BOUNDS: ActionFeedback
GRID_LAYER_UNSPECIFIED: GridLayer
GRID_LAYER_NAVIGABLE: GridLayer
GRID_LAYER_OBSTACLE: GridLayer
GRID_LAYER_EXPLORED: GridLayer
GRID_LAYER_SEMANTIC: GridLayer
GRID_LAYER_AFFORDANCE: GridLayer
GRID_CELL_TYPE_UNSPECIFIED: GridCellType
GRID_CELL_TYPE_U8: GridCellType
GRID_CELL_TYPE_U32: GridCellType
GRID_CELL_TYPE_F32: GridCellType
FEEDBACK_TYPE_UNSPECIFIED: FeedbackType
FEEDBACK_TYPE_SUCCESS: FeedbackType
FEEDBACK_TYPE_OBSTRUCTED: FeedbackType
FEEDBACK_TYPE_OUT_OF_BOUNDS: FeedbackType
FEEDBACK_TYPE_OTHER_FAILURE: FeedbackType

class PointXZ(_message.Message):
    __slots__ = ("x", "z")
    X_FIELD_NUMBER: _ClassVar[int]
    Z_FIELD_NUMBER: _ClassVar[int]
    x: float
    z: float
    def __init__(self, x: _Optional[float] = ..., z: _Optional[float] = ...) -> None: ...

class Vec3(_message.Message):
    __slots__ = ("x", "y", "z")
    X_FIELD_NUMBER: _ClassVar[int]
    Y_FIELD_NUMBER: _ClassVar[int]
    Z_FIELD_NUMBER: _ClassVar[int]
    x: float
    y: float
    z: float
    def __init__(self, x: _Optional[float] = ..., y: _Optional[float] = ..., z: _Optional[float] = ...) -> None: ...

class BoxXZ(_message.Message):
    __slots__ = ("min_x", "min_z", "max_x", "max_z")
    MIN_X_FIELD_NUMBER: _ClassVar[int]
    MIN_Z_FIELD_NUMBER: _ClassVar[int]
    MAX_X_FIELD_NUMBER: _ClassVar[int]
    MAX_Z_FIELD_NUMBER: _ClassVar[int]
    min_x: float
    min_z: float
    max_x: float
    max_z: float
    def __init__(self, min_x: _Optional[float] = ..., min_z: _Optional[float] = ..., max_x: _Optional[float] = ..., max_z: _Optional[float] = ...) -> None: ...

class AgentPose(_message.Message):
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

class Intrinsics(_message.Message):
    __slots__ = ("fx", "fy", "cx", "cy", "width", "height")
    FX_FIELD_NUMBER: _ClassVar[int]
    FY_FIELD_NUMBER: _ClassVar[int]
    CX_FIELD_NUMBER: _ClassVar[int]
    CY_FIELD_NUMBER: _ClassVar[int]
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    def __init__(self, fx: _Optional[float] = ..., fy: _Optional[float] = ..., cx: _Optional[float] = ..., cy: _Optional[float] = ..., width: _Optional[int] = ..., height: _Optional[int] = ...) -> None: ...

class Frame(_message.Message):
    __slots__ = ("width", "height", "rgb", "depth_m", "instance", "instance_types", "intrinsics", "world_from_camera", "agent_pose", "rgb_runs", "instance_runs", "depth_runs")
    class InstanceTypesEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: int
        value: str
        def __init__(self, key: _Optional[int] = ..., value: _Optional[str] = ...) -> None: ...
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    RGB_FIELD_NUMBER: _ClassVar[int]
    DEPTH_M_FIELD_NUMBER: _ClassVar[int]
    INSTANCE_FIELD_NUMBER: _ClassVar[int]
    INSTANCE_TYPES_FIELD_NUMBER: _ClassVar[int]
    INTRINSICS_FIELD_NUMBER: _ClassVar[int]
    WORLD_FROM_CAMERA_FIELD_NUMBER: _ClassVar[int]
    AGENT_POSE_FIELD_NUMBER: _ClassVar[int]
    RGB_RUNS_FIELD_NUMBER: _ClassVar[int]
    INSTANCE_RUNS_FIELD_NUMBER: _ClassVar[int]
    DEPTH_RUNS_FIELD_NUMBER: _ClassVar[int]
    width: int
    height: int
    rgb: bytes
    depth_m: bytes
    instance: bytes
    instance_types: _containers.ScalarMap[int, str]
    intrinsics: Intrinsics
    world_from_camera: _containers.RepeatedScalarFieldContainer[float]
    agent_pose: AgentPose
    rgb_runs: bytes
    instance_runs: bytes
    depth_runs: bytes
    def __init__(self, width: _Optional[int] = ..., height: _Optional[int] = ..., rgb: _Optional[bytes] = ..., depth_m: _Optional[bytes] = ..., instance: _Optional[bytes] = ..., instance_types: _Optional[_Mapping[int, str]] = ..., intrinsics: _Optional[_Union[Intrinsics, _Mapping]] = ..., world_from_camera: _Optional[_Iterable[float]] = ..., agent_pose: _Optional[_Union[AgentPose, _Mapping]] = ..., rgb_runs: _Optional[bytes] = ..., instance_runs: _Optional[bytes] = ..., depth_runs: _Optional[bytes] = ...) -> None: ...

class RgbImage(_message.Message):
    __slots__ = ("width", "height", "rgb")
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    RGB_FIELD_NUMBER: _ClassVar[int]
    width: int
    height: int
    rgb: bytes
    def __init__(self, width: _Optional[int] = ..., height: _Optional[int] = ..., rgb: _Optional[bytes] = ...) -> None: ...

class Grid(_message.Message):
    __slots__ = ("layer", "cell_type", "cols", "rows", "cell_m", "origin_x", "origin_z", "data")
    LAYER_FIELD_NUMBER: _ClassVar[int]
    CELL_TYPE_FIELD_NUMBER: _ClassVar[int]
    COLS_FIELD_NUMBER: _ClassVar[int]
    ROWS_FIELD_NUMBER: _ClassVar[int]
    CELL_M_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_X_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_Z_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    layer: GridLayer
    cell_type: GridCellType
    cols: int
    rows: int
    cell_m: float
    origin_x: float
    origin_z: float
    data: bytes
    def __init__(self, layer: _Optional[_Union[GridLayer, str]] = ..., cell_type: _Optional[_Union[GridCellType, str]] = ..., cols: _Optional[int] = ..., rows: _Optional[int] = ..., cell_m: _Optional[float] = ..., origin_x: _Optional[float] = ..., origin_z: _Optional[float] = ..., data: _Optional[bytes] = ...) -> None: ...

class ObjectMemoryEntry(_message.Message):
    __slots__ = ("object_id", "object_class", "center", "bbox", "center_y", "score", "observations", "first_seen_step", "last_seen_step")
    OBJECT_ID_FIELD_NUMBER: _ClassVar[int]
    OBJECT_CLASS_FIELD_NUMBER: _ClassVar[int]
    CENTER_FIELD_NUMBER: _ClassVar[int]
    BBOX_FIELD_NUMBER: _ClassVar[int]
    CENTER_Y_FIELD_NUMBER: _ClassVar[int]
    SCORE_FIELD_NUMBER: _ClassVar[int]
    OBSERVATIONS_FIELD_NUMBER: _ClassVar[int]
    FIRST_SEEN_STEP_FIELD_NUMBER: _ClassVar[int]
    LAST_SEEN_STEP_FIELD_NUMBER: _ClassVar[int]
    object_id: int
    object_class: str
    center: PointXZ
    bbox: BoxXZ
    center_y: float
    score: float
    observations: int
    first_seen_step: int
    last_seen_step: int
    def __init__(self, object_id: _Optional[int] = ..., object_class: _Optional[str] = ..., center: _Optional[_Union[PointXZ, _Mapping]] = ..., bbox: _Optional[_Union[BoxXZ, _Mapping]] = ..., center_y: _Optional[float] = ..., score: _Optional[float] = ..., observations: _Optional[int] = ..., first_seen_step: _Optional[int] = ..., last_seen_step: _Optional[int] = ...) -> None: ...

class TargetFeedback(_message.Message):
    __slots__ = ("kind", "description")
    KIND_FIELD_NUMBER: _ClassVar[int]
    DESCRIPTION_FIELD_NUMBER: _ClassVar[int]
    kind: FeedbackType
    description: str
    def __init__(self, kind: _Optional[_Union[FeedbackType, str]] = ..., description: _Optional[str] = ...) -> None: ...

class TargetMemoryEntry(_message.Message):
    __slots__ = ("target_object", "object_id", "position", "feedback", "subtask_index", "step")
    TARGET_OBJECT_FIELD_NUMBER: _ClassVar[int]
    OBJECT_ID_FIELD_NUMBER: _ClassVar[int]
    POSITION_FIELD_NUMBER: _ClassVar[int]
    FEEDBACK_FIELD_NUMBER: _ClassVar[int]
    SUBTASK_INDEX_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    target_object: str
    object_id: int
    position: PointXZ
    feedback: TargetFeedback
    subtask_index: int
    step: int
    def __init__(self, target_object: _Optional[str] = ..., object_id: _Optional[int] = ..., position: _Optional[_Union[PointXZ, _Mapping]] = ..., feedback: _Optional[_Union[TargetFeedback, _Mapping]] = ..., subtask_index: _Optional[int] = ..., step: _Optional[int] = ...) -> None: ...

class Subtask(_message.Message):
    __slots__ = ("index", "text", "requirement", "preference", "candidate_types")
    INDEX_FIELD_NUMBER: _ClassVar[int]
    TEXT_FIELD_NUMBER: _ClassVar[int]
    REQUIREMENT_FIELD_NUMBER: _ClassVar[int]
    PREFERENCE_FIELD_NUMBER: _ClassVar[int]
    CANDIDATE_TYPES_FIELD_NUMBER: _ClassVar[int]
    index: int
    text: str
    requirement: str
    preference: str
    candidate_types: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, index: _Optional[int] = ..., text: _Optional[str] = ..., requirement: _Optional[str] = ..., preference: _Optional[str] = ..., candidate_types: _Optional[_Iterable[str]] = ...) -> None: ...

class ReasonerSpec(_message.Message):
    __slots__ = ("backend", "model", "temperature", "seed")
    BACKEND_FIELD_NUMBER: _ClassVar[int]
    MODEL_FIELD_NUMBER: _ClassVar[int]
    TEMPERATURE_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    backend: str
    model: str
    temperature: float
    seed: int
    def __init__(self, backend: _Optional[str] = ..., model: _Optional[str] = ..., temperature: _Optional[float] = ..., seed: _Optional[int] = ...) -> None: ...

class ReasonerUsage(_message.Message):
    __slots__ = ("backend", "model", "calls", "failed_calls", "prompt_tokens", "completion_tokens", "latency_s", "fallback_used")
    BACKEND_FIELD_NUMBER: _ClassVar[int]
    MODEL_FIELD_NUMBER: _ClassVar[int]
    CALLS_FIELD_NUMBER: _ClassVar[int]
    FAILED_CALLS_FIELD_NUMBER: _ClassVar[int]
    PROMPT_TOKENS_FIELD_NUMBER: _ClassVar[int]
    COMPLETION_TOKENS_FIELD_NUMBER: _ClassVar[int]
    LATENCY_S_FIELD_NUMBER: _ClassVar[int]
    FALLBACK_USED_FIELD_NUMBER: _ClassVar[int]
    backend: str
    model: str
    calls: int
    failed_calls: int
    prompt_tokens: int
    completion_tokens: int
    latency_s: float
    fallback_used: bool
    def __init__(self, backend: _Optional[str] = ..., model: _Optional[str] = ..., calls: _Optional[int] = ..., failed_calls: _Optional[int] = ..., prompt_tokens: _Optional[int] = ..., completion_tokens: _Optional[int] = ..., latency_s: _Optional[float] = ..., fallback_used: _Optional[bool] = ...) -> None: ...

class ErrorDetail(_message.Message):
    __slots__ = ("kind", "message", "field")
    KIND_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    FIELD_FIELD_NUMBER: _ClassVar[int]
    kind: str
    message: str
    field: str
    def __init__(self, kind: _Optional[str] = ..., message: _Optional[str] = ..., field: _Optional[str] = ...) -> None: ...
