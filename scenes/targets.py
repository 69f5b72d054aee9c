"""The renderer's framebuffers for one frame size, and reading a finished frame back to numpy.

One set per (width, height, MSAA samples), made when first asked for (``RenderTargets.create``).
With MSAA the scene is drawn into the multisampled set and resolved into the single-sampled one,
where the overlays are drawn; without it the two are the same textures.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import moderngl
import numpy as np


@dataclass
class RenderTargets:
    """Framebuffers of one (width, height, samples) and the host buffers they are read into."""

    scene_full: moderngl.Framebuffer  # colour + ids + depth (+ z buffer)
    scene_colour: moderngl.Framebuffer  # colour (+ z buffer): when ids/depth are not asked for
    scene_textures: tuple[moderngl.Texture, moderngl.Texture, moderngl.Texture]
    final_colour: moderngl.Framebuffer  # single-sampled colour (the same as the scene without MSAA)
    final_idd: moderngl.Framebuffer  # single-sampled ids + depth
    final_colour_tex: moderngl.Texture
    drop_src: moderngl.Framebuffer  # copy of the final colour that lens drops refract
    drop_src_tex: moderngl.Texture
    rgba_buf: np.ndarray  # the colour as read (four components: a plain copy, where three cost a conversion)
    ids_buf: np.ndarray
    depth_buf: np.ndarray

    @classmethod
    def create(cls, ctx: moderngl.Context, w: int, h: int, samples: int) -> RenderTargets:
        size = (w, h)
        colour = ctx.texture(size, 4, samples=samples)
        ids = ctx.texture(size, 1, samples=samples, dtype="u1")
        lin = ctx.texture(size, 1, samples=samples, dtype="f4")
        zbuf = ctx.depth_renderbuffer(size, samples=samples)
        full = ctx.framebuffer([colour, ids, lin], zbuf)
        col_only = ctx.framebuffer([colour], zbuf)
        if samples:
            final_tex = ctx.texture(size, 4)
            final_colour = ctx.framebuffer([final_tex])
            final_idd = ctx.framebuffer([ctx.texture(size, 1, dtype="u1"), ctx.texture(size, 1, dtype="f4")])
        else:
            final_tex, final_colour = colour, col_only
            final_idd = ctx.framebuffer([ids, lin])
        drop_tex = ctx.texture(size, 4)
        drop_tex.repeat_x = drop_tex.repeat_y = False
        return cls(full, col_only, (colour, ids, lin), final_colour, final_idd, final_tex,
                   ctx.framebuffer([drop_tex]), drop_tex, np.empty((h, w, 4), np.uint8),
                   np.empty((h, w), np.uint8), np.empty((h, w), np.float32))

    def read(self, ids: bool, depth: bool) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """The final colour (H, W, 3) uint8, and the ids and depth when asked for: new arrays."""
        # RGBA, then RGB by OpenCV: llvmpipe's three-component read converts pixel by pixel
        # (1.4 ms at 1280x720 against 0.25 ms for both steps here)
        self.final_colour.read_into(self.rgba_buf, components=4, attachment=0)
        rgb = cv2.cvtColor(self.rgba_buf, cv2.COLOR_RGBA2RGB)
        frame_ids = frame_depth = None
        if ids:
            self.final_idd.read_into(self.ids_buf, components=1, attachment=0, dtype="u1")
            frame_ids = self.ids_buf.copy()
        if depth:
            self.final_idd.read_into(self.depth_buf, components=1, attachment=1, dtype="f4")
            frame_depth = self.depth_buf.copy()
        return rgb, frame_ids, frame_depth
