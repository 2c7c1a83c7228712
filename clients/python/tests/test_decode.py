"""Decoding and encoding of the protocol's messages, no server needed."""

from __future__ import annotations

import numpy as np
import pytest

import tpmddn
from tpmddn.v1 import arena_pb2, common_pb2, episodes_pb2
from tpmddn._http import parse_sse


def _sensors(w=5, h=3, semantic=True):
    return tpmddn.Sensors.from_proto(arena_pb2.SensorSpec(width=w, height=h, semantic=semantic, panorama_views=4))


def _view(w=5, h=3, semantic=True):
    rgb = np.arange(h * w * 3, dtype=np.uint8).reshape(h, w, 3)
    depth = (np.arange(h * w, dtype=np.float32) * 0.5).reshape(h, w)
    inst = np.arange(h * w, dtype=np.uint32).reshape(h, w) % 3
    v = arena_pb2.View(
        rgb=rgb.tobytes(),
        depth_m=depth.astype("<f4").tobytes(),
        start_from_camera=list(np.eye(4).ravel()),
        pose=arena_pb2.ArenaPose(x=1.25, z=-0.5, yaw_deg=90, horizon_deg=30),
    )
    if semantic:
        v.instance = inst.astype("<u4").tobytes()
        v.instance_types.update({1: "Sofa", 2: "Television"})
    return v, rgb, depth, inst


def test_view_decodes_to_shaped_arrays():
    v, rgb, depth, inst = _view()
    d = tpmddn.decode_view(v, 5, 3)
    assert d.rgb.shape == (3, 5, 3) and d.rgb.dtype == np.uint8
    assert d.depth.shape == (3, 5) and d.depth.dtype == np.float32
    assert d.segmentation.shape == (3, 5) and d.segmentation.dtype == np.uint32
    np.testing.assert_array_equal(d.rgb, rgb)
    np.testing.assert_array_equal(d.depth, depth)
    np.testing.assert_array_equal(d.segmentation, inst)
    assert d.instance_types == {1: "Sofa", 2: "Television"}
    assert d.types_in_view() == {"Sofa", "Television"}
    assert tuple(d.pose) == (1.25, -0.5, 90.0, 30.0)
    assert d.pose.as_array().shape == (4,)
    assert d.start_from_camera.shape == (4, 4)
    d.rgb[0, 0, 0] = 7  # writable, not a view of the message
    d.depth[0, 0] = 1.0


def test_depth_is_little_endian_f32():
    v = arena_pb2.View(rgb=bytes(3), depth_m=np.array([1.5], dtype="<f4").tobytes())
    assert tpmddn.decode_view(v, 1, 1).depth[0, 0] == np.float32(1.5)
    v = arena_pb2.View(rgb=bytes(3), depth_m=np.array([1.5], dtype=">f4").tobytes())
    assert tpmddn.decode_view(v, 1, 1).depth[0, 0] != np.float32(1.5)


def test_no_segmentation_without_the_semantic_sensor():
    v, *_ = _view(semantic=False)
    d = tpmddn.decode_view(v, 5, 3)
    assert d.segmentation is None and d.instance_types == {} and d.types_in_view() == set()


@pytest.mark.parametrize("field", ["rgb", "depth_m", "instance"])
def test_a_buffer_of_the_wrong_length_is_an_error(field):
    v, *_ = _view()
    setattr(v, field, getattr(v, field)[:-1])
    with pytest.raises(tpmddn.DecodeError, match=field):
        tpmddn.decode_view(v, 5, 3)


def test_observation_carries_the_episode_and_feedback():
    v, *_ = _view()
    begin = tpmddn.Begin("val-0001", 1, "find a sofa", 50, _sensors())
    o = arena_pb2.Observation(
        episode_id="val-0001", step=3, view=v,
        last_action=common_pb2.ACTION_MOVE_AHEAD, last_feedback=common_pb2.ACTION_FEEDBACK_OBSTRUCTED,
    )
    obs = tpmddn.decode_observation(o, begin)
    assert (obs.episode_id, obs.step, obs.instruction, obs.max_steps, obs.steps_left) == ("val-0001", 3, "find a sofa", 50, 47)
    assert obs.last_action is tpmddn.Action.MOVE_AHEAD
    assert obs.last_feedback is tpmddn.Feedback.OBSTRUCTED
    assert obs.rgb.shape == (3, 5, 3) and obs.depth.shape == (3, 5) and obs.segmentation.shape == (3, 5)
    start = tpmddn.decode_observation(arena_pb2.Observation(episode_id="val-0001", view=v), begin)
    assert start.last_action is None and start.last_feedback is None


