#!/usr/bin/env bash
# The protos' contract (proto/buf.yaml): `buf lint` under the project's rules, and `buf breaking`
# against proto/tpmddn-v1.binpb, the image of the last release of `tpmddn.v1`, so a field
# renumbered, a type changed or an RPC removed fails CI. buf comes from npm (@bufbuild/buf) into a
# throwaway folder. Run from the repository root.
set -euo pipefail
cd "$(dirname "$0")/.."
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
npm install --silent --no-audit --no-fund --prefix "$work" @bufbuild/buf@1.75.0 >/dev/null
buf=$work/node_modules/.bin/buf
"$buf" --version
cd proto
"$buf" lint
"$buf" breaking --against tpmddn-v1.binpb
echo "buf: lint clean, nothing breaks tpmddn-v1.binpb"
