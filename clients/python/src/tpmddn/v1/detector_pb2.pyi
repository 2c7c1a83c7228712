from tpmddn.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class DetectRequest(_message.Message):
    __slots__ = ("images", "classes", "min_score", "want_masks")
    IMAGES_FIELD_NUMBER: _ClassVar[int]
    CLASSES_FIELD_NUMBER: _ClassVar[int]
    MIN_SCORE_FIELD_NUMBER: _ClassVar[int]
    WANT_MASKS_FIELD_NUMBER: _ClassVar[int]
    images: _containers.RepeatedCompositeFieldContainer[_common_pb2.RgbImage]
    classes: _containers.RepeatedScalarFieldContainer[str]
    min_score: float
    want_masks: bool
    def __init__(self, images: _Optional[_Iterable[_Union[_common_pb2.RgbImage, _Mapping]]] = ..., classes: _Optional[_Iterable[str]] = ..., min_score: _Optional[float] = ..., want_masks: _Optional[bool] = ...) -> None: ...

class PixelBox(_message.Message):
    __slots__ = ("x_min", "y_min", "x_max", "y_max")
    X_MIN_FIELD_NUMBER: _ClassVar[int]
    Y_MIN_FIELD_NUMBER: _ClassVar[int]
    X_MAX_FIELD_NUMBER: _ClassVar[int]
    Y_MAX_FIELD_NUMBER: _ClassVar[int]
    x_min: float
    y_min: float
    x_max: float
    y_max: float
    def __init__(self, x_min: _Optional[float] = ..., y_min: _Optional[float] = ..., x_max: _Optional[float] = ..., y_max: _Optional[float] = ...) -> None: ...

class Detection(_message.Message):
    __slots__ = ("class_name", "score", "box", "mask")
    CLASS_NAME_FIELD_NUMBER: _ClassVar[int]
    SCORE_FIELD_NUMBER: _ClassVar[int]
    BOX_FIELD_NUMBER: _ClassVar[int]
    MASK_FIELD_NUMBER: _ClassVar[int]
    class_name: str
    score: float
    box: PixelBox
    mask: bytes
    def __init__(self, class_name: _Optional[str] = ..., score: _Optional[float] = ..., box: _Optional[_Union[PixelBox, _Mapping]] = ..., mask: _Optional[bytes] = ...) -> None: ...

class ImageDetections(_message.Message):
    __slots__ = ("detections",)
    DETECTIONS_FIELD_NUMBER: _ClassVar[int]
    detections: _containers.RepeatedCompositeFieldContainer[Detection]
    def __init__(self, detections: _Optional[_Iterable[_Union[Detection, _Mapping]]] = ...) -> None: ...

class DetectResponse(_message.Message):
    __slots__ = ("results", "detector")
    RESULTS_FIELD_NUMBER: _ClassVar[int]
    DETECTOR_FIELD_NUMBER: _ClassVar[int]
    results: _containers.RepeatedCompositeFieldContainer[ImageDetections]
    detector: str
    def __init__(self, results: _Optional[_Iterable[_Union[ImageDetections, _Mapping]]] = ..., detector: _Optional[str] = ...) -> None: ...

class DescribeDetectorRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class DetectorInfo(_message.Message):
    __slots__ = ("name", "version", "open_vocabulary", "classes", "produces_masks")
    NAME_FIELD_NUMBER: _ClassVar[int]
    VERSION_FIELD_NUMBER: _ClassVar[int]
    OPEN_VOCABULARY_FIELD_NUMBER: _ClassVar[int]
    CLASSES_FIELD_NUMBER: _ClassVar[int]
    PRODUCES_MASKS_FIELD_NUMBER: _ClassVar[int]
    name: str
    version: str
    open_vocabulary: bool
    classes: _containers.RepeatedScalarFieldContainer[str]
    produces_masks: bool
    def __init__(self, name: _Optional[str] = ..., version: _Optional[str] = ..., open_vocabulary: _Optional[bool] = ..., classes: _Optional[_Iterable[str]] = ..., produces_masks: _Optional[bool] = ...) -> None: ...
