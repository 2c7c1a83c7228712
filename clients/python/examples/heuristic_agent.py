#!/usr/bin/env python3
"""A simple heuristic agent in the Arena: walk ahead until the depth straight ahead is below
0.5 m, then turn; declare Done when the semantic sensor shows, near the agent, an object whose
type the instruction names.

    python clients/python/examples/heuristic_agent.py --server 127.0.0.1:50058 --token T \
        --split val --episodes 5 --json
"""

from __future__ import annotations

import os
import random
import re
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import tpmddn  # noqa: E402
from _common import run  # noqa: E402

A = tpmddn.Action


def type_words(object_type: str) -> set[str]:
    """`CoffeeTable` -> {"coffee table", "table"}: what an instruction may call it."""
    words = [w.lower() for w in re.findall(r"[A-Z][a-z]*|[a-z]+|\d+", object_type)]
    out = {" ".join(words)}
    if words:
        out.add(words[-1])
    return {w for w in out if len(w) > 2}


class HeuristicAgent:
    """Obstacle avoidance on depth, and Done on a named type seen within `near_m`."""

    name = "heuristic"

    def __init__(self, seed: int = 0, near_m: float = 1.2, clearance_m: float = 0.5):
        self.seed = seed
        self.near_m = near_m
        self.clearance_m = clearance_m

    def reset(self, begin: tpmddn.Begin) -> None:
        self.rng = random.Random(f"{self.seed}:{begin.episode_id}")
        self.instruction = begin.instruction.lower()
        self.declared: set[int] = set()  # instance ids already declared Done
        self.turning = 0

    def _named_and_near(self, obs: tpmddn.Observation) -> int | None:
        seg = obs.segmentation
        if seg is None:
            return None
        for inst, object_type in obs.instance_types.items():
            if inst in self.declared or not any(w in self.instruction for w in type_words(object_type)):
                continue
            mask = seg == inst
            if mask.sum() < 20:
                continue
            d = obs.depth[mask]
            d = d[d > 0]
            if d.size and float(np.median(d)) < self.near_m:
                return inst
        return None

    def act(self, obs: tpmddn.Observation):
        if obs.view.pose.horizon_deg < 0:
            return A.LOOK_DOWN
        target = self._named_and_near(obs)
        if target is not None:
            self.declared.add(target)
            return A.DONE
        h, w = obs.depth.shape
        centre = obs.depth[h // 3: 2 * h // 3, w // 3: 2 * w // 3]
        hits = centre[centre > 0]
        blocked = hits.size > 0 and float(np.percentile(hits, 10)) < self.clearance_m
        if blocked or obs.last_feedback == tpmddn.Feedback.OBSTRUCTED:
            if self.turning == 0:
                self.turning = self.rng.choice([-1, 1])
            return A.ROTATE_LEFT if self.turning < 0 else A.ROTATE_RIGHT
        self.turning = 0
        return A.MOVE_AHEAD


if __name__ == "__main__":
    sys.exit(run(lambda args: HeuristicAgent(args.seed), __doc__.splitlines()[0], "heuristic"))
