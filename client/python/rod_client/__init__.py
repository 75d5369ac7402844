"""rod_client: a small Python client of a RoD render farm (the rod.v1 gRPC API).

Needs the generated stubs (the CMake target rod_python_stubs writes them to
<build>/client/python/generated; put that folder on PYTHONPATH) and grpcio + protobuf
(Debian: python3-grpcio, python3-protobuf).

    from rod_client import Client, render_settings, read_view, job_spec

    with Client("127.0.0.1:7878", token=None) as farm:
        bundle = farm.upload_bundle({"demo.rad": "scenes/demo/demo.rad"}, ["demo.rad"])
        spec = job_spec(bundle, render_settings(spp=64, x=640, y=480),
                        [read_view("scenes/demo/demo.vf")], name="demo")
        job = farm.submit(spec)
        for event in farm.watch(job):
            print(event)
        print(farm.fetch(job, "out"))  # ['out/frame_0001.exr', 'out/frame_0001.png', 'out/stats.json']

The messages are rod.v1's generated classes, also reachable as rod_client.settings_pb2,
rod_client.render_service_pb2 and rod_client.blob_service_pb2. The command line:
`python3 -m rod_client --help`.
"""

from ._proto import blob_service_pb2, render_service_pb2, settings_pb2
from .client import CHUNK_BYTES, Client, RodError
from .settings import job_spec, read_view, render_settings

__all__ = ["Client", "RodError", "CHUNK_BYTES", "render_settings", "read_view", "job_spec",
           "settings_pb2", "render_service_pb2", "blob_service_pb2"]
