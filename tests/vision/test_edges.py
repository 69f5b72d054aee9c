"""Edge maps inside the RoI: Canny baseline and Structured Forests (a random model here; the shipped
one in test_sf_shipped.py), whose fast path gives exactly what cv2.ximgproc gives."""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest
from vision_synth import Approach, render

from vision import _mask_kernels as MK
from vision.edges import (
    EdgeConfig,
    EdgeDetector,
    _cumulative_histogram,
    _percentile_u8,
    adaptive_blur_sigma,
    band_mask,
    crop_roi,
    line_to_crop,
    noise_sigma,
    snap_edges,
    untied_l2_threshold,
)
from vision.geometry import polygon_bbox
from vision.sf.model import ModelError, random_model, save_model
from vision.types import Roi


@pytest.fixture(scope="module")
def frame():
    return render(Approach(distance_m=500, lateral_m=8, yaw_deg=1.0), 640, 360)


def _roi(f) -> Roi:
    return Roi(f.polygon, polygon_bbox(f.polygon, 640, 360))


def test_crop_maps_frame_pixels_exactly(frame) -> None:
    cfg = EdgeConfig(work_size_px=256)
    crop = crop_roi(frame.image, _roi(frame), cfg)
    assert max(crop.image.shape[:2]) <= 256 and crop.scale > 1  # a small RoI is enlarged
    # the polygon in crop pixels maps back onto the frame polygon
    back = crop.polygon / crop.scale + np.array(crop.origin)
    np.testing.assert_allclose(back, frame.polygon, atol=1e-9)


def test_canny_edges_lie_on_the_runway_outline_and_only_near_it(frame) -> None:
    cfg = EdgeConfig()
    crop = crop_roi(frame.image, _roi(frame), cfg)
    det = EdgeDetector(cfg)
    edges = det.detect(crop.image, crop.polygon)
    assert edges.dtype == np.uint8 and set(np.unique(edges)) <= {0, 255}
    vs, us = np.nonzero(edges)
    pts = np.stack([us, vs], 1) / crop.scale + np.array(crop.origin)  # frame px
    d_left = np.abs(frame.left.distance(pts))
    d_right = np.abs(frame.right.distance(pts))
    # both sidelines are traced: many edge pixels within 1.5 px of each
    expected = np.linalg.norm(frame.polygon[0] - frame.polygon[3]) * crop.scale
    assert (d_left < 1.5).sum() > 0.6 * expected and (d_right < 1.5).sum() > 0.6 * expected
    # nothing far outside the polygon survives the mask (grass texture, field boundaries)
    from cv2 import pointPolygonTest
    poly = frame.polygon.astype(np.float32)
    dist = np.array([pointPolygonTest(poly, (float(u), float(v)), True) for u, v in pts])
    assert dist.min() > -(cfg.mask_margin_px + 2) / crop.scale
    unmasked = det.detect(crop.image, None)
    assert (unmasked > 0).sum() >= (edges > 0).sum()


