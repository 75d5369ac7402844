"""The generated rod.v1 modules, imported once with a message that says where they come from."""

try:
    from rod.v1 import blob_service_pb2, blob_service_pb2_grpc
    from rod.v1 import render_service_pb2, render_service_pb2_grpc
    from rod.v1 import settings_pb2
except ImportError as e:  # pragma: no cover - depends on the environment
    raise ImportError(
        "rod_client needs the generated rod.v1 stubs and grpcio/protobuf: build the "
        "rod_python_stubs target and put <build>/client/python/generated on PYTHONPATH "
        f"(Debian: apt install python3-grpcio python3-protobuf) ({e})") from e

__all__ = ["blob_service_pb2", "blob_service_pb2_grpc", "render_service_pb2",
           "render_service_pb2_grpc", "settings_pb2"]
