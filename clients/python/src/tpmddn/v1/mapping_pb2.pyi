from tpmddn.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class MappingSettings(_message.Message):
    __slots__ = ("segmenter", "min_score", "new_object_os", "merge_os", "merge_ros", "overlap_distance_m", "match_iou", "grid_cell_m", "floor_max_height_m", "obstacle_max_height_m", "obstacle_dilation_m", "ignored_classes")
    SEGMENTER_FIELD_NUMBER: _ClassVar[int]
    MIN_SCORE_FIELD_NUMBER: _ClassVar[int]
    NEW_OBJECT_OS_FIELD_NUMBER: _ClassVar[int]
    MERGE_OS_FIELD_NUMBER: _ClassVar[int]
    MERGE_ROS_FIELD_NUMBER: _ClassVar[int]
    OVERLAP_DISTANCE_M_FIELD_NUMBER: _ClassVar[int]
    MATCH_IOU_FIELD_NUMBER: _ClassVar[int]
    GRID_CELL_M_FIELD_NUMBER: _ClassVar[int]
    FLOOR_MAX_HEIGHT_M_FIELD_NUMBER: _ClassVar[int]
    OBSTACLE_MAX_HEIGHT_M_FIELD_NUMBER: _ClassVar[int]
    OBSTACLE_DILATION_M_FIELD_NUMBER: _ClassVar[int]
    IGNORED_CLASSES_FIELD_NUMBER: _ClassVar[int]
    segmenter: str
    min_score: float
    new_object_os: float
    merge_os: float
    merge_ros: float
    overlap_distance_m: float
    match_iou: float
    grid_cell_m: float
    floor_max_height_m: float
    obstacle_max_height_m: float
    obstacle_dilation_m: float
    ignored_classes: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, segmenter: _Optional[str] = ..., min_score: _Optional[float] = ..., new_object_os: _Optional[float] = ..., merge_os: _Optional[float] = ..., merge_ros: _Optional[float] = ..., overlap_distance_m: _Optional[float] = ..., match_iou: _Optional[float] = ..., grid_cell_m: _Optional[float] = ..., floor_max_height_m: _Optional[float] = ..., obstacle_max_height_m: _Optional[float] = ..., obstacle_dilation_m: _Optional[float] = ..., ignored_classes: _Optional[_Iterable[str]] = ...) -> None: ...

class IntegrateRequest(_message.Message):
    __slots__ = ("episode_id", "step", "frames", "settings")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    FRAMES_FIELD_NUMBER: _ClassVar[int]
    SETTINGS_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    step: int
    frames: _containers.RepeatedCompositeFieldContainer[_common_pb2.Frame]
    settings: MappingSettings
    def __init__(self, episode_id: _Optional[str] = ..., step: _Optional[int] = ..., frames: _Optional[_Iterable[_Union[_common_pb2.Frame, _Mapping]]] = ..., settings: _Optional[_Union[MappingSettings, _Mapping]] = ...) -> None: ...

class IntegrateResponse(_message.Message):
    __slots__ = ("detections", "objects_added", "objects_updated", "objects_total", "changed")
    DETECTIONS_FIELD_NUMBER: _ClassVar[int]
    OBJECTS_ADDED_FIELD_NUMBER: _ClassVar[int]
    OBJECTS_UPDATED_FIELD_NUMBER: _ClassVar[int]
    OBJECTS_TOTAL_FIELD_NUMBER: _ClassVar[int]
    CHANGED_FIELD_NUMBER: _ClassVar[int]
    detections: int
    objects_added: int
    objects_updated: int
    objects_total: int
    changed: _containers.RepeatedCompositeFieldContainer[_common_pb2.ObjectMemoryEntry]
    def __init__(self, detections: _Optional[int] = ..., objects_added: _Optional[int] = ..., objects_updated: _Optional[int] = ..., objects_total: _Optional[int] = ..., changed: _Optional[_Iterable[_Union[_common_pb2.ObjectMemoryEntry, _Mapping]]] = ...) -> None: ...

class ListObjectsRequest(_message.Message):
    __slots__ = ("episode_id", "object_classes")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    OBJECT_CLASSES_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    object_classes: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, episode_id: _Optional[str] = ..., object_classes: _Optional[_Iterable[str]] = ...) -> None: ...

class ListObjectsResponse(_message.Message):
    __slots__ = ("objects",)
    OBJECTS_FIELD_NUMBER: _ClassVar[int]
    objects: _containers.RepeatedCompositeFieldContainer[_common_pb2.ObjectMemoryEntry]
    def __init__(self, objects: _Optional[_Iterable[_Union[_common_pb2.ObjectMemoryEntry, _Mapping]]] = ...) -> None: ...

class GetGridsRequest(_message.Message):
    __slots__ = ("episode_id", "layers")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    LAYERS_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    layers: _containers.RepeatedScalarFieldContainer[_common_pb2.GridLayer]
    def __init__(self, episode_id: _Optional[str] = ..., layers: _Optional[_Iterable[_Union[_common_pb2.GridLayer, str]]] = ...) -> None: ...

class GetGridsResponse(_message.Message):
    __slots__ = ("grids",)
    GRIDS_FIELD_NUMBER: _ClassVar[int]
    grids: _containers.RepeatedCompositeFieldContainer[_common_pb2.Grid]
    def __init__(self, grids: _Optional[_Iterable[_Union[_common_pb2.Grid, _Mapping]]] = ...) -> None: ...

class ResetMapRequest(_message.Message):
    __slots__ = ("episode_id",)
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    def __init__(self, episode_id: _Optional[str] = ...) -> None: ...

class ResetMapResponse(_message.Message):
    __slots__ = ("objects_removed",)
    OBJECTS_REMOVED_FIELD_NUMBER: _ClassVar[int]
    objects_removed: int
    def __init__(self, objects_removed: _Optional[int] = ...) -> None: ...
