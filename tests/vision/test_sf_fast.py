"""The fast Structured Forests path (``vision.sf.fast``) gives OpenCV's bits: channels equal
``RFFeatureGetter``, edge maps equal ``detectEdges`` for 1, 2 and 4 trees evaluated, orientation
and NMS equal ``computeOrientation`` / ``edgesNms``; on rendered runway crops and synthetic images,
at 320x240 and odd sizes, with buffers reused across sizes."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np
import pytest
from skimage import data

from sitl.bridges.renderer import shared_renderer
from sitl.datasets import edges as ED
from vision.edges import DEFAULT_SF_MODEL
from vision.sf import fast, synthetic
from vision.sf import features as F
from vision.sf import model as M
from vision.sf.inference import patch_grid

TREES = (1, 2, 4)


@pytest.fixture(scope="module")
def shipped() -> M.Model:
    return M.load_model(DEFAULT_SF_MODEL)


@pytest.fixture(scope="module")
def opencv(shipped: M.Model, tmp_path_factory: pytest.TempPathFactory) -> dict[int, object]:
    """OpenCV's detector of the shipped forest for each number of trees evaluated."""
    tmp = tmp_path_factory.mktemp("sf")
    out = {}
    for k in TREES:
        path = M.save_model(shipped.with_trees_to_evaluate(k), tmp / f"t{k}.yml.gz")
        out[k] = cv2.ximgproc.createStructuredEdgeDetection(str(path))
    return out


@pytest.fixture(scope="module")
def images() -> dict[str, np.ndarray]:
    """float32 RGB in [0, 1]: rendered RoI crops (as the edge stage sees them, one resized to
    320x240) and synthetic ones (shapes, noise, a photo), at 320x240 and odd sizes."""
    cfg = ED.eval_config(frames_per_class=1, airports=("EGHF",), weather=(("clear", 1), ("overcast", 1)),
                         runways_per_airport=1)
    crops = [s.image for s in ED.generate(cfg, shared_renderer())]
    rng = np.random.default_rng(0)
    out = {f"rendered_{i}_{c.shape[1]}x{c.shape[0]}": (c / 255.0).astype(np.float32) for i, c in enumerate(crops)}
    out["rendered_320x240"] = (cv2.resize(crops[0], (320, 240), interpolation=cv2.INTER_LINEAR) / 255.0).astype(
        np.float32)
    out["shapes_320x240"] = synthetic.shapes_scene(rng, 240, 320)[0]
    out["shapes_163x121"] = synthetic.shapes_scene(rng, 121, 163)[0]
    out["noise_83x61"] = rng.random((61, 83, 3), dtype=np.float32)
    out["photo_177x121"] = (data.astronaut()[100:221, 50:227] / 255.0).astype(np.float32)
    return out


def _getter_channels(img: np.ndarray) -> np.ndarray:
    padded = F.pad_image(img)
    out = np.zeros((*F.shrunk_size(*padded.shape[:2]), F.N_CHANNELS), np.float32)
    cv2.ximgproc.createRFFeatureGetter().getFeatures(padded, out, 4, 0, 2, F.N_CHANNELS, 4)
    return out


@pytest.mark.parametrize("shape", [(240, 320), (61, 83), (63, 85), (1, 40), (17, 2), (121, 163)])
def test_channels_equal_rffeaturegetter(shipped: M.Model, shape: tuple[int, int]) -> None:
    """Odd heights whose padded half-size rounds down (61 + 16 = 77 -> 38, histogram 39) take the
    histogram-resize branch; 63 does not."""
    img = np.random.default_rng(shape[0]).random((*shape, 3), dtype=np.float32)
    det = fast.FastEdgeDetector(shipped, 32, 32)
    assert det.features == "numba"
    ours = det.channels(img)
    ref = _getter_channels(img)
    assert ours.shape == ref.shape
    assert np.array_equal(ours, ref), [c for c in range(13) if not np.array_equal(ours[..., c], ref[..., c])]


@pytest.mark.parametrize("trees", TREES)
def test_edge_maps_equal_opencv(shipped: M.Model, opencv: dict, images: dict, trees: int) -> None:
    det = fast.FastEdgeDetector(shipped, 240, 320, n_trees_eval=trees)
    for name, img in images.items():
        ref = opencv[trees].detectEdges(img)
        out = det(img)
        assert out.shape == img.shape[:2] and out.dtype == np.float32
        assert np.array_equal(out, ref), f"{name}: max |diff| {np.abs(out - ref).max()}"
        if name.startswith("rendered"):
            assert ref.max() > 0.3  # the forest really votes on runway scenes


