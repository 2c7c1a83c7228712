"""The client's protocol handling against an in-process fake Arena (tests/fake_arena.py)."""

from __future__ import annotations

import grpc
import numpy as np
import pytest

import tpmddn


class Scripted:
    """Two MoveAheads, then Done: the fake scores it a success."""

    def __init__(self):
        self.resets = 0
        self.seen: list[tuple[str, int]] = []
        self.ended: list[dict] = []

    def reset(self, begin):
        self.resets += 1
        self.episode = begin.episode_id

    def act(self, obs):
        assert obs.episode_id == self.episode  # one instance per running episode
        self.seen.append((obs.episode_id, obs.step))
        return tpmddn.Action.MOVE_AHEAD if obs.step < 2 else (tpmddn.Action.DONE, 0)

    def episode_end(self, record):
        self.ended.append(record)


def test_evaluate_plays_every_episode_and_sends_the_token(fake_arena):
    address, token, servicer = fake_arena
    agent = Scripted()
    with tpmddn.ArenaClient(address, token) as client:
        result = client.evaluate(agent, split="val", episodes=3, progress=False)
    assert [r["episode_id"] for r in result["episodes"]] == ["val-0000", "val-0001", "val-0002"]
    assert result["sr"] == 100.0 and result["isr"] == 100.0 and result["stl"] == 3.0
    assert agent.resets == 3 and len(agent.ended) == 3
    assert all(md.get("authorization") == f"Bearer {token}" for md in servicer.seen_metadata)
    assert len(servicer.seen_metadata) == 2  # StartEvaluation and Play


def test_concurrent_episodes_get_their_own_agent(fake_arena):
    address, token, _ = fake_arena
    prototype = Scripted()
    with tpmddn.ArenaClient(address, token) as client:
        result = client.evaluate(prototype, split="val", episodes=5, concurrency=3, progress=False)
    assert sorted(r["episode_id"] for r in result["episodes"]) == [f"val-{i:04d}" for i in range(5)]
    assert result["sr"] == 100.0
    assert prototype.resets == 0  # copies played, the prototype untouched


def test_an_agent_class_is_a_factory_and_a_function_is_an_agent(fake_arena):
    address, token, _ = fake_arena
    with tpmddn.ArenaClient(address, token) as client:
        r1 = client.evaluate(Scripted, split="val", episodes=2, concurrency=2, progress=False)
        r2 = client.evaluate(lambda obs: "RotateLeft", split="val", episodes=1, progress=False)
    assert r1["sr"] == 100.0
    assert r2["sr"] == 0.0 and r2["stl"] is None and r2["episodes"][0]["stop_reason"] == "max_steps"


def test_look_around_gives_a_panorama_then_acts_again(fake_arena):
    address, token, _ = fake_arena

    class Looker:
        def reset(self, begin):
            self.asked = 0

        def act(self, obs):
            if obs.panorama is None:
                self.asked += 1
                return tpmddn.LOOK_AROUND
            assert len(obs.panorama) == 4
            assert [v.pose.yaw_deg for v in obs.panorama] == [0, 90, 180, 270]
            assert obs.panorama[0].rgb.shape == obs.rgb.shape
            return tpmddn.Action.MOVE_AHEAD if obs.step < 2 else tpmddn.Action.DONE

    with tpmddn.ArenaClient(address, token) as client:
        result = client.evaluate(Looker(), split="val", episodes=1, progress=False)
    assert result["sr"] == 100.0


def test_observations_are_decoded(fake_arena):
    address, token, _ = fake_arena
    seen = []

    def act(obs):
        seen.append(obs)
        return tpmddn.Action.MOVE_AHEAD

    with tpmddn.ArenaClient(address, token) as client:
        client.evaluate(act, split="val", episodes=1, progress=False)
    first, second = seen[0], seen[1]
    assert first.rgb.shape == (6, 8, 3) and first.rgb.dtype == np.uint8
    assert first.depth.shape == (6, 8) and first.depth.dtype == np.float32
    assert first.segmentation.shape == (6, 8) and first.instance_types == {1: "Wall", 2: "Sofa"}
    assert first.pose.x == 0.0 and second.pose.x == 0.25
    assert first.last_action is None and second.last_action is tpmddn.Action.MOVE_AHEAD
    assert second.last_feedback is tpmddn.Feedback.SUCCESS
    assert first.instruction.startswith("find a sofa")


def test_a_bad_token_is_unauthenticated(fake_arena):
    address, _, _ = fake_arena
    with tpmddn.ArenaClient(address, "tp-wrong") as client:
        with pytest.raises(grpc.RpcError) as e:
            client.evaluate(Scripted(), split="val", episodes=1, progress=False)
    assert e.value.code() == grpc.StatusCode.UNAUTHENTICATED


def test_agent_errors_surface(fake_arena):
    address, token, _ = fake_arena

    def broken(obs):
        raise KeyError("boom")

    with tpmddn.ArenaClient(address, token) as client:
        with pytest.raises(KeyError):
            client.evaluate(broken, split="val", episodes=1, progress=False)
        with pytest.raises(ValueError):
            client.evaluate(lambda obs: "Fly", split="val", episodes=1, progress=False)


def test_progress_bar_goes_to_stderr(fake_arena, capsys):
    address, token, _ = fake_arena
    with tpmddn.ArenaClient(address, token) as client:
        client.evaluate(Scripted(), split="val", episodes=2, progress=True)
    out, err = capsys.readouterr()
    assert out == "" and "2/2 episodes" in err


def test_the_env_passes_check_env(fake_arena):
    from gymnasium.utils.env_checker import check_env

    address, token, _ = fake_arena
    env = tpmddn.ArenaEnv(address, token, split="val", episodes=3)
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()


def test_the_env_ends_episodes(fake_arena):
    address, token, _ = fake_arena
    env = tpmddn.ArenaEnv(address, token, split="val", episodes=["val-0004", "val-0005"])
    try:
        obs, info = env.reset(seed=1)
        assert info["episode_id"] == "val-0004" and obs["rgb"].shape == (6, 8, 3)
        assert obs in env.observation_space
        for action in (0, 0):
            obs, reward, terminated, truncated, info = env.step(action)
            assert (reward, terminated, truncated) == (0.0, False, False)
        obs, reward, terminated, truncated, info = env.step(5)  # Done, near the sofa
        assert terminated and not truncated and reward == 1.0 and info["record"]["success"]
        with pytest.raises(RuntimeError):
            env.step(0)
        obs, info = env.reset()
        assert info["episode_id"] == "val-0005"
        for _ in range(6):
            obs, reward, terminated, truncated, info = env.step(1)
        assert truncated and not terminated and reward == 0.0
        assert info["record"]["stop_reason"] == "max_steps"
        _, info = env.reset()
        assert info["episode_id"] == "val-0004"  # round again
    finally:
        env.close()


@pytest.mark.parametrize("example", ["random_agent.py", "heuristic_agent.py"])
def test_examples_run_in_one_command(fake_arena, example):
    import json
    import subprocess
    import sys

    from conftest import PACKAGE_ROOT

    address, token, _ = fake_arena
    out = subprocess.run(
        [sys.executable, str(PACKAGE_ROOT / "examples" / example), "--server", address, "--token", token,
         "--split", "val", "--episodes", "5", "--json"],
        capture_output=True, text=True, timeout=120,
    )
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert {"sr", "isr", "ispl", "stl", "episodes"} <= set(doc) and len(doc["episodes"]) == 5
    assert "5/5 episodes" in out.stderr
    if example == "heuristic_agent.py":
        assert doc["sr"] == 100.0  # walks to the fake's sofa and declares it
