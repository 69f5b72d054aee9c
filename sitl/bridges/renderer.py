"""The process's one renderer (an EGL context is costly, and several in one process have crashed
Mesa): made on first use, shared by every run, bank and dataset in the process."""

from __future__ import annotations

from scenes.renderer import Renderer

_renderer: Renderer | None = None


def shared_renderer() -> Renderer:
    global _renderer
    if _renderer is None:
        _renderer = Renderer()
    return _renderer