def test_buffers_are_reused_across_sizes(shipped: M.Model, opencv: dict, images: dict) -> None:
    """Smaller images run in the buffers of a larger capacity, larger ones grow them; stale data
    from the previous image never leaks into the next."""
    det = fast.FastEdgeDetector(shipped, 100, 100, n_trees_eval=1)
    order = ["shapes_163x121", "noise_83x61", "shapes_320x240", "photo_177x121", "noise_83x61"]
    for name in order:
        img = images[name]
        assert np.array_equal(det(img), opencv[1].detectEdges(img)), name
    assert (det._ws.height, det._ws.width) == (240, 320)


def test_deterministic_and_independent_of_lanes(shipped: M.Model, images: dict) -> None:
    img = images["rendered_320x240"]
    a = fast.FastEdgeDetector(shipped, 240, 320, n_trees_eval=2, lanes=1)(img)
    det = fast.FastEdgeDetector(shipped, 240, 320, n_trees_eval=2, lanes=16)
    assert np.array_equal(det(img), a) and np.array_equal(det(img), a)


@pytest.mark.parametrize("features", ["opencv", "numpy"])
def test_other_feature_sources_agree(shipped: M.Model, images: dict, features: str) -> None:
    img = images["shapes_163x121"]
    ref = fast.FastEdgeDetector(shipped, 121, 163, n_trees_eval=1)(img)
    assert np.array_equal(fast.FastEdgeDetector(shipped, 121, 163, n_trees_eval=1, features=features)(img), ref)


@pytest.mark.parametrize("options", [
    {"gradientSmoothingRadius": 2},  # the LUV images are smoothed before the gradients
    {"gradientNormalizationRadius": 0, "regFeatureSmoothingRadius": 0},  # no smoothing at all
    {"stride": 4, "ssFeatureSmoothingRadius": 4},
])
def test_other_options_equal_opencv(tmp_path: Path, images: dict, options: dict) -> None:
    m = M.random_model(np.random.default_rng(5), n_trees=4, depth=8, n_trees_eval=2)
    m = dataclasses.replace(m, options=dataclasses.replace(m.options, **options))
    sed = cv2.ximgproc.createStructuredEdgeDetection(str(M.save_model(m, tmp_path / "m.yml")))
    det = fast.FastEdgeDetector(m, 64, 64)
    for name in ("shapes_163x121", "noise_83x61", "photo_177x121"):
        img = images[name]
        ref = sed.detectEdges(img)
        assert ref.max() > 0
        assert np.array_equal(det(img), ref), name


def test_duplicate_bins_are_counted(tmp_path: Path, images: dict) -> None:
    """A leaf listing a bin twice votes twice there (OpenCV adds the step twice): the vote table
    must reach that far."""
    m = M.random_model(np.random.default_rng(6), n_trees=2, depth=4, n_trees_eval=2, bins_per_leaf=8)
    bins = m.edge_bins.copy()
    bins[1::2] = bins[0::2]  # every other bin repeated
    m = dataclasses.replace(m, edge_bins=bins)
    sed = cv2.ximgproc.createStructuredEdgeDetection(str(M.save_model(m, tmp_path / "m.yml")))
    img = images["shapes_163x121"]
    assert np.array_equal(fast.FastEdgeDetector(m, 121, 163)(img), sed.detectEdges(img))


@pytest.mark.parametrize("r,s,m", [(2, 0, 1.0), (1, 3, 1.0), (3, 5, 1.2), (2, 200, 0.9)])
def test_orientation_and_nms_equal_opencv(shipped: M.Model, opencv: dict, images: dict, r: int, s: int,
                                          m: float) -> None:
    det = fast.FastEdgeDetector(shipped, 240, 320, n_trees_eval=1)
    sed = opencv[1]
    for name in ("rendered_320x240", "shapes_163x121", "photo_177x121"):
        e = det(images[name])
        o = sed.computeOrientation(e)
        assert np.array_equal(det.orientation(e), o), name
        ref = sed.edgesNms(e, o, r=r, s=s, m=m)
        assert np.array_equal(det.nms(e, r, s, m), ref), name
        for t in (0.05, 0.1, 0.3):  # gated NMS: the same binary map at any threshold >= the gate
            assert np.array_equal(det.nms(e, r, s, m, gate=t) > t, ref > t), (name, t)


