"""Weather and light → the numbers the shaders use, plus the seeded lens-drop map.

Units are linear radiance in the renderer's own scale: 1.0 is about a white card in full sun.
Fog is Koschmieder's law: a surface at distance d keeps exp(-βd) of its radiance and gains
(1 - exp(-βd)) of the fog's, with β = 3.912 / visibility. The same law fogs the sky through a
haze layer, so the horizon melts into the fog as it does outdoors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from scenes import sky
from scenes.types import Weather

HAZE_LAYER_M = 1500.0  # thickness of the scattering layer the sky is seen through
LOW_VISIBILITY_M = 5000.0  # runway lights are switched on below this (or at night)


def _smoothstep(e0: float, e1: float, x: float) -> float:
    t = min(max((x - e0) / (e1 - e0), 0.0), 1.0)
    return t * t * (3 - 2 * t)


def sun_direction_enu(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Unit vector (3,) towards the sun; azimuth clockwise from true north."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    return np.array([math.sin(az) * math.cos(el), math.cos(az) * math.cos(el), math.sin(el)])


def _air_mass(elevation_deg: float) -> float:
    """Kasten & Young (1989) relative optical air mass."""
    el = max(elevation_deg, -0.5)
    return 1.0 / (math.sin(math.radians(el)) + 0.50572 * (el + 6.07995) ** -1.6364)


@dataclass(frozen=True)
class Lighting:
    """Everything the shaders need to light, fog and expose a frame."""

    sun_dir: np.ndarray  # (3,) ENU, towards the sun
    sun_rgb: np.ndarray  # direct irradiance on a surface facing the sun
    sky_rgb: np.ndarray  # ambient irradiance from the sky on an upward surface
    zenith_rgb: np.ndarray  # sky radiance overhead
    horizon_rgb: np.ndarray  # sky radiance at the horizon
    fog_rgb: np.ndarray  # radiance of an infinitely deep fog
    beta_per_m: float
    sun_disc: float  # 0..1, how much of the sun's disc and halo shows
    lights_on: bool
    light_gain: float  # runway-light intensity scale
    wetness: float  # 0..1 of the runway
    snow_cover: float
    rain: float
    snow: float
    base_exposure: float  # exposure before metering
    # the physical sky (scenes.sky; sky_model 0: the gradient sky and none of these are used)
    sky_model: int = 0
    perez: np.ndarray = field(default_factory=lambda: np.zeros((5, 3)))  # A..E for Y, x, y
    sky_zen: np.ndarray = field(default_factory=lambda: np.zeros(3))  # zenith Yxy / F(0, θs), Y in units
    sky_sun: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    sky_floor: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sky_overcast: float = 0.0  # how far the physical sky is greyed towards the overcast gradient
    clouds: sky.CloudLayer | None = None
    cloud_offset: tuple[float, float] = (0.0, 0.0)
    sky_beta: float = 0.0  # the sky's haze extinction beyond what the physical sky holds
    veil: float = 0.0  # low-sun washout: glare veil over the frame when the sun is near the view


# How much a cloud kind greys the sky's colour and dims the direct sun everywhere (its shadows
# dim the sun locally on top of this).
_CLOUD_OVERCAST = {"none": (0.0, 0.0), "cumulus": (0.12, 0.0), "broken": (0.35, 0.0), "overcast": (0.9, 0.9)}


def lighting(weather: Weather) -> Lighting:
    """Sun, sky and fog radiance for the weather (deterministic, no randomness)."""
    el = weather.sun_elevation_deg
    if weather.night:
        el = min(el, -18.0)
    day = _smoothstep(-8.0, 10.0, el)  # twilight ramps the sky from night to day
    sun_up = _smoothstep(-1.0, 2.0, el)
    m = _air_mass(el)
    extinction = np.exp(-np.array([0.03, 0.055, 0.10]) * m)  # reddening of the low sun
    oc = weather.overcast
    oc_sky, oc_sun = _CLOUD_OVERCAST[weather.clouds]
    oc_sky, oc_sun = max(oc, oc_sky), max(oc, oc_sun)
    if weather.turbidity is not None:
        # hazier air reddens and dims the direct sun more (Linke-like scaling of the extinction)
        extinction = np.exp(-np.array([0.03, 0.055, 0.10]) * m * (weather.turbidity / 2.5))
    sun_rgb = 1.4 * extinction * sun_up * (1.0 - 0.92 * oc_sun)
    oc = oc_sky
    night_sky = np.array([0.0006, 0.0008, 0.0014])
    clear_sky = np.array([0.20, 0.26, 0.38])
    grey_sky = np.array([0.40, 0.41, 0.43])
    sky_rgb = day * (0.35 + 0.65 * _smoothstep(-4.0, 25.0, el)) * ((1 - oc) * clear_sky + oc * grey_sky) + night_sky
    dusk = _smoothstep(15.0, 0.0, el) * _smoothstep(-8.0, -1.0, el) * (1 - oc)
    zenith = day * ((1 - oc) * np.array([0.16, 0.30, 0.70]) + oc * np.array([0.52, 0.53, 0.56]))
    horizon = day * ((1 - oc) * np.array([0.62, 0.70, 0.82]) + oc * np.array([0.60, 0.61, 0.62]))
    horizon = horizon * (1 - 0.5 * dusk) + dusk * np.array([0.9, 0.45, 0.2]) * day * 1.2
    zenith = zenith + night_sky * 1.5
    horizon = horizon + night_sky * 3.0
    phys = _physical_sky(weather, el, day, oc, zenith, horizon) if weather.turbidity is not None else None
    if phys is not None:
        zenith, horizon = phys["zenith_rgb"], phys["horizon_rgb"]
    if weather.fog_colour_rgb is not None:
        fog = np.asarray(weather.fog_colour_rgb, dtype=np.float64)
    else:
        # A deep fog glows with the light it scatters: the sky's grey, a little of the sun. With
        # the physical sky the horizon is the model's, around the whole horizon: the haze takes the
        # low sun's colour.
        w_horizon, w_light = (0.55, 0.45) if phys is None else (0.75, 0.25)
        fog = w_horizon * horizon + w_light * (sky_rgb + 0.25 * sun_rgb) * 1.3
    snow_fall = weather.snow
    extra: dict = {} if phys is None else {k: v for k, v in phys.items() if k not in ("zenith_rgb", "horizon_rgb")}
    layer = sky.cloud_layer(weather.clouds, weather.cloud_base_m)
    if layer is not None:
        extra.update(clouds=layer, cloud_offset=sky.cloud_offset(weather.seed))
    base = 1.0 / max(
        float(np.dot(sky_rgb + sun_rgb * max(math.sin(math.radians(el)), 0.0), [0.2126, 0.7152, 0.0722])) * 2.5, 1e-3
    )
    return Lighting(
        sun_dir=sun_direction_enu(weather.sun_azimuth_deg, el),
        sun_rgb=sun_rgb,
        sky_rgb=sky_rgb,
        zenith_rgb=zenith,
        horizon_rgb=horizon,
        fog_rgb=fog,
        beta_per_m=weather.beta_per_m,
        sun_disc=sun_up * (1 - oc) ** 2,
        lights_on=weather.is_dark or weather.visibility_m < LOW_VISIBILITY_M,
        light_gain=0.08 if weather.is_dark else 12.0,  # night: low intensity step
        wetness=(0.4 + 0.6 * weather.rain) if weather.is_wet else 0.0,
        snow_cover=weather.snow_cover,
        rain=weather.rain,
        snow=snow_fall,
        base_exposure=float(np.clip(base, 0.2, 400.0)),
        **extra,
    )


def _physical_sky(weather: Weather, el: float, day: float, oc: float, grey_zenith: np.ndarray,
                  grey_horizon: np.ndarray) -> dict:
    """Preetham's sky for the shaders, and its zenith and horizon (around the horizon) for the
    exposure meter and the fog colour; greyed towards the gradient's values by the overcast."""
    t = float(weather.turbidity)
    sun = sun_direction_enu(weather.sun_azimuth_deg, el)
    model_sun = np.array([sun[0], sun[1], max(sun[2], 0.01)])
    model_sun /= np.linalg.norm(model_sun)
    coeffs = sky.perez_coefficients(t)
    ts = sky.sun_zenith(model_sun)
    zen = sky.zenith_yxy(t, ts)
    f0 = sky._perez(np.array([1.0]), np.array([ts]), coeffs)[0]
    scale = np.array([sky.SKY_UNITS_PER_KCD * day, 1.0, 1.0])
    night = np.array([0.0006, 0.0008, 0.0014])
    az = np.radians(np.arange(0, 360, 30))
    ring = np.column_stack([np.sin(az) * 0.9986, np.cos(az) * 0.9986, np.full(len(az), 0.0523)])  # 3° up
    clear_horizon = sky.preetham_rgb(ring, model_sun, t).mean(axis=0) * day + night * 3.0
    clear_zenith = sky.preetham_rgb(np.array([[0.0, 0.0, 1.0]]), model_sun, t)[0] * day + night * 1.5
    return {
        "sky_model": 1,
        "perez": coeffs,
        "sky_zen": zen * scale / f0,
        "sky_sun": model_sun,
        "sky_floor": night * 1.5,
        # Preetham's model is for a sun above the horizon: as it sets, the twilight gradient
        # (blue above, the afterglow's band at the horizon) takes over
        "sky_overcast": max(oc, 0.9 * _smoothstep(6.0, -2.0, el)),
        "sky_beta": max(weather.beta_per_m - 3.912 / sky.turbidity_visibility_m(t), 0.0),
        "zenith_rgb": (1 - oc) * clear_zenith + oc * grey_zenith,
        "horizon_rgb": (1 - oc) * clear_horizon + oc * grey_horizon,
        # low sun: the haze around it veils the frame; hazier air more
        "veil": 0.25 * max(0.0, 1.0 - el / 25.0) ** 2 * min(t / 4.0, 1.5) * (1 - oc),
    }


