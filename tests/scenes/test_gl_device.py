"""Choosing the EGL device: a GPU when there is one, llvmpipe otherwise, or the one asked for."""

from __future__ import annotations

import pytest

from scenes import gl_device


def _all_devices() -> list[gl_device.Device]:
    count = gl_device.device_count()
    assert count is not None and count >= 1  # glcontext's EGL backend says how many it found
    out = []
    for i in range(count):
        try:
            ctx, dev = gl_device.open_device(i)
        except Exception:  # noqa: BLE001 - a device without GL 3.3 is not a candidate
            continue
        ctx.release()
        out.append(dev)
    return out


def test_auto_prefers_hardware_and_falls_back_to_llvmpipe():
    devices = _all_devices()
    ctx, chosen = gl_device.open_device("auto")
    try:
        assert ctx.info["GL_RENDERER"] == chosen.renderer
        if any(not d.software for d in devices):
            assert not chosen.software
        else:  # this CPU-only machine: nothing changes, llvmpipe draws
            assert chosen.software and "llvmpipe" in chosen.renderer
    finally:
        ctx.release()
    ctx, soft = gl_device.open_device("llvmpipe")
    ctx.release()
    assert soft.software


def test_bad_specs_say_what_there_is():
    count = gl_device.device_count()
    with pytest.raises(gl_device.DeviceError, match=rf"index {count + 3} out of range: EGL found {count} device"):
        gl_device.open_device(count + 3)
    with pytest.raises(gl_device.DeviceError, match="expected auto, llvmpipe or a device index"):
        gl_device.parse_spec("nvidia")
    assert gl_device.parse_spec(None) == "auto" and gl_device.parse_spec(" 1 ") == 1


def test_software_renderer_names():
    assert gl_device.is_software("llvmpipe (LLVM 15.0.6, 256 bits)")
    assert not gl_device.is_software("NVIDIA GeForce RTX 3080/PCIe/SSE2")
