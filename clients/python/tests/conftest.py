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


class Server:
    """A `tpmddn serve ...` process started by `start_server`."""

    def __init__(self, proc: subprocess.Popen, address: str, err_path: pathlib.Path, err):
        self.proc, self.address, self.err_path, self._err = proc, address, err_path, err

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._err.close()


def start_server(bin: pathlib.Path, args: list[str], pattern: str, work: pathlib.Path, name: str) -> Server:
    """Runs `bin args...` from the repository root and waits (120 s) for a stdout line matching
    `pattern` (its group 1 is the address)."""
    out_path, err_path = work / f"{name}.out", work / f"{name}.err"
    err = open(err_path, "wb")
    proc = subprocess.Popen([str(bin), *args], cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=err)
    lines: "queue.Queue[str]" = queue.Queue()

    def pump():
        assert proc.stdout is not None
        with open(out_path, "wb") as out:
            for raw in proc.stdout:
                out.write(raw)
                out.flush()
                lines.put(raw.decode("utf-8", "replace"))

    threading.Thread(target=pump, daemon=True).start()
    deadline = time.monotonic() + 120
    while True:
        if proc.poll() is not None:
            err.close()
            pytest.fail(f"{' '.join(args[:2])} exited with {proc.returncode}: {err_path.read_text(errors='replace')}")
        if time.monotonic() > deadline:
            proc.kill()
            err.close()
            pytest.fail(f"{' '.join(args[:2])} printed no line matching {pattern!r} within 120 s")
        try:
            line = lines.get(timeout=0.2)
        except queue.Empty:
            continue
        m = re.search(pattern, line)
        if m:
            return Server(proc, m.group(1).removeprefix("http://"), err_path, err)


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
    server = start_server(
        tpmddn_bin,
        ["serve", "arena", "--listen", "127.0.0.1:0", "--database-url", database_url, "--data", str(data)],
        r"arena listening on (\S+)",
        work,
        "arena",
    )
    try:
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
        yield LiveArena(server.address, doc["token"], database_url, tpmddn_bin, participant)
    finally:
        server.stop()


@pytest.fixture(scope="session")
def live_rest(tpmddn_bin, tmp_path_factory):
    """`tpmddn serve orchestrator` and `tpmddn serve leaderboard` with REST on port 0:
    {"orchestrator": "http://ADDR", "leaderboard": "http://ADDR"}."""
    work = tmp_path_factory.mktemp("rest")
    servers = []
    try:
        for name, extra in (("orchestrator", ["--run-workers", "1"]), ("leaderboard", [])):
            servers.append(
                start_server(
                    tpmddn_bin,
                    ["serve", name, "--listen", "127.0.0.1:0", "--http-listen", "127.0.0.1:0",
                     "--database-url", f"sqlite://{work / name}.db?mode=rwc", *extra],
                    rf"^{name} http listening on (\S+)",
                    work,
                    name,
                )
            )
        yield {name: "http://" + s.address for name, s in zip(("orchestrator", "leaderboard"), servers)}
    finally:
        for s in servers:
            s.stop()


@pytest.fixture()
def fake_arena():
    """An in-process fake Arena (tests/fake_arena.py): (address, token, servicer)."""
    import fake_arena as fa

    server, address, servicer = fa.serve()
    try:
        yield address, fa.TOKEN, servicer
    finally:
        server.stop(grace=None)