def test_auto_canny_thresholds_follow_contrast(frame) -> None:
    det = EdgeDetector(EdgeConfig())
    crop = crop_roi(frame.image, _roi(frame), EdgeConfig()).image
    lo1, hi1 = det.canny_thresholds(crop[:, :, 1])
    low_contrast = (crop[:, :, 1] // 3 + 80).astype(np.uint8)
    lo2, hi2 = det.canny_thresholds(low_contrast)
    assert hi2 < hi1 and lo1 == pytest.approx(0.4 * hi1)
    flat = np.full((100, 100, 3), 90, np.uint8)
    assert det.detect(flat).sum() == 0  # the floor keeps noise-free flat crops edge-free
    fixed = EdgeDetector(EdgeConfig(canny_low=10, canny_high=30))
    assert fixed.canny_thresholds(crop[:, :, 1]) == (10.0, 30.0)


def test_structured_forests_with_a_random_model(frame, tmp_path) -> None:
    path = save_model(random_model(np.random.default_rng(0), n_trees=4, depth=5), tmp_path / "m.yml")
    # the forest's own edges (no snapping onto Canny's, which moves them off the threshold's pixels)
    cfg = EdgeConfig(method="sf", model_path=str(path), sf_threshold=0.05, sf_snap_px=0)
    det = EdgeDetector(cfg)
    crop = crop_roi(frame.image, _roi(frame), cfg)
    strength = det.strength(crop.image)
    assert strength.shape == crop.image.shape[:2] and strength.dtype == np.float32
    assert np.isfinite(strength).all() and strength.max() > 0
    edges = det.detect(crop.image, crop.polygon)
    assert edges.shape == crop.image.shape[:2] and set(np.unique(edges)) <= {0, 255}
    assert ((strength > 0.05) * 255 >= edges).all()  # the mask only removes


@pytest.mark.parametrize("trees,stride", [(1, None), (2, None), (None, None), (2, 4)])
def test_fast_sf_path_equals_opencv(frame, tmp_path, trees, stride) -> None:
    """The default backend (vision.sf.fast, gated NMS in detect, the forest and NMS only where the
    mask needs them) against cv2.ximgproc's detectEdges + computeOrientation + edgesNms on the same
    crop, for the number of trees evaluated (None: the file's 4) and the stride (None: the file's 2)."""
    path = save_model(random_model(np.random.default_rng(2), n_trees=4, depth=7), tmp_path / "m.yml")
    fast_cfg = EdgeConfig(method="sf", model_path=str(path), sf_threshold=0.05, sf_trees=trees, sf_stride=stride)
    cv_cfg = EdgeConfig(method="sf", model_path=str(path), sf_threshold=0.05, sf_trees=trees, sf_stride=stride,
                        sf_backend="opencv")
    fast, ref = EdgeDetector(fast_cfg), EdgeDetector(cv_cfg)
    assert fast._fast is not None and ref._sf is not None
    crop = crop_roi(frame.image, _roi(frame), fast_cfg)
    assert np.array_equal(fast.edge_map(crop.image), ref.edge_map(crop.image))
    assert np.array_equal(fast.strength(crop.image), ref.strength(crop.image))
    edges = fast.detect(crop.image, crop.polygon)
    assert edges.any() and np.array_equal(edges, ref.detect(crop.image, crop.polygon))
    odd = np.ascontiguousarray(crop.image[3:120, 5:200])  # any crop size, buffers reused
    assert np.array_equal(fast.detect(odd), ref.detect(odd))


def test_invalid_model_is_refused_before_opencv_sees_it(tmp_path) -> None:
    path = save_model(random_model(np.random.default_rng(1), n_trees=2, depth=3), tmp_path / "bad.yml")
    text = path.read_text().replace("numberOfTreesToEvaluate: 2", "numberOfTreesToEvaluate: 0")
    path.write_text(text)  # 0 would crash OpenCV with SIGFPE
    with pytest.raises(ModelError, match="numberOfTreesToEvaluate"):
        EdgeDetector(EdgeConfig(method="sf", model_path=str(path)))
    with pytest.raises(ModelError, match="does not exist"):
        EdgeDetector(EdgeConfig(method="sf", model_path=str(tmp_path / "missing.yml")))


def test_config_errors() -> None:
    # method "sf" without a path takes the shipped model (tests/vision/test_sf_shipped.py checks it).
    assert EdgeConfig(method="sf").model_path
    with pytest.raises(ValueError, match="both canny_low and canny_high"):
        EdgeConfig(canny_low=10)
    with pytest.raises(ValueError, match="method"):
        EdgeConfig(method="sobel")
    with pytest.raises(ValueError, match="sf_backend"):
        EdgeConfig(method="sf", sf_backend="gpu")
    with pytest.raises(ValueError, match="sf_trees"):
        EdgeConfig(method="sf", sf_trees=0)
    with pytest.raises(ValueError, match="sf_stride"):
        EdgeConfig(method="sf", sf_stride=3)
    with pytest.raises(ValueError, match="sf_band_px"):
        EdgeConfig(method="sf", sf_band_px=-1.0)
    with pytest.raises(ValueError, match="uint8 BGR crop"):
        EdgeDetector().detect(np.zeros((10, 10), np.uint8))


def test_more_trees_than_the_model_has_are_refused(tmp_path) -> None:
    path = save_model(random_model(np.random.default_rng(3), n_trees=2, depth=3), tmp_path / "m.yml")
    with pytest.raises(ValueError, match="only 2 trees"):
        EdgeDetector(EdgeConfig(method="sf", model_path=str(path), sf_trees=4))


def test_canny_noise_floor_and_roi_statistics() -> None:
    import cv2

    rng = np.random.default_rng(0)
    flat = np.clip(120 + rng.normal(0, 12, (120, 160)), 0, 255).astype(np.uint8)
    gray = cv2.GaussianBlur(flat, (5, 5), 1.0)
    plain = EdgeDetector(EdgeConfig(canny_min_high=10, canny_noise_k=0))
    assert EdgeConfig().canny_noise_k > 0  # the noise floor is on by default
    floored = EdgeDetector(EdgeConfig(canny_min_high=10, canny_noise_k=3))
    assert floored.canny_thresholds(gray)[1] > plain.canny_thresholds(gray)[1]
    n_plain = int((cv2.Canny(gray, *plain.canny_thresholds(gray), L2gradient=True) > 0).sum())
    n_floor = int((cv2.Canny(gray, *floored.canny_thresholds(gray), L2gradient=True) > 0).sum())
    assert n_floor < 0.5 * n_plain  # the noise is not turned into edges
    # roi statistics: a strong edge outside the region no longer sets the threshold inside
    img = gray.copy()
    img[:, :20] = 255
    region = np.zeros(img.shape, np.uint8)
    region[:, 60:] = 255
    roi = EdgeDetector(EdgeConfig(canny_stats="roi", canny_min_high=10, canny_high_percentile=99, canny_noise_k=0))
    crop = EdgeDetector(EdgeConfig(canny_min_high=10, canny_high_percentile=99, canny_noise_k=0))
    assert roi.canny_thresholds(img, region)[1] < crop.canny_thresholds(img)[1]
    with pytest.raises(ValueError, match="canny_stats must be 'crop' or 'roi'"):
        EdgeConfig(canny_stats="frame")
    with pytest.raises(ValueError, match="canny_noise_k must be >= 0"):
        EdgeConfig(canny_noise_k=-1)


def _at_offset(a: np.ndarray, offset: int) -> np.ndarray:
    """A copy of ``a`` whose data starts ``offset`` items past a 64-byte boundary."""
    buf = np.empty(a.nbytes + 128, np.uint8)
    start = (-buf.ctypes.data) % 64 + offset * a.itemsize
    out = buf[start:start + a.nbytes].view(a.dtype).reshape(a.shape)
    out[...] = a
    return out


def test_canny_thresholds_are_exact_wherever_the_crop_lies_in_memory() -> None:
    # cv2.magnitude's SIMD result is not correctly rounded and varies with the arrays' alignment and
    # OpenCV's thread count: a lockstep run then gave other sidelines in another process.
    rng = np.random.default_rng(3)
    gray = cv2.GaussianBlur(rng.integers(0, 256, (143, 171), np.uint8), (5, 5), 1.0)
    gx = cv2.Sobel(gray, cv2.CV_64F, 1, 0, ksize=3)
    gy = cv2.Sobel(gray, cv2.CV_64F, 0, 1, ksize=3)
    mag = np.sqrt(gx * gx + gy * gy).astype(np.float32)  # exact in float64, then rounded once
    threads = cv2.getNumThreads()
    try:
        for pct in range(80, 100):
            det = EdgeDetector(EdgeConfig(canny_min_high=1, canny_noise_k=0, canny_high_percentile=pct))
            hi = float(np.percentile(mag, pct))
            for n in (1, max(2, threads)):
                cv2.setNumThreads(n)
                for off in range(4):
                    assert det.canny_thresholds(_at_offset(gray, off))[1] == hi, (pct, n, off)
    finally:
        cv2.setNumThreads(threads)


def test_cannys_edges_do_not_depend_on_opencvs_thread_count() -> None:
    # OpenCV 5.1's L2 Canny breaks a tie between a pixel's squared gradient and the squared threshold
    # differently on its threaded path; thresholds whose squares are integers (a percentile of the
    # gradient is one) made the edges, and a lockstep run's sidelines, depend on the thread count.
    assert untied_l2_threshold(math.sqrt(1800)) ** 2 % 1 == pytest.approx(0.5)
    assert untied_l2_threshold(30.3) ** 2 == pytest.approx(918.5)
    assert untied_l2_threshold(0.0) == 0.0
    rng = np.random.default_rng(5)
    threads = cv2.getNumThreads()
    try:
        for _ in range(150):
            h, w = (int(v) for v in rng.integers(30, 160, 2))
            gray = cv2.GaussianBlur(rng.integers(0, 256, (h, w), np.uint8), (5, 5), float(rng.uniform(0.8, 2.0)))
            bgr = cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)
            k = int(rng.integers(100, 3000))
            det = EdgeDetector(EdgeConfig(method="canny", canny_low=math.sqrt(k), canny_high=math.sqrt(4 * k),
                                          blur_sigma=0.0, min_span=0))
            maps = set()
            for n in (1, 2, 4):
                cv2.setNumThreads(n)
                maps.add(det.detect(bgr).tobytes())
            assert len(maps) == 1, (h, w, k)
    finally:
        cv2.setNumThreads(threads)


