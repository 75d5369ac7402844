"""`Client`: one channel to a RoD scheduler, a method per RPC of BlobService and RenderService."""

from __future__ import annotations

import hashlib
import os
import tempfile
from typing import Iterator, Mapping, Sequence

import grpc

from ._proto import blob_service_pb2 as bs
from ._proto import blob_service_pb2_grpc as bs_grpc
from ._proto import render_service_pb2 as rs
from ._proto import render_service_pb2_grpc as rs_grpc

CHUNK_BYTES = 1 << 20          #: upload chunk: the protocol's limit of 1 MiB per message
MAX_HASHES_PER_CALL = 10_000   #: HasBlobs refuses more (RESOURCE_EXHAUSTED)
_MAX_MESSAGE_BYTES = 64 << 20  #: as the C++ client's channel (proto/farm/grpc_support.cpp)


class RodError(Exception):
    """What the client refuses itself: a result file name that would leave the output
    folder, chunks out of order, a reply that does not add up. Failures the scheduler
    reports arrive as grpc.RpcError (see its code() and details())."""


def _file_sha256(path: str | os.PathLike) -> tuple[str, int]:
    """(lower-case hex SHA-256, size in bytes) of a local file."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as f:
        while chunk := f.read(CHUNK_BYTES):
            h.update(chunk)
            size += len(chunk)
    return h.hexdigest(), size


def _safe_result_name(name: str) -> bool:
    return bool(name) and "/" not in name and ".." not in name and "\\" not in name and "\0" not in name


class Client:
    """A connection to a RoD scheduler (`rod-server`).

    `address` is host:port; `token` the scheduler's --token, sent as
    "authorization: Bearer TOKEN" on every call; `tls_ca` a PEM file of the CA of the
    scheduler's certificate (TLS; without it the channel is plain text, which the
    scheduler allows on loopback only). Every call has a deadline: `timeout_s` seconds for
    the single-answer calls, `stream_timeout_s` for uploads, watches and fetches (a watch
    lasts as long as its job); each method also takes its own `timeout_s`.

    Errors: grpc.RpcError with the scheduler's status (INVALID_ARGUMENT naming the field,
    NOT_FOUND, UNAUTHENTICATED, DEADLINE_EXCEEDED, UNAVAILABLE, ...), RodError for what the
    client refuses, OSError for local files. Use it as a context manager, or close().
    """

    def __init__(self, address: str, token: str | None = None, tls_ca: str | os.PathLike | None = None,
                 timeout_s: float = 30, stream_timeout_s: float = 24 * 3600):
        options = [("grpc.max_receive_message_length", _MAX_MESSAGE_BYTES),
                   ("grpc.max_send_message_length", _MAX_MESSAGE_BYTES)]
        if tls_ca:
            with open(tls_ca, "rb") as f:
                credentials = grpc.ssl_channel_credentials(root_certificates=f.read())
            self._channel = grpc.secure_channel(address, credentials, options)
        else:
            self._channel = grpc.insecure_channel(address, options)
        self._metadata = (("authorization", f"Bearer {token}"),) if token else ()
        self.timeout_s = timeout_s
        self.stream_timeout_s = stream_timeout_s
        self._blobs = bs_grpc.BlobServiceStub(self._channel)
        self._render = rs_grpc.RenderServiceStub(self._channel)

    def close(self) -> None:
        self._channel.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _call(self, method, request, timeout_s: float | None, stream: bool = False):
        if timeout_s is None:
            timeout_s = self.stream_timeout_s if stream else self.timeout_s
        return method(request, timeout=timeout_s, metadata=self._metadata)

    # --- BlobService -------------------------------------------------------------------

    def upload_bundle(self, files: Mapping[str, str | os.PathLike], scene_files: Sequence[str],
                      timeout_s: float | None = None) -> rs.Bundle:
        """Uploads a scene and returns its rod.v1.Bundle, ready for a JobSpec.

        `files` maps each path inside the bundle ('/'-separated, relative: what the scene's
        files call each other) to a local file; `scene_files` are bundle paths in the order
        the scene loads them. Only blobs the scheduler lacks (HasBlobs) are sent, in 1 MiB
        chunks. The scheduler checks the paths when the job is submitted.
        """
        bundle = rs.Bundle(scene_files=list(scene_files))
        local_of: dict[str, str | os.PathLike] = {}  # sha256 -> one local file with it
        for rel, local in files.items():
            sha, size = _file_sha256(local)
            bundle.files.add(path=rel, sha256=sha, size=size)
            local_of.setdefault(sha, local)
        missing: list[str] = []
        hashes = list(local_of)
        for start in range(0, len(hashes), MAX_HASHES_PER_CALL):
            request = bs.HasBlobsRequest(sha256=hashes[start:start + MAX_HASHES_PER_CALL])
            missing.extend(self._call(self._blobs.HasBlobs, request, timeout_s).missing)
        if missing:
            reply = self._call(self._blobs.UploadBlobs, self._chunks(missing, local_of), timeout_s, stream=True)
            if reply.stored + reply.already_had != len(missing):
                raise RodError(f"UploadBlobs: sent {len(missing)} blobs, the scheduler counted "
                               f"{reply.stored} stored + {reply.already_had} already had")
        return bundle

    @staticmethod
    def _chunks(hashes: Sequence[str], local_of: Mapping[str, str | os.PathLike]) -> Iterator[bs.UploadBlobsRequest]:
        for sha in hashes:
            with open(local_of[sha], "rb") as f:
                offset = 0
                data = f.read(CHUNK_BYTES)
                while True:
                    following = f.read(CHUNK_BYTES) if data else b""
                    yield bs.UploadBlobsRequest(sha256=sha, offset=offset, data=data, last=not following)
                    if not following:
                        break
                    offset += len(data)
                    data = following

    # --- RenderService -----------------------------------------------------------------

    def submit(self, spec: rs.JobSpec, timeout_s: float | None = None) -> str:
        """Queues a job (rod.v1.JobSpec, see job_spec()); returns its id ("j" + number)."""
        return self._call(self._render.SubmitJob, rs.SubmitJobRequest(spec=spec), timeout_s).job_id

    def watch(self, job_id: str, previews: bool = False, timeout_s: float | None = None) -> Iterator[rs.JobEvent]:
        """Yields the job's rod.v1.JobEvent messages: its state so far (a status event, a
        tile event per finished tile, a frame event per finished frame), then live events;
        ends after the status event that ends the job. With `previews`, tile events carry
        8-bit sRGB pixels. Leaving the loop early cancels the stream."""
        call = self._call(self._render.WatchJob, rs.WatchJobRequest(job_id=job_id, previews=previews),
                          timeout_s, stream=True)
        try:
            yield from call
        finally:
            call.cancel()  # no-op when the stream has ended

    def get(self, job_id: str, timeout_s: float | None = None) -> rs.GetJobResponse:
        """The job's rod.v1.GetJobResponse: `status` (JobStatus) and `spec` (JobSpec)."""
        return self._call(self._render.GetJob, rs.GetJobRequest(job_id=job_id), timeout_s)

    def list(self, limit: int = 0, timeout_s: float | None = None) -> list[rs.JobStatus]:
        """The JobStatus of up to `limit` jobs (0: the scheduler's default, 100), newest first."""
        return list(self._call(self._render.ListJobs, rs.ListJobsRequest(limit=limit), timeout_s).jobs)

    def cancel(self, job_id: str, timeout_s: float | None = None) -> rs.JobStatus:
        """Cancels a job; returns its JobStatus. FAILED_PRECONDITION if it has ended."""
        return self._call(self._render.CancelJob, rs.CancelJobRequest(job_id=job_id), timeout_s).status

    def fetch(self, job_id: str, out_dir: str | os.PathLike, frame_index: int | None = None,
              timeout_s: float | None = None) -> list[str]:
        """Writes the job's result files into `out_dir` (created if needed) and returns
        their paths: per finished frame frame_NNNN.exr and frame_NNNN.png, and stats.json;
        with `frame_index` (an index into JobSpec.frames) that frame's only. Each file is
        written under a temporary name and renamed when its last chunk has arrived, so a
        file in `out_dir` is always whole. A name with '/' or '..' is refused (RodError)."""
        os.makedirs(out_dir, exist_ok=True)
        request = rs.FetchResultRequest(job_id=job_id)
        if frame_index is not None:
            request.frame_index = frame_index
        written: list[str] = []
        current: str | None = None  # the file being received
        temp_path = ""
        out = None
        try:
            for chunk in self._call(self._render.FetchResult, request, timeout_s, stream=True):
                if current is None:
                    if not _safe_result_name(chunk.file_name):
                        raise RodError(f"FetchResult: refused file name \"{chunk.file_name}\"")
                    current = chunk.file_name
                    fd, temp_path = tempfile.mkstemp(dir=out_dir, prefix=f".{current}.", suffix=".part")
                    out = os.fdopen(fd, "wb")
                if chunk.file_name != current or chunk.offset != out.tell():
                    raise RodError(f"FetchResult: chunk of \"{chunk.file_name}\" at offset {chunk.offset}, "
                                   f"expected \"{current}\" at {out.tell()}")
                out.write(chunk.data)
                if not chunk.last:
                    continue
                if out.tell() != chunk.size:
                    raise RodError(f"FetchResult: \"{current}\" has {out.tell()} bytes, the scheduler "
                                   f"says {chunk.size}")
                out.close()
                out = None
                final = os.path.join(out_dir, current)
                os.replace(temp_path, final)
                temp_path = ""
                written.append(final)
                current = None
            if current is not None:
                raise RodError(f"FetchResult: the stream ended inside \"{current}\"")
        finally:
            if out is not None:
                out.close()
            if temp_path:
                os.unlink(temp_path)
        return written
