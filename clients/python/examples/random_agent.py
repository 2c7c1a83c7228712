#!/usr/bin/env python3
"""A random agent in the Arena: a uniformly random primitive action at every step.

    python clients/python/examples/random_agent.py --server 127.0.0.1:50058 --token T \
        --split val --episodes 5 --json

prints {"sr", "isr", "ispl", "stl", "episodes", ...} (SR, ISR, ISPL in percent, STL in steps).
"""

from __future__ import annotations

import os
import random
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import tpmddn  # noqa: E402
from _common import run  # noqa: E402


class RandomAgent:
    """Picks one of the six actions at random (seeded by the episode, so a run repeats)."""

    name = "random"

    def __init__(self, seed: int = 0):
        self.seed = seed
        self.rng = random.Random(seed)

    def reset(self, begin: tpmddn.Begin) -> None:
        self.rng = random.Random(f"{self.seed}:{begin.episode_id}")

    def act(self, obs: tpmddn.Observation) -> tpmddn.Action:
        return self.rng.choice(list(tpmddn.Action))


if __name__ == "__main__":
    sys.exit(run(lambda args: RandomAgent(args.seed), __doc__.splitlines()[0], "random"))