def _fogged(image: np.ndarray, transmission: float, airlight: float = 190.0) -> np.ndarray:
    """Koschmieder's model: each pixel keeps ``transmission`` of itself, the rest is the fog's light."""
    return np.clip(np.rint(transmission * image + (1.0 - transmission) * airlight), 0, 255).astype(np.uint8)


def _traced(frame, crop, edges) -> tuple[float, float]:
    """Edge pixels within 1.5 px of each sideline, as a fraction of the sideline's length (crop px)."""
    vs, us = np.nonzero(edges)
    pts = np.stack([us, vs], 1) / crop.scale + np.array(crop.origin)
    expected = np.linalg.norm(frame.polygon[0] - frame.polygon[3]) * crop.scale
    return ((np.abs(frame.left.distance(pts)) < 1.5).sum() / expected,
            (np.abs(frame.right.distance(pts)) < 1.5).sum() / expected)


def test_a_fogged_runway_is_stretched_back_to_its_edges(frame) -> None:
    # Canny here: the forest still traces this crisp synthetic runway at 5 % transmission; on the
    # scene renderer's fog it does not (tests/sitl/test_fog_edges.py)
    method = "canny"
    foggy = _fogged(frame.image, 0.05)
    cfg = EdgeConfig(method=method)
    crop = crop_roi(foggy, _roi(frame), cfg)
    plain = EdgeDetector(EdgeConfig(method=method, min_span=0)).detect(crop.image, crop.polygon)
    assert max(_traced(frame, crop, plain)) < 0.2  # daylight-tuned thresholds see (almost) nothing
    det = EdgeDetector(cfg)
    assert min(_traced(frame, crop, det.detect(crop.image, crop.polygon))) > 0.6
    clear = crop_roi(frame.image, _roi(frame), cfg)
    assert det.stretched(clear.image, clear.polygon) is clear.image  # daylight contrast: untouched


