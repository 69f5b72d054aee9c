"""A camera behind the cockpit windscreen: the cockpit's reflection in the glass, rain running
over it, and a wiper. Applied on the CPU to the finished image (``scenes.camera``), seeded.

* **Reflection**: the glare shield and the lit instrument displays below the camera mirror in the
  inclined glass into the lower part of the view. The camera is focused far away and the virtual
  image is about a metre off, so it is strongly defocused: a faint, blurred, additive veil,
  brighter in a bright cockpit (``cockpit_light``, from the daylight) and most visible against
  dark ground, as in real cockpit footage.
* **Rain**: in flight the airflow pushes water up and outwards over the glass: rivulets (thin,
  wavering streaks that refract the scene behind them) and beads. Where they lie persists over a
  run (the weather's seed); each frame moves them a little along their flow (the frame's seed).
* **Wiper**: a dark blade pivoting below the image, sweeping ±75° and back once per cycle
  (``wiper_phase`` in [0, 1)); the glass it has just swept is clear and wets again over half a
  cycle. The blade's pixels are the airframe in the id buffer.
"""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np

WIPER_SWEEP_DEG = 75.0
REFLECTION_GAIN = 0.16  # of full white, in a fully lit cockpit


@lru_cache(maxsize=4)
def reflection_layer(width: int, height: int, seed: int) -> np.ndarray:
    """(H, W, 3) float32 in [0, 1]: the defocused mirror image of the cockpit (cached)."""
    rng = np.random.default_rng([seed, 0xC0C])
    img = np.zeros((height, width, 3), np.float32)
    top = int(height * rng.uniform(0.55, 0.65))  # the glare shield's reflected edge
    img[top:] = (0.10, 0.10, 0.11)
    n = int(rng.integers(3, 6))
    xs = np.sort(rng.uniform(0.08, 0.92, n)) * width
    for x in xs:  # instrument displays: bluish-white screens with a darker bezel
        w = width * rng.uniform(0.07, 0.13)
        y0 = top + height * rng.uniform(0.06, 0.12)
        h = height * rng.uniform(0.10, 0.16)
        colour = (0.45, 0.55, 0.70) if rng.uniform() < 0.7 else (0.60, 0.55, 0.35)
        cv2.rectangle(img, (int(x - w / 2), int(y0)), (int(x + w / 2), int(y0 + h)), colour, -1)
    sigma = 0.018 * width
    img = cv2.GaussianBlur(img, (0, 0), sigma)
    img.flags.writeable = False
    return img


@lru_cache(maxsize=4)
def _rain_field(width: int, height: int, rain_q: int, seed: int) -> tuple[np.ndarray, ...]:
    """Persistent rivulets and beads: (start points (N, 2), directions (N, 2), lengths, widths, beads (M, 3))."""
    rain = rain_q / 100.0
    rng = np.random.default_rng([seed, 0x3A1])
    n = int(round(110 * rain)) + 1  # the same glass whatever the resolution
    start = np.column_stack([rng.uniform(0, width, n), rng.uniform(0.1 * height, 1.1 * height, n)])
    # up and outwards, more sideways towards the edges of the glass
    out = (start[:, 0] - width / 2) / (width / 2)
    ang = np.radians(-90.0 + 35.0 * out + rng.normal(0.0, 8.0, n))
    direction = np.column_stack([np.cos(ang), np.sin(ang)])
    length = rng.uniform(0.06, 0.28, n) * height
    widths = np.maximum(np.round(rng.choice([2.0, 3.0, 3.0, 4.0, 6.0], n) * height / 720), 1).astype(int)
    m = int(round(160 * rain))
    beads = np.column_stack([rng.uniform(0, width, m), rng.uniform(0, height, m),
                             rng.uniform(0.8, 2.5, m) * height / 720])
    return start, direction, length, widths, beads


def rain_mask(width: int, height: int, rain: float, seed: int, frame_seed: int) -> np.ndarray:
    """(H, W) float32 in [0, 1]: how much water covers each pixel of the glass this frame."""
    mask = np.zeros((height, width), np.float32)
    if rain <= 0:
        return mask
    start, direction, length, widths, beads = _rain_field(width, height, int(round(rain * 100)), seed)
    rng = np.random.default_rng([frame_seed, 0x3A2])
    shift = rng.uniform(0.0, 0.3, len(start))[:, None] * length[:, None] * direction  # flow this frame
    wobble = rng.normal(0.0, 1.5, (len(start), 4))
    for k in range(len(start)):
        p0 = start[k] + shift[k]
        pts = [p0 + direction[k] * length[k] * t + np.array([-direction[k][1], direction[k][0]]) * wobble[k, i]
               for i, t in enumerate((0.0, 0.33, 0.66, 1.0))]
        poly = np.round(np.array(pts) * 4).astype(np.int32)  # 2 fractional bits
        cv2.polylines(mask, [poly], False, 1.0, int(widths[k]), cv2.LINE_AA, shift=2)
    for x, y, r in beads:
        cv2.circle(mask, (int(x * 4), int(y * 4)), max(int(r * 4), 4), 1.0, -1, cv2.LINE_AA, shift=2)
    return mask


def _wiper_angle_deg(phase: float) -> float:
    """Blade angle from vertical (+ right): up from -75° to +75° in the first half cycle, back in the second."""
    tri = 2 * phase if phase < 0.5 else 2 - 2 * phase
    return -WIPER_SWEEP_DEG + 2 * WIPER_SWEEP_DEG * tri


