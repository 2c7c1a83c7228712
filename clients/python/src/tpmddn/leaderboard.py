"""A thin wrapper of the leaderboard's REST API (`tpmddn serve leaderboard --http-listen ADDR`):
the ranked tables and submissions.

    lb = tpmddn.leaderboard.LeaderboardClient("http://127.0.0.1:8081")
    for entry in lb.leaderboard("val", rank_by="sr")["entries"]:
        print(entry["rank"], entry["submission"]["participant"], entry["submission"]["metrics"])

Rates are fractions in [0, 1] as the API gives them (the web page prints percentages).
"""

from __future__ import annotations

import time
from typing import Any, Iterator, Optional
from urllib.parse import quote

from ._http import ApiError, RestClient

#: Submission states after which nothing changes.
FINAL_STATES = frozenset({"scored", "rejected"})


class LeaderboardClient(RestClient):
    """The leaderboard at `base_url`."""

    def leaderboard(self, split: str, rank_by: str = "sr", page_size: int = 0, page_token: str = "") -> dict[str, Any]:
        """GET /v1/leaderboard/{split}: {"split", "rank_by", "entries": [{"rank", "submission"}],
        "next_page_token"}."""
        return self.get_json(
            f"/v1/leaderboard/{quote(split, safe='')}",
            rank_by=rank_by,
            page_size=page_size or None,
            page_token=page_token,
        )

    def entries(self, split: str, rank_by: str = "sr") -> Iterator[dict[str, Any]]:
        """Every entry of a split's table, following the pages."""
        token = ""
        while True:
            page = self.leaderboard(split, rank_by=rank_by, page_token=token)
            yield from page.get("entries", [])
            token = page.get("next_page_token", "")
            if not token:
                return

    def submission(self, submission_id: str, include_episodes: bool = False) -> dict[str, Any]:
        """GET /v1/submissions/{id}: a submission, its scores and (optionally) its records."""
        return self.get_json(f"/v1/submissions/{quote(submission_id, safe='')}", include_episodes=include_episodes)

    def submit(self, submission: dict[str, Any]) -> dict[str, Any]:
        """POST /v1/submissions (the body of `tpmddn leaderboard submission`); returns it pending."""
        return self.post_json("/v1/submissions", submission)

    def wait(self, submission_id: str, timeout: Optional[float] = None, poll_s: float = 0.5) -> dict[str, Any]:
        """Polls a submission until it is scored or rejected."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            s = self.submission(submission_id, include_episodes=True)
            if s.get("state") in FINAL_STATES:
                return s
            if deadline is not None and time.monotonic() >= deadline:
                raise TimeoutError(f"submission {submission_id} not scored within {timeout} s")
            time.sleep(poll_s)

    def openapi(self) -> dict[str, Any]:
        """GET /openapi.json."""
        return self.get_json("/openapi.json")


Client = LeaderboardClient

__all__ = ["ApiError", "Client", "FINAL_STATES", "LeaderboardClient"]