def test_a_faint_runway_past_the_stretch_keeps_its_edges_above_cannys_floor(frame) -> None:
    # 2 % transmission: after the span stretch the sidelines' gradients lie between the floor of 20
    # and the earlier one of 40 (the 1.2 km fog runs' runway beyond ~600 m)
    foggy = _fogged(frame.image, 0.02)
    cfg = EdgeConfig(method="canny")
    crop = crop_roi(foggy, _roi(frame), cfg)
    old = EdgeDetector(EdgeConfig(canny_min_high=40.0, canny_noise_k=0.0)).detect(crop.image, crop.polygon)
    assert max(_traced(frame, crop, old)) < 0.2
    assert min(_traced(frame, crop, EdgeDetector(cfg).detect(crop.image, crop.polygon))) > 0.6


def test_the_stretch_is_bounded_and_configurable() -> None:
    flat = np.full((64, 64, 3), 120, np.uint8)
    flat[::7, ::5] = 123  # a nearly flat crop: a 3-level span is raised by max_gain at most
    out = EdgeDetector(EdgeConfig(max_gain=4.0)).stretched(flat)
    assert int(out.max()) - int(out.min()) <= 4 * 3 + 1
    with pytest.raises(ValueError, match="span_percentiles"):
        EdgeConfig(span_percentiles=(50.0, 10.0))
    with pytest.raises(ValueError, match="max_gain"):
        EdgeConfig(max_gain=0.5)


