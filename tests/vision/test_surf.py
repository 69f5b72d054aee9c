"""Tests of our SURF (vision.surf) on real photographs, against OpenCV's SIFT as a peer.

Repeatability / matching-score protocol (a distance/scale simplification of Mikolajczyk et al.
2005), applied identically to both detectors:

* each detector keeps its ``N_BEST`` strongest keypoints (by response) per image, so detectors
  with different default densities are compared at the same density;
* only keypoints at least ``MARGIN_PX`` inside both images after mapping count; ``n`` is the
  smaller of the two counts;
* (a, b) correspond when ``|H a - b| <= EPS_PX`` and size(b) is within a factor ``SCALE_TOL``
  of size(a) times the local scale of H at a (``sqrt |det J_H|``);
* repeatability = (keypoints of A with a corresponding keypoint in B) / n;
* matching score = (mutual nearest-neighbour L2 descriptor matches that correspond) / n.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np
import pytest
import skimage.data

from vision._surf_hessian import box_filter, hessian_layer, integral_image
from vision.surf import Surf

N_BEST = 800
MARGIN_PX = 8.0
EPS_PX = 3.0
SCALE_TOL = 1.5
# Ours must reach this fraction of SIFT's score on every transform (mean over the images).
MIN_RATIO_VS_SIFT = {"repeatability": 0.8, "matching_score": 0.55}

DetectFn = Callable[[np.ndarray], tuple[list[cv2.KeyPoint], np.ndarray]]


# -- evaluation helpers -------------------------------------------------------------------------


def _project(h: np.ndarray, pts: np.ndarray) -> np.ndarray:
    p = np.hstack([pts, np.ones((len(pts), 1))]) @ h.T
    return p[:, :2] / p[:, 2:3]


def _local_scale(h: np.ndarray, pts: np.ndarray, eps: float = 0.5) -> np.ndarray:
    a = _project(h, pts)
    jx = (_project(h, pts + [eps, 0.0]) - a) / eps
    jy = (_project(h, pts + [0.0, eps]) - a) / eps
    return np.sqrt(np.abs(jx[:, 0] * jy[:, 1] - jx[:, 1] * jy[:, 0]))


def _inside(pts: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    h, w = shape[:2]
    m = MARGIN_PX
    return (pts[:, 0] >= m) & (pts[:, 1] >= m) & (pts[:, 0] < w - m) & (pts[:, 1] < h - m)


def _strongest(kps: list[cv2.KeyPoint], desc: np.ndarray) -> tuple[list, np.ndarray]:
    order = np.argsort([-k.response for k in kps], kind="stable")[:N_BEST]
    return [kps[i] for i in order], desc[order]


def score_pair(det: DetectFn, img_a: np.ndarray, img_b: np.ndarray, h_ab: np.ndarray) -> dict:
    """Repeatability and matching score of ``det`` from ``img_a`` to ``img_b = H(img_a)``."""
    ka, da = _strongest(*det(img_a))
    kb, db = _strongest(*det(img_b))
    pa = np.array([k.pt for k in ka]).reshape(-1, 2)
    pb = np.array([k.pt for k in kb]).reshape(-1, 2)
    sa, sb = np.array([k.size for k in ka]), np.array([k.size for k in kb])
    pa_in_b = _project(h_ab, pa)
    va = _inside(pa_in_b, img_b.shape) & _inside(pa, img_a.shape)
    vb = _inside(_project(np.linalg.inv(h_ab), pb), img_a.shape) & _inside(pb, img_b.shape)
    n = int(min(va.sum(), vb.sum()))
    assert n >= 100, f"too few keypoints in the common region ({n}) for a meaningful score"
    dist = np.linalg.norm(pa_in_b[:, None, :] - pb[None, :, :], axis=2)
    ratio = sb[None, :] / (sa * _local_scale(h_ab, pa))[:, None]
    corr = (dist <= EPS_PX) & (ratio <= SCALE_TOL) & (ratio >= 1.0 / SCALE_TOL)
    corr &= va[:, None] & vb[None, :]
    matches = cv2.BFMatcher(cv2.NORM_L2, crossCheck=True).match(da, db)
    good = sum(1 for m in matches if corr[m.queryIdx, m.trainIdx])
    return {"repeatability": corr.any(axis=1).sum() / n, "matching_score": good / n}


def _gray(rgb_or_gray: np.ndarray) -> np.ndarray:
    if rgb_or_gray.ndim == 2:
        return rgb_or_gray
    return cv2.cvtColor(rgb_or_gray, cv2.COLOR_RGB2GRAY)


IMAGES = {
    "camera": lambda: skimage.data.camera(),
    "astronaut": lambda: _gray(skimage.data.astronaut()),
    "coffee": lambda: _gray(skimage.data.coffee()),
    "brick": lambda: skimage.data.brick(),
}


def _rotation(shape: tuple[int, ...], deg: float, scale: float = 1.0) -> np.ndarray:
    h, w = shape[:2]
    return np.vstack([cv2.getRotationMatrix2D((w / 2, h / 2), deg, scale), [0, 0, 1]])


def _perspective(shape: tuple[int, ...]) -> np.ndarray:
    h, w = shape[:2]
    src = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    dst = np.float32([[0.10 * w, 0.05 * h], [0.92 * w, 0], [w, h], [0.02 * w, 0.90 * h]])
    return cv2.getPerspectiveTransform(src, dst)


def _transform(name: str, img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(transformed image, homography from the original to it)."""
    if name == "brightness":  # darker, lower contrast, offset: an affine photometric change
        out = np.clip(img.astype(np.float32) * 0.7 + 40.0, 0, 255).astype(np.uint8)
        return out, np.eye(3)
    h = {
        "rotate30": lambda: _rotation(img.shape, 30.0),
        "scale0.7": lambda: _rotation(img.shape, 0.0, 0.7),
        "perspective": lambda: _perspective(img.shape),
    }[name]()
    warped = cv2.warpPerspective(img, h, (img.shape[1], img.shape[0]), flags=cv2.INTER_LINEAR)
    return warped, h


