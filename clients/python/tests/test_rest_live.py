"""The REST wrappers (tpmddn.episodes, tpmddn.leaderboard) against `tpmddn serve orchestrator`
and `tpmddn serve leaderboard` on port 0."""

from __future__ import annotations

import pytest

import tpmddn


def test_a_run_is_submitted_watched_and_read(live_rest):
    api = tpmddn.episodes.EpisodesClient(live_rest["orchestrator"], token="tp-notebook")
    caps = api.capabilities()
    assert "random" in [m["name"] for m in caps["methods"]]
    run = api.submit_run(split="val", limit=2, method="random", max_steps=10, seed=3, label="py")
    assert run["state"] in {"queued", "running"} and run["episodes_total"] == 2
    events = []
    final = api.wait(run["run_id"], on_event=events.append, timeout=300)
    assert final["state"] == "succeeded", final
    assert {e["event"] for e in events} >= {"run", "episode_finished"}
    records = api.records(run["run_id"])
    assert sorted(r["episode_id"] for r in records) == ["val-0000", "val-0001"]
    assert 0.0 <= final["metrics"]["sr"] <= 1.0
    t = api.trajectory(run["run_id"], "val-0000", 0)
    assert t["episode_id"] == "val-0000" and len(t["steps"]) == t["record"]["steps"]
    png = api.top_down_png(run["run_id"], "val-0000", 0, max_side_px=200)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    listed = api.list_runs(states=["succeeded"])
    assert run["run_id"] in [r["run_id"] for r in listed["runs"]]
    with pytest.raises(tpmddn.episodes.ApiError) as e:
        api.get_run("no-such-run")
    assert e.value.status == 404 and e.value.code == "NotFound"

    # The same run's actions, submitted to the leaderboard and scored by replay.
    lb = tpmddn.leaderboard.LeaderboardClient(live_rest["leaderboard"])
    body = {
        "participant": "notebook",
        "method": "random",
        "description": "the episodes API's random run",
        "split": "val",
        "episodes": [
            {
                "episode_id": r["episode_id"],
                "steps": [{"action": s["action"]} for s in api.trajectory(run["run_id"], r["episode_id"], 0)["steps"]],
            }
            for r in records
        ],
        "zero_shot": True,
        "large_model_inference": False,
        "explicit_history": False,
    }
    sub = lb.submit(body)
    scored = lb.wait(sub["submission_id"], timeout=300)
    assert scored["state"] == "scored", scored
    board = lb.leaderboard("val", rank_by="sr")
    assert board["split"] == "val"
    assert sub["submission_id"] in [e["submission"]["submission_id"] for e in lb.entries("val")]
    with pytest.raises(tpmddn.leaderboard.ApiError) as e:
        lb.leaderboard("val", rank_by="nonsense")
    assert e.value.status == 400