def test_a_blur_before_the_forest_takes_sensor_noise_out_and_keeps_the_sidelines(frame) -> None:
    rng = np.random.default_rng(3)
    noisy = np.clip(frame.image + rng.normal(0.0, 10.0, frame.image.shape), 0, 255).astype(np.uint8)
    cfg = EdgeConfig(method="sf")
    crop = crop_roi(noisy, _roi(frame), cfg)
    clean = crop_roi(frame.image, _roi(frame), cfg)
    plain, blurred = EdgeDetector(EdgeConfig(method="sf")), EdgeDetector(EdgeConfig(method="sf", sf_blur_sigma=1.6))
    out = {}
    cases = (("plain", plain, crop.image), ("blurred", blurred, crop.image), ("clean", plain, clean.image))
    for key, det, image in cases:
        edges = det.detect(image, crop.polygon)
        vs, us = np.nonzero(edges)
        pts = np.stack([us, vs], 1) / crop.scale + np.array(crop.origin)
        off = (np.abs(frame.left.distance(pts)) > 3) & (np.abs(frame.right.distance(pts)) > 3)
        out[key] = (int(off.sum()), min(_traced(frame, crop, edges)))
    # edges away from the sidelines that the noise added (the clean crop has paint and horizon
    # edges too): 256 without the blur, 159 with it
    assert out["blurred"][0] - out["clean"][0] < 0.75 * (out["plain"][0] - out["clean"][0])
    assert out["blurred"][1] > 0.6  # both sidelines still traced along most of their length
    assert EdgeConfig(method="sf").sf_blur_sigma == 0.0  # off by default: earlier runs keep their edges
    with pytest.raises(ValueError, match="sf_blur_sigma"):
        EdgeConfig(method="sf", sf_blur_sigma=-1.0)


def test_the_stretchs_percentiles_are_numpys_to_the_bit() -> None:
    rng = np.random.default_rng(11)
    for k in range(400):
        h, w = (int(v) for v in rng.integers(1, 40, 2))
        if k % 2:
            gray = rng.integers(0, 256, (h, w)).astype(np.uint8)
        else:  # narrow spans, as in fog, where the interpolation between equal neighbours matters
            gray = np.clip(rng.normal(120, rng.uniform(0.2, 20), (h, w)), 0, 255).astype(np.uint8)
        mask = (rng.random((h, w)) < rng.uniform(0.05, 1.0)).astype(np.uint8) * 255
        if not mask.any():
            continue
        for m in (mask, None):
            counts = _cumulative_histogram(gray, m)
            values = gray if m is None else gray[m > 0]
            for p in (0.0, 2.0, 50.0, 98.0, 100.0, float(rng.uniform(0, 100))):
                assert _percentile_u8(counts, p) == float(np.percentile(values, p))
    with pytest.raises(ValueError, match="no values"):
        _percentile_u8(np.zeros(256, np.int64), 50.0)


def test_the_noise_estimate_reads_sensor_noise_and_not_the_runways_edges(frame) -> None:
    rng = np.random.default_rng(5)
    # sidelines, paint, textured grass and a horizon without sensor noise: structure, not noise
    still = render(Approach(distance_m=500, lateral_m=8, yaw_deg=1.0), 640, 360, noise=0.0).image
    assert noise_sigma(still) < 0.5
    for sigma in (2.0, 4.0, 8.0):  # the same noise in every channel: grey noise of that std
        noisy = np.clip(still + rng.normal(0.0, sigma, still.shape[:2])[..., None], 0, 255)
        assert noise_sigma(noisy.astype(np.uint8)) == pytest.approx(sigma, rel=0.15)
    assert noise_sigma(np.zeros((2, 9, 3), np.uint8)) == 0.0  # too small to measure


