"""rod_client against a real rod-server and rod-worker on loopback, and fetch() against an
in-process fake scheduler for what a real one never sends.

Environment: ROD_SERVER, ROD_WORKER (the binaries), ROD_SOURCE_DIR (the checkout, for
scenes/demo); PYTHONPATH with the generated stubs and client/python. CTest's
python_client test sets all four.
"""

import hashlib
import json
import os
import re
import shutil
import struct
import subprocess
import tempfile
import time
import unittest
from concurrent import futures

try:
    import grpc
except ImportError as e:  # Debian: python3-grpcio
    grpc = None
    _NO_GRPC = f"grpc is not importable ({e}); use /usr/bin/python3 with python3-grpcio"

if grpc is not None:
    from rod_client import Client, RodError, job_spec, read_view, render_settings
    from rod_client import render_service_pb2 as rs
    from rod_client import settings_pb2 as st
    from rod.v1 import render_service_pb2_grpc as rs_grpc

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
EXR_MAGIC = b"\x76\x2f\x31\x01"
START_TIMEOUT_S = 15  # a process that has not said "listening" by then is broken
WATCH_TIMEOUT_S = 30  # the 48x48 frame takes well under 1 s once a worker has it


def _env_missing():
    return [name for name in ("ROD_SERVER", "ROD_WORKER", "ROD_SOURCE_DIR") if not os.environ.get(name)]


class FarmTestCase(unittest.TestCase):
    """Starts rod-server and rod-worker processes in a temporary folder; tearDown ends them."""

    def setUp(self):
        missing = _env_missing()
        if missing:
            self.skipTest(f"{', '.join(missing)} not set (CTest's python_client test sets them)")
        self.tmp = tempfile.mkdtemp(prefix="rod-python-client-")
        self.addCleanup(shutil.rmtree, self.tmp, ignore_errors=True)
        self.processes = []  # (Popen, name, log path)
        self.clients = []
        # tearDown ends the processes; this also runs when a setUp fails after a start.
        self.addCleanup(self.stop_all)
        source = os.environ["ROD_SOURCE_DIR"]
        self.demo_rad = os.path.join(source, "scenes", "demo", "demo.rad")
        self.demo_vf = os.path.join(source, "scenes", "demo", "demo.vf")

    def tearDown(self):
        self.stop_all()

    def stop_all(self):
        """Closes the clients, then terminates the processes, newest first (kill after 5 s)."""
        # Clients first: rod-server's shutdown waits (up to 2 s) for connected channels.
        for client in self.clients:
            client.close()
        self.clients = []
        for proc, _, _ in reversed(self.processes):
            if proc.poll() is None:
                proc.terminate()
        for proc, _, _ in reversed(self.processes):
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)

    def _spawn(self, name, args):
        log = os.path.join(self.tmp, f"{name}.log")
        with open(log, "wb") as out:
            proc = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        self.processes.append((proc, name, log))
        return proc, log

    def _log(self, path):
        with open(path, errors="replace") as f:
            return f.read()

    def start_server(self, token=None):
        """Starts rod-server on a free loopback port; returns "127.0.0.1:PORT"."""
        name = f"server{len(self.processes)}"
        args = [os.environ["ROD_SERVER"], "--listen", "127.0.0.1:0", "--store", os.path.join(self.tmp, name), "-q"]
        if token:
            args += ["--token", token]
        proc, log = self._spawn(name, args)
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            m = re.search(r"rod-server: listening on port (\d+), store ", self._log(log))
            if m:
                return f"127.0.0.1:{m.group(1)}"
            if proc.poll() is not None:
                self.fail(f"rod-server exited with {proc.returncode}: {self._log(log)}")
            time.sleep(0.02)
        self.fail(f"rod-server did not print its port within {START_TIMEOUT_S} s: {self._log(log)}")

    def connect(self, address, **kw):
        """A Client that tearDown closes before it ends the processes."""
        client = Client(address, **kw)
        self.clients.append(client)
        return client

    def start_worker(self, address, token=None):
        name = f"worker{len(self.processes)}"
        args = [os.environ["ROD_WORKER"], "--server", address, "--threads", "1",
                "--cache-dir", os.path.join(self.tmp, name + "-cache"), "-q"]
        if token:
            args += ["--token", token]
        return self._spawn(name, args)

    def assert_rpc_error(self, code, call, *args, details=None, **kw):
        with self.assertRaises(grpc.RpcError) as caught:
            call(*args, **kw)
        self.assertEqual(caught.exception.code(), code, caught.exception.details())
        if details is not None:
            self.assertIn(details, caught.exception.details())
        return caught.exception

    def demo_bundle(self, farm, path="demo.rad"):
        return farm.upload_bundle({path: self.demo_rad}, [path])

    def process_logs(self):
        return "\n".join(f"--- {n}:\n{self._log(log)}" for _, n, log in self.processes)


