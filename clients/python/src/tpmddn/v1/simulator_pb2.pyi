from tpmddn.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class GeneratedScene(_message.Message):
    __slots__ = ("seed", "rooms", "asset_split")
    SEED_FIELD_NUMBER: _ClassVar[int]
    ROOMS_FIELD_NUMBER: _ClassVar[int]
    ASSET_SPLIT_FIELD_NUMBER: _ClassVar[int]
    seed: int
    rooms: int
    asset_split: str
    def __init__(self, seed: _Optional[int] = ..., rooms: _Optional[int] = ..., asset_split: _Optional[str] = ...) -> None: ...

class HouseJson(_message.Message):
    __slots__ = ("name", "json")
    NAME_FIELD_NUMBER: _ClassVar[int]
    JSON_FIELD_NUMBER: _ClassVar[int]
    name: str
    json: str
    def __init__(self, name: _Optional[str] = ..., json: _Optional[str] = ...) -> None: ...

class IthorScene(_message.Message):
    __slots__ = ("scene",)
    SCENE_FIELD_NUMBER: _ClassVar[int]
    scene: str
    def __init__(self, scene: _Optional[str] = ...) -> None: ...

class EpisodeScene(_message.Message):
    __slots__ = ("split", "episode_id")
    SPLIT_FIELD_NUMBER: _ClassVar[int]
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    split: str
    episode_id: str
    def __init__(self, split: _Optional[str] = ..., episode_id: _Optional[str] = ...) -> None: ...

class SceneSource(_message.Message):
    __slots__ = ("generated", "house_json", "ithor", "episode")
    GENERATED_FIELD_NUMBER: _ClassVar[int]
    HOUSE_JSON_FIELD_NUMBER: _ClassVar[int]
    ITHOR_FIELD_NUMBER: _ClassVar[int]
    EPISODE_FIELD_NUMBER: _ClassVar[int]
    generated: GeneratedScene
    house_json: HouseJson
    ithor: IthorScene
    episode: EpisodeScene
    def __init__(self, generated: _Optional[_Union[GeneratedScene, _Mapping]] = ..., house_json: _Optional[_Union[HouseJson, _Mapping]] = ..., ithor: _Optional[_Union[IthorScene, _Mapping]] = ..., episode: _Optional[_Union[EpisodeScene, _Mapping]] = ...) -> None: ...

class AgentConfig(_message.Message):
    __slots__ = ("radius_m", "camera_height_m", "move_step_m", "rotate_step_deg", "look_step_deg", "min_horizon_deg", "max_horizon_deg", "width", "height", "hfov_deg", "panorama_views", "grid_cell_m")
    RADIUS_M_FIELD_NUMBER: _ClassVar[int]
    CAMERA_HEIGHT_M_FIELD_NUMBER: _ClassVar[int]
    MOVE_STEP_M_FIELD_NUMBER: _ClassVar[int]
    ROTATE_STEP_DEG_FIELD_NUMBER: _ClassVar[int]
    LOOK_STEP_DEG_FIELD_NUMBER: _ClassVar[int]
    MIN_HORIZON_DEG_FIELD_NUMBER: _ClassVar[int]
    MAX_HORIZON_DEG_FIELD_NUMBER: _ClassVar[int]
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    HFOV_DEG_FIELD_NUMBER: _ClassVar[int]
    PANORAMA_VIEWS_FIELD_NUMBER: _ClassVar[int]
    GRID_CELL_M_FIELD_NUMBER: _ClassVar[int]
    radius_m: float
    camera_height_m: float
    move_step_m: float
    rotate_step_deg: float
    look_step_deg: float
    min_horizon_deg: float
    max_horizon_deg: float
    width: int
    height: int
    hfov_deg: float
    panorama_views: int
    grid_cell_m: float
    def __init__(self, radius_m: _Optional[float] = ..., camera_height_m: _Optional[float] = ..., move_step_m: _Optional[float] = ..., rotate_step_deg: _Optional[float] = ..., look_step_deg: _Optional[float] = ..., min_horizon_deg: _Optional[float] = ..., max_horizon_deg: _Optional[float] = ..., width: _Optional[int] = ..., height: _Optional[int] = ..., hfov_deg: _Optional[float] = ..., panorama_views: _Optional[int] = ..., grid_cell_m: _Optional[float] = ...) -> None: ...

