"""Fixtures: a fake in-process Arena, and a real `tpmddn serve arena` on port 0.

The real server is the binary named by TPMDDN_BIN (default `target/debug/tpmddn` under the
repository root). When TPMDDN_BIN is set the binary must exist; when it is not set and the
default is missing, the tests that need it are skipped.
"""

from __future__ import annotations

import json
import os
import pathlib
import queue
import re
import subprocess
import sys
import threading
import time

import pytest

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

PACKAGE_ROOT = HERE.parent
REPO_ROOT = PACKAGE_ROOT.parent.parent
PROTO_ROOT = REPO_ROOT / "proto"


def _binary() -> pathlib.Path | None:
    given = os.environ.get("TPMDDN_BIN")
    if given:
        path = pathlib.Path(given)
        if not path.is_absolute():
            path = (REPO_ROOT / path).resolve()
        if not path.exists():
            pytest.fail(f"TPMDDN_BIN={given}: no such file")
        return path
    path = REPO_ROOT / "target" / "debug" / "tpmddn"
    return path if path.exists() else None


@pytest.fixture(scope="session")
def tpmddn_bin() -> pathlib.Path:
    path = _binary()
    if path is None:
        pytest.skip("no tpmddn binary (build it with cargo build -p tpmddn-cli, or set TPMDDN_BIN)")
    return path


class LiveArena:
    def __init__(self, address: str, token: str, database_url: str, bin: pathlib.Path, participant: str):
        self.address = address
        self.token = token
        self.database_url = database_url
        self.bin = bin
        self.participant = participant


@pytest.fixture(scope="session")
def live_arena(tpmddn_bin, tmp_path_factory):
    """`tpmddn serve arena --listen 127.0.0.1:0` on a fresh SQLite bank, with a participant."""
    work = tmp_path_factory.mktemp("arena")
    database_url = f"sqlite://{work / 'arena.db'}?mode=rwc"
    data = REPO_ROOT / "data" / "tpmddn-v1"
    out_path, err_path = work / "arena.out", work / "arena.err"
    err = open(err_path, "wb")
    proc = subprocess.Popen(
        [str(tpmddn_bin), "serve", "arena", "--listen", "127.0.0.1:0", "--database-url", database_url, "--data", str(data)],
        cwd=REPO_ROOT,
        stdout=subprocess.PIPE,
        stderr=err,
    )
    lines: "queue.Queue[str]" = queue.Queue()

    def pump():
        assert proc.stdout is not None
        with open(out_path, "wb") as out:
            for raw in proc.stdout:
                out.write(raw)
                out.flush()
                lines.put(raw.decode("utf-8", "replace"))

    threading.Thread(target=pump, daemon=True).start()
    address = None
    deadline = time.monotonic() + 120
    try:
        while address is None:
            if proc.poll() is not None:
                pytest.fail(f"tpmddn serve arena exited with {proc.returncode}: {err_path.read_text(errors='replace')}")
            if time.monotonic() > deadline:
                pytest.fail("tpmddn serve arena did not print 'arena listening on ADDR' within 120 s")
            try:
                line = lines.get(timeout=0.2)
            except queue.Empty:
                continue
            m = re.search(r"arena listening on (\S+)", line)
            if m:
                address = m.group(1).removeprefix("http://")
        participant = "pytest"
        added = subprocess.run(
            [str(tpmddn_bin), "participants", "add", participant, "--database-url", database_url, "--json"],
            cwd=REPO_ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert added.returncode == 0, added.stderr
        doc = json.loads(added.stdout)
        assert doc["participant"] == participant
        yield LiveArena(address, doc["token"], database_url, tpmddn_bin, participant)
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        err.close()


@pytest.fixture()
def fake_arena():
    """An in-process fake Arena (tests/fake_arena.py): (address, token, servicer)."""
    import fake_arena as fa

    server, address, servicer = fa.serve()
    try:
        yield address, fa.TOKEN, servicer
    finally:
        server.stop(grace=None)