@unittest.skipIf(grpc is None, _NO_GRPC if grpc is None else "")
class RenderTest(FarmTestCase):
    def test_demo_frame_renders_and_fetches(self):
        address = self.start_server()
        self.start_worker(address)
        farm = self.connect(address, timeout_s=10)
        bundle = self.demo_bundle(farm)
        with open(self.demo_rad, "rb") as f:
            content = f.read()
        self.assertEqual([(b.path, b.sha256, b.size) for b in bundle.files],
                         [("demo.rad", hashlib.sha256(content).hexdigest(), len(content))])
        self.assertEqual(list(bundle.scene_files), ["demo.rad"])
        self.assertEqual(self.demo_bundle(farm), bundle)  # the second time nothing is missing

        # pixel_aspect 0: exactly x by y pixels (the demo view is 60 x 45 degrees).
        settings = render_settings(spp=4, x=48, y=48, tiles=4, pixel_aspect=0)
        view = read_view(self.demo_vf)
        self.assertTrue(view.startswith("-vtv "), view)
        spec = job_spec(bundle, settings, [view], name="python client test", first_frame=1)
        job_id = farm.submit(spec)
        self.assertRegex(job_id, r"^j\d+$")

        try:
            events = list(farm.watch(job_id, timeout_s=WATCH_TIMEOUT_S))
        except grpc.RpcError as e:
            status = farm.get(job_id).status
            self.fail(f"watch: {e.code().name} ({e.details()}); job {rs.JobState.Name(status.state)}, "
                      f"{status.tiles} tiles planned, {status.tiles_done} done\n{self.process_logs()}")
        statuses = [e.status for e in events if e.HasField("status")]
        tiles = [e.tile for e in events if e.HasField("tile")]
        frames = [e.frame for e in events if e.HasField("frame")]
        self.assertTrue(statuses, "no status event")
        self.assertEqual(statuses[-1].state, rs.JOB_STATE_DONE,
                         f"{statuses[-1]}\n{self.process_logs()}")
        self.assertEqual(events[-1].WhichOneof("event"), "status", "the watch ends with the job's end")

        self.assertEqual(sorted(t.tile_index for t in tiles), [0, 1, 2, 3], tiles)
        self.assertTrue(all(t.frame_index == 0 and t.frame_tiles == 4 for t in tiles), tiles)
        covered = set()
        for t in tiles:
            self.assertTrue(0 <= t.rect.x0 < t.rect.x1 <= 48 and 0 <= t.rect.y0 < t.rect.y1 <= 48, t.rect)
            cells = {(x, y) for x in range(t.rect.x0, t.rect.x1) for y in range(t.rect.y0, t.rect.y1)}
            self.assertFalse(covered & cells, f"tile {t.tile_index} overlaps another")
            covered |= cells
        self.assertEqual(len(covered), 48 * 48, "the tiles cover the frame")
        self.assertEqual([(f.frame_index, f.frame_number) for f in frames], [(0, 1)])

        got = farm.get(job_id)
        self.assertEqual(got.status.state, rs.JOB_STATE_DONE)
        self.assertEqual((got.status.frames, got.status.frames_done, got.status.tiles_done), (1, 1, 4))
        self.assertEqual(got.spec.name, "python client test")
        self.assertIn(job_id, [j.job_id for j in farm.list(10)])

        out = os.path.join(self.tmp, "result")
        paths = farm.fetch(job_id, out)
        names = ["frame_0001.exr", "frame_0001.png", "stats.json"]
        self.assertEqual(sorted(os.path.basename(p) for p in paths), names)
        self.assertEqual(sorted(os.listdir(out)), names, "no temporary file is left")
        with open(os.path.join(out, "frame_0001.exr"), "rb") as f:
            self.assertEqual(f.read(4), EXR_MAGIC)
        with open(os.path.join(out, "frame_0001.png"), "rb") as f:
            png = f.read()
        self.assertEqual(png[:8], PNG_SIGNATURE)
        self.assertEqual(png[12:16], b"IHDR")
        self.assertEqual(struct.unpack(">II", png[16:24]), (48, 48))
        with open(os.path.join(out, "stats.json")) as f:
            stats = json.load(f)
        self.assertEqual(stats["job_id"], job_id)
        self.assertEqual(stats["name"], "python client test")

        one = farm.fetch(job_id, os.path.join(self.tmp, "frame0"), frame_index=0)
        self.assertEqual(sorted(os.path.basename(p) for p in one), names)
        self.assert_rpc_error(grpc.StatusCode.FAILED_PRECONDITION, farm.cancel, job_id)


