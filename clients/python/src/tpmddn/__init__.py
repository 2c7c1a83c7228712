"""Python client of TP-MDDN's Arena (`tpmddn.v1.Arena`), with thin wrappers of the episodes API
and the leaderboard's REST reads.

    import tpmddn
    client = tpmddn.ArenaClient("127.0.0.1:50058", token)
    result = client.evaluate(agent, split="val", episodes=5)   # sr, isr, ispl, stl, episodes

`tpmddn.ArenaEnv` is the same as a `gymnasium.Env`; `tpmddn.episodes` and
`tpmddn.leaderboard` talk to the orchestrator's and the leaderboard's REST APIs.
"""

from __future__ import annotations

from . import episodes, leaderboard
from .client import ArenaClient, Evaluation, PlayStream, ProtocolError, action_message, episode_ids
from .observation import (
    LOOK_AROUND,
    Action,
    Begin,
    DecodeError,
    Feedback,
    Observation,
    Pose,
    Sensors,
    View,
    decode_observation,
    decode_view,
    record_to_dict,
)

__version__ = "0.1.0"


def __getattr__(name: str):
    # gymnasium is imported only when the environment is used.
    if name in ("ArenaEnv", "ACTIONS"):
        from . import env

        return getattr(env, name)
    raise AttributeError(f"module 'tpmddn' has no attribute {name!r}")


__all__ = [
    "ACTIONS",
    "Action",
    "ArenaClient",
    "ArenaEnv",
    "Begin",
    "DecodeError",
    "Evaluation",
    "Feedback",
    "LOOK_AROUND",
    "Observation",
    "PlayStream",
    "Pose",
    "ProtocolError",
    "Sensors",
    "View",
    "action_message",
    "decode_observation",
    "decode_view",
    "episode_ids",
    "episodes",
    "leaderboard",
    "record_to_dict",
]