class CreateSessionRequest(_message.Message):
    __slots__ = ("scene", "agent", "start_pose", "start_seed")
    SCENE_FIELD_NUMBER: _ClassVar[int]
    AGENT_FIELD_NUMBER: _ClassVar[int]
    START_POSE_FIELD_NUMBER: _ClassVar[int]
    START_SEED_FIELD_NUMBER: _ClassVar[int]
    scene: SceneSource
    agent: AgentConfig
    start_pose: _common_pb2.AgentPose
    start_seed: int
    def __init__(self, scene: _Optional[_Union[SceneSource, _Mapping]] = ..., agent: _Optional[_Union[AgentConfig, _Mapping]] = ..., start_pose: _Optional[_Union[_common_pb2.AgentPose, _Mapping]] = ..., start_seed: _Optional[int] = ...) -> None: ...

class SessionInfo(_message.Message):
    __slots__ = ("session_id", "house_id", "pose", "rooms", "objects", "navigable_area_m2", "session_token")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    HOUSE_ID_FIELD_NUMBER: _ClassVar[int]
    POSE_FIELD_NUMBER: _ClassVar[int]
    ROOMS_FIELD_NUMBER: _ClassVar[int]
    OBJECTS_FIELD_NUMBER: _ClassVar[int]
    NAVIGABLE_AREA_M2_FIELD_NUMBER: _ClassVar[int]
    SESSION_TOKEN_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    house_id: str
    pose: _common_pb2.AgentPose
    rooms: int
    objects: int
    navigable_area_m2: float
    session_token: str
    def __init__(self, session_id: _Optional[str] = ..., house_id: _Optional[str] = ..., pose: _Optional[_Union[_common_pb2.AgentPose, _Mapping]] = ..., rooms: _Optional[int] = ..., objects: _Optional[int] = ..., navigable_area_m2: _Optional[float] = ..., session_token: _Optional[str] = ...) -> None: ...

class ResetRequest(_message.Message):
    __slots__ = ("session_id", "start_pose")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    START_POSE_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    start_pose: _common_pb2.AgentPose
    def __init__(self, session_id: _Optional[str] = ..., start_pose: _Optional[_Union[_common_pb2.AgentPose, _Mapping]] = ...) -> None: ...

class StepRequest(_message.Message):
    __slots__ = ("session_id", "action")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    ACTION_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    action: _common_pb2.Action
    def __init__(self, session_id: _Optional[str] = ..., action: _Optional[_Union[_common_pb2.Action, str]] = ...) -> None: ...

class StepOutcome(_message.Message):
    __slots__ = ("action", "feedback", "pose", "steps_taken")
    ACTION_FIELD_NUMBER: _ClassVar[int]
    FEEDBACK_FIELD_NUMBER: _ClassVar[int]
    POSE_FIELD_NUMBER: _ClassVar[int]
    STEPS_TAKEN_FIELD_NUMBER: _ClassVar[int]
    action: _common_pb2.Action
    feedback: _common_pb2.ActionFeedback
    pose: _common_pb2.AgentPose
    steps_taken: int
    def __init__(self, action: _Optional[_Union[_common_pb2.Action, str]] = ..., feedback: _Optional[_Union[_common_pb2.ActionFeedback, str]] = ..., pose: _Optional[_Union[_common_pb2.AgentPose, _Mapping]] = ..., steps_taken: _Optional[int] = ...) -> None: ...

class ObserveRequest(_message.Message):
    __slots__ = ("session_id",)
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    def __init__(self, session_id: _Optional[str] = ...) -> None: ...

class PanoramaRequest(_message.Message):
    __slots__ = ("session_id",)
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    def __init__(self, session_id: _Optional[str] = ...) -> None: ...

class PanoramaResponse(_message.Message):
    __slots__ = ("frames",)
    FRAMES_FIELD_NUMBER: _ClassVar[int]
    frames: _containers.RepeatedCompositeFieldContainer[_common_pb2.Frame]
    def __init__(self, frames: _Optional[_Iterable[_Union[_common_pb2.Frame, _Mapping]]] = ...) -> None: ...

class GetSceneInfoRequest(_message.Message):
    __slots__ = ("session_id",)
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    def __init__(self, session_id: _Optional[str] = ...) -> None: ...

