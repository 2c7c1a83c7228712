#!/usr/bin/env python3
"""Latency of GET /v1/runs/{id} on the episodes API while idle connections are held open.

Opens --idle TCP connections to the REST port and leaves them idle (nothing sent), then sends
--requests GETs of one run over one keep-alive connection, one after another, and prints the
p50, p99 and largest latency in milliseconds, and how many idle connections were still open at
the end. Standard library only; loopback only.

    python3 tools/load/rest_p99.py --base http://127.0.0.1:8080 --run-id run-... \
        --idle 1000 --requests 2000
"""

import argparse
import http.client
import json
import socket
import sys
import time
import urllib.parse


def percentile(values, p):
    ordered = sorted(values)
    k = min(len(ordered) - 1, max(0, int(round(p / 100.0 * (len(ordered) - 1)))))
    return ordered[k]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="http://HOST:PORT of the episodes API")
    ap.add_argument("--run-id", required=True)
    ap.add_argument("--idle", type=int, default=1000)
    ap.add_argument("--requests", type=int, default=2000)
    args = ap.parse_args()
    url = urllib.parse.urlparse(args.base)
    host, port = url.hostname, url.port or 80
    if host not in ("127.0.0.1", "localhost", "::1"):
        sys.exit("loopback only")

    idle = []
    for _ in range(args.idle):
        s = socket.create_connection((host, port))
        idle.append(s)

    conn = http.client.HTTPConnection(host, port, timeout=30)
    path = f"/v1/runs/{args.run_id}"
    latencies = []
    states = {}
    for _ in range(args.requests):
        t0 = time.perf_counter()
        conn.request("GET", path)
        r = conn.getresponse()
        body = r.read()
        latencies.append((time.perf_counter() - t0) * 1000.0)
        if r.status != 200:
            sys.exit(f"GET {path}: {r.status} {body[:200]!r}")
        state = json.loads(body).get("state")
        states[state] = states.get(state, 0) + 1

    still_open = 0
    for s in idle:
        s.setblocking(False)
        try:
            data = s.recv(1)
            if data:
                still_open += 1
        except BlockingIOError:
            still_open += 1
        except OSError:
            pass
        s.close()
    print(json.dumps({
        "requests": len(latencies),
        "p50_ms": round(percentile(latencies, 50), 3),
        "p99_ms": round(percentile(latencies, 99), 3),
        "max_ms": round(max(latencies), 3),
        "idle_connections": args.idle,
        "idle_still_open": still_open,
        "run_states_seen": states,
    }))


if __name__ == "__main__":
    main()