def test_the_adaptive_blur_is_off_under_the_gate_and_grows_with_noise_and_scale() -> None:
    cfg = EdgeConfig(method="sf")
    assert (cfg.sf_noise_gate, cfg.sf_noise_target) == (2.0, 0.8)
    assert adaptive_blur_sigma(None, 2.0, cfg) == 0.0
    assert adaptive_blur_sigma(1.9, 2.0, cfg) == 0.0  # what clean renders measure: left as they are
    # 1 / (2 sqrt(pi) b) of white noise's std is left after a Gaussian of sigma b (source px)
    b = adaptive_blur_sigma(4.0, 1.0, cfg)
    assert b == pytest.approx(4.0 / (2 * np.sqrt(np.pi) * 0.8))
    assert adaptive_blur_sigma(4.0, 2.0, cfg) == pytest.approx(2 * b)  # an enlarged crop: in its px
    assert adaptive_blur_sigma(40.0, 2.0, cfg) == 8.0  # bounded
    assert adaptive_blur_sigma(4.0, 1.0, replace(cfg, sf_noise_gate=0.0)) == 0.0
    with pytest.raises(ValueError, match="sf_noise_gate"):
        EdgeConfig(sf_noise_gate=-1.0)
    with pytest.raises(ValueError, match="sf_noise_target"):
        EdgeConfig(sf_noise_target=0.0)


def test_the_forest_blurs_a_noisy_crop_by_its_own_noise_and_leaves_a_clean_one(frame) -> None:
    cfg = EdgeConfig(method="sf")
    roi = _roi(frame)
    clean = crop_roi(frame.image, roi, cfg)
    assert clean.noise_sigma is not None and clean.noise_sigma < cfg.sf_noise_gate
    assert crop_roi(frame.image, roi, EdgeConfig()).noise_sigma is None  # Canny does not use it
    assert crop_roi(frame.image, roi, replace(cfg, sf_blur_sigma=1.0)).noise_sigma is None  # a fixed blur
    det = EdgeDetector(cfg)
    # under the gate: the same bits as without the estimate
    np.testing.assert_array_equal(det.detect(clean.image, clean.polygon, None, clean.noise_sigma, clean.scale),
                                  det.detect(clean.image, clean.polygon))
    rng = np.random.default_rng(3)
    noisy = np.clip(frame.image + rng.normal(0.0, 8.0, frame.image.shape), 0, 255).astype(np.uint8)
    crop = crop_roi(noisy, roi, cfg)
    assert crop.noise_sigma > cfg.sf_noise_gate
    out = {}
    for key, image, noise in (("plain", crop.image, None), ("adaptive", crop.image, crop.noise_sigma),
                              ("clean", clean.image, None)):
        edges = det.detect(image, crop.polygon, None, noise, crop.scale)
        vs, us = np.nonzero(edges)
        pts = np.stack([us, vs], 1) / crop.scale + np.array(crop.origin)
        off = (np.abs(frame.left.distance(pts)) > 3) & (np.abs(frame.right.distance(pts)) > 3)
        out[key] = (int(off.sum()), min(_traced(frame, crop, edges)))
    # the edges away from the sidelines that the noise added (the clean crop has paint and horizon edges)
    assert out["adaptive"][0] - out["clean"][0] < 0.5 * (out["plain"][0] - out["clean"][0]), out
    assert out["adaptive"][1] > 0.6  # both sidelines still traced along most of their length