def auto_exposure(
    lit: Lighting, cam_forward_enu: np.ndarray, cam_height_m: float, vfov_deg: float, key: float = 0.2
) -> float:
    """Exposure a metering camera would pick: key / log-average luminance of the expected frame.

    The frame is split at the horizon into sky (seen through the haze at ~10°) and ground (grey
    albedo 0.2, fogged at the distance of the middle of the visible ground). Deterministic and
    cheap: no readback, no frame history.
    """
    w = np.array([0.2126, 0.7152, 0.0722])
    e = 0.17  # sin 10°
    t_sky = math.exp(-lit.beta_per_m * HAZE_LAYER_M / e)
    sky = lit.fog_rgb * (1 - t_sky) + t_sky * (lit.zenith_rgb + (lit.horizon_rgb - lit.zenith_rgb) * (1 - e) ** 5)
    ground = 0.2 * (lit.sun_rgb * max(lit.sun_dir[2], 0.0) + lit.sky_rgb)
    pitch = math.degrees(math.asin(float(np.clip(cam_forward_enu[2], -1, 1))))
    half = vfov_deg / 2
    f_sky = float(np.clip((pitch + half) / (2 * half), 0.0, 1.0))
    mid = (pitch - half + min(pitch + half, 0.0)) / 2
    dist = cam_height_m / max(math.sin(math.radians(-mid)), 1e-3) if mid < 0 else 5e4
    t_g = math.exp(-lit.beta_per_m * min(max(dist, 1.0), 5e4))
    ground_seen = ground * t_g + lit.fog_rgb * (1 - t_g)
    log_avg = f_sky * math.log(max(float(sky @ w), 1e-5)) + (1 - f_sky) * math.log(max(float(ground_seen @ w), 1e-5))
    return float(np.clip(key / math.exp(log_avg), 0.05, 40.0))


