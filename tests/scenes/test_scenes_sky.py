"""The physical sky (Preetham) and the cloud layer: the model's shape, the numpy twin of the
shaders' cloud noise against real renders (shadows on the ground), the sun behind a cloud, and
validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scenes import sky
from scenes.geometry import approach_pose, camera_pose_from_aircraft
from scenes.sky_gl import sun_behind_clouds
from scenes.types import CameraIntrinsics, CameraModel, Weather
from scenes.weather import lighting, sun_direction_enu

TINY = CameraIntrinsics.from_fov(64, 48, 20)


def _dir(az_deg: float, el_deg: float) -> np.ndarray:
    return sun_direction_enu(az_deg, el_deg)


def test_preetham_sky_has_the_shape_of_a_clear_sky() -> None:
    sun = _dir(180.0, 30.0)
    towards, away, zenith = sky.preetham_rgb(np.stack([_dir(180, 20), _dir(0, 20), _dir(0, 90)]), sun, 3.0)
    lum = np.array([0.2126, 0.7152, 0.0722])
    assert towards @ lum > 1.5 * (away @ lum)  # brighter around the sun
    assert zenith[2] > zenith[0]  # blue overhead
    # hazier air: a paler, brighter zenith (less deep blue)
    hazy = sky.preetham_rgb(_dir(0, 90)[None], sun, 8.0)[0]
    clear = sky.preetham_rgb(_dir(0, 90)[None], sun, 2.0)[0]
    assert hazy @ lum > clear @ lum and hazy[2] / hazy[0] < 0.6 * clear[2] / clear[0]
    # the zenith luminance falls as the sun sets (Preetham's eq. A.2)
    assert sky.zenith_yxy(3.0, math.radians(30))[0] > sky.zenith_yxy(3.0, math.radians(80))[0] > 0


def test_rendered_physical_sky_reddens_towards_a_low_sun(renderer, egfd) -> None:
    intr = CameraIntrinsics.from_fov(96, 54, 30)
    w = Weather(turbidity=3.0, sun_azimuth_deg=0.0, sun_elevation_deg=6.0, auto_exposure=False, visibility_m=80_000)
    rgb = {}
    for name, heading in (("towards", 20.0), ("away", 200.0)):
        pose = camera_pose_from_aircraft(np.array([0.0, -3000.0, 300.0]), heading, 15.0, 0.0)
        rgb[name] = renderer.draw(egfd, pose, intr, w, CameraModel(mount="belly")).rgb[:10].reshape(-1, 3).mean(0)
    assert rgb["towards"].sum() > rgb["away"].sum()
    assert rgb["towards"][0] / rgb["towards"][2] > rgb["away"][0] / rgb["away"][2]  # warmer towards the sun
    gradient = renderer.draw(egfd, approach_pose(egfd.runway, 1500.0), intr, Weather(), CameraModel(mount="belly"))
    physical = renderer.draw(egfd, approach_pose(egfd.runway, 1500.0), intr, Weather(turbidity=3.0),
                             CameraModel(mount="belly"))
    assert not np.array_equal(gradient.rgb, physical.rgb)


def test_cloud_noise_twin_is_seeded_and_covers_as_its_kind() -> None:
    pts = np.stack(np.meshgrid(np.linspace(-20e3, 20e3, 120), np.linspace(-20e3, 20e3, 120)), -1)
    cover = {}
    for kind in ("cumulus", "broken", "overcast"):
        layer = sky.cloud_layer(kind)
        cover[kind] = float((sky.cloud_density(pts, layer, sky.cloud_offset(1)) > 0.5).mean())
    assert cover["cumulus"] < cover["broken"] < cover["overcast"]
    assert 0.1 < cover["cumulus"] < 0.5 and cover["overcast"] > 0.95
    layer = sky.cloud_layer("broken")
    a = sky.cloud_density(pts, layer, sky.cloud_offset(1))
    assert np.array_equal(a, sky.cloud_density(pts, layer, sky.cloud_offset(1)))
    assert not np.array_equal(a, sky.cloud_density(pts, layer, sky.cloud_offset(2)))
    with pytest.raises(ValueError, match="clouds must be"):
        sky.cloud_layer("cirrus")


def _shadow_density(point_xy: np.ndarray, weather: Weather) -> float:
    lit = lighting(weather)
    d = lit.sun_dir
    q = point_xy + d[:2] * (lit.clouds.base_m / d[2])
    return float(sky.cloud_density(q, lit.clouds, lit.cloud_offset))


def test_cloud_shadows_on_the_ground_follow_the_twin(renderer, egfd) -> None:
    """A camera looking straight down at a field point: with the seed whose cloud shades the point
    (the numpy twin says so) the ground is darker than with a seed whose cloud misses it, and two
    seeds that both miss it give the same bytes."""
    base = Weather(clouds="cumulus", sun_elevation_deg=50.0, auto_exposure=False)
    point = np.array([-1500.0, 2500.0])  # grass, away from the airport
    dens = {s: _shadow_density(point, Weather(**{**base.__dict__, "seed": s})) for s in range(40)}
    shaded = [s for s, v in dens.items() if v > 0.95]
    clear = [s for s, v in dens.items() if v < 0.01]
    assert shaded and len(clear) >= 2, "the seeds must give both cases"
    pose = camera_pose_from_aircraft(np.array([*point, 200.0]), 0.0, -90.0, 0.0)

    def centre(seed: int) -> np.ndarray:
        w = Weather(**{**base.__dict__, "seed": seed})
        return renderer.draw(egfd, pose, TINY, w, CameraModel(mount="belly")).rgb[20:28, 28:36].astype(float)

    lit, dark = centre(clear[0]), centre(shaded[0])
    np.testing.assert_array_equal(lit, centre(clear[1]))
    assert dark.mean() < 0.8 * lit.mean()


def test_the_sun_behind_a_cloud_loses_its_disc() -> None:
    w = Weather(clouds="overcast", sun_elevation_deg=40.0)
    lit = lighting(w)
    pose = approach_pose_for_test()
    dimmed = sun_behind_clouds(lit, pose)
    assert lit.sun_disc > 0.0 and dimmed.sun_disc < 0.2 * lit.sun_disc
    clear = lighting(Weather(sun_elevation_deg=40.0))
    assert sun_behind_clouds(clear, pose) is clear


def approach_pose_for_test():
    return camera_pose_from_aircraft(np.array([0.0, -2000.0, 100.0]), 0.0, 0.0, 0.0)


def test_weather_fields_are_validated() -> None:
    with pytest.raises(ValueError, match="turbidity"):
        Weather(turbidity=20.0)
    with pytest.raises(ValueError, match="clouds"):
        Weather(clouds="cirrus")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="cloud_base_m"):
        Weather(clouds="broken", cloud_base_m=10.0)


@pytest.mark.parametrize("weather", [Weather(sun_elevation_deg=25.0, sun_azimuth_deg=120.0),
                                     Weather(sun_elevation_deg=4.0, sun_azimuth_deg=250.0, visibility_m=3000.0)])
def test_the_sky_map_gives_each_direction_the_skys_radiance(renderer, egfd, weather) -> None:
    """What the water reflects: ``sky_map(d)`` against ``sky_radiance(d)`` computed per direction,
    from the zenith to half a degree above the horizon, towards the sun and away from it."""
    import moderngl

    from scenes import shaders
    from scenes.post_shaders import FULLSCREEN_VS
    from scenes.sky_gl import SKY_MAP_GLSL, SkyMap

    ctx, lit = renderer.ctx, lighting(weather)
    pose = approach_pose(egfd.runway, 3000.0, 3.0)
    dirs = [_dir(az, el) for az in (0.0, 120.0, 250.0, 300.0) for el in (90.0, 45.0, 10.0, 2.0, 0.5)]
    n = len(dirs)
    ctx.__enter__()

    def uniforms(prog):
        renderer._common_uniforms(prog, np.eye(4), pose, lit, 1.0)

    sky_map = SkyMap(ctx, shaders.COMMON)
    sky_map.update(lit, uniforms)
    out = {}
    for name, call in (("exact", "sky_radiance(u_dirs[i])"), ("map", "sky_map(u_dirs[i])")):
        prog = ctx.program(
            vertex_shader=FULLSCREEN_VS,
            fragment_shader=shaders.COMMON + SKY_MAP_GLSL + f"uniform vec3 u_dirs[{n}];\nout vec4 o;\n"
            f"void main() {{ int i = int(gl_FragCoord.x); o = vec4({call}, 1.0); }}")
        uniforms(prog)
        prog["u_dirs"].value = [tuple(float(v) for v in d) for d in dirs]
        if "u_sky_map" in prog:
            prog["u_sky_map"].value = 3
            sky_map.texture.use(3)
        tex = ctx.texture((n, 1), 4, dtype="f4")
        fbo = ctx.framebuffer([tex])
        fbo.use()
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        ctx.vertex_array(prog, []).render(moderngl.TRIANGLES, vertices=3)
        out[name] = np.frombuffer(tex.read(), np.float32).reshape(n, 4)[:, :3].copy()
        fbo.release()
        tex.release()
    sky_map.release()
    exact, mapped = out["exact"], out["map"]
    assert np.all(exact > 0.0)
    assert np.all(np.abs(mapped - exact) <= 0.02 * exact + 2e-3), np.abs(mapped - exact).max()