TRANSFORMS = ("rotate30", "scale0.7", "brightness", "perspective")


@pytest.fixture(scope="module")
def scores() -> dict[str, dict[str, dict[str, float]]]:
    """``scores[transform][detector][metric]``, mean over IMAGES, measured in this run."""
    cv2.setNumThreads(1)
    ours = Surf()
    sift = cv2.SIFT_create()
    dets: dict[str, DetectFn] = {
        "surf": ours.detect_and_compute,
        "sift": lambda g: sift.detectAndCompute(g, None),
    }
    out: dict = {}
    for t in TRANSFORMS:
        per = {d: {"repeatability": [], "matching_score": []} for d in dets}
        for load in IMAGES.values():
            img = load()
            warped, h = _transform(t, img)
            for d, fn in dets.items():
                for k, v in score_pair(fn, img, warped, h).items():
                    per[d][k].append(v)
        out[t] = {d: {k: float(np.mean(v)) for k, v in m.items()} for d, m in per.items()}
    return out


# -- invariance against SIFT --------------------------------------------------------------------


@pytest.mark.parametrize("transform", TRANSFORMS)
@pytest.mark.parametrize("metric", ["repeatability", "matching_score"])
def test_within_reach_of_sift(scores: dict, transform: str, metric: str) -> None:
    ours, peer = scores[transform]["surf"][metric], scores[transform]["sift"][metric]
    ratio = ours / peer
    print(f"{transform:12s} {metric:15s} surf {ours:.3f} sift {peer:.3f} ratio {ratio:.2f}")
    assert peer > 0.3, f"SIFT peer measured {peer:.3f}: the test setup is broken"
    assert ratio >= MIN_RATIO_VS_SIFT[metric], (
        f"{transform}: our {metric} {ours:.3f} is {ratio:.2f} x SIFT's {peer:.3f}"
    )


def test_brightness_change_is_nearly_invisible(scores: dict) -> None:
    # Haar sums ignore an offset and normalisation removes the gain: only thresholding and
    # rounding to uint8 can change anything.
    s = scores["brightness"]["surf"]
    assert s["repeatability"] > 0.9 and s["matching_score"] > 0.9, s