@lru_cache(maxsize=4)
def _pixel_angles(width: int, height: int) -> tuple[np.ndarray, tuple[float, float]]:
    pivot = (width / 2, height * 1.12)
    uu, vv = np.meshgrid(np.arange(width, dtype=np.float32), np.arange(height, dtype=np.float32))
    ang = np.degrees(np.arctan2(uu - pivot[0], pivot[1] - vv))
    ang.flags.writeable = False
    return ang, pivot


def _wetness(ang: np.ndarray, phase: float) -> np.ndarray:
    """Wetness 0 (just swept) .. 1 at pixels of angle ``ang``: the phase since the blade last passed
    (up stroke at f, down stroke at 1 - f), over half a cycle to wet again; outside the sweep, wet."""
    f = np.clip((ang + WIPER_SWEEP_DEG) / (2 * WIPER_SWEEP_DEG), 0.0, 1.0) / 2
    since = np.minimum((phase - f) % 1.0, (phase - (1.0 - f)) % 1.0)
    wet = np.clip(since / 0.5, 0.0, 1.0).astype(np.float32)
    wet[np.abs(ang) > WIPER_SWEEP_DEG] = 1.0
    return wet


def _blade(width: int, height: int, phase: float) -> np.ndarray:
    ang, pivot = _pixel_angles(width, height)
    a = math.radians(_wiper_angle_deg(phase))
    blade = np.zeros((height, width), np.float32)
    tip = (pivot[0] + 1.25 * height * math.sin(a), pivot[1] - 1.25 * height * math.cos(a))
    thick = max(int(round(0.018 * width)), 2)
    cv2.line(blade, (int(pivot[0] * 4), int(pivot[1] * 4)), (int(tip[0] * 4), int(tip[1] * 4)), 1.0, thick,
             cv2.LINE_AA, shift=2)
    return blade


def wiper(width: int, height: int, phase: float) -> tuple[np.ndarray, np.ndarray]:
    """(blade coverage (H, W) float32 in [0, 1], wetness (H, W) float32: 0 just swept, 1 wet)."""
    return _blade(width, height, phase), _wetness(_pixel_angles(width, height)[0], phase)


@lru_cache(maxsize=4)
def _reflection_rows(width: int, height: int, seed: int) -> tuple[int, np.ndarray]:
    """The first row the reflection reaches, and the layer from there (float32, × 255 × gain)."""
    layer = reflection_layer(width, height, seed)
    rows = np.flatnonzero(layer.max(axis=(1, 2)) > 0.5 / (255.0 * REFLECTION_GAIN))
    r0 = int(rows[0]) if len(rows) else height
    out = np.ascontiguousarray(layer[r0:] * np.float32(255.0 * REFLECTION_GAIN))
    out.flags.writeable = False
    return r0, out


def apply_windscreen(rgb: np.ndarray, *, rain: float, seed: int, frame_seed: int, cockpit_light: float,
                     wiper_phase: float | None) -> tuple[np.ndarray, np.ndarray | None]:
    """(H, W, 3) uint8 → (the image through the windscreen, the wiper blade's coverage or None).

    Only the pixels each effect reaches are touched (the reflection's rows, the wet pixels, the
    blade), which keeps a 1280×720 frame to a few milliseconds."""
    h, w = rgb.shape[:2]
    out = np.array(rgb, dtype=np.uint8, order="C")
    r0, refl = _reflection_rows(w, h, seed)
    if r0 < h and cockpit_light > 0:
        lower = out[r0:].astype(np.float32)
        lower += refl * np.float32(cockpit_light)
        lower += 0.5
        out[r0:] = np.clip(lower, 0, 255, out=lower).astype(np.uint8)
    flat = out.reshape(-1, 3)
    if rain > 0:
        water = cv2.GaussianBlur(rain_mask(w, h, rain, seed, frame_seed), (0, 0), 0.8).reshape(-1)
        idx = np.flatnonzero(water > 0.004)
        wv = water[idx]
        if wiper_phase is not None:
            wv = wv * _wetness(_pixel_angles(w, h)[0].reshape(-1)[idx], wiper_phase)
        # water refracts a blurred, displaced patch of the scene, and the upper side of each
        # rivulet catches the sky (a bright rim)
        k = max(3, int(round(0.006 * w)))
        ys, xs = np.divmod(idx, w)
        src = np.clip(ys - k, 0, h - 1) * w + np.clip(xs - k // 2, 0, w - 1)
        behind = cv2.blur(out, (3, 3)).reshape(-1, 3)[src].astype(np.float32)
        rim = np.clip(wv - water[np.clip(ys - 2, 0, h - 1) * w + xs], 0.0, 1.0)[:, None]
        a = (0.9 * wv)[:, None]
        res = flat[idx].astype(np.float32) * (1 - a) + (behind * 0.8 + 20.0) * a + 70.0 * rim
        flat[idx] = np.clip(res + 0.5, 0, 255).astype(np.uint8)
    blade = None
    if wiper_phase is not None:
        blade = _blade(w, h, wiper_phase)
        idx = np.flatnonzero(blade)
        b = blade.reshape(-1)[idx][:, None]
        flat[idx] = np.clip(flat[idx] * (1 - b) + 12.0 * b + 0.5, 0, 255).astype(np.uint8)
    return out, blade