def lens_drops(width: int, height: int, rain: float, seed: int) -> np.ndarray:
    """(N, 3) float32 drops on the lens: centre x, y and radius in pixels. Seeded, persistent."""
    if rain <= 0.0:
        return np.zeros((0, 3), np.float32)
    rng = np.random.default_rng([seed, 104_729])
    n = int(round(4 + 40 * rain))
    scale = min(width, height)
    r = scale * rng.uniform(0.008, 0.035, n) * (0.6 + rain)
    return np.column_stack([rng.uniform(0, width, n), rng.uniform(0, height, n), r]).astype(np.float32)


def rain_streaks(width: int, height: int, rain: float, seed: int) -> np.ndarray:
    """(2N, 4) float32 line vertices (x, y px, size, alpha), slanted; new every frame (seed)."""
    rng = np.random.default_rng([seed, 7_777])
    n = int(round(350 * rain * width * height / (1280 * 720)))
    x, y = rng.uniform(0, width, n), rng.uniform(0, height, n)
    length = rng.uniform(20, 90, n) * height / 720
    dx, dy = 0.18 * length, length
    a = rng.uniform(0.10, 0.30, n)
    v = np.empty((2 * n, 4), np.float32)
    v[0::2] = np.column_stack([x, y, np.ones(n), a])
    v[1::2] = np.column_stack([x + dx, y + dy, np.ones(n), a])
    return v


def snowflakes(width: int, height: int, snow: float, seed: int) -> np.ndarray:
    """(N, 4) float32 points (x, y px, diameter px, alpha); new every frame (seed)."""
    rng = np.random.default_rng([seed, 9_001])
    n = int(round(1500 * snow * width * height / (1280 * 720)))
    size = rng.choice([2.0, 3.0, 4.0, 6.0, 9.0], n, p=[0.4, 0.3, 0.15, 0.1, 0.05]) * height / 720
    return np.column_stack(
        [rng.uniform(0, width, n), rng.uniform(0, height, n), np.maximum(size, 1.5), rng.uniform(0.5, 0.95, n)]
    ).astype(np.float32)