# -- exact properties ---------------------------------------------------------------------------


def _bay_kernels(size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dense Dxx, Dyy, Dxy kernels written from the paper's description, not from the code.

    Octave-0 size s0 = 9 + 6 l, lobe l0 = s0 / 3; Dxx: three l0-wide, (2 l0 - 1)-tall centred
    lobes +1/-2/+1; Dxy: four l0 x l0 lobes around the centre row/column, +1 -1 / -1 +1; each
    lobe weighted by 1 / its area; larger octaves scale the octave-0 kernel by 2**o.
    """
    k = 1
    while size % (2 * k) == 0:
        k *= 2
    s0 = size // k
    l0 = s0 // 3
    pad = (l0 + 1) // 2
    dxx = np.zeros((s0, s0))
    for i, w in enumerate((1.0, -2.0, 1.0)):
        dxx[pad : s0 - pad, i * l0 : (i + 1) * l0] = w / (l0 * (s0 - 2 * pad))
    c = s0 // 2
    dxy = np.zeros((s0, s0))
    a, b = slice(c - l0, c), slice(c + 1, c + 1 + l0)
    for rows, cols, w in ((a, a, 1.0), (a, b, -1.0), (b, a, -1.0), (b, b, 1.0)):
        dxy[rows, cols] = w / (l0 * l0)
    up = np.ones((k, k)) / (k * k)  # each octave-0 pixel becomes a k x k block, same mean
    return np.kron(dxx, up), np.kron(dxx.T, up), np.kron(dxy, up)


@pytest.mark.parametrize(("size", "step"), [(9, 1), (15, 1), (21, 1), (18, 2), (30, 2)])
def test_box_hessian_matches_direct_correlation(size: int, step: int) -> None:
    rng = np.random.default_rng(7)
    img = rng.integers(0, 256, size=(57, 64), dtype=np.uint8)
    det, trace, grid = hessian_layer(integral_image(img), size, step)
    kxx, kyy, kxy = _bay_kernels(size)
    assert det.shape == ((57 - size) // step + 1, (64 - size) // step + 1)
    for i in range(det.shape[0]):
        for j in range(det.shape[1]):
            patch = img[i * step : i * step + size, j * step : j * step + size].astype(float)
            dxx, dyy, dxy = (float((patch * kk).sum()) for kk in (kxx, kyy, kxy))
            assert det[i, j] == pytest.approx(dxx * dyy - 0.81 * dxy * dxy, rel=1e-4, abs=1e-2)
            assert trace[i, j] == pytest.approx(dxx + dyy, rel=1e-4, abs=1e-3)
    assert grid.margin == (size // 2) // step


def test_filter_geometry_of_the_9x9_base() -> None:
    f = box_filter(9)  # the published 9x9 filters: 3x5 lobes for Dxx, 3x3 for Dxy
    assert (f.lobe, f.band, f.xy_a, f.xy_b) == (3, (2, 7), (1, 4), (5, 8))
    assert f.w_dd == pytest.approx(1 / 15) and f.w_xy == pytest.approx(1 / 9)
    with pytest.raises(ValueError, match="9 \\+ 6 l"):
        box_filter(12)


def test_integral_image_is_exact() -> None:
    img = skimage.data.camera()
    ii = integral_image(img)
    assert ii.shape == (513, 513) and ii[0].sum() == 0 and ii[:, 0].sum() == 0
    assert ii[-1, -1] == int(img.astype(np.int64).sum())
    assert ii[100, 37] == int(img[:100, :37].astype(np.int64).sum())


def _blob(sigma: float, dark: bool, x: float = 120.3, y: float = 130.6) -> np.ndarray:
    yy, xx = np.mgrid[0:256, 0:256]
    blob = np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * sigma**2))
    return (128 + (-100 if dark else 100) * blob).astype(np.uint8)


@pytest.mark.parametrize(("dark", "sign"), [(True, 1), (False, -1)])
def test_gaussian_blob_is_found_at_its_centre_with_its_laplacian_sign(dark: bool, sign: int) -> None:
    kps = Surf().detect(_blob(4.0, dark))
    assert len(kps) >= 1
    k = kps[0]  # the strongest
    assert abs(k.pt[0] - 120.3) < 0.3 and abs(k.pt[1] - 130.6) < 0.3, k.pt
    assert k.class_id == sign  # a dark blob is a minimum: positive Laplacian


def test_blob_size_is_proportional_to_blob_scale() -> None:
    # Scale covariance: the selected filter size grows linearly with the blob's sigma, across
    # layers and octaves (sigma 4 -> octave 0, sigma 8 and 10 -> octave 1). The constant
    # (size ~ 5.3 sigma for these box filters) is measured, not a spec value.
    sizes = {s: Surf().detect(_blob(s, dark=True))[0].size for s in (4.0, 5.0, 8.0, 10.0)}
    per_sigma = np.array([size / s for s, size in sizes.items()])
    assert np.all(np.abs(per_sigma / per_sigma.mean() - 1.0) < 0.06), sizes
    assert 4.5 < per_sigma.mean() < 6.5, sizes


def test_rotating_by_90_degrees_rotates_keypoints_exactly() -> None:
    # rot90 is exact resampling and box filters are symmetric under it, so keypoints map
    # one to one, angles turn by 90 degrees and descriptors are (almost) unchanged.
    img = skimage.data.camera()
    surf = Surf(max_keypoints=300)
    ka, da = surf.detect_and_compute(img)
    kb, db = surf.detect_and_compute(np.ascontiguousarray(np.rot90(img)))
    w = img.shape[1]
    pb = {(round(k.pt[0], 2), round(k.pt[1], 2)): i for i, k in enumerate(kb)}
    found = angle_ok = desc_ok = 0
    for i, k in enumerate(ka):
        j = pb.get((round(k.pt[1], 2), round(w - 1 - k.pt[0], 2)))  # (x, y) -> (y, W-1-x)
        if j is None:
            continue
        found += 1
        turn = (kb[j].angle - k.angle) % 360.0
        angle_ok += min(abs(turn - 270.0), abs(turn + 90.0)) < 0.5
        desc_ok += float(np.linalg.norm(da[i] - db[j])) < 0.02
    assert found >= 0.95 * len(ka), (found, len(ka))
    assert angle_ok >= 0.95 * found and desc_ok >= 0.95 * found, (found, angle_ok, desc_ok)


def test_deterministic() -> None:
    img = skimage.data.astronaut()  # RGB treated as BGR: fine, it only has to be repeatable
    a_k, a_d = Surf().detect_and_compute(img)
    b_k, b_d = Surf().detect_and_compute(img.copy())
    fields = [(k.pt, k.size, k.angle, k.response, k.octave, k.class_id) for k in a_k]
    assert fields == [(k.pt, k.size, k.angle, k.response, k.octave, k.class_id) for k in b_k]
    assert np.array_equal(a_d, b_d)


def test_keypoint_and_descriptor_contract() -> None:
    img = skimage.data.coffee()[:, :, ::-1]  # RGB -> BGR
    kps, desc = Surf().detect_and_compute(img)
    assert len(kps) > 200 and desc.shape == (len(kps), 64) and desc.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(desc, axis=1), 1.0, atol=1e-5)
    resp = np.array([k.response for k in kps])
    assert np.all(resp > 100.0) and np.all(np.diff(resp) <= 0)  # thresholded, sorted
    assert {k.class_id for k in kps} == {-1, 1}
    assert all(0.0 <= k.angle < 360.0 for k in kps)
    assert all(k.size >= 9.0 * 0.6 and k.octave in (0, 1, 2, 3) for k in kps)
    # Colour input is converted exactly as OpenCV would.
    gray_kps, gray_desc = Surf().detect_and_compute(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
    assert [k.pt for k in gray_kps] == [k.pt for k in kps] and np.array_equal(gray_desc, desc)


def test_opencv_matchers_accept_our_descriptors() -> None:
    img = skimage.data.camera()
    surf = Surf(max_keypoints=400)
    ka, da = surf.detect_and_compute(img)
    kb, db = surf.detect_and_compute(_transform("scale0.7", img)[0])
    bf = cv2.BFMatcher(cv2.NORM_L2).knnMatch(da, db, k=2)
    flann = cv2.FlannBasedMatcher({"algorithm": 1, "trees": 4}, {"checks": 64})
    fl = flann.knnMatch(da, db, k=2)
    assert len(bf) == len(da) and len(fl) == len(da)
    # The ratio-test survivors are geometrically right (homography from the test transform).
    h = _rotation(img.shape, 0.0, 0.7)
    good = [m for m, n in bf if m.distance < 0.7 * n.distance]
    pa = _project(h, np.array([ka[m.queryIdx].pt for m in good]))
    pb = np.array([kb[m.trainIdx].pt for m in good])
    assert len(good) > 50 and np.mean(np.linalg.norm(pa - pb, axis=1) < 3.0) > 0.9


def test_upright_and_extended_shapes() -> None:
    img = skimage.data.camera()
    k_up, d_up = Surf(upright=True, max_keypoints=200).detect_and_compute(img)
    assert d_up.shape == (200, 64) and all(k.angle == 0.0 for k in k_up)
    k_ex, d_ex = Surf(extended=True, max_keypoints=200).detect_and_compute(img)
    assert d_ex.shape == (200, 128) and d_ex.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(d_ex, axis=1), 1.0, atol=1e-5)
    _, d_both = Surf(extended=True, upright=True, max_keypoints=200).detect_and_compute(img)
    assert d_both.shape == (200, 128)
    # Same keypoints whatever the descriptor: extended only changes what is computed.
    assert [k.pt for k in k_ex] == [k.pt for k in k_up]
    # Extended is a refinement: summing sign-split halves gives back the 64-d sums' directions.
    _, d64 = Surf(max_keypoints=200).detect_and_compute(img)
    halves = d_ex.reshape(200, 16, 8)
    merged = np.concatenate(
        [halves[:, :, 0:1] + halves[:, :, 1:2], halves[:, :, 4:5] + halves[:, :, 5:6],
         halves[:, :, 2:3] + halves[:, :, 3:4], halves[:, :, 6:7] + halves[:, :, 7:8]], axis=2,
    ).reshape(200, 64)  # fmt: skip
    merged /= np.linalg.norm(merged, axis=1, keepdims=True)
    np.testing.assert_allclose(merged, d64, atol=1e-5)


def test_compute_matches_detect_and_compute() -> None:
    img = skimage.data.camera()
    surf = Surf(max_keypoints=150)
    kps, desc = surf.detect_and_compute(img)
    again_k, again_d = surf.compute(img, kps)
    assert np.array_equal(again_d, desc)  # keypoints carry float32; descriptors use the same
    assert [k.angle for k in again_k] == [k.angle for k in kps]
    # Angle -1 (OpenCV's "unset") means: estimate it, which gives the detector's angle back.
    unset = [cv2.KeyPoint(k.pt[0], k.pt[1], k.size, -1.0, k.response, k.octave) for k in kps]
    est_k, est_d = surf.compute(img, unset)
    assert [k.angle for k in est_k] == [k.angle for k in kps]
    assert np.array_equal(est_d, desc)


def test_mask_and_max_keypoints() -> None:
    img = skimage.data.camera()
    mask = np.zeros(img.shape, np.uint8)
    mask[100:300, 150:400] = 255
    kps, desc = Surf().detect_and_compute(img, mask)
    assert len(kps) > 20 and len(desc) == len(kps)
    assert all(150 <= round(k.pt[0]) < 400 and 100 <= round(k.pt[1]) < 300 for k in kps)
    every = Surf().detect(img)
    best = Surf(max_keypoints=50).detect(img)
    assert len(best) == 50 and len(every) > 50
    assert [k.response for k in best] == [k.response for k in every[:50]]


def test_higher_threshold_gives_a_subset() -> None:
    img = skimage.data.camera()
    low = {(k.pt, k.size) for k in Surf(hessian_threshold=100).detect(img)}
    high = {(k.pt, k.size) for k in Surf(hessian_threshold=1000).detect(img)}
    assert 0 < len(high) < len(low) and high <= low


def test_flat_image_has_no_keypoints() -> None:
    kps, desc = Surf().detect_and_compute(np.full((64, 80), 90, np.uint8))
    assert kps == [] and desc.shape == (0, 64) and desc.dtype == np.float32
    kps, desc = Surf().detect_and_compute(np.zeros((8, 8), np.uint8))  # smaller than any filter
    assert kps == [] and desc.shape == (0, 64)


@pytest.mark.parametrize(
    ("image", "message"),
    [
        (np.zeros((32, 32), np.float64), "uint8, got dtype float64"),
        (np.zeros((32, 32), np.uint16), "uint8, got dtype uint16"),
        (np.zeros((2, 32, 32, 3), np.uint8), "got shape \\(2, 32, 32, 3\\)"),
        (np.zeros((32, 32, 2), np.uint8), "got shape \\(32, 32, 2\\)"),
        (np.zeros((0, 32), np.uint8), "empty"),
        ([[1, 2], [3, 4]], "got list"),
    ],
)
def test_rejects_bad_images(image: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Surf().detect_and_compute(image)  # type: ignore[arg-type]


def test_rejects_bad_masks_and_parameters() -> None:
    img = np.zeros((32, 32), np.uint8)
    with pytest.raises(ValueError, match="does not match image shape"):
        Surf().detect_and_compute(img, np.ones((16, 32), np.uint8))
    with pytest.raises(ValueError, match="mask must be a uint8 or bool"):
        Surf().detect(img, np.ones((32, 32), np.float32))
    for kwargs in ({"hessian_threshold": -1}, {"n_octaves": 0}, {"n_octave_layers": 1.5},
                   {"max_keypoints": 0}):  # fmt: skip
        with pytest.raises(ValueError, match=next(iter(kwargs))):
            Surf(**kwargs)
    with pytest.raises(ValueError, match="size > 0"):
        Surf().compute(img, [cv2.KeyPoint(5.0, 5.0, 0.0)])


def _fogged(img: np.ndarray, contrast: float) -> np.ndarray:
    """The image with its contrast about mid-grey scaled by ``contrast`` (what fog does, Koschmieder)."""
    return np.clip(np.rint(128.0 + (img.astype(np.float64) - 128.0) * contrast), 0, 255).astype(np.uint8)


def test_threshold_floor_fills_the_budget_on_a_low_contrast_image() -> None:
    img = skimage.data.camera()
    low = _fogged(img, 0.12)
    fixed = Surf(max_keypoints=300).detect(low)
    floored_kps, floored_desc = Surf(max_keypoints=300, min_hessian_threshold=1.0).detect_and_compute(low)
    assert len(fixed) < 150  # the determinant goes as contrast squared: most features fall below 100
    assert len(floored_kps) == 300 and floored_desc.shape == (300, 64)
    # the budget is filled with the image's own features: those of the full-contrast image
    clear = np.array([k.pt for k in Surf(max_keypoints=300).detect(img)])
    pts = np.array([k.pt for k in floored_kps])
    near = np.min(np.linalg.norm(pts[:, None, :] - clear[None, :, :], axis=2), axis=1) <= 2.0
    assert near.mean() > 0.6
    # and every keypoint of the fixed threshold is kept, in the same order, with the same descriptor
    assert [k.pt for k in floored_kps[: len(fixed)]] == [k.pt for k in fixed]


def test_threshold_floor_leaves_an_image_that_fills_the_budget_unchanged() -> None:
    img = skimage.data.camera()
    k0, d0 = Surf(max_keypoints=300).detect_and_compute(img)
    k1, d1 = Surf(max_keypoints=300, min_hessian_threshold=1.0).detect_and_compute(img)
    assert len(k0) == 300
    assert [(k.pt, k.size, k.response) for k in k0] == [(k.pt, k.size, k.response) for k in k1]
    assert np.array_equal(d0, d1)


@pytest.mark.parametrize("floor", [-1.0, 150.0, float("nan")])
def test_threshold_floor_must_lie_below_the_threshold(floor: float) -> None:
    with pytest.raises(ValueError, match="min_hessian_threshold"):
        Surf(hessian_threshold=100.0, min_hessian_threshold=floor)