def test_nms_uses_double_cos_like_opencv(opencv: dict) -> None:
    """On a near-flat map the last bit of cos/sin decides suppression; with orientations where the
    float32 cosine differs from ``(float) cos(double)``, the kernel (double, like the C++) still
    equals OpenCV."""
    sed = opencv[1]
    det = fast.FastEdgeDetector(M.random_model(np.random.default_rng(0), 2, 3), 16, 16)
    rng = np.random.default_rng(3)
    o = rng.uniform(0, np.pi, 200_000).astype(np.float32)
    flips = np.float32(np.cos(o.astype(np.float64))) != np.cos(o)
    assert flips.any()
    orient = rng.choice(o[flips], (64, 512)).astype(np.float32)
    e = (0.5 + rng.integers(0, 3, (64, 512)) * 1e-7).astype(np.float32)
    ref = sed.edgesNms(e, orient, r=2, s=0, m=1.0)
    assert (ref == 0).any() and (ref > 0).any()
    assert np.array_equal(det.nms(e, orientation=orient), ref)


def test_bad_inputs_named(shipped: M.Model) -> None:
    det = fast.FastEdgeDetector(shipped, 16, 16)
    with pytest.raises(ValueError, match="float32"):
        det(np.zeros((20, 20, 3), np.uint8))
    with pytest.raises(ValueError, match="edge map"):
        det.nms(np.zeros((20, 20, 3), np.float32))
    with pytest.raises(ValueError, match="features"):
        fast.FastEdgeDetector(shipped, 16, 16, features="gpu")


def _square_grow(region: np.ndarray, px: int) -> np.ndarray:
    return cv2.dilate(region, np.ones((2 * px + 1, 2 * px + 1), np.uint8)) if px else region


@pytest.mark.parametrize("grow", [0, 5])
def test_a_region_gives_the_same_map_there_from_fewer_locations(shipped: M.Model, images: dict, grow: int) -> None:
    """``det(img, region, grow)``: the forest at the locations whose votes reach the region (grown
    by ``grow``) only; the map is the full one's, bit for bit, there, and lower elsewhere."""
    det = fast.FastEdgeDetector(shipped, 240, 320, n_trees_eval=2)
    for name in ("rendered_320x240", "photo_177x121", "shapes_163x121"):
        img = images[name]
        h, w = img.shape[:2]
        full = det(img).copy()
        region = np.zeros((h, w), np.uint8)  # a slanted band, as around a predicted sideline
        cv2.line(region, (w // 3, h - 1), (w // 2, 0), 255, thickness=9)
        need = det.locations(region, grow)
        gh, gw = patch_grid(*F.shrunk_size(h + 16, w + 16), det.model)  # every location: (h, w) padded by 8
        assert need.shape == (gh, gw) and det.locations(np.full((h, w), 255, np.uint8)).all()
        assert 0 < need.sum() < gh * gw
        part = det(img, region, grow)
        inside = _square_grow(region, grow) > 0
        assert np.array_equal(part[inside], full[inside]), name
        assert (part <= full).all() and (part < full).any(), name
    empty = np.zeros((121, 163), np.uint8)
    assert not det.locations(empty).any() and not det(images["shapes_163x121"], empty).any()
    with pytest.raises(ValueError, match="region"):
        det(images["shapes_163x121"], np.ones((10, 10), np.uint8))


def test_nms_in_a_region_equals_the_full_nms_there(shipped: M.Model, images: dict) -> None:
    """NMS examines and writes the region only; fed a map exact within ``nms_reach`` of it (what
    the edge stage asks the forest for), it gives the full NMS's values there and 0 elsewhere."""
    det = fast.FastEdgeDetector(shipped, 240, 320, n_trees_eval=2)
    img = images["rendered_320x240"]
    full_nms = det.nms(det(img), gate=0.1)
    region = np.zeros(img.shape[:2], np.uint8)
    cv2.fillConvexPoly(region, np.array([[40, 230], [300, 220], [200, 20], [120, 10]], np.int32), 255)
    reach = det.nms_reach(2)
    assert reach == shipped.options.gradientNormalizationRadius + 1
    part = det.nms(det(img, region, reach), gate=0.1, region=region)
    assert np.array_equal(part[region > 0], full_nms[region > 0]) and full_nms[region > 0].any()
    assert not part[region == 0].any()