@unittest.skipIf(grpc is None, _NO_GRPC if grpc is None else "")
class ErrorTest(FarmTestCase):
    def setUp(self):
        super().setUp()
        self.farm = self.connect(self.start_server(), timeout_s=10)

    def spec(self, bundle, **settings):
        kw = dict(spp=4, x=48, y=48, tiles=4)
        kw.update(settings)
        return job_spec(bundle, render_settings(**kw), [read_view(self.demo_vf)], name="errors")

    def test_spp_zero_is_invalid_argument_naming_the_field(self):
        spec = self.spec(self.demo_bundle(self.farm), spp=0)
        self.assert_rpc_error(grpc.StatusCode.INVALID_ARGUMENT, self.farm.submit, spec, details="settings.spp")

    def test_unknown_job_is_not_found(self):
        self.assert_rpc_error(grpc.StatusCode.NOT_FOUND, self.farm.get, "j999999")
        self.assert_rpc_error(grpc.StatusCode.NOT_FOUND, self.farm.cancel, "j999999")
        self.assert_rpc_error(grpc.StatusCode.NOT_FOUND, lambda: list(self.farm.watch("j999999")))

    def test_bundle_path_outside_the_bundle_is_invalid_argument(self):
        spec = self.spec(self.demo_bundle(self.farm, path="../x"))
        self.assert_rpc_error(grpc.StatusCode.INVALID_ARGUMENT, self.farm.submit, spec,
                              details="bundle.files[0].path")

    def test_queued_job_cancels_once(self):
        # No worker: the job stays queued, its frame is not finished.
        job_id = self.farm.submit(self.spec(self.demo_bundle(self.farm)))
        self.assert_rpc_error(grpc.StatusCode.NOT_FOUND, self.farm.fetch, job_id,
                              os.path.join(self.tmp, "none"), frame_index=0)
        self.assertEqual(self.farm.cancel(job_id).state, rs.JOB_STATE_CANCELLED)
        self.assertEqual(self.farm.get(job_id).status.state, rs.JOB_STATE_CANCELLED)
        self.assert_rpc_error(grpc.StatusCode.FAILED_PRECONDITION, self.farm.cancel, job_id)
        events = list(self.farm.watch(job_id, timeout_s=10))
        self.assertEqual(events[-1].status.state, rs.JOB_STATE_CANCELLED)


@unittest.skipIf(grpc is None, _NO_GRPC if grpc is None else "")
class TokenTest(FarmTestCase):
    def test_calls_need_the_token(self):
        address = self.start_server(token="secret")
        for token in (None, "wrong"):
            farm = self.connect(address, token=token, timeout_s=10)
            self.assert_rpc_error(grpc.StatusCode.UNAUTHENTICATED, farm.list)
        self.assertEqual(self.connect(address, token="secret", timeout_s=10).list(), [])


