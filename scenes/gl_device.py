"""Choosing the EGL device the renderer draws on: a hardware GPU when there is one, Mesa's
llvmpipe (software, on the CPU) otherwise.

EGL lists its devices (EGL_EXT_device_enumeration); glcontext's EGL backend opens the one at
``device_index``. A device is "software" when its GL_RENDERER names one of Mesa's CPU drivers.
The choice is a spec: ``"auto"`` (the first hardware device, else software), ``"llvmpipe"`` (the
software device even when a GPU is there: the reference machine's bytes), or a device index.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import moderngl

SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "software rasterizer")
_MAX_PROBE = 16  # devices tried when the backend does not say how many it found


class DeviceError(ValueError):
    """A device spec that names no usable device (the message says what there is)."""


@dataclass(frozen=True)
class Device:
    index: int
    renderer: str  # GL_RENDERER
    vendor: str  # GL_VENDOR

    @property
    def software(self) -> bool:
        return is_software(self.renderer)


def is_software(renderer: str) -> bool:
    low = renderer.lower()
    return any(name in low for name in SOFTWARE_RENDERERS)


def _open(index: int, require: int) -> moderngl.Context:
    return moderngl.create_standalone_context(backend="egl", device_index=index, require=require)


def device_count() -> int | None:
    """How many EGL devices there are, from the backend's answer to an index past the end (None
    when it does not say)."""
    try:
        ctx = _open(_MAX_PROBE * 64, 330)
    except Exception as exc:  # noqa: BLE001 - moderngl raises plain Exceptions
        found = re.search(r"found (\d+) devices?", str(exc))
        return int(found.group(1)) if found else None
    ctx.release()
    return None


def parse_spec(spec: str | int | None) -> str | int:
    """``None``/``""`` -> ``"auto"``; a number -> its index; ``"auto"``/``"llvmpipe"`` as given."""
    if spec is None or (isinstance(spec, str) and not spec.strip()):
        return "auto"
    if isinstance(spec, int):
        return spec
    text = spec.strip().lower()
    if text in ("auto", "llvmpipe"):
        return text
    if text.isdigit():
        return int(text)
    raise DeviceError(f"unknown GL device '{spec}': expected auto, llvmpipe or a device index (0, 1, ...)")


def open_device(spec: str | int | None = None, require: int = 330) -> tuple[moderngl.Context, Device]:
    """A standalone context on the device ``spec`` chooses, and which device it is."""
    choice = parse_spec(spec)
    count = device_count()
    if isinstance(choice, int):
        if choice < 0 or (count is not None and choice >= count):
            raise DeviceError(f"GL device index {choice} out of range: EGL found {count} device(s) "
                              f"(0..{(count or 1) - 1}); use auto or llvmpipe")
        ctx = _open(choice, require)
        return ctx, _describe(choice, ctx)
    fallback: tuple[moderngl.Context, Device] | None = None
    errors: list[str] = []
    for index in range(count if count is not None else _MAX_PROBE):
        try:
            ctx = _open(index, require)
        except Exception as exc:  # noqa: BLE001 - a device that cannot give a GL 3.3 context is skipped
            if count is None:
                if index == 0:
                    raise  # no device at all: EGL itself is missing or broken
                break
            errors.append(f"{index}: {exc}")
            continue
        dev = _describe(index, ctx)
        wanted = dev.software if choice == "llvmpipe" else not dev.software
        if wanted:
            if fallback is not None:
                fallback[0].release()
            return ctx, dev
        if fallback is None and dev.software:
            fallback = (ctx, dev)
        else:
            ctx.release()
    if fallback is not None and choice == "auto":
        return fallback
    if choice == "llvmpipe":
        raise DeviceError("no software (llvmpipe) EGL device: install libegl-mesa0 libgl1-mesa-dri, or use auto")
    raise DeviceError(f"no EGL device gives an OpenGL {require // 100}.{require % 100 // 10} context"
                      + (f" ({'; '.join(errors)})" if errors else ""))


def _describe(index: int, ctx: moderngl.Context) -> Device:
    info = ctx.info
    return Device(index, str(info.get("GL_RENDERER", "?")), str(info.get("GL_VENDOR", "?")))
