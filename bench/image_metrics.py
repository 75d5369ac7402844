"""Image I/O and error metrics shared by the bench scripts.

Images are float32 numpy arrays of shape (height, width, 3), linear RGB radiance
(W sr^-1 m^-2 per channel, Radiance's units), row 0 at the top.

EXR goes through the PyPI `OpenEXR` package, not `mitsuba.Bitmap`: with Dr.Jit's
thread count set to 1 (`drjit.set_thread_count(1)`), `mi.Bitmap` hangs reading an EXR
(Mitsuba 3.9.1, drjit 1.5.0), and the single-thread renders need that setting.
Radiance pictures (RGBE `.hdr`) are decoded here in numpy (flat and run-length scanlines).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

# Radiance's luminance weights for its RGB primaries (rad/ray.h: 0.265, 0.670, 0.065),
# the ones the brief names; result in the same units as the channels.
LUMINANCE_WEIGHTS = np.array([0.265, 0.670, 0.065], dtype=np.float64)

# relMSE denominator offset: (a-b)^2 / (b^2 + 1e-2), per pixel and channel.
RELMSE_EPSILON = 1e-2


def read_exr(path: str | Path) -> np.ndarray:
    """Read an RGB(A) EXR as (h, w, 3) float32; alpha is dropped."""
    import OpenEXR

    with OpenEXR.File(str(path)) as exr:
        channels = exr.channels()
        if "RGB" in channels:
            pixels = channels["RGB"].pixels
        elif "RGBA" in channels:
            pixels = channels["RGBA"].pixels[..., :3]
        elif all(c in channels for c in ("R", "G", "B")):
            pixels = np.stack([channels[c].pixels for c in ("R", "G", "B")], axis=-1)
        else:
            raise ValueError(f"{path}: no R, G, B channels (found {sorted(channels)})")
    return np.ascontiguousarray(pixels, dtype=np.float32)


def write_exr(path: str | Path, image: np.ndarray) -> None:
    """Write (h, w, 3) linear RGB as a float32 EXR (ZIP compression)."""
    import OpenEXR

    image = np.ascontiguousarray(image, dtype=np.float32)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"write_exr: expected (h, w, 3), got {image.shape}")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"RGB": image}) as exr:
        exr.write(str(path))


def _decode_rgbe_scanline(data: bytes, pos: int, width: int) -> tuple[np.ndarray, int]:
    """One scanline of RGBE bytes (new-style RLE or flat) -> (width, 4) uint8, new pos."""
    if (
        8 <= width < 0x8000
        and data[pos] == 2
        and data[pos + 1] == 2
        and (data[pos + 2] & 0x80) == 0
    ):
        if (data[pos + 2] << 8 | data[pos + 3]) != width:
            raise ValueError("RGBE: scanline length mismatch")
        pos += 4
        line = np.empty((4, width), dtype=np.uint8)
        for c in range(4):
            x = 0
            while x < width:
                count = data[pos]
                pos += 1
                if count > 128:  # a run
                    count -= 128
                    line[c, x : x + count] = data[pos]
                    pos += 1
                else:  # literal bytes
                    line[c, x : x + count] = np.frombuffer(data, np.uint8, count, pos)
                    pos += count
                x += count
        return line.T, pos
    # Flat (uncompressed) scanline; old-style RLE is not written by rpict.
    flat = np.frombuffer(data, np.uint8, 4 * width, pos).reshape(width, 4)
    if np.any(np.all(flat[:, :3] == 1, axis=1)):
        raise ValueError("RGBE: old-style run-length encoding is not supported")
    return flat.copy(), pos + 4 * width


def read_hdr(path: str | Path) -> np.ndarray:
    """Read a Radiance RGBE picture (`-Y h +X w` orientation) as (h, w, 3) float32.

    Values are divided by the header's EXPOSURE (product of all EXPOSURE lines), so
    the result is the radiance rpict computed, as `pvalue -o` would print it.
    """
    data = Path(path).read_bytes()
    header_end = data.find(b"\n\n")
    if header_end < 0:
        raise ValueError(f"{path}: no end of Radiance header")
    header = data[:header_end].decode("latin-1")
    if "FORMAT=32-bit_rle_rgbe" not in header and "FORMAT=" in header:
        raise ValueError(f"{path}: not an RGBE picture")
    exposure = 1.0
    for m in re.finditer(r"^EXPOSURE=\s*([0-9.eE+-]+)", header, re.MULTILINE):
        exposure *= float(m.group(1))
    res_end = data.find(b"\n", header_end + 2)
    res = data[header_end + 2 : res_end].decode("ascii").split()
    if len(res) != 4 or res[0] != "-Y" or res[2] != "+X":
        raise ValueError(f"{path}: orientation {' '.join(res)} not supported (want -Y h +X w)")
    height, width = int(res[1]), int(res[3])
    pos = res_end + 1
    rgbe = np.empty((height, width, 4), dtype=np.uint8)
    for y in range(height):
        rgbe[y], pos = _decode_rgbe_scanline(data, pos, width)
    e = rgbe[..., 3].astype(np.int32)
    scale = np.where(e > 0, np.ldexp(1.0, e - (128 + 8)), 0.0)
    rgb = (rgbe[..., :3].astype(np.float64) + 0.5) * scale[..., None]
    rgb[e == 0] = 0.0
    return (rgb / exposure).astype(np.float32)


def read_image(path: str | Path) -> np.ndarray:
    suffix = Path(path).suffix.lower()
    if suffix == ".exr":
        return read_exr(path)
    if suffix in (".hdr", ".pic", ".rgbe"):
        return read_hdr(path)
    raise ValueError(f"{path}: unknown image type {suffix!r}")


def luminance(image: np.ndarray) -> np.ndarray:
    """Per-pixel luminance 0.265 R + 0.670 G + 0.065 B."""
    return image.astype(np.float64) @ LUMINANCE_WEIGHTS


def relmse(test: np.ndarray, reference: np.ndarray) -> float:
    """Mean over pixels and channels of (test - ref)^2 / (ref^2 + 1e-2)."""
    t = test.astype(np.float64)
    r = reference.astype(np.float64)
    return float(np.mean((t - r) ** 2 / (r * r + RELMSE_EPSILON)))


def relmse_map(test: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per-pixel relMSE (mean over the three channels), shape (h, w)."""
    t = test.astype(np.float64)
    r = reference.astype(np.float64)
    return np.mean((t - r) ** 2 / (r * r + RELMSE_EPSILON), axis=2)


