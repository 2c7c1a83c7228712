"""The committed stubs (src/tpmddn/v1) match the repository's proto files."""

from __future__ import annotations

import importlib
import pathlib
import sys

import pytest

from conftest import PACKAGE_ROOT, PROTO_ROOT

sys.path.insert(0, str(PACKAGE_ROOT / "tools"))
import generate_stubs  # noqa: E402

COMMITTED = PACKAGE_ROOT / "src" / "tpmddn" / "v1"


def _need_proto():
    if not (PROTO_ROOT / "tpmddn" / "v1").is_dir():
        pytest.skip(f"no proto folder at {PROTO_ROOT}")


def test_every_proto_has_committed_stubs():
    _need_proto()
    for rel in generate_stubs.proto_files(PROTO_ROOT):
        stem = pathlib.Path(rel).stem
        for suffix in ("_pb2.py", "_pb2.pyi", "_pb2_grpc.py"):
            assert (COMMITTED / f"{stem}{suffix}").is_file(), f"{stem}{suffix} is missing: run tools/generate_stubs.py"


def _strip_json_names(file) -> None:
    """protoc fills `json_name` in descriptor sets but not in generated modules."""

    def message(m):
        for f in list(m.field) + list(m.extension):
            f.ClearField("json_name")
        for n in m.nested_type:
            message(n)

    for m in file.message_type:
        message(m)
    for f in file.extension:
        f.ClearField("json_name")


def test_committed_descriptors_equal_the_protos(tmp_path):
    """Whatever grpcio-tools is installed: each committed module's file descriptor equals the
    one protoc makes of the proto file today."""
    _need_proto()
    pytest.importorskip("grpc_tools")
    import grpc_tools
    from google.protobuf import descriptor_pb2
    from grpc_tools import protoc

    out = tmp_path / "set.pb"
    well_known = pathlib.Path(grpc_tools.__file__).parent / "_proto"
    files = generate_stubs.proto_files(PROTO_ROOT)
    code = protoc.main(["protoc", f"-I{PROTO_ROOT}", f"-I{well_known}", f"--descriptor_set_out={out}", *files])
    assert code == 0
    fds = descriptor_pb2.FileDescriptorSet.FromString(out.read_bytes())
    assert len(fds.file) == len(files)
    for fresh in fds.file:
        module = importlib.import_module("tpmddn.v1." + pathlib.Path(fresh.name).stem + "_pb2")
        committed = descriptor_pb2.FileDescriptorProto.FromString(module.DESCRIPTOR.serialized_pb)
        _strip_json_names(committed)
        _strip_json_names(fresh)
        assert committed == fresh, f"{fresh.name} changed: run clients/python/tools/generate_stubs.py"


def test_regenerated_stubs_are_byte_identical(tmp_path):
    """With the pinned grpcio-tools, regenerating gives exactly the committed files."""
    _need_proto()
    pytest.importorskip("grpc_tools")
    from importlib.metadata import version

    if version("grpcio-tools") != generate_stubs.PINNED_GRPCIO_TOOLS:
        pytest.skip(f"grpcio-tools {version('grpcio-tools')}, the stubs are pinned to {generate_stubs.PINNED_GRPCIO_TOOLS}")
    written = generate_stubs.generate(PROTO_ROOT, tmp_path)
    assert written
    names = {p.name for p in written}
    committed = {p.name for p in COMMITTED.glob("*_pb2*.py*")}
    assert names == committed
    for p in written:
        assert p.read_bytes() == (COMMITTED / p.name).read_bytes(), f"{p.name} differs: run tools/generate_stubs.py"
