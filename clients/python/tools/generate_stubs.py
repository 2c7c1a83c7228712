#!/usr/bin/env python3
"""Regenerates the committed gRPC/protobuf stubs in src/tpmddn/v1/ from the repository's proto/.

    python clients/python/tools/generate_stubs.py [--proto DIR] [--out DIR]

Needs grpcio-tools (pinned: see PINNED_GRPCIO_TOOLS). The stubs are committed so that
`pip install ./clients/python` needs neither grpcio-tools nor the proto folder; the test
tests/test_stubs.py regenerates them into a temporary folder and fails when they differ.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

#: The grpcio-tools version the committed stubs were generated with.
PINNED_GRPCIO_TOOLS = "1.85.1"

HERE = pathlib.Path(__file__).resolve().parent
PACKAGE_ROOT = HERE.parent  # clients/python
DEFAULT_PROTO = PACKAGE_ROOT.parent.parent / "proto"
DEFAULT_OUT = PACKAGE_ROOT / "src"


def proto_files(proto_root: pathlib.Path) -> list[str]:
    """Every .proto file of the tpmddn/v1 package, relative to `proto_root`, sorted."""
    return sorted(p.relative_to(proto_root).as_posix() for p in (proto_root / "tpmddn" / "v1").glob("*.proto"))


def generate(proto_root: pathlib.Path, out: pathlib.Path) -> list[pathlib.Path]:
    """Writes `*_pb2.py`, `*_pb2.pyi` and `*_pb2_grpc.py` for every proto under `out/tpmddn/v1/`."""
    import grpc_tools
    from grpc_tools import protoc

    files = proto_files(proto_root)
    if not files:
        raise SystemExit(f"no .proto files under {proto_root}/tpmddn/v1")
    (out / "tpmddn" / "v1").mkdir(parents=True, exist_ok=True)
    well_known = pathlib.Path(grpc_tools.__file__).parent / "_proto"
    args = [
        "grpc_tools.protoc",
        f"-I{proto_root}",
        f"-I{well_known}",
        f"--python_out={out}",
        f"--pyi_out={out}",
        f"--grpc_python_out={out}",
        *files,
    ]
    code = protoc.main(args)
    if code != 0:
        raise SystemExit(f"protoc failed ({code}): {' '.join(args)}")
    return sorted((out / "tpmddn" / "v1").glob("*_pb2*.py*"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--proto", type=pathlib.Path, default=DEFAULT_PROTO)
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    try:
        from importlib.metadata import version

        have = version("grpcio-tools")
        if have != PINNED_GRPCIO_TOOLS:
            print(f"warning: grpcio-tools {have}, the stubs are pinned to {PINNED_GRPCIO_TOOLS}", file=sys.stderr)
    except Exception:  # noqa: BLE001 - only a warning
        pass
    for path in generate(args.proto.resolve(), args.out.resolve()):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
