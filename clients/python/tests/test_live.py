"""Against a real `tpmddn serve arena` on port 0 (see conftest.py: TPMDDN_BIN)."""

from __future__ import annotations

import json
import subprocess
import sys

import grpc
import numpy as np
import pytest

import tpmddn
from conftest import PACKAGE_ROOT

sys.path.insert(0, str(PACKAGE_ROOT / "examples"))
from random_agent import RandomAgent  # noqa: E402


def _in_range(result):
    for k in ("sr", "isr", "ispl"):
        assert 0.0 <= result[k] <= 100.0, (k, result[k])
    assert result["stl"] is None or result["stl"] >= 1.0


def test_random_agent_on_five_val_episodes(live_arena):
    with tpmddn.ArenaClient(live_arena.address, live_arena.token) as client:
        result = client.evaluate(RandomAgent(seed=1), split="val", episodes=5, progress=False)
    _in_range(result)
    assert len(result["episodes"]) == 5
    assert sorted(r["episode_id"] for r in result["episodes"]) == [f"val-{i:04d}" for i in range(5)]
    for r in result["episodes"]:
        assert 0.0 <= r["isr"] <= 1.0 and 1 <= r["steps"] <= 50
        assert r["stop_reason"] in {"all_done", "max_steps", "gave_up", "timed_out"}
    assert result["evaluation_id"].startswith("ev-")
    with tpmddn.ArenaClient(live_arena.address, live_arena.token) as client:
        ev = client.get_evaluation(result["evaluation_id"])
    assert ev.state == "done" and ev.episodes_done == 5


def test_concurrent_episodes_on_one_stream(live_arena):
    with tpmddn.ArenaClient(live_arena.address, live_arena.token) as client:
        result = client.evaluate(RandomAgent(seed=1), split="val", episodes=4, concurrency=4, progress=False)
    _in_range(result)
    assert sorted(r["episode_id"] for r in result["episodes"]) == [f"val-{i:04d}" for i in range(4)]


def test_the_same_actions_give_the_same_records(live_arena):
    with tpmddn.ArenaClient(live_arena.address, live_arena.token) as client:
        a = client.evaluate(RandomAgent(seed=3), split="val", episodes=["val-0007"], progress=False)
        b = client.evaluate(RandomAgent(seed=3), split="val", episodes=["val-0007"], concurrency=2, progress=False)
    keep = ("episode_id", "steps", "success", "isr", "ispl", "stop_reason", "path_length_m")
    assert [{k: r[k] for k in keep} for r in a["episodes"]] == [{k: r[k] for k in keep} for r in b["episodes"]]


def test_observations_have_the_sensor_shapes(live_arena):
    seen = []

    def act(obs):
        seen.append(obs)
        return tpmddn.Action.ROTATE_RIGHT if len(seen) < 3 else tpmddn.Action.DONE

    with tpmddn.ArenaClient(live_arena.address, live_arena.token) as client:
        ev = client.start(split="val", episodes=1, agent_name="shapes")
        s = ev.sensors
        assert s.width > 0 and s.height > 0
        client.play(ev, act, progress=False)
    obs = seen[0]
    assert obs.rgb.shape == (s.height, s.width, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.shape == (s.height, s.width) and obs.depth.dtype == np.float32
    assert np.isfinite(obs.depth).all() and (obs.depth >= 0).all() and obs.depth.max() > 0
    if s.semantic:
        assert obs.segmentation.shape == (s.height, s.width) and obs.segmentation.dtype == np.uint32
        ids = set(np.unique(obs.segmentation).tolist()) - {0}
        assert ids and ids <= set(obs.instance_types)
    assert (obs.pose.x, obs.pose.z) == (0.0, 0.0)  # the position is relative to the start; the yaw is a compass heading
    assert obs.instruction and obs.step == 0
    turned = (seen[1].pose.yaw_deg - obs.pose.yaw_deg) % 360.0
    assert seen[1].step == 1 and min(turned, 360.0 - turned) == pytest.approx(s.rotate_step_deg)


def test_look_around_when_offered(live_arena):
    with tpmddn.ArenaClient(live_arena.address, live_arena.token) as client:
        ev = client.start(split="val", episodes=1, agent_name="looker")
        if ev.sensors.panorama_views == 0:
            pytest.skip("this phase offers no panorama")
        views = []

        def act(obs):
            if obs.panorama is None and obs.step == 0:
                return tpmddn.LOOK_AROUND
            if obs.panorama is not None:
                views.append(obs.panorama)
            return tpmddn.Action.DONE

        client.play(ev, act, progress=False)
    assert len(views[0]) == ev.sensors.panorama_views
    assert views[0][0].rgb.shape == (ev.sensors.height, ev.sensors.width, 3)


def test_check_env_passes(live_arena):
    from gymnasium.utils.env_checker import check_env

    env = tpmddn.ArenaEnv(live_arena.address, live_arena.token, split="val", episodes=2)
    try:
        check_env(env, skip_render_check=True)
        obs, info = env.reset(seed=0)
        assert obs in env.observation_space and info["episode_id"] == "val-0000"
        total = 0
        while True:
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            total += 1
            if terminated or truncated:
                break
        assert 0.0 <= reward <= 1.0 and info["record"]["episode_id"] == "val-0000"
        assert total == info["record"]["steps"]
    finally:
        env.close()


def test_a_bad_token_is_unauthenticated(live_arena):
    with tpmddn.ArenaClient(live_arena.address, "tp-" + "0" * 64) as client:
        with pytest.raises(grpc.RpcError) as e:
            client.start(split="val", episodes=1)
        assert e.value.code() == grpc.StatusCode.UNAUTHENTICATED
    with tpmddn.ArenaClient(live_arena.address, live_arena.token) as good:
        ev = good.start(split="val", episodes=1, agent_name="victim")
    with tpmddn.ArenaClient(live_arena.address, "tp-wrong") as bad:
        stream = bad.open_stream(ev.evaluation_id)
        with pytest.raises(grpc.RpcError) as e:
            stream.recv()
        stream.close()
        assert e.value.code() == grpc.StatusCode.UNAUTHENTICATED


def test_unknown_episode_is_invalid_argument(live_arena):
    with tpmddn.ArenaClient(live_arena.address, live_arena.token) as client:
        with pytest.raises(grpc.RpcError) as e:
            client.start(split="val", episodes=["val-9999"])
    assert e.value.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert "val-9999" in e.value.details()


@pytest.mark.parametrize("example", ["random_agent.py", "heuristic_agent.py"])
def test_examples_print_the_aggregate(live_arena, example):
    out = subprocess.run(
        [sys.executable, str(PACKAGE_ROOT / "examples" / example), "--server", live_arena.address,
         "--token", live_arena.token, "--split", "val", "--episodes", "5", "--json"],
        capture_output=True, text=True, timeout=600,
    )
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert {"sr", "isr", "ispl", "stl", "episodes"} <= set(doc)
    _in_range(doc)
    assert len(doc["episodes"]) == 5
