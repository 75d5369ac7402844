"""python3 -m rod_client submit|watch|fetch|jobs|cancel: the farm from a shell."""

from __future__ import annotations

import argparse
import os
import sys

import grpc

from . import Client, RodError, job_spec, read_view, render_service_pb2 as rs, render_settings


def _describe(event: rs.JobEvent) -> str:
    kind = event.WhichOneof("event")
    if kind == "status":
        s = event.status
        line = (f"{s.job_id} {rs.JobState.Name(s.state)[len('JOB_STATE_'):]}: frames {s.frames_done}/{s.frames}, "
                f"tiles {s.tiles_done}/{s.tiles}")
        return line + (f" ({s.error})" if s.error else "")
    if kind == "tile":
        t = event.tile
        return (f"frame index {t.frame_index} tile {t.tile_index + 1}/{t.frame_tiles} "
                f"[{t.rect.x0},{t.rect.x1})x[{t.rect.y0},{t.rect.y1}) by {t.worker_id or '?'}")
    f = event.frame
    return f"frame {f.frame_number} done in {f.seconds:.2f} s"


def _watch(farm: Client, job_id: str) -> int:
    last = None
    for event in farm.watch(job_id):
        print(_describe(event), flush=True)
        if event.HasField("status"):
            last = event.status.state
    return 0 if last == rs.JOB_STATE_DONE else 1


def _submit(farm: Client, a) -> int:
    root = a.root or os.path.commonpath([os.path.dirname(os.path.abspath(p)) for p in a.scene])
    rel = [os.path.relpath(os.path.abspath(p), root).replace(os.sep, "/") for p in a.scene]
    bundle = farm.upload_bundle(dict(zip(rel, a.scene)), rel)
    views = list(a.view) + [read_view(f) for f in a.view_file]
    if not views:
        raise SystemExit("rod_client: submit: give --view or --view-file")
    settings = render_settings(a.method, a.spp, a.x, a.y, tiles=a.tiles)
    job_id = farm.submit(job_spec(bundle, settings, views, name=a.name, first_frame=a.first_frame))
    print(job_id, flush=True)
    return _watch(farm, job_id) if a.watch else 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python3 -m rod_client", description="A client of a RoD render farm.")
    p.add_argument("--server", default="127.0.0.1:7878", help="scheduler address, host:port")
    p.add_argument("--token", default=os.environ.get("ROD_TOKEN"), help="bearer token (default $ROD_TOKEN)")
    p.add_argument("--tls-ca", help="PEM file of the CA of the scheduler's certificate")
    p.add_argument("--timeout", type=float, default=30, help="seconds for each single-answer call")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("submit", help="upload scene files and queue a job; prints its id")
    s.add_argument("scene", nargs="+", help="scene files, in load order")
    s.add_argument("--root", help="bundle root (default: the scene files' common folder)")
    s.add_argument("--view", action="append", default=[], help="a frame's view in -vf syntax")
    s.add_argument("--view-file", action="append", default=[], help="a Radiance view file, one frame each")
    s.add_argument("--method", default="path", choices=["path", "ic"])
    s.add_argument("--spp", type=int, default=16)
    s.add_argument("-x", "--x", type=int, default=512)
    s.add_argument("-y", "--y", type=int, default=512)
    s.add_argument("--tiles", type=int, default=64)
    s.add_argument("--name", default="")
    s.add_argument("--first-frame", type=int, default=1)
    s.add_argument("--watch", action="store_true", help="then watch it to its end")
    w = sub.add_parser("watch", help="print a job's events until it ends")
    w.add_argument("job_id")
    f = sub.add_parser("fetch", help="write a job's result files into a folder")
    f.add_argument("job_id")
    f.add_argument("out_dir")
    f.add_argument("--frame-index", type=int, help="only this frame (index into the job's frames)")
    j = sub.add_parser("jobs", help="list jobs, newest first")
    j.add_argument("--limit", type=int, default=0)
    c = sub.add_parser("cancel", help="cancel a job")
    c.add_argument("job_id")
    a = p.parse_args(argv)

    try:
        with Client(a.server, token=a.token, tls_ca=a.tls_ca, timeout_s=a.timeout) as farm:
            if a.command == "submit":
                return _submit(farm, a)
            if a.command == "watch":
                return _watch(farm, a.job_id)
            if a.command == "fetch":
                for path in farm.fetch(a.job_id, a.out_dir, a.frame_index):
                    print(path)
                return 0
            if a.command == "jobs":
                for status in farm.list(a.limit):
                    print(_describe(rs.JobEvent(status=status)) + (f" \"{status.name}\"" if status.name else ""))
                return 0
            print(_describe(rs.JobEvent(status=farm.cancel(a.job_id))))
            return 0
    except grpc.RpcError as e:
        print(f"rod_client: {a.command}: {e.code().name}: {e.details()}", file=sys.stderr)
    except (RodError, OSError, ValueError) as e:
        print(f"rod_client: {a.command}: {e}", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
