"""Decoding of the Arena's messages into numpy arrays and plain Python values.

Buffers on the wire are row-major, `height` rows of `width` pixels (from the evaluation's
SensorSpec); multi-byte numbers are little-endian.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np
from google.protobuf import json_format

from .v1 import arena_pb2, common_pb2, episodes_pb2


class Action(enum.IntEnum):
    """The primitive actions (values are `tpmddn.v1.Action`'s)."""

    MOVE_AHEAD = common_pb2.ACTION_MOVE_AHEAD
    ROTATE_LEFT = common_pb2.ACTION_ROTATE_LEFT
    ROTATE_RIGHT = common_pb2.ACTION_ROTATE_RIGHT
    LOOK_UP = common_pb2.ACTION_LOOK_UP
    LOOK_DOWN = common_pb2.ACTION_LOOK_DOWN
    DONE = common_pb2.ACTION_DONE

    @classmethod
    def parse(cls, value: Any) -> "Action":
        """An Action from an Action, an int (the wire value), or a name: `MoveAhead`,
        `move_ahead`, `MOVE_AHEAD`, `ACTION_MOVE_AHEAD` (case-insensitive)."""
        if isinstance(value, cls):
            return value
        if isinstance(value, (bool, np.bool_)):
            raise ValueError(f"not an action: {value!r}")
        if isinstance(value, (int, np.integer)):
            return cls(int(value))
        if isinstance(value, str):
            bare = value.strip().upper()
            if bare.startswith("ACTION_"):
                bare = bare[len("ACTION_"):]
            bare = bare.replace("_", "").replace("-", "")
            for a in cls:
                if a.name.replace("_", "") == bare:
                    return a
        raise ValueError(
            f"not an action: {value!r} (expected one of {', '.join(a.name for a in cls)}, "
            "their values 1 to 6, or their names)"
        )


class Feedback(enum.IntEnum):
    """What the last action did (values are `tpmddn.v1.ActionFeedback`'s)."""

    UNSPECIFIED = common_pb2.ACTION_FEEDBACK_UNSPECIFIED
    SUCCESS = common_pb2.ACTION_FEEDBACK_SUCCESS
    OBSTRUCTED = common_pb2.ACTION_FEEDBACK_OBSTRUCTED
    OUT_OF_BOUNDS = common_pb2.ACTION_FEEDBACK_OUT_OF_BOUNDS


class _LookAround:
    """The sentinel an agent returns from `act` to ask for a panorama first."""

    _instance: Optional["_LookAround"] = None

    def __new__(cls) -> "_LookAround":
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "tpmddn.LOOK_AROUND"

    def __reduce__(self) -> str:
        return "LOOK_AROUND"

    def __copy__(self) -> "_LookAround":
        return self

    def __deepcopy__(self, memo: Any) -> "_LookAround":
        return self


#: Return this from `agent.act(obs)` to receive a panorama (`obs.panorama`, a list of Views)
#: before answering; `act` is then called again with the same observation.
LOOK_AROUND = _LookAround()


@dataclass(frozen=True)
class Sensors:
    """What the agent's body and sensors are (`tpmddn.v1.SensorSpec`)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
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

    @classmethod
    def from_proto(cls, spec: arena_pb2.SensorSpec) -> "Sensors":
        i = spec.intrinsics
        return cls(
            width=spec.width,
            height=spec.height,
            fx=i.fx,
            fy=i.fy,
            cx=i.cx,
            cy=i.cy,
            camera_height_m=spec.camera_height_m,
            radius_m=spec.radius_m,
            move_step_m=spec.move_step_m,
            rotate_step_deg=spec.rotate_step_deg,
            look_step_deg=spec.look_step_deg,
            min_horizon_deg=spec.min_horizon_deg,
            max_horizon_deg=spec.max_horizon_deg,
            panorama_views=spec.panorama_views,
            semantic=spec.semantic,
            step_deadline_ms=spec.step_deadline_ms,
            resume_grace_ms=spec.resume_grace_ms,
            success_distance_m=spec.success_distance_m,
            max_message_bytes=spec.max_message_bytes,
        )


@dataclass(frozen=True)
class Pose:
    """The agent's pose relative to the episode's start: displacement (x, z) in metres along the
    house's axes, compass yaw in degrees [0, 360) (0 faces +z, 90 faces +x) and camera horizon in
    degrees (positive looks down)."""

    x: float
    z: float
    yaw_deg: float
    horizon_deg: float

    def as_array(self) -> np.ndarray:
        """(x, z, yaw_deg, horizon_deg) as a float64 array."""
        return np.array([self.x, self.z, self.yaw_deg, self.horizon_deg], dtype=np.float64)

    def __iter__(self):
        return iter((self.x, self.z, self.yaw_deg, self.horizon_deg))


@dataclass
class View:
    """One camera view, decoded: `rgb` H×W×3 uint8, `depth` H×W float32 metres (0 where nothing
    was hit), `segmentation` H×W uint32 instance ids (None without the semantic sensor) with
    `instance_types` {id: object type}, `start_from_camera` the 4×4 camera-to-start transform,
    and the `pose`."""

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: Optional[np.ndarray]
    instance_types: dict[int, str]
    start_from_camera: Optional[np.ndarray]
    pose: Pose

    def types_in_view(self) -> set[str]:
        """The object types of the instances visible in this view (empty without segmentation)."""
        if self.segmentation is None:
            return set()
        ids = np.unique(self.segmentation)
        return {self.instance_types[int(i)] for i in ids if int(i) in self.instance_types}


@dataclass
class Begin:
    """An episode begins (`tpmddn.v1.EpisodeBegin`), with the evaluation's sensors."""

    episode_id: str
    index: int
    instruction: str
    max_steps: int
    sensors: Sensors


@dataclass
class Observation:
    """What the agent gets after the start and after every action.

    `step` is the number of actions taken so far; `last_action` / `last_feedback` are None at
    the start. `panorama` is filled (a list of Views, the first at the current yaw, each next
    rotated right) when the agent asked for one with LOOK_AROUND.
    """

    episode_id: str
    step: int
    instruction: str
    max_steps: int
    view: View
    last_action: Optional[Action]
    last_feedback: Optional[Feedback]
    panorama: Optional[list[View]] = None
    sensors: Optional[Sensors] = field(default=None, repr=False)

    # Shortcuts to the current view.
    @property
    def rgb(self) -> np.ndarray:
        return self.view.rgb

    @property
    def depth(self) -> np.ndarray:
        return self.view.depth

    @property
    def segmentation(self) -> Optional[np.ndarray]:
        return self.view.segmentation

    @property
    def instance_types(self) -> dict[int, str]:
        return self.view.instance_types

    @property
    def pose(self) -> Pose:
        return self.view.pose

    @property
    def steps_left(self) -> int:
        return max(0, self.max_steps - self.step)


class DecodeError(ValueError):
    """A message whose buffers disagree with the sensor spec."""


def _buffer(data: bytes, dtype: str, shape: tuple[int, ...], name: str) -> np.ndarray:
    expected = int(np.prod(shape)) * np.dtype(dtype).itemsize
    if len(data) != expected:
        raise DecodeError(f"{name}: {len(data)} bytes, expected {expected} for shape {shape}")
    # A copy: writable, owned, native byte order.
    return np.frombuffer(data, dtype=dtype).reshape(shape).astype(dtype[1:], copy=True)


def decode_view(view: arena_pb2.View, width: int, height: int) -> View:
    """A wire View as numpy arrays (`width`, `height` from the SensorSpec)."""
    if width <= 0 or height <= 0:
        raise DecodeError(f"sensor shape {width}x{height} is not positive")
    if view.rgb_runs or view.depth_runs or view.instance_runs:
        # Sent only to a client that asks (StartEvaluationRequest.run_length); this one does not.
        raise DecodeError("the view is run-length coded, which this client did not ask for")
    rgb = _buffer(view.rgb, "|u1", (height, width, 3), "rgb")
    depth = _buffer(view.depth_m, "<f4", (height, width), "depth_m")
    segmentation = None
    if view.instance:
        segmentation = _buffer(view.instance, "<u4", (height, width), "instance")
    start_from_camera = None
    if len(view.start_from_camera) == 16:
        start_from_camera = np.array(view.start_from_camera, dtype=np.float64).reshape(4, 4)
    p = view.pose
    return View(
        rgb=rgb,
        depth=depth,
        segmentation=segmentation,
        instance_types={int(k): v for k, v in view.instance_types.items()},
        start_from_camera=start_from_camera,
        pose=Pose(p.x, p.z, p.yaw_deg, p.horizon_deg),
    )


def decode_observation(obs: arena_pb2.Observation, begin: Begin) -> Observation:
    """A wire Observation of the episode that `begin` started."""
    s = begin.sensors
    return Observation(
        episode_id=obs.episode_id,
        step=obs.step,
        instruction=begin.instruction,
        max_steps=begin.max_steps,
        view=decode_view(obs.view, s.width, s.height),
        last_action=Action(obs.last_action) if obs.last_action else None,
        last_feedback=Feedback(obs.last_feedback) if obs.last_feedback else None,
        sensors=s,
    )


def decode_panorama(pano: arena_pb2.Panorama, sensors: Sensors) -> list[View]:
    """A wire Panorama's views."""
    return [decode_view(v, sensors.width, sensors.height) for v in pano.views]


def message_to_dict(message: Any) -> dict[str, Any]:
    """A protobuf message as a dict with the proto's field names, every field present
    (enums by name)."""
    return json_format.MessageToDict(
        message,
        preserving_proto_field_name=True,
        always_print_fields_with_no_presence=True,
    )


def record_to_dict(record: episodes_pb2.EpisodeRecord) -> dict[str, Any]:
    """An EpisodeRecord as a dict (proto field names; `stop_reason` as a lower-case name such as
    `all_done`, `max_steps`, `timed_out`; 64-bit integers as ints)."""
    d = message_to_dict(record)
    d["stop_reason"] = episodes_pb2.StopReason.Name(record.stop_reason).removeprefix("STOP_REASON_").lower()
    usage = d.get("usage")
    if isinstance(usage, dict):
        for k in ("prompt_tokens", "completion_tokens"):
            if k in usage:
                usage[k] = int(usage[k])
    if not record.HasField("error"):
        d.pop("error", None)
    return d


def metrics_to_percentages(metrics: episodes_pb2.Metrics) -> dict[str, Any]:
    """The aggregate as `tpmddn bench --json` prints it: SR, ISR, ISPL as percentages, STL in
    steps (None when no episode succeeded)."""
    return {
        "sr": metrics.sr * 100.0,
        "isr": metrics.isr * 100.0,
        "ispl": metrics.ispl * 100.0,
        "stl": metrics.stl if metrics.HasField("stl") else None,
        "scored_episodes": metrics.episodes,
        "subtasks": metrics.subtasks,
        "subtasks_found": metrics.subtasks_found,
    }
