"""Building rod.v1 messages: render settings with `rod render`'s defaults, views, job specs."""

from __future__ import annotations

import os
from typing import Iterable, Mapping

from ._proto import render_service_pb2 as rs
from ._proto import settings_pb2 as st

#: `rod render`'s defaults (client/rpict_options.h, client/render_job.cpp), rpict's where
#: rpict has one. A proto3 field left 0 would mostly mean the same to the scheduler, but
#: not for every field (pixel_jitter 0 is no jitter, min_weight 0 no cut-off), so every
#: field is set explicitly.
_DEFAULTS = dict(
    seed=0,
    pixel_aspect=1.0,      # rpict -pa (0: exactly x by y pixels)
    max_reflections=7,     # rpict -lr
    min_weight=1e-4,       # rpict -lw
    pixel_jitter=1.0,      # rpict -pj (RoD: the whole pixel)
    filter=st.PIXEL_FILTER_BOX,
    tiles=64,              # tiles per frame
    tiling=st.TILE_SCHEME_KD,
    exposure=1.0,          # PNG preview multiplier
    reinhard=False,
)
_IC_DEFAULTS = dict(
    ambient_bounces=0,        # -ab
    accuracy=0.2,             # -aa
    resolution=64,            # -ar
    divisions=512,            # -ad
    super_samples=128,        # -as
    direct_threshold=0.05,    # -dt
    direct_certainty=0.5,     # -dc
    direct_jitter=0.0,        # -dj
    direct_sampling=0.25,     # -ds
    direct_relays=1,          # -dr
    direct_pretest=512,       # -dp
    specular_threshold=0.15,  # -st
    guard_behind=True,
    guard_neighbour=False,
    guard_gradient=True,
    guard_leak=True,
    guard_near=True,
    guard_occlusion=True,
    ward_records=False,       # hessian records
)
_GUIDANCE_DEFAULTS = dict(importance=st.IMPORTANCE_NONE, adaptive_first_rays=1,  # rod render --adaptive-first
                          selective_accuracy=st.SELECTIVE_ACCURACY_FALLBACK)  # --selective-aa

# Enum fields that also take a name: "path", "METHOD_PATH" or the number.
_ENUMS = {"method": ("METHOD_", st.Method), "filter": ("PIXEL_FILTER_", st.PixelFilter),
          "tiling": ("TILE_SCHEME_", st.TileScheme), "importance": ("IMPORTANCE_", st.Importance),
          "selective_accuracy": ("SELECTIVE_ACCURACY_", st.SelectiveAccuracy)}


def _enum(field: str, value):
    prefix, enum = _ENUMS[field]
    if isinstance(value, int):
        return value
    name = str(value).upper()
    if not name.startswith(prefix):
        name = prefix + name
    try:
        return enum.Value(name)
    except ValueError:
        known = ", ".join(n[len(prefix):].lower() for n in enum.keys() if not n.endswith("UNSPECIFIED"))
        raise ValueError(f"{field}: \"{value}\" is not one of {known}") from None


def _fill(message, values: Mapping[str, object]):
    for key, value in values.items():
        if key not in message.DESCRIPTOR.fields_by_name:
            raise TypeError(f"{message.DESCRIPTOR.full_name} has no field \"{key}\"")
        if key in _ENUMS:
            value = _enum(key, value)
        field = message.DESCRIPTOR.fields_by_name[key]
        if field.label == field.LABEL_REPEATED:
            del getattr(message, key)[:]
            getattr(message, key).extend(value)
        else:
            setattr(message, key, value)


def _sub(message, field: str, defaults: dict, given):
    """Fills sub-message `field` from `defaults` updated by `given` (a dict or a message)."""
    target = getattr(message, field)
    if given is not None and not isinstance(given, Mapping):
        target.CopyFrom(given)  # a whole message: taken as it is
        return
    _fill(target, {**defaults, **(given or {})})


def render_settings(method="path", spp: int = 16, x: int = 512, y: int = 512, **kw) -> st.RenderSettings:
    """A rod.v1.RenderSettings with the defaults of `rod render`.

    `method` is "path" or "ic" (or a rod.v1.Method); `x`, `y` are rpict's -x/-y (the
    largest width and height; with pixel_aspect=0 exactly the frame's size). Any other
    RenderSettings field can be given by name, e.g. ``tiles=16, filter="gaussian",
    tiling="strips"``; `ic` and `guidance` take a dict of fields that update the defaults
    (``ic={"ambient_bounces": 2}``) or a whole message. Unknown names raise TypeError,
    unknown enum names ValueError. Ranges are checked by the scheduler (INVALID_ARGUMENT
    naming the field), not here.
    """
    ic = kw.pop("ic", None)
    guidance = kw.pop("guidance", None)
    m = st.RenderSettings()
    _fill(m, {**_DEFAULTS, "method": method, "spp": spp, "x_max": x, "y_max": y, **kw})
    _sub(m, "ic", _IC_DEFAULTS, ic)
    _sub(m, "guidance", _GUIDANCE_DEFAULTS, guidance)
    return m


def read_view(path: str | os.PathLike) -> str:
    """The view of a Radiance view file in -vf syntax ("-vtv -vp ... -vd ..."): its first
    line that is not empty or a comment, without a leading "rview"/"rpict" word."""
    with open(path, encoding="utf-8") as f:
        for line in f:
            words = line.split()
            if not words or words[0].startswith("#"):
                continue
            if words[0] in ("rview", "rpict") or words[0].endswith(("/rview", "/rpict")):
                words = words[1:]
            return " ".join(words)
    raise ValueError(f"{path}: no view in the file")


def job_spec(bundle: rs.Bundle, settings: st.RenderSettings, views: Iterable[str], name: str = "",
             first_frame: int = 1, **kw) -> rs.JobSpec:
    """A rod.v1.JobSpec with one frame per view, numbered from `first_frame`. Other JobSpec
    fields (cache_mode, ic_buffer) by name."""
    spec = rs.JobSpec(name=name, bundle=bundle, settings=settings, **kw)
    for k, view in enumerate(views):
        spec.frames.add(number=first_frame + k, view=view)
    return spec