def luminance_bias(test: np.ndarray, reference: np.ndarray) -> float:
    """Relative bias of the mean luminance: mean L(test) / mean L(ref) - 1."""
    return float(luminance(test).mean() / luminance(reference).mean() - 1.0)


def to_srgb(image: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """Linear RGB -> sRGB-encoded values in [0, 1] (clip, then the sRGB curve)."""
    x = np.clip(image.astype(np.float64) * exposure, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055).astype(
        np.float32
    )


def flip_ldr(test: np.ndarray, reference: np.ndarray, exposure: float = 1.0) -> float:
    """Mean NVIDIA FLIP (flip-evaluator, LDR mode, default 67 ppd) on sRGB images."""
    import flip_evaluator

    _, mean_error, _ = flip_evaluator.evaluate(
        to_srgb(reference, exposure), to_srgb(test, exposure), "LDR", inputsRGB=True,
        applyMagma=False,
    )
    return float(mean_error)


def write_png(path: str | Path, image: np.ndarray, exposure: float = 1.0) -> None:
    """sRGB preview at the given exposure (clipped)."""
    from PIL import Image

    srgb = (to_srgb(image, exposure) * 255.0 + 0.5).astype(np.uint8)
    Image.fromarray(srgb, "RGB").save(str(path))


def relmse_region(test: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """relMSE (as `relmse`) over the pixels where the (h, w) boolean mask is set; nan if none."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return float("nan")
    return float(relmse_map(test, reference)[mask].mean())


def flip_hdr_map(test: np.ndarray, reference: np.ndarray, ppd: float = 67.0) -> np.ndarray:
    """Per-pixel NVIDIA FLIP (flip-evaluator, HDR mode) of linear RGB images, shape (h, w).

    HDR-FLIP tone-maps both images (ACES) at the exposures flip-evaluator derives from the
    reference's range and keeps each pixel's largest LDR-FLIP; `ppd` as in `flip_ldr`.
    """
    import flip_evaluator

    error, _, _ = flip_evaluator.evaluate(
        np.ascontiguousarray(np.maximum(reference, 0.0), dtype=np.float32),
        np.ascontiguousarray(np.maximum(test, 0.0), dtype=np.float32), "HDR",
        applyMagma=False, computeMeanError=False, parameters={"ppd": float(ppd)},
    )
    return np.asarray(error, dtype=np.float64).reshape(reference.shape[:2])