class RoomInfo(_message.Message):
    __slots__ = ("id", "room_type", "floor_polygon")
    ID_FIELD_NUMBER: _ClassVar[int]
    ROOM_TYPE_FIELD_NUMBER: _ClassVar[int]
    FLOOR_POLYGON_FIELD_NUMBER: _ClassVar[int]
    id: str
    room_type: str
    floor_polygon: _containers.RepeatedCompositeFieldContainer[_common_pb2.PointXZ]
    def __init__(self, id: _Optional[str] = ..., room_type: _Optional[str] = ..., floor_polygon: _Optional[_Iterable[_Union[_common_pb2.PointXZ, _Mapping]]] = ...) -> None: ...

class SceneObject(_message.Message):
    __slots__ = ("id", "name", "object_type", "asset_id", "center", "aabb_size", "rotation_y_deg", "room_id", "parent", "structural")
    ID_FIELD_NUMBER: _ClassVar[int]
    NAME_FIELD_NUMBER: _ClassVar[int]
    OBJECT_TYPE_FIELD_NUMBER: _ClassVar[int]
    ASSET_ID_FIELD_NUMBER: _ClassVar[int]
    CENTER_FIELD_NUMBER: _ClassVar[int]
    AABB_SIZE_FIELD_NUMBER: _ClassVar[int]
    ROTATION_Y_DEG_FIELD_NUMBER: _ClassVar[int]
    ROOM_ID_FIELD_NUMBER: _ClassVar[int]
    PARENT_FIELD_NUMBER: _ClassVar[int]
    STRUCTURAL_FIELD_NUMBER: _ClassVar[int]
    id: int
    name: str
    object_type: str
    asset_id: str
    center: _common_pb2.Vec3
    aabb_size: _common_pb2.Vec3
    rotation_y_deg: float
    room_id: str
    parent: int
    structural: bool
    def __init__(self, id: _Optional[int] = ..., name: _Optional[str] = ..., object_type: _Optional[str] = ..., asset_id: _Optional[str] = ..., center: _Optional[_Union[_common_pb2.Vec3, _Mapping]] = ..., aabb_size: _Optional[_Union[_common_pb2.Vec3, _Mapping]] = ..., rotation_y_deg: _Optional[float] = ..., room_id: _Optional[str] = ..., parent: _Optional[int] = ..., structural: _Optional[bool] = ...) -> None: ...

class SceneInfo(_message.Message):
    __slots__ = ("house_id", "rooms", "objects", "navigable_area_m2", "bounds")
    HOUSE_ID_FIELD_NUMBER: _ClassVar[int]
    ROOMS_FIELD_NUMBER: _ClassVar[int]
    OBJECTS_FIELD_NUMBER: _ClassVar[int]
    NAVIGABLE_AREA_M2_FIELD_NUMBER: _ClassVar[int]
    BOUNDS_FIELD_NUMBER: _ClassVar[int]
    house_id: str
    rooms: _containers.RepeatedCompositeFieldContainer[RoomInfo]
    objects: _containers.RepeatedCompositeFieldContainer[SceneObject]
    navigable_area_m2: float
    bounds: _common_pb2.BoxXZ
    def __init__(self, house_id: _Optional[str] = ..., rooms: _Optional[_Iterable[_Union[RoomInfo, _Mapping]]] = ..., objects: _Optional[_Iterable[_Union[SceneObject, _Mapping]]] = ..., navigable_area_m2: _Optional[float] = ..., bounds: _Optional[_Union[_common_pb2.BoxXZ, _Mapping]] = ...) -> None: ...

class GeodesicDistanceRequest(_message.Message):
    __slots__ = ("session_id", "to")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    FROM_FIELD_NUMBER: _ClassVar[int]
    TO_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    to: _common_pb2.PointXZ
    def __init__(self, session_id: _Optional[str] = ..., to: _Optional[_Union[_common_pb2.PointXZ, _Mapping]] = ..., **kwargs) -> None: ...

class GeodesicDistanceResponse(_message.Message):
    __slots__ = ("distance_m",)
    DISTANCE_M_FIELD_NUMBER: _ClassVar[int]
    distance_m: float
    def __init__(self, distance_m: _Optional[float] = ...) -> None: ...

class CloseSessionRequest(_message.Message):
    __slots__ = ("session_id",)
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    def __init__(self, session_id: _Optional[str] = ...) -> None: ...

class CloseSessionResponse(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...
