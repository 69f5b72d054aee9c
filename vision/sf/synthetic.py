"""Synthetic scenes with exactly known segmentations, for tests, baselines and benchmarks.

Shapes are drawn with cv2 without anti-aliasing into the image and the label map with the
same calls, so the segmentation is exact. Within-region texture and noise give false gradients
that a learnt detector should ignore and Canny does not.
"""

from __future__ import annotations

import cv2
import numpy as np


def shapes_scene(
    rng: np.random.Generator, height: int = 120, width: int = 160, n_shapes: int = 6,
    noise: float = 0.03, texture: float = 0.08,
) -> tuple[np.ndarray, np.ndarray]:
    """One scene: ``(image (H, W, 3) float32 RGB in [0, 1], segmentation (H, W) int32)``.

    Labels are 0 for the background and 1..n for the shapes (later shapes occlude earlier).
    """
    seg = np.zeros((height, width), np.int32)
    base = rng.uniform(0.1, 0.9, 3)
    img = np.empty((height, width, 3), np.float32)
    img[:] = base
    for k in range(1, n_shapes + 1):
        colour = rng.uniform(0.0, 1.0, 3)
        kind = rng.integers(0, 3)
        mask = np.zeros((height, width), np.uint8)
        if kind == 0:  # convex quad, e.g. a runway seen in perspective
            cx, cy = rng.uniform(0, width), rng.uniform(0, height)
            r = rng.uniform(0.1, 0.4) * min(height, width)
            ang = np.sort(rng.uniform(0, 2 * np.pi, 4))
            pts = np.stack([cx + r * np.cos(ang), cy + r * np.sin(ang)], 1).astype(np.int32)
            cv2.fillConvexPoly(mask, pts, 1, lineType=cv2.LINE_8)
        elif kind == 1:
            c = (int(rng.uniform(0, width)), int(rng.uniform(0, height)))
            cv2.circle(mask, c, int(rng.uniform(0.05, 0.3) * min(height, width)), 1, -1,
                       lineType=cv2.LINE_8)
        else:  # long thin stripe, like runway markings
            p0 = (int(rng.uniform(0, width)), int(rng.uniform(0, height)))
            p1 = (int(rng.uniform(0, width)), int(rng.uniform(0, height)))
            cv2.line(mask, p0, p1, 1, int(rng.integers(3, 9)), lineType=cv2.LINE_8)
        sel = mask.astype(bool)
        seg[sel] = k
        img[sel] = colour
    # low-frequency within-region texture (false edges for Canny) plus pixel noise
    tex = cv2.resize(rng.normal(0, 1, (height // 8 + 1, width // 8 + 1, 3)).astype(np.float32),
                     (width, height), interpolation=cv2.INTER_CUBIC)
    img = img + texture * tex + rng.normal(0, noise, img.shape).astype(np.float32)
    return np.clip(img, 0, 1).astype(np.float32), seg


def shapes_dataset(
    seed: int, n: int, height: int = 120, width: int = 160
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """``n`` scenes from one seed: ``(images, segmentations)`` lists as in :func:`shapes_scene`."""
    rng = np.random.default_rng(seed)
    pairs = [shapes_scene(rng, height, width, n_shapes=int(rng.integers(3, 9))) for _ in range(n)]
    return [p[0] for p in pairs], [p[1] for p in pairs]
