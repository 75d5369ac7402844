#!/usr/bin/env python3
"""Mitsuba 3's cornell_box() rendered as the shared ground truth was, with the
emitter's BSDF as given (white) or black.

Mitsuba's emitter rectangle carries the white diffuse BSDF, so besides emitting it
reflects the light that reaches its lit (downward) face; Radiance's `light` material
only emits. `--emitter black` swaps the emitter's BSDF for a diffuse one of
reflectance 0, which is what `shared/scenes/cornell/cornell.rad` describes.

Settings of `shared/scenes/cornell/reference-mitsuba-4096spp.exr` (its SOURCE.md):
variant scalar_rgb, integrator `path` with max_depth -1 (unbounded) and rr_depth 8,
box pixel filter, 256 x 256, independent sampler.  The seed is that of `mi.render`
(default 0).

Subcommands (run with bench/.venv/bin/python):
  render   --emitter white|black --spp N --seed S --threads T -o out.exr [--stats s.json]
  compare  A.exr B.exr [--json out.json]        how A (white emitter) differs from B (black)
  variance --spp 16 --seeds 0-7 --reference ref.exr [--json out.json]
           relMSE of independent low-spp renders against a high-spp reference

Thread control: `drjit.set_thread_count(T)` sets the nanothread pool that Mitsuba's
scalar renderer splits its 32x32 blocks over; the calling thread takes part, so T
threads are busy (T-1 workers).  Mitsuba logs "T+1 threads" for it.  The image
does not depend on T (samplers are seeded per pixel).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import image_metrics as im  # noqa: E402
from bench_env import machine  # noqa: E402

VARIANT = "scalar_rgb"
WIDTH = HEIGHT = 256


def _mi():
    import mitsuba as mi

    if mi.variant() != VARIANT:
        mi.set_variant(VARIANT)
    return mi


def scene_dict(emitter: str = "white", max_depth: int = -1, rr_depth: int = 8,
               rfilter: str = "box", width: int = WIDTH, height: int = HEIGHT) -> dict:
    """mi.cornell_box() with the ground truth's integrator and film settings."""
    mi = _mi()
    d = mi.cornell_box()
    d["integrator"] = {"type": "path", "max_depth": max_depth, "rr_depth": rr_depth}
    film = d["sensor"]["film"]
    film["rfilter"] = {"type": rfilter}
    film["width"], film["height"] = width, height
    if emitter == "black":
        d["light"]["bsdf"] = {"type": "diffuse",
                              "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}}
    elif emitter != "white":
        raise ValueError(f"emitter: {emitter!r}, expected 'white' or 'black'")
    return d


def load_scene(emitter: str = "white", **kwargs):
    return _mi().load_dict(scene_dict(emitter, **kwargs))


def render(scene, spp: int, seed: int, threads: int) -> tuple[np.ndarray, dict]:
    """Render; returns the (h, w, 3) image and timing (wall and process CPU seconds)."""
    import drjit as dr

    mi = _mi()
    dr.set_thread_count(threads)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    image = mi.render(scene, spp=spp, seed=seed)
    arr = np.array(image, dtype=np.float32)
    stats = {
        "seconds": time.perf_counter() - wall0,
        "cpu_seconds": time.process_time() - cpu0,
        "threads": threads,
        "spp": spp,
        "seed": seed,
    }
    return arr, stats


def versions() -> dict:
    import drjit as dr
    mi = _mi()
    return {"mitsuba": mi.__version__, "drjit": dr.__version__, "variant": VARIANT,
            "python": platform.python_version()}


# --- regions -----------------------------------------------------------------

REGIONS = ["emitter", "ceiling", "floor", "back", "red-wall", "green-wall", "boxes", "none"]


def region_map(seed: int = 0) -> np.ndarray:
    """Per-pixel index into REGIONS, from one sample per pixel (shape index + position)."""
    import drjit as dr
    mi = _mi()
    d = scene_dict()
    d["integrator"] = {"type": "aov", "aovs": "si:shape_index,p:position"}
    scene = mi.load_dict(d)
    dr.set_thread_count(max(2, dr.thread_count()))
    aov = np.array(mi.render(scene, spp=1, seed=seed))
    names = [s.id() for s in scene.shapes()]
    index = np.rint(aov[..., 0]).astype(int) - 1  # 0 = no hit
    pos = aov[..., 1:4]
    out = np.full(index.shape, REGIONS.index("none"), dtype=np.int32)
    for i, name in enumerate(names):
        sel = index == i
        if name == "light":
            out[sel] = REGIONS.index("emitter")
        elif name in ("red-wall", "green-wall"):
            out[sel] = REGIONS.index(name)
        else:  # Mitsuba merges the white shapes into one mesh: split by position.
            y, z = pos[..., 1], pos[..., 2]
            out[sel & (np.abs(y - 1) < 1e-3)] = REGIONS.index("ceiling")
            out[sel & (np.abs(y + 1) < 1e-3)] = REGIONS.index("floor")
            out[sel & (np.abs(z + 1) < 1e-3)] = REGIONS.index("back")
            rest = sel & (np.abs(y - 1) >= 1e-3) & (np.abs(y + 1) >= 1e-3) & (np.abs(z + 1) >= 1e-3)
            out[rest] = REGIONS.index("boxes")
    return out


def compare(a: np.ndarray, b: np.ndarray, regions: np.ndarray | None = None) -> dict:
    """How image a differs from image b (b = reference)."""
    la, lb = im.luminance(a), im.luminance(b)
    result = {
        "mean_rgb_a": a.mean(axis=(0, 1)).tolist(),
        "mean_rgb_b": b.mean(axis=(0, 1)).tolist(),
        "mean_luminance_a": float(la.mean()),
        "mean_luminance_b": float(lb.mean()),
        "mean_luminance_ratio": float(la.mean() / lb.mean()),
        "mean_rgb_ratio": (a.mean(axis=(0, 1)) / b.mean(axis=(0, 1))).tolist(),
        "relmse": im.relmse(a, b),
    }
    # 16 x 16 blocks: luminance ratio distribution.
    h, w = la.shape
    blocks = (la.reshape(h // 16, 16, w // 16, 16).mean(axis=(1, 3))
              / np.maximum(lb.reshape(h // 16, 16, w // 16, 16).mean(axis=(1, 3)), 1e-12))
    result["block16_luminance_ratio_percentiles"] = {
        str(p): float(np.percentile(blocks, p)) for p in (0, 5, 50, 95, 100)}
    if regions is not None:
        per = {}
        rmap = im.relmse_map(a, b)
        for i, name in enumerate(REGIONS):
            sel = regions == i
            if not sel.any():
                continue
            per[name] = {
                "pixels": int(sel.sum()),
                "luminance_ratio": float(la[sel].mean() / max(lb[sel].mean(), 1e-12)),
                "mean_luminance_b": float(lb[sel].mean()),
                "relmse": float(rmap[sel].mean()),
            }
        result["regions"] = per
        notemit = regions != REGIONS.index("emitter")
        result["luminance_ratio_without_emitter_pixels"] = float(
            la[notemit].mean() / lb[notemit].mean())
    return result


def draw_ratio(a: np.ndarray, b: np.ndarray, path: str) -> None:
    """Luminance ratio a/b on 8 x 8-pixel blocks (per pixel it is noisy: the paths part
    once they reach the emitter); blocks darker than 1e-3 are masked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h, w = a.shape[:2]
    la = im.luminance(a).reshape(h // 8, 8, w // 8, 8).mean(axis=(1, 3))
    lb = im.luminance(b).reshape(h // 8, 8, w // 8, 8).mean(axis=(1, 3))
    ratio = np.ma.masked_where(lb < 1e-3, la / np.maximum(lb, 1e-12))
    fig, ax = plt.subplots(figsize=(5.2, 4.4), dpi=110)
    shown = ax.imshow(ratio, cmap="viridis", interpolation="nearest",
                      vmin=np.percentile(ratio.compressed(), 1),
                      vmax=np.percentile(ratio.compressed(), 99))
    fig.colorbar(shown, ax=ax, label="luminance ratio")
    ax.set_title("Mitsuba cornell_box(), 8x8-pixel blocks: emitter BSDF white / black",
                 fontsize=8)
    ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _parse_seeds(text: str) -> list[int]:
    seeds: list[int] = []
    for part in text.split(","):
        if "-" in part:
            lo, hi = part.split("-")
            seeds.extend(range(int(lo), int(hi) + 1))
        else:
            seeds.append(int(part))
    return seeds


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)

    r = sub.add_parser("render", help="render cornell_box() to an EXR")
    r.add_argument("--emitter", choices=["white", "black"], default="white")
    r.add_argument("--spp", type=int, required=True)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--threads", type=int, default=1)
    r.add_argument("--max-depth", type=int, default=-1)
    r.add_argument("--rr-depth", type=int, default=8)
    r.add_argument("-o", "--output", required=True)
    r.add_argument("--png", help="also write an sRGB preview at exposure 1")
    r.add_argument("--stats", help="write timing and settings as JSON")

    c = sub.add_parser("compare", help="difference of A (white emitter) against B (black)")
    c.add_argument("a")
    c.add_argument("b")
    c.add_argument("--json")
    c.add_argument("--ratio-png", help="draw the per-pixel luminance ratio A/B")

    v = sub.add_parser("variance", help="relMSE of low-spp renders against a reference")
    v.add_argument("--emitter", choices=["white", "black"], default="black")
    v.add_argument("--spp", type=int, default=16)
    v.add_argument("--seeds", default="1-8")
    v.add_argument("--threads", type=int, default=1)
    v.add_argument("--reference", required=True)
    v.add_argument("--json")

    args = p.parse_args(argv)

    if args.cmd == "render":
        scene = load_scene(args.emitter, max_depth=args.max_depth, rr_depth=args.rr_depth)
        image, stats = render(scene, args.spp, args.seed, args.threads)
        im.write_exr(args.output, image)
        if args.png:
            im.write_png(args.png, image)
        stats.update(emitter=args.emitter, max_depth=args.max_depth, rr_depth=args.rr_depth,
                     rfilter="box", width=WIDTH, height=HEIGHT, sampler="independent",
                     output=str(args.output), mean_rgb=image.mean(axis=(0, 1)).tolist(),
                     versions=versions(), machine=machine())
        print(json.dumps(stats, indent=2))
        if args.stats:
            Path(args.stats).write_text(json.dumps(stats, indent=2) + "\n")
        return 0

    if args.cmd == "compare":
        a, b = im.read_image(args.a), im.read_image(args.b)
        result = compare(a, b, region_map())
        result.update(a=str(args.a), b=str(args.b))
        print(json.dumps(result, indent=2))
        if args.json:
            Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
        if args.ratio_png:
            draw_ratio(a, b, args.ratio_png)
        return 0

    if args.cmd == "variance":
        ref = im.read_image(args.reference)
        scene = load_scene(args.emitter)
        runs = []
        for seed in _parse_seeds(args.seeds):
            image, stats = render(scene, args.spp, seed, args.threads)
            e = im.relmse(image, ref)
            runs.append({"seed": seed, "relmse": e, "bias": im.luminance_bias(image, ref),
                         "seconds": stats["seconds"], "cpu_seconds": stats["cpu_seconds"]})
            print(f"seed {seed}: relMSE {e:.6g}  bias {runs[-1]['bias']:+.5f}  "
                  f"{stats['seconds']:.2f} s", flush=True)
        values = np.array([x["relmse"] for x in runs])
        result = {
            "what": "relMSE (mean over pixels and channels of (a-b)^2/(b^2+1e-2)) of "
                    f"Mitsuba {args.spp}-spp renders (emitter BSDF {args.emitter}) "
                    "against the high-spp reference",
            "reference": Path(args.reference).name,
            "emitter": args.emitter, "spp": args.spp, "threads": args.threads,
            "integrator": {"type": "path", "max_depth": -1, "rr_depth": 8},
            "rfilter": "box", "width": WIDTH, "height": HEIGHT,
            "relmse_mean": float(values.mean()), "relmse_std": float(values.std(ddof=1))
            if len(values) > 1 else 0.0,
            "relmse_min": float(values.min()), "relmse_max": float(values.max()),
            "runs": runs, "versions": versions(), "machine": machine(),
        }
        print(json.dumps({k: v for k, v in result.items() if k != "runs"}, indent=2))
        if args.json:
            Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
        return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