def test_the_grown_mask_is_cv2_dilate_of_the_filled_polygon() -> None:
    """The row-run dilation of the mask gives cv2.dilate's pixels (random convex polygons, partly off
    the crop, several margins); rows of more than one run are left to cv2.dilate."""
    rng = np.random.default_rng(7)
    for margin in (0, 1, 4, 12):
        det = EdgeDetector(EdgeConfig(mask_margin_px=margin))
        for _ in range(60):
            h, w = (int(v) for v in rng.integers(8, 160, 2))
            pts = rng.uniform(-25, max(h, w) + 25, (int(rng.integers(3, 8)), 2)).astype(np.float32)
            hull = cv2.convexHull(pts).reshape(-1, 2).astype(np.float64)
            ref = np.zeros((h, w), np.uint8)
            cv2.fillConvexPoly(ref, np.round(hull).astype(np.int32), 255)
            if margin:
                k = 2 * margin + 1
                ref = cv2.dilate(ref, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
            assert np.array_equal(det._mask((h, w), hull), ref)
    two_runs = np.zeros((4, 10), np.uint8)
    two_runs[1, [2, 3, 7]] = 255
    lo, hi = np.empty(4, np.int64), np.empty(4, np.int64)
    assert not MK.row_runs(two_runs, lo, hi)
    assert MK.row_runs(two_runs[:, :5], lo, hi) and (lo[1], hi[1]) == (2, 3) and hi[0] < lo[0]


def test_band_mask_and_line_to_crop(frame) -> None:
    crop = crop_roi(frame.image, _roi(frame), EdgeConfig())
    line = line_to_crop(frame.left, crop)
    pts = (frame.polygon[[0, 3]] - np.array(crop.origin)) * crop.scale  # the left side's corners, crop px
    assert np.allclose(line.distance(pts), 0.0, atol=1e-9)
    band = band_mask(crop.image.shape[:2], [line], 3.0)
    vs, us = np.nonzero(band)
    assert band.dtype == np.uint8 and set(np.unique(band)) == {0, 255}
    assert np.abs(line.distance(np.stack([us, vs], axis=1))).max() <= 3.0
    assert (band > 0).sum() > 5 * crop.image.shape[0]  # ~7 px of every row


def test_sf_bands_keep_the_full_crop_edges_inside_them(frame, tmp_path) -> None:
    """With ``sf_band_px``, SF edges only near the given lines, and there exactly the full crop's
    (the forest runs on fewer locations); Canny, or sf_band_px 0, ignores the bands. The forest's
    own edges: snapped onto Canny's, a band's edge pixels may move up to sf_snap_px out of it."""
    path = save_model(random_model(np.random.default_rng(2), n_trees=4, depth=7), tmp_path / "m.yml")
    base = EdgeConfig(method="sf", model_path=str(path), sf_threshold=0.05, sf_snap_px=0)
    full, banded = EdgeDetector(base), EdgeDetector(replace(base, sf_band_px=6.0))
    crop = crop_roi(frame.image, _roi(frame), base)
    bands = [line_to_crop(frame.left, crop), line_to_crop(frame.right, crop)]
    ref = full.detect(crop.image, crop.polygon)
    got = banded.detect(crop.image, crop.polygon, bands)
    inside = band_mask(crop.image.shape[:2], bands, 6.0)
    assert got.any() and np.array_equal(got, ref & inside)
    assert (ref & ~inside).any()  # the bands did remove edges
    assert np.array_equal(banded.detect(crop.image, crop.polygon), ref)  # no bands given: the whole crop
    assert np.array_equal(full.detect(crop.image, crop.polygon, bands), ref)  # sf_band_px 0
    canny = EdgeDetector(EdgeConfig(sf_band_px=6.0))
    assert np.array_equal(canny.detect(crop.image, crop.polygon, bands), canny.detect(crop.image, crop.polygon))


def test_snapping_moves_the_forests_edges_onto_cannys_and_keeps_the_rest() -> None:
    forest = np.zeros((40, 60), np.uint8)
    canny = np.zeros_like(forest)
    forest[5:35, 10] = 255  # a forest edge with Canny's 2 px beside it
    canny[5:35, 12] = 255
    forest[5:35, 30] = 255  # a forest edge Canny does not see
    canny[5:35, 50] = 255  # a Canny edge (texture) 20 px from every forest edge
    out = snap_edges(forest, canny, 3)
    assert out[5:35, 12].all() and not out[:, 10].any()  # moved onto Canny's
    assert out[5:35, 30].all()  # kept where Canny has nothing
    assert not out[:, 50].any()  # Canny alone is not an edge
    assert int((out > 0).sum()) == 60
    # within 1 px Canny's edge is too far to stand for the forest's: the forest's stays, Canny's goes
    one = snap_edges(forest, canny, 1)
    assert one[5:35, 10].all() and not one[:, 12].any()
    np.testing.assert_array_equal(snap_edges(forest, canny, 0), forest)
    for bad in (-1, 9, 2.5):
        with pytest.raises(ValueError, match="sf_snap_px"):
            EdgeConfig(method="sf", sf_snap_px=bad)


def _angle_error_deg(pts: np.ndarray, line) -> float:
    """The angle between a Huber line fit to ``pts`` (frame px) and ``line``."""
    vx, vy, _, _ = cv2.fitLine(pts.astype(np.float32), cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
    n = line.normal
    return float(np.degrees(np.arcsin(min(1.0, abs(vx * n[0] + vy * n[1])))))


@pytest.mark.parametrize("distance_m", [900, 1400])
def test_snapped_forest_edges_give_the_sidelines_angle_on_a_small_noisy_runway(distance_m) -> None:
    # a far runway (25-40 px wide) through a soft lens with 6 grey levels of noise: the forest finds
    # both sidelines but its edges wander along them; Canny's, where the forest has an edge, do not
    f = render(Approach(distance_m=distance_m, lateral_m=8, yaw_deg=1.0), 640, 360)
    roi = _roi(f)
    soft = cv2.GaussianBlur(f.image, (0, 0), 1.0)
    errors: dict[int, list[float]] = {0: [], 3: []}
    detectors = {snap: EdgeDetector(EdgeConfig(method="sf", sf_snap_px=snap)) for snap in errors}
    for seed in range(4):
        rng = np.random.default_rng(seed)
        noisy = np.clip(soft + rng.normal(0.0, 6.0, soft.shape), 0, 255).astype(np.uint8)
        for snap in errors:
            crop = crop_roi(noisy, roi, detectors[snap].config)
            edges = detectors[snap].detect(crop.image, crop.polygon, None, crop.noise_sigma, crop.scale)
            vs, us = np.nonzero(edges)
            pts = np.stack([us, vs], 1) / crop.scale + np.array(crop.origin)
            for side in (f.left, f.right):
                near = pts[np.abs(side.distance(pts)) < 3.0]
                assert len(near) > 40  # traced either way
                errors[snap].append(_angle_error_deg(near, side))
    rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in errors.items()}
    assert rms[3] < 0.7 * rms[0], rms


def test_a_clean_crop_keeps_the_forests_own_edges_and_a_degraded_one_is_snapped(frame) -> None:
    # clean and contrasted: no stretch, no noise blur, so no snapping unless asked for
    cfg = EdgeConfig(method="sf")
    crop = crop_roi(frame.image, _roi(frame), cfg)
    own = EdgeDetector(replace(cfg, sf_snap_px=0)).detect(crop.image, crop.polygon, None, crop.noise_sigma, crop.scale)
    default = EdgeDetector(cfg).detect(crop.image, crop.polygon, None, crop.noise_sigma, crop.scale)
    always = EdgeDetector(replace(cfg, sf_snap_always=True)).detect(crop.image, crop.polygon, None,
                                                                     crop.noise_sigma, crop.scale)
    np.testing.assert_array_equal(default, own)
    assert not np.array_equal(always, own)
    # the same runway at 5 % transmission is stretched: snapped by default
    foggy = crop_roi(_fogged(frame.image, 0.05), _roi(frame), cfg)
    args = (foggy.image, foggy.polygon, None, foggy.noise_sigma, foggy.scale)
    assert not np.array_equal(EdgeDetector(cfg).detect(*args),
                              EdgeDetector(replace(cfg, sf_snap_px=0)).detect(*args))
