"""What the example agents share: the command line and printing the result."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, Callable


def run(make_agent: Callable[[argparse.Namespace], Any], description: str, default_name: str) -> int:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--server", required=True, help="the Arena, HOST:PORT")
    p.add_argument("--token", required=True, help="the participant's token (tpmddn participants add)")
    p.add_argument("--split", default="val", help="a public split (val, test, test-long, train)")
    p.add_argument("--phase", default="", help="a phase instead of a split")
    p.add_argument("--episodes", default=None,
                   help="how many episodes (the first N of the split), or comma-separated ids; default: all")
    p.add_argument("--concurrency", type=int, default=1, help="episodes played at once (1 to 16)")
    p.add_argument("--seed", type=int, default=0, help="the agent's random seed")
    p.add_argument("--agent-name", default=default_name)
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    args = p.parse_args()

    import tpmddn

    episodes: Any = None
    if args.episodes:
        episodes = int(args.episodes) if args.episodes.isdigit() else args.episodes.split(",")
    with tpmddn.ArenaClient(args.server, args.token) as client:
        result = client.evaluate(
            make_agent(args),
            split=args.split,
            phase=args.phase,
            episodes=episodes,
            concurrency=args.concurrency,
            agent_name=args.agent_name,
            progress=not args.no_progress,
        )
    if args.json:
        json.dump(result, sys.stdout)
        sys.stdout.write("\n")
    else:
        stl = "-" if result["stl"] is None else f"{result['stl']:.2f}"
        print(f"{result['evaluation_id']}: {len(result['episodes'])} episodes of {result['split'] or result['phase']}")
        print(f"SR {result['sr']:.2f}  ISR {result['isr']:.2f}  ISPL {result['ispl']:.2f}  STL {stl}")
    return 0
