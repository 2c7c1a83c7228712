"""Generated protobuf and gRPC stubs of the `tpmddn.v1` wire contract (`proto/tpmddn/v1/`).

Do not edit: regenerate with `python clients/python/tools/generate_stubs.py`;
`tests/test_stubs.py` checks that they match the proto files.
"""
