"""The process's one renderer (an EGL context is costly, and several in one process have crashed
Mesa): made on first use, shared by every run, bank and dataset in the process.

The EGL device is chosen by ``$RUNWAY_SITL_GL_DEVICE`` (``auto``: a GPU when there is one, else
llvmpipe; ``llvmpipe``; or a device index); the CLI's ``--gl-device`` sets it for the process and
the sweep's workers.
"""

from __future__ import annotations

import os

from scenes.gl_device import DeviceError
from scenes.renderer import Renderer
from sitl.errors import InputError

GL_DEVICE_ENV = "RUNWAY_SITL_GL_DEVICE"

_renderer: Renderer | None = None


def gl_device_spec() -> str:
    return os.environ.get(GL_DEVICE_ENV, "").strip() or "auto"


def shared_renderer() -> Renderer:
    global _renderer
    if _renderer is None:
        spec = gl_device_spec()
        try:
            _renderer = Renderer(spec)
        except DeviceError as exc:
            raise InputError(f"${GL_DEVICE_ENV} / --gl-device", spec, str(exc)) from None
    return _renderer
