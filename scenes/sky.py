"""The physically based clear sky (Preetham, Shirley & Smits 1999) and cloud layers.

Preetham's model gives the sky's luminance Y and chromaticity (x, y) in any direction from the
sun's position and the atmosphere's turbidity T (2: very clear, 3: clear, 6: hazy, 10: thin fog):
each is its zenith value times the Perez et al. (1993) distribution

    F(θ, γ) = (1 + A exp(B / cos θ)) (1 + C exp(D γ) + E cos² γ),    value = zenith · F(θ, γ) / F(0, θs)

(θ: the direction's zenith angle, γ: its angle from the sun, θs: the sun's zenith angle), with
A..E linear in T. Yxy is converted to linear sRGB and scaled into the renderer's units
(``SKY_UNITS_PER_KCD``); the shaders evaluate the same formula per sky vertex (``shaders.COMMON``),
and this module's numpy twin gives the fog colour, the exposure meter's sky and the tests.

Clouds are one seeded layer at a base height: value noise over the plane (the shaders' integer
hash, twinned here exactly), thresholded by the cover of the kind. The sky pass draws it where a
view ray meets the base; the ground and pavement shaders dim the sun where the ray to the sun
crosses it (the clouds' shadows); the sun's disc and glare are dimmed by the cloud in front of the
sun (``cloud_density_towards``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Perez coefficients A..E as (slope, intercept) in turbidity, for Y, x and y (Preetham 1999, appendix)
_PEREZ = np.array([
    # Y                  x                    y
    [[0.1787, -1.4630], [-0.0193, -0.2592], [-0.0167, -0.2608]],  # A
    [[-0.3554, 0.4275], [-0.0665, 0.0008], [-0.0950, 0.0092]],  # B
    [[-0.0227, 5.3251], [-0.0004, 0.2125], [-0.0079, 0.2102]],  # C
    [[0.1206, -2.5771], [-0.0641, -0.8989], [-0.0441, -1.6537]],  # D
    [[-0.0670, 0.3703], [-0.0033, 0.0452], [-0.0109, 0.0529]],  # E
])
_XYZ_TO_RGB = np.array([[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]])
# Renderer units: 1.0 is a white card in full sun (~100 klx / π ≈ 32 kcd/m², lit by sun and sky
# together at about 1.6 units), so one kcd/m² of sky is about 1.6 / 32 units.
SKY_UNITS_PER_KCD = 0.05
TURBIDITY_RANGE = (1.7, 10.0)



def turbidity_visibility_m(turbidity: float) -> float:
    """Meteorological range the clear-sky turbidity stands for (Preetham 1999, fig. 3: T 2 ~ 35 km,
    3 ~ 21 km, 6 ~ 9 km, 10 ~ 5 km; fitted as 80 km / T^1.2)."""
    return 80_000.0 / turbidity**1.2


CLOUD_KINDS: tuple[str, ...] = ("none", "broken", "overcast", "cumulus")


@dataclass(frozen=True)
class CloudLayer:
    """A cloud layer: cover (0..1 of the sky), edge softness, base height, feature size, shade."""

    kind: str
    cover: float
    softness: float
    base_m: float
    scale_m: float
    darkness: float  # how much of the sun a full cloud takes (its shadow on the ground)


def cloud_layer(kind: str, base_m: float | None = None) -> CloudLayer | None:
    """The layer of ``kind`` ("none": None). ``base_m`` overrides the kind's typical base."""
    if kind not in CLOUD_KINDS:
        raise ValueError(f"clouds must be one of {', '.join(CLOUD_KINDS)}, got {kind!r}")
    if kind == "none":
        return None
    cover, soft, base, scale, dark = {
        "broken": (0.65, 0.10, 1200.0, 1400.0, 0.80),  # 5-7 oktas, stratocumulus
        "overcast": (1.0, 0.30, 500.0, 900.0, 0.92),  # 8 oktas, low stratus
        "cumulus": (0.38, 0.05, 1500.0, 1100.0, 0.85),  # fair-weather cumulus, 2-4 oktas
    }[kind]
    return CloudLayer(kind, cover, soft, float(base if base_m is None else base_m), scale, dark)


def perez_coefficients(turbidity: float) -> np.ndarray:
    """(5, 3): A..E for Y, x, y at ``turbidity``."""
    return _PEREZ[..., 0] * turbidity + _PEREZ[..., 1]


def zenith_yxy(turbidity: float, sun_zenith_rad: float) -> np.ndarray:
    """(3,) zenith luminance (kcd/m²) and chromaticity x, y (Preetham 1999, eq. A.2 and A.3)."""
    t, s = turbidity, sun_zenith_rad
    chi = (4.0 / 9.0 - t / 120.0) * (math.pi - 2.0 * s)
    y_lum = (4.0453 * t - 4.9710) * math.tan(chi) - 0.2155 * t + 2.4192
    s2, s3 = s * s, s * s * s
    x = (t * t * (0.00166 * s3 - 0.00375 * s2 + 0.00209 * s)
         + t * (-0.02903 * s3 + 0.06377 * s2 - 0.03202 * s + 0.00394)
         + (0.11693 * s3 - 0.21196 * s2 + 0.06052 * s + 0.25886))
    y = (t * t * (0.00275 * s3 - 0.00610 * s2 + 0.00317 * s)
         + t * (-0.04214 * s3 + 0.08970 * s2 - 0.04153 * s + 0.00516)
         + (0.15346 * s3 - 0.26756 * s2 + 0.06670 * s + 0.26688))
    return np.array([max(y_lum, 0.0), x, y])


