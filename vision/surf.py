"""SURF (Speeded-Up Robust Features, Bay et al. 2008) in vectorised numpy.

OpenCV's wheels exclude SURF, so this is our own implementation with OpenCV-compatible
parameters and outputs: keypoints are :class:`cv2.KeyPoint` (``size`` = box filter size,
``response`` = Hessian determinant, ``class_id`` = Laplacian sign, ``angle`` in degrees) and
descriptors are float32 rows matched with L2, so ``cv2.BFMatcher(cv2.NORM_L2)`` and FLANN work.

Pipeline: integral image -> Fast-Hessian box filters per octave/layer -> strict 3x3x3 maxima ->
one Newton step in (x, y, scale) -> orientation from Haar responses (sliding 60 degree window)
-> 4x4 x (sum dx, sum dy, sum |dx|, sum |dy|) descriptor. See ``_surf_hessian`` and
``_surf_descriptor``; constants are in ``/work/shared/specs/surf.md``.

Deliberate, measured departures from OpenCV's implementation (details where they live):

* lobe geometry of the 21/27/33 filters follows Bay et al.'s ``l0 = size / 3`` layout rather
  than OpenCV's rounding of the 9x9 pattern (``_surf_hessian.BoxFilter``);
* Haar wavelets are evaluated at sub-pixel positions (bilinear integral image) instead of
  snapping samples to pixels, and the orientation wavelets have side 2s instead of 4s
  (``_surf_descriptor``);
* keypoint sizes are not rounded to integers after interpolation.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from vision._surf_descriptor import descriptors, orientations
from vision._surf_hessian import Extrema, fast_hessian, integral_image

__all__ = ["Surf", "as_gray_u8", "check_mask"]


def as_gray_u8(image: np.ndarray, name: str = "image") -> np.ndarray:
    """Validate an 8-bit image and return it as a contiguous ``(H, W)`` uint8 grey image.

    Args:
        image: ``(H, W)`` grey, ``(H, W, 1)``, ``(H, W, 3)`` BGR or ``(H, W, 4)`` BGRA, uint8.
        name: what to call the argument in error messages.

    Raises:
        ValueError: not a numpy array, not uint8, wrong number of dimensions or channels, or empty.
    """
    if not isinstance(image, np.ndarray):
        raise ValueError(f"{name} must be a numpy uint8 array, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise ValueError(f"{name} must be uint8, got dtype {image.dtype} with shape {image.shape}")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 3 and image.shape[2] in (3, 4):
        code = cv2.COLOR_BGR2GRAY if image.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        image = cv2.cvtColor(np.ascontiguousarray(image), code)
    if image.ndim != 2:
        raise ValueError(f"{name} must be (H, W) grey or (H, W, 3) BGR, got shape {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError(f"{name} is empty, got shape {image.shape}")
    return np.ascontiguousarray(image)


def check_mask(mask: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray | None:
    """Validate an optional detection mask: ``(H, W)`` uint8 or bool matching the image."""
    if mask is None:
        return None
    if not isinstance(mask, np.ndarray) or mask.dtype not in (np.uint8, np.bool_):
        what = getattr(mask, "dtype", type(mask).__name__)
        raise ValueError(f"mask must be a uint8 or bool numpy array, got {what}")
    if mask.shape != shape:
        raise ValueError(f"mask shape {mask.shape} does not match image shape {shape}")
    return mask


def _f32(a: np.ndarray) -> np.ndarray:
    """Round to float32 precision (what cv2.KeyPoint keeps), computing on in float64."""
    return a.astype(np.float32).astype(np.float64)


class Surf:
    """SURF detector and descriptor with OpenCV's parameters and Feature2D-like methods.

    Args:
        hessian_threshold: minimum box-filter Hessian determinant, in grey levels squared of
            the uint8 image (the units of OpenCV's ``hessianThreshold``; default 100).
        n_octaves: octaves; octave ``o`` uses filters ``(9 + 6 l) << o``, sampled every ``2**o``.
        n_octave_layers: layers searched for maxima per octave (``+2`` filters are evaluated).
        extended: 128-value descriptors instead of 64.
        upright: skip orientation (U-SURF); keypoint angles are 0 and the descriptor is
            computed on the image axes, which is faster and more distinctive when the camera
            does not roll much.
        max_keypoints: keep only the strongest this many keypoints (by response); None keeps all.
        min_hessian_threshold: with ``max_keypoints``, an image where fewer than ``max_keypoints``
            keypoints pass ``hessian_threshold`` is searched again down to this threshold, and the
            strongest ``max_keypoints`` of that search are kept (None: never). The determinant goes
            as the square of the image's contrast, so a fixed threshold tuned on clear daylight
            leaves a low-contrast image (1.2 km fog: 20-60 keypoints on the runway's references and
            frames, against 400 in clear weather) with too few features to match; the floor fills the
            keypoint budget with the strongest features the image has. An image that fills it at
            ``hessian_threshold`` gets exactly the keypoints it got without a floor (the second
            search runs only when the first comes short, and its strongest ``max_keypoints`` then
            include every keypoint of the first).

    Detection is deterministic: the same image gives identical keypoints and descriptors.
    """

    def __init__(
        self,
        hessian_threshold: float = 100.0,
        n_octaves: int = 4,
        n_octave_layers: int = 3,
        extended: bool = False,
        upright: bool = False,
        max_keypoints: int | None = None,
        min_hessian_threshold: float | None = None,
    ) -> None:
        if not np.isfinite(hessian_threshold) or hessian_threshold < 0:
            raise ValueError(f"hessian_threshold must be finite and >= 0, got {hessian_threshold}")
        if int(n_octaves) != n_octaves or n_octaves < 1:
            raise ValueError(f"n_octaves must be an integer >= 1, got {n_octaves}")
        if int(n_octave_layers) != n_octave_layers or n_octave_layers < 1:
            raise ValueError(f"n_octave_layers must be an integer >= 1, got {n_octave_layers}")
        if max_keypoints is not None and (int(max_keypoints) != max_keypoints or max_keypoints < 1):
            raise ValueError(f"max_keypoints must be None or an integer >= 1, got {max_keypoints}")
        if min_hessian_threshold is not None and not (
                np.isfinite(min_hessian_threshold) and 0 <= min_hessian_threshold <= hessian_threshold):
            raise ValueError(f"min_hessian_threshold must be None or in [0, hessian_threshold "
                             f"{hessian_threshold}], got {min_hessian_threshold}")
        self.hessian_threshold = float(hessian_threshold)
        self.min_hessian_threshold = None if min_hessian_threshold is None else float(min_hessian_threshold)
        self.n_octaves = int(n_octaves)
        self.n_octave_layers = int(n_octave_layers)
        self.extended = bool(extended)
        self.upright = bool(upright)
        self.max_keypoints = None if max_keypoints is None else int(max_keypoints)

    def __repr__(self) -> str:
        return (
            f"Surf(hessian_threshold={self.hessian_threshold}, n_octaves={self.n_octaves}, "
            f"n_octave_layers={self.n_octave_layers}, extended={self.extended}, "
            f"upright={self.upright}, max_keypoints={self.max_keypoints}, "
            f"min_hessian_threshold={self.min_hessian_threshold})"
        )

    def descriptor_size(self) -> int:
        """Number of float32 values per descriptor (64 or 128)."""
        return 128 if self.extended else 64

    # -- detection ----------------------------------------------------------------------------

    def _detect_arrays(self, ii: np.ndarray, mask: np.ndarray | None) -> Extrema:
        """Extrema sorted by decreasing response, masked and capped (searched again down to
        ``min_hessian_threshold`` when too few pass ``hessian_threshold``)."""
        out = self._extrema_at(ii, mask, self.hessian_threshold)
        floor = self.min_hessian_threshold
        if (floor is not None and self.max_keypoints is not None and floor < self.hessian_threshold
                and len(out.x) < self.max_keypoints):
            out = self._extrema_at(ii, mask, floor)
        return out

    def _extrema_at(self, ii: np.ndarray, mask: np.ndarray | None, threshold: float) -> Extrema:
        ext = fast_hessian(ii, threshold, self.n_octaves, self.n_octave_layers)
        keep = np.ones(len(ext.x), dtype=bool)
        if mask is not None and keep.size:
            h, w = mask.shape
            cx = np.clip(np.rint(ext.x).astype(np.int64), 0, w - 1)
            cy = np.clip(np.rint(ext.y).astype(np.int64), 0, h - 1)
            keep &= mask[cy, cx] != 0  # the keypoint centre must lie in the mask
        # Stable sort on (-response, y, x) so equal responses still order deterministically.
        idx = np.flatnonzero(keep)
        order = idx[np.lexsort((ext.x[idx], ext.y[idx], -ext.response[idx]))]
        if self.max_keypoints is not None:
            order = order[: self.max_keypoints]
        # cv2.KeyPoint stores float32: describe exactly the keypoints we hand out, so that
        # compute(gray, keypoints) reproduces detect_and_compute's descriptors bit for bit.
        return Extrema(
            *(_f32(ext.x[order]), _f32(ext.y[order]), _f32(ext.size[order])),
            *(ext.response[order], ext.laplacian[order], ext.octave[order]),
        )

    def detect(self, gray: np.ndarray, mask: np.ndarray | None = None) -> list[cv2.KeyPoint]:
        """Detect keypoints (with orientation unless upright).

        Args:
            gray: ``(H, W)`` uint8 grey or ``(H, W, 3)`` uint8 BGR.
            mask: optional ``(H, W)`` uint8/bool; keypoints whose centre is 0 there are dropped.

        Returns:
            keypoints sorted by decreasing response.
        """
        gray = as_gray_u8(gray)
        mask = check_mask(mask, gray.shape)
        ii = integral_image(gray)
        ext = self._detect_arrays(ii, mask)
        return self._keypoints(ext, self._angles(ii, ext.x, ext.y, ext.size))

    def compute(
        self, gray: np.ndarray, keypoints: Sequence[cv2.KeyPoint]
    ) -> tuple[list[cv2.KeyPoint], np.ndarray]:
        """Descriptors for given keypoints (like OpenCV's ``Feature2D.compute``).

        A keypoint's ``angle`` is used when it is >= 0; a keypoint with ``angle < 0`` (OpenCV's
        "not set") gets its orientation computed. In upright mode angles are forced to 0.

        Args:
            gray: ``(H, W)`` uint8 grey or ``(H, W, 3)`` uint8 BGR.
            keypoints: N keypoints with ``size`` > 0 (SURF filter size in pixels).

        Returns:
            ``(keypoints, descriptors)``: N new keypoints carrying the angles used and an
            ``(N, 64|128)`` float32 array, rows unit-norm.
        """
        gray = as_gray_u8(gray)
        ii = integral_image(gray).astype(np.float64)
        kps = list(keypoints)
        x = np.array([k.pt[0] for k in kps], dtype=np.float64)
        y = np.array([k.pt[1] for k in kps], dtype=np.float64)
        size = np.array([k.size for k in kps], dtype=np.float64)
        if np.any(~(size > 0)):
            raise ValueError("every keypoint needs size > 0 (the SURF filter size in pixels)")
        angle = np.array([k.angle for k in kps], dtype=np.float64)
        if self.upright:
            angle[:] = 0.0
        elif np.any(angle < 0):
            unset = angle < 0
            angle[unset] = _f32(orientations(ii, x[unset], y[unset], size[unset]))
        out = [
            cv2.KeyPoint(k.pt[0], k.pt[1], k.size, float(a), k.response, k.octave, k.class_id)
            for k, a in zip(kps, angle, strict=True)
        ]
        return out, descriptors(ii, x, y, size, None if self.upright else angle, self.extended)

    def detect_and_compute(
        self, gray: np.ndarray, mask: np.ndarray | None = None
    ) -> tuple[list[cv2.KeyPoint], np.ndarray]:
        """Detect keypoints and compute their descriptors in one pass over the integral image.

        Args:
            gray: ``(H, W)`` uint8 grey or ``(H, W, 3)`` uint8 BGR.
            mask: optional ``(H, W)`` uint8/bool; keypoints whose centre is 0 there are dropped.

        Returns:
            ``(keypoints, descriptors)``: N keypoints sorted by decreasing response and an
            ``(N, 64|128)`` float32 array (``(0, 64|128)`` when nothing is found).
        """
        gray = as_gray_u8(gray)
        mask = check_mask(mask, gray.shape)
        ii = integral_image(gray)
        ext = self._detect_arrays(ii, mask)
        iif = ii.astype(np.float64)  # one conversion shared by orientation and descriptor
        angle = self._angles(iif, ext.x, ext.y, ext.size)
        desc = descriptors(
            iif, ext.x, ext.y, ext.size, None if self.upright else angle, self.extended
        )
        return self._keypoints(ext, angle), desc

    # OpenCV spelling, so a Surf can stand in where code calls Feature2D methods.
    detectAndCompute = detect_and_compute  # noqa: N815

    # -- helpers ------------------------------------------------------------------------------

    def _angles(self, ii: np.ndarray, x: np.ndarray, y: np.ndarray, size: np.ndarray) -> np.ndarray:
        if self.upright:
            return np.zeros(len(x))
        return _f32(orientations(ii, x, y, size))

    @staticmethod
    def _keypoints(ext: Extrema, angle: np.ndarray) -> list[cv2.KeyPoint]:
        return [
            cv2.KeyPoint(float(x), float(y), float(s), float(a), float(r), int(o), int(c))
            for x, y, s, a, r, o, c in zip(
                ext.x, ext.y, ext.size, angle, ext.response, ext.octave, ext.laplacian, strict=True
            )
        ]
