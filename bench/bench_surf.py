"""SURF (ours) vs OpenCV's SIFT, and the re-detection frame budget, on one core.

Run with ``.venv/bin/python -m bench surf``. Images are real photographs shipped with
scikit-image: ``camera`` at 512x512, and ``astronaut`` resized to a 1280x720 "frame" (and
area-downsampled to 640x360, the working resolution).

The re-detection frame is what the landing pipeline does when it has lost the runway: detect
on the frame, match against 12 cached reference images (BFMatcher L2, k=2, ratio 0.75), take
the reference with most matches and fit a RANSAC homography. The frame is 1280x720; with a
working resolution of 640x360 the area-downsampling is part of the timed work.
"""

from __future__ import annotations

import cv2
import numpy as np
import skimage.data

from bench.common import Figure, median_time, pin_one_core
from vision.surf import Surf

BUDGET_MS = 120.0
N_REFERENCES = 12


def _images() -> dict[str, np.ndarray]:
    frame = cv2.cvtColor(skimage.data.astronaut(), cv2.COLOR_RGB2GRAY)
    frame = cv2.resize(frame, (1280, 720), interpolation=cv2.INTER_CUBIC)
    return {
        "512x512": skimage.data.camera(),
        "640x360": cv2.resize(frame, (640, 360), interpolation=cv2.INTER_AREA),
        "1280x720": frame,
    }


def _references(frame: np.ndarray, n: int) -> list[np.ndarray]:
    """``n`` views of the frame under mild, different homographies (seeded)."""
    rng = np.random.default_rng(0)
    h, w = frame.shape
    src = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    refs = []
    for _ in range(n):
        dst = src + rng.uniform(-0.06, 0.06, size=(4, 2)).astype(np.float32) * [w, h]
        hom = cv2.getPerspectiveTransform(src, dst.astype(np.float32))
        refs.append(cv2.warpPerspective(frame, hom, (w, h), flags=cv2.INTER_LINEAR))
    return refs


def _redetect(
    surf: Surf, frame: np.ndarray, work: tuple[int, int] | None, refs: list[np.ndarray]
) -> tuple[float, int, int]:
    """Median time of one re-detection frame (s), keypoints on the frame, inliers found."""
    ref_desc = []
    ref_pts = []
    for r in refs:
        img = r if work is None else cv2.resize(r, work, interpolation=cv2.INTER_AREA)
        k, d = surf.detect_and_compute(img)
        ref_desc.append(d)
        ref_pts.append(np.float32([p.pt for p in k]))
    matcher = cv2.BFMatcher(cv2.NORM_L2)
    result = {}

    def once() -> None:
        img = frame if work is None else cv2.resize(frame, work, interpolation=cv2.INTER_AREA)
        kps, desc = surf.detect_and_compute(img)
        best: list = []
        best_ref = 0
        for i, d in enumerate(ref_desc):
            pairs = matcher.knnMatch(desc, d, k=2)
            good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < 0.75 * p[1].distance]
            if len(good) > len(best):
                best, best_ref = good, i
        inliers = 0
        if len(best) >= 4:
            a = np.float32([kps[m.queryIdx].pt for m in best])
            b = ref_pts[best_ref][[m.trainIdx for m in best]]
            _, mask = cv2.findHomography(a, b, cv2.RANSAC, 3.0)
            inliers = int(mask.sum()) if mask is not None else 0
        result["n"], result["inliers"] = len(kps), inliers

    t = median_time(once, repeat=5, warmup=1)
    return t, result["n"], result["inliers"]


def run() -> list[Figure]:
    cv2.setNumThreads(1)
    pin_one_core()
    figures: list[Figure] = []
    images = _images()
    sift = cv2.SIFT_create()
    for res, img in images.items():
        for label, surf in (("default", Surf()), ("upright", Surf(upright=True))):
            t = median_time(lambda s=surf, im=img: s.detect_and_compute(im), repeat=3, warmup=1)
            n = len(surf.detect(img))
            figures.append(Figure(f"surf {label} detect+describe {res}", t * 1e3, "ms"))
            figures.append(Figure(f"surf {label} keypoints {res}", n, "count"))
        t = median_time(lambda im=img: sift.detectAndCompute(im, None), repeat=3, warmup=1)
        figures.append(Figure(f"sift detect+describe {res}", t * 1e3, "ms"))
        figures.append(Figure(f"sift keypoints {res}", len(sift.detect(img, None)), "count"))

    frame = images["1280x720"]
    refs = _references(frame, N_REFERENCES)
    configs = [
        ("full-res default max500", Surf(max_keypoints=500), None),
        ("640x360 default", Surf(), (640, 360)),
        ("640x360 default max500", Surf(max_keypoints=500), (640, 360)),
        ("640x360 upright thr400", Surf(hessian_threshold=400, upright=True), (640, 360)),
        ("640x360 upright max500", Surf(upright=True, max_keypoints=500), (640, 360)),
        ("640x360 upright max300", Surf(upright=True, max_keypoints=300), (640, 360)),
    ]
    for label, surf, work in configs:
        t, n, inliers = _redetect(surf, frame, work, refs)
        note = f"{n} frame keypoints, {inliers} RANSAC inliers on the best of {N_REFERENCES} refs"
        goal = f"<= {BUDGET_MS:.0f} ms"
        figures.append(Figure(f"redetect 1280x720 frame, {label}", t * 1e3, "ms", goal, note))
    return figures
