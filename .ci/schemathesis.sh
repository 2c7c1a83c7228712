#!/usr/bin/env bash
# Property tests of the REST APIs from their OpenAPI documents: schemathesis (PyPI) generates
# requests for every operation of the episodes API and the leaderboard and checks that none is
# answered with a server error (5xx), against `tpmddn serve orchestrator` and `tpmddn serve
# leaderboard` on loopback (the debug binary the tests built), and that both servers are still
# running afterwards. Run from the repository root after `cargo test`.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/debug/tpmddn
[ -x "$bin" ] || { echo "schemathesis.sh: $bin is missing (run cargo test first)" >&2; exit 1; }
work=$(mktemp -d)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  rm -rf "$work"
}
trap cleanup EXIT

python3 -m venv "$work/venv"
"$work/venv/bin/pip" install --quiet --disable-pip-version-check schemathesis==4.32.5

# start NAME ARGS...: runs `tpmddn serve NAME ARGS...` in the background (its pid joins
# `pids`, so the EXIT trap stops it) and waits for its REST address, left in `addr`. Not run in
# a subshell: the pid must reach this shell's `pids`.
start() {
  local name=$1; shift
  "$bin" serve "$name" --listen 127.0.0.1:0 --http-listen 127.0.0.1:0 \
    --database-url "sqlite://$work/$name.db?mode=rwc" "$@" >"$work/$name.out" 2>"$work/$name.err" &
  local pid=$!
  pids+=("$pid")
  addr=""
  for _ in $(seq 1 600); do
    addr=$(sed -n "s/^$name http listening on //p" "$work/$name.out")
    [ -n "$addr" ] && return 0
    kill -0 "$pid" 2>/dev/null || { cat "$work/$name.err" >&2; return 1; }
    sleep 0.1
  done
  echo "schemathesis.sh: $name did not start" >&2
  return 1
}

start orchestrator --run-workers 1
orchestrator=$addr
start leaderboard
leaderboard=$addr
for api in "orchestrator $orchestrator" "leaderboard $leaderboard"; do
  set -- $api
  echo "-- $1 (http://$2)"
  "$work/venv/bin/schemathesis" run "services/$1/openapi.json" --url "http://$2" \
    --checks not_a_server_error --max-examples 50 --workers 1 --seed 1 --no-color
done
for p in "${pids[@]}"; do
  kill -0 "$p" || { echo "schemathesis.sh: a server died during the run" >&2; exit 1; }
done
echo "schemathesis: no server error, both servers still running"
