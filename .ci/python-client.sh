#!/usr/bin/env bash
# The Python client's tests (clients/python): installs the package as a fresh machine would
# (`pip install ./clients/python` in a new venv, from PyPI) and runs its pytest suite, whose live
# tests start `tpmddn serve arena` on port 0 from the debug binary the tests built. Run from the
# repository root after `cargo test`.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$PWD/target/debug/tpmddn
[ -x "$bin" ] || { echo "python-client.sh: $bin is missing (run cargo test first)" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

python3 -m venv "$work/venv"
"$work/venv/bin/pip" install --quiet --disable-pip-version-check ./clients/python pytest grpcio-tools==1.85.1
cd clients/python
TPMDDN_BIN=$bin "$work/venv/bin/python" -m pytest -q -p no:cacheprovider tests
