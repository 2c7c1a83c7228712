"""A thin wrapper of the orchestrator's episodes REST API (`tpmddn serve orchestrator
--http-listen ADDR`): submit a run of a built-in method, watch it, read its records.

    api = tpmddn.episodes.EpisodesClient("http://127.0.0.1:8080")
    run = api.submit_run(split="val", limit=5, method="awm")
    final = api.wait(run["run_id"])            # follows the run's server-sent events
    print(final["state"], final["metrics"])
    records = api.records(run["run_id"])

Bodies are the API's JSON (field names as in episodes.proto; rates in [0, 1]). Errors raise
`tpmddn.episodes.ApiError` with the HTTP status and the server's code and message.
"""

from __future__ import annotations

import time
from typing import Any, Callable, Iterator, Optional, Sequence
from urllib.parse import quote

from ._http import ApiError, RestClient, parse_sse

#: Run states after which nothing changes.
TERMINAL_STATES = frozenset({"succeeded", "failed", "cancelled", "degraded"})


class EpisodesClient(RestClient):
    """The episodes API at `base_url`; the token, when given, is sent as `Authorization:
    Bearer` (it identifies the submitter for the run queue's fairness)."""

    def submit_run(
        self,
        body: Optional[dict[str, Any]] = None,
        *,
        split: Optional[str] = None,
        episode_ids: Sequence[str] = (),
        limit: int = 0,
        method: str = "awm",
        max_steps: Optional[int] = None,
        success_distance_m: Optional[float] = None,
        repeats: int = 0,
        seed: int = 0,
        label: str = "",
        request_id: str = "",
        agent: Optional[dict[str, Any]] = None,
    ) -> dict[str, Any]:
        """POST /v1/runs: a run of a built-in `method` on `split` (or the full request `body`)."""
        if body is None:
            if split is None:
                raise TypeError("submit_run: give a split (or the whole request body)")
            body = {
                "dataset": {"split": split, "episode_ids": list(episode_ids), "limit": int(limit)},
                "agent": dict(agent) if agent is not None else {"method": method},
                "repeats": int(repeats),
                "seed": int(seed),
                "label": label,
                "request_id": request_id,
            }
            if agent is not None and "method" not in body["agent"]:
                body["agent"]["method"] = method
            if max_steps is not None:
                body["max_steps"] = int(max_steps)
            if success_distance_m is not None:
                body["success_distance_m"] = float(success_distance_m)
        return self.post_json("/v1/runs", body)

    def get_run(self, run_id: str, include_episodes: bool = False) -> dict[str, Any]:
        """GET /v1/runs/{id}."""
        return self.get_json(f"/v1/runs/{quote(run_id, safe='')}", include_episodes=include_episodes)

    def list_runs(self, states: Sequence[str] = (), page_size: int = 0, page_token: str = "") -> dict[str, Any]:
        """GET /v1/runs: {"runs": [...], "next_page_token": ...}, newest first."""
        return self.get_json(
            "/v1/runs", states=",".join(states), page_size=page_size or None, page_token=page_token
        )

    def cancel_run(self, run_id: str) -> dict[str, Any]:
        """POST /v1/runs/{id}/cancel (idempotent)."""
        return self.post_json(f"/v1/runs/{quote(run_id, safe='')}/cancel")

    def events(self, run_id: str, include_steps: bool = False, timeout: Optional[float] = None) -> Iterator[dict[str, Any]]:  # type: ignore[override]
        """GET /v1/runs/{id}/events: the run's progress as server-sent events, each
        {"event": "run" | "episode_started" | "episode_step" | "status" | "episode_finished",
        "id": sequence, "data": the RunEvent}; ends when the server closes the stream."""
        return super().events(
            f"/v1/runs/{quote(run_id, safe='')}/events", timeout=timeout, include_steps=include_steps
        )

    def wait(
        self,
        run_id: str,
        *,
        on_event: Optional[Callable[[dict[str, Any]], None]] = None,
        timeout: Optional[float] = None,
        include_episodes: bool = True,
    ) -> dict[str, Any]:
        """Follows the run's events until it is in a terminal state, then returns it (with its
        records). `on_event` sees every event; `timeout` bounds the wait (seconds)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            left = None if deadline is None else max(deadline - time.monotonic(), 0.1)
            try:
                for ev in self.events(run_id, timeout=left):
                    if on_event is not None:
                        on_event(ev)
                    data = ev.get("data")
                    if ev.get("event") == "run" and isinstance(data, dict):
                        if data.get("run", {}).get("state") in TERMINAL_STATES:
                            return self.get_run(run_id, include_episodes=include_episodes)
            except (TimeoutError, OSError):
                if deadline is not None and time.monotonic() >= deadline:
                    raise TimeoutError(f"run {run_id} did not end within {timeout} s") from None
            run = self.get_run(run_id, include_episodes=include_episodes)
            if run.get("state") in TERMINAL_STATES:
                return run
            if deadline is not None and time.monotonic() >= deadline:
                raise TimeoutError(f"run {run_id} did not end within {timeout} s")
            time.sleep(0.5)

    def records(self, run_id: str) -> list[dict[str, Any]]:
        """The run's episode records."""
        return list(self.get_run(run_id, include_episodes=True).get("episodes", []))

    def trajectory(self, run_id: str, episode_id: str, repeat: int = 0) -> dict[str, Any]:
        """GET /v1/runs/{id}/episodes/{episode}/{repeat}/trajectory."""
        return self.get_json(
            f"/v1/runs/{quote(run_id, safe='')}/episodes/{quote(episode_id, safe='')}/{int(repeat)}/trajectory"
        )

    def top_down_png(self, run_id: str, episode_id: str, repeat: int = 0, max_side_px: int = 0) -> bytes:
        """GET .../topdown.png: the PNG bytes."""
        png, _ = self.get_bytes(
            f"/v1/runs/{quote(run_id, safe='')}/episodes/{quote(episode_id, safe='')}/{int(repeat)}/topdown.png",
            max_side_px=max_side_px or None,
        )
        return png

    def capabilities(self) -> dict[str, Any]:
        """GET /v1/capabilities: methods, reasoner backends, segmenters."""
        return self.get_json("/v1/capabilities")

    def openapi(self) -> dict[str, Any]:
        """GET /openapi.json."""
        return self.get_json("/openapi.json")


Client = EpisodesClient

__all__ = ["ApiError", "Client", "EpisodesClient", "TERMINAL_STATES", "parse_sse"]