@pytest.mark.parametrize(
    "value,expected",
    [
        (1, tpmddn.Action.MOVE_AHEAD),
        (tpmddn.Action.DONE, tpmddn.Action.DONE),
        ("MoveAhead", tpmddn.Action.MOVE_AHEAD),
        ("rotate_left", tpmddn.Action.ROTATE_LEFT),
        ("ACTION_LOOK_DOWN", tpmddn.Action.LOOK_DOWN),
        (np.int64(3), tpmddn.Action.ROTATE_RIGHT),
    ],
)
def test_actions_parse(value, expected):
    assert tpmddn.Action.parse(value) is expected


@pytest.mark.parametrize("value", [0, 7, "Jump", True, None, 1.0])
def test_bad_actions_are_refused(value):
    with pytest.raises(ValueError):
        tpmddn.Action.parse(value)


def test_answers_become_agent_messages():
    m = tpmddn.action_message("e", 4, "MoveAhead")
    assert m.WhichOneof("message") == "action"
    assert (m.action.episode_id, m.action.step, m.action.action) == ("e", 4, common_pb2.ACTION_MOVE_AHEAD)
    assert not m.action.HasField("subtask_index")
    m = tpmddn.action_message("e", 5, (tpmddn.Action.DONE, 2))
    assert m.action.action == common_pb2.ACTION_DONE and m.action.subtask_index == 2
    m = tpmddn.action_message("e", 5, (tpmddn.Action.DONE, 0))
    assert m.action.HasField("subtask_index") and m.action.subtask_index == 0
    m = tpmddn.action_message("e", 6, tpmddn.LOOK_AROUND, _sensors())
    assert m.WhichOneof("message") == "look_around" and m.look_around.step == 6
    with pytest.raises(ValueError):
        tpmddn.action_message("e", 6, (tpmddn.Action.MOVE_AHEAD, 1))
    no_panorama = tpmddn.Sensors.from_proto(arena_pb2.SensorSpec(width=1, height=1, panorama_views=0))
    with pytest.raises(ValueError, match="panorama"):
        tpmddn.action_message("e", 6, tpmddn.LOOK_AROUND, no_panorama)


def test_look_around_is_a_singleton_through_copies():
    import copy
    import pickle

    assert copy.deepcopy(tpmddn.LOOK_AROUND) is tpmddn.LOOK_AROUND
    assert pickle.loads(pickle.dumps(tpmddn.LOOK_AROUND)) is tpmddn.LOOK_AROUND


def test_records_and_metrics_as_dicts():
    r = episodes_pb2.EpisodeRecord(
        episode_id="val-0000", stop_reason=episodes_pb2.STOP_REASON_TIMED_OUT, steps=12, isr=1 / 3,
        subtasks=[episodes_pb2.SubtaskResult(index=0, found=True, found_step=4)],
        usage=common_pb2.ReasonerUsage(prompt_tokens=5),
    )
    d = tpmddn.record_to_dict(r)
    assert d["episode_id"] == "val-0000" and d["stop_reason"] == "timed_out" and d["steps"] == 12
    assert d["success"] is False and d["subtasks"][0]["found_step"] == 4
    assert d["usage"]["prompt_tokens"] == 5 and "error" not in d
    from tpmddn.observation import metrics_to_percentages

    m = metrics_to_percentages(episodes_pb2.Metrics(sr=0.2, isr=0.5, ispl=0.25))
    assert (m["sr"], m["isr"], m["ispl"], m["stl"]) == (pytest.approx(20.0), 50.0, 25.0, None)
    assert metrics_to_percentages(episodes_pb2.Metrics(stl=17.5))["stl"] == 17.5


def test_episode_ids():
    assert tpmddn.episode_ids("val", None) == []
    assert tpmddn.episode_ids("val", 3) == ["val-0000", "val-0001", "val-0002"]
    assert tpmddn.episode_ids("test-long", 1) == ["test-long-0000"]
    assert tpmddn.episode_ids("val", ["val-0007"]) == ["val-0007"]
    with pytest.raises(ValueError):
        tpmddn.episode_ids("val", 0)


def test_server_sent_events_parse():
    raw = [
        b": keep-alive\n", b"event: run\n", b"id: 1\n", b'data: {"run": {"state": "running"}}\n', b"\n",
        b"event: episode_finished\n", b"data: not json\n", b"\n",
    ]
    events = list(parse_sse(raw))
    assert events[0] == {"event": "run", "id": "1", "data": {"run": {"state": "running"}}}
    assert events[1]["event"] == "episode_finished" and events[1]["data"] == "not json"


def test_env_spaces_follow_the_sensors():
    from tpmddn.env import observation_space

    space = observation_space(_sensors(w=7, h=4, semantic=True))
    assert space["rgb"].shape == (4, 7, 3) and space["rgb"].dtype == np.uint8
    assert space["depth"].shape == (4, 7) and space["depth"].dtype == np.float32
    assert space["segmentation"].dtype == np.uint32
    assert space["pose"].shape == (4,)
    assert space["instruction"].contains("Find a sofa — then, a TV; please.")
    assert "segmentation" not in observation_space(_sensors(semantic=False)).spaces