@unittest.skipIf(grpc is None, _NO_GRPC if grpc is None else "")
class RenderSettingsTest(unittest.TestCase):
    def test_defaults_are_rod_render_s(self):
        s = render_settings()
        self.assertEqual((s.method, s.spp, s.x_max, s.y_max), (st.METHOD_PATH, 16, 512, 512))
        self.assertEqual((s.pixel_aspect, s.max_reflections, s.pixel_jitter), (1, 7, 1))
        self.assertAlmostEqual(s.min_weight, 1e-4)
        self.assertEqual((s.filter, s.tiles, s.tiling, s.exposure), (st.PIXEL_FILTER_BOX, 64, st.TILE_SCHEME_KD, 1))
        ic = s.ic
        self.assertEqual((ic.ambient_bounces, ic.resolution, ic.divisions, ic.super_samples), (0, 64, 512, 128))
        for field, value in (("accuracy", 0.2), ("direct_threshold", 0.05), ("direct_certainty", 0.5),
                             ("direct_jitter", 0), ("direct_sampling", 0.25), ("specular_threshold", 0.15)):
            self.assertAlmostEqual(getattr(ic, field), value, places=6, msg=field)
        self.assertEqual((ic.guard_behind, ic.guard_neighbour, ic.guard_gradient, ic.guard_leak, ic.guard_near,
                          ic.guard_occlusion, ic.ward_records), (True, False, True, True, True, True, False))
        self.assertEqual(s.guidance.importance, st.IMPORTANCE_NONE)
        self.assertEqual(s.guidance.selective_accuracy, st.SELECTIVE_ACCURACY_FALLBACK)

    def test_names_and_nested_fields(self):
        s = render_settings("ic", 8, x=64, y=32, filter="gaussian", tiling="STRIPS", ic={"ambient_bounces": 2})
        self.assertEqual((s.method, s.filter, s.tiling), (st.METHOD_IC, st.PIXEL_FILTER_GAUSSIAN, st.TILE_SCHEME_STRIPS))
        self.assertEqual((s.ic.ambient_bounces, s.ic.divisions), (2, 512))
        s = render_settings(guidance={"selective_accuracy": "off"})
        self.assertEqual(s.guidance.selective_accuracy, st.SELECTIVE_ACCURACY_OFF)
        with self.assertRaises(ValueError):
            render_settings(guidance={"selective_accuracy": "sometimes"})
        with self.assertRaises(ValueError):
            render_settings(method="photon")
        with self.assertRaises(TypeError):
            render_settings(sp=4)

    def test_read_view_drops_the_program_word(self):
        path = os.path.join(tempfile.mkdtemp(), "v.vf")
        self.addCleanup(shutil.rmtree, os.path.dirname(path))
        with open(path, "w") as f:
            f.write("# a comment\n\nrpict -vtv -vp 0 0 1  -vd 0 1 0\n")
        self.assertEqual(read_view(path), "-vtv -vp 0 0 1 -vd 0 1 0")


if grpc is not None:
    class _FakeResults(rs_grpc.RenderServiceServicer):
        """Streams a fixed list of FetchResultResponse, as a broken or hostile scheduler might."""

        def __init__(self):
            self.chunks = []

        def FetchResult(self, request, context):
            yield from self.chunks


@unittest.skipIf(grpc is None, _NO_GRPC if grpc is None else "")
class FetchTest(unittest.TestCase):
    def setUp(self):
        self.fake = _FakeResults()
        self.server = grpc.server(futures.ThreadPoolExecutor(max_workers=2))
        rs_grpc.add_RenderServiceServicer_to_server(self.fake, self.server)
        port = self.server.add_insecure_port("127.0.0.1:0")
        self.server.start()
        self.addCleanup(self.server.stop, None)
        self.farm = Client(f"127.0.0.1:{port}", timeout_s=10)
        self.addCleanup(self.farm.close)
        self.out = tempfile.mkdtemp(prefix="rod-fetch-")
        self.addCleanup(shutil.rmtree, self.out)

    def chunk(self, name, offset, data, last, size):
        return rs.FetchResultResponse(file_name=name, offset=offset, data=data, last=last, size=size)

    def test_chunks_are_joined_and_renamed_at_the_last(self):
        self.fake.chunks = [self.chunk("a.png", 0, b"abc", False, 5), self.chunk("a.png", 3, b"de", True, 5),
                            self.chunk("stats.json", 0, b"{}", True, 2)]
        paths = self.farm.fetch("j1", self.out)
        self.assertEqual(paths, [os.path.join(self.out, "a.png"), os.path.join(self.out, "stats.json")])
        with open(paths[0], "rb") as f:
            self.assertEqual(f.read(), b"abcde")

    def test_names_leaving_the_folder_are_refused(self):
        for name in ("../evil", "a/b", "..", ""):
            self.fake.chunks = [self.chunk(name, 0, b"x", True, 1)]
            with self.assertRaises(RodError, msg=name):
                self.farm.fetch("j1", self.out)
        self.assertEqual(os.listdir(self.out), [])

    def test_a_cut_stream_leaves_no_file(self):
        self.fake.chunks = [self.chunk("a.exr", 0, b"abc", False, 6)]
        with self.assertRaises(RodError):
            self.farm.fetch("j1", self.out)
        self.fake.chunks = [self.chunk("a.exr", 0, b"abc", False, 6), self.chunk("a.exr", 4, b"def", True, 6)]
        with self.assertRaises(RodError):
            self.farm.fetch("j1", self.out)
        self.assertEqual(os.listdir(self.out), [])


if __name__ == "__main__":
    unittest.main()
