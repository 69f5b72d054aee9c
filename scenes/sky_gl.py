"""The physical sky and the cloud layer as the shaders take them (uniforms), and the sun dimmed by
the cloud in front of it. Kept apart from the renderer so its edits stay a few call sites."""

from __future__ import annotations

from dataclasses import replace

import moderngl
import numpy as np

from scenes.sky import cloud_density_towards
from scenes.types import CameraPose
from scenes.weather import Lighting


def _put(prog: moderngl.Program, name: str, value) -> None:
    members = getattr(prog, "_members", None)
    u = members.get(name) if members is not None else (prog[name] if name in prog else None)
    if u is not None:
        u.value = value


def sky_uniforms(prog: moderngl.Program, lit: Lighting) -> None:
    """Sky-model and cloud uniforms (unused ones are optimised away and skipped)."""
    _put(prog, "u_sky_model", int(lit.sky_model))
    if lit.sky_model:
        _put(prog, "u_perez", [tuple(float(v) for v in row) for row in lit.perez])
        _put(prog, "u_sky_zen", tuple(float(v) for v in lit.sky_zen))
        _put(prog, "u_sky_sun", tuple(float(v) for v in lit.sky_sun))
        _put(prog, "u_sky_floor", tuple(float(v) for v in lit.sky_floor))
        _put(prog, "u_overcast", float(lit.sky_overcast))
        _put(prog, "u_sky_beta", float(lit.sky_beta))
    c = lit.clouds
    _put(prog, "u_cloud_cover", 0.0 if c is None else float(c.cover))
    if c is not None:
        _put(prog, "u_cloud_soft", float(c.softness))
        _put(prog, "u_cloud_base", float(c.base_m))
        _put(prog, "u_cloud_scale", float(c.scale_m))
        _put(prog, "u_cloud_dark", float(c.darkness))
        _put(prog, "u_cloud_offset", tuple(float(v) for v in lit.cloud_offset))


def sun_behind_clouds(lit: Lighting, pose: CameraPose) -> Lighting:
    """The lighting with the sun's disc (and so its glare) dimmed by the cloud the camera sees it
    through; unchanged with no clouds."""
    if lit.clouds is None:
        return lit
    dens = cloud_density_towards(pose.position, np.asarray(lit.sun_dir), lit.clouds, lit.cloud_offset)
    if dens <= 0.0:
        return lit
    return replace(lit, sun_disc=lit.sun_disc * (1.0 - lit.clouds.darkness * dens))
