#!/usr/bin/env python3
"""Steps per second of the Python random agent over the Arena, with 1 and more episodes at once.

Plays the first --episodes episodes of --split with the example random agent
(clients/python/examples/random_agent.py) once for each --concurrency value, and prints, per
value, the steps the server scored, the wall time from StartEvaluation to EvaluationEnd and their
ratio. Needs the `tpmddn` package (pip install ./clients/python) and a running
`tpmddn serve arena`; loopback only.

    python3 tools/load/arena_steps.py --server 127.0.0.1:50058 --token T --split val \
        --episodes 16 --concurrency 1,4
"""

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "../../clients/python/examples"))

import tpmddn  # noqa: E402
from random_agent import RandomAgent  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--server", required=True, help="the Arena, HOST:PORT (loopback)")
    ap.add_argument("--token", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--concurrency", default="1,4", help="comma-separated values, 1 to 16")
    args = ap.parse_args()
    host = args.server.rsplit(":", 1)[0]
    if host not in ("127.0.0.1", "localhost", "[::1]"):
        ap.error("--server: loopback only")
    out = []
    with tpmddn.ArenaClient(args.server, args.token) as client:
        for c in [int(v) for v in args.concurrency.split(",") if v]:
            started = time.perf_counter()
            result = client.evaluate(
                RandomAgent, split=args.split, episodes=args.episodes, concurrency=c, progress=False
            )
            wall = time.perf_counter() - started
            steps = sum(int(e.get("steps", 0)) for e in result["episodes"])
            out.append({
                "concurrency": c,
                "episodes": len(result["episodes"]),
                "steps": steps,
                "wall_s": round(wall, 3),
                "steps_per_s": round(steps / wall, 1),
            })
    json.dump({"split": args.split, "runs": out}, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