def _perez(cos_theta: np.ndarray, gamma: np.ndarray, c: np.ndarray) -> np.ndarray:
    """F(θ, γ) for (..., ) angles and one column of coefficients per channel → (..., 3)."""
    a, b, cc, d, e = (c[i] for i in range(5))
    ct = np.maximum(cos_theta, 0.02)[..., None]  # at and below the horizon: the horizon's value
    cg = np.cos(gamma)[..., None]
    return (1 + a * np.exp(b / ct)) * (1 + cc * np.exp(d * gamma[..., None]) + e * cg * cg)


def sun_zenith(sun_dir: np.ndarray) -> float:
    """The sun's zenith angle, held just above the horizon (the model is for a sun that is up)."""
    return float(math.acos(min(max(float(sun_dir[2]), 0.01), 1.0)))


def preetham_rgb(dirs: np.ndarray, sun_dir: np.ndarray, turbidity: float) -> np.ndarray:
    """(N, 3) unit ENU directions → (N, 3) linear sRGB sky radiance in renderer units (clear sky,
    before the haze layer and the twilight ramp the renderer adds)."""
    dirs = np.asarray(dirs, dtype=np.float64)
    sun = np.asarray(sun_dir, dtype=np.float64)
    sun = np.array([sun[0], sun[1], max(sun[2], 0.01)])
    sun /= np.linalg.norm(sun)
    coeffs = perez_coefficients(turbidity)
    ts = sun_zenith(sun)
    zen = zenith_yxy(turbidity, ts)
    gamma = np.arccos(np.clip(dirs @ sun, -1.0, 1.0))
    f = _perez(dirs[:, 2], gamma, coeffs)
    f0 = _perez(np.array([1.0]), np.array([ts]), coeffs)[0]
    yxy = zen * f / f0
    return yxy_to_rgb(yxy) * SKY_UNITS_PER_KCD


def yxy_to_rgb(yxy: np.ndarray) -> np.ndarray:
    """(..., 3) Y, x, y → (..., 3) linear sRGB (D65 primaries), clipped at 0."""
    y_lum, x, y = yxy[..., 0], yxy[..., 1], np.maximum(yxy[..., 2], 1e-6)
    xyz = np.stack([x / y * y_lum, y_lum, (1 - x - y) / y * y_lum], axis=-1)
    return np.maximum(xyz @ _XYZ_TO_RGB.T, 0.0)


# -- clouds: the shaders' value noise, twinned ------------------------------------------------------

def _hash(px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """The shaders' integer hash (``shaders.COMMON`` hash), bit for bit, in uint32 arithmetic."""
    x = px.astype(np.int64).astype(np.uint32)
    y = py.astype(np.int64).astype(np.uint32)
    with np.errstate(over="ignore"):
        h = (x * np.uint32(0x8DA6B343)) ^ (y * np.uint32(0xD8163841))
        h ^= h >> np.uint32(13)
        h *= np.uint32(0x5BD1E995)
        h ^= h >> np.uint32(15)
    return (h & np.uint32(0xFFFF)).astype(np.float64) / 65535.0


def value_noise(xy: np.ndarray) -> np.ndarray:
    """(..., 2) → (...,) the shaders' ``value_noise``."""
    xy = np.asarray(xy, dtype=np.float64)
    i = np.floor(xy)
    f = xy - i
    u = f * f * (3 - 2 * f)
    ix, iy = i[..., 0], i[..., 1]
    a, b = _hash(ix, iy), _hash(ix + 1, iy)
    c, d = _hash(ix, iy + 1), _hash(ix + 1, iy + 1)
    return (a + (b - a) * u[..., 0]) + ((c + (d - c) * u[..., 0]) - (a + (b - a) * u[..., 0])) * u[..., 1]


def cloud_offset(seed: int) -> tuple[float, float]:
    """Where the seeded layer's noise starts, in noise cells (so a seed moves the whole layer)."""
    rng = np.random.default_rng([seed, 0xC10D])
    return float(rng.uniform(0, 4096)), float(rng.uniform(0, 4096))


def cloud_density(xy_m: np.ndarray, layer: CloudLayer, offset: tuple[float, float]) -> np.ndarray:
    """(..., 2) points of the cloud base (ENU metres) → (...,) density 0..1 (the shaders' formula)."""
    q = np.asarray(xy_m, dtype=np.float64) / layer.scale_m + np.asarray(offset)
    n = 0.5 * value_noise(q) + 0.3 * value_noise(q * 2.03 + 17.0) + 0.2 * value_noise(q * 4.01 + 41.0)
    lo = 1.0 - layer.cover
    t = np.clip((n - (lo - layer.softness)) / (2 * layer.softness), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def cloud_density_towards(cam_pos: np.ndarray, direction: np.ndarray, layer: CloudLayer,
                          offset: tuple[float, float]) -> float:
    """Density of the cloud a ray from ``cam_pos`` along ``direction`` meets (0 when it misses)."""
    d = np.asarray(direction, dtype=np.float64)
    height = layer.base_m - float(cam_pos[2])
    if d[2] <= 0.01 or height <= 0:
        return 0.0
    t = height / d[2]
    p = np.asarray(cam_pos[:2], dtype=np.float64) + t * d[:2]
    return float(cloud_density(p, layer, offset))
