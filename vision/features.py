"""Pick a feature detector by name: our SURF (default) or OpenCV's SIFT / ORB.

Every detector exposes the same ``detect_and_compute(gray, mask) -> (keypoints, descriptors)``
and says which norm its descriptors are matched with, so the runway pipeline can switch
detector from configuration without caring which one it got::

    det = create_detector("surf", hessian_threshold=400, upright=True)
    kps, desc = det.detect_and_compute(gray, None)
    matcher = det.matcher()  # cv2.BFMatcher with the right norm
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np

from vision.surf import Surf, as_gray_u8, check_mask

__all__ = ["DETECTORS", "Detector", "create_detector"]


@dataclass(frozen=True)
class Detector:
    """A named feature detector with one common interface.

    Attributes:
        name: ``"surf"``, ``"sift"`` or ``"orb"``.
        norm: ``cv2.NORM_L2`` (float descriptors) or ``cv2.NORM_HAMMING`` (binary, ORB).
        descriptor_size: values (float32) or bytes (uint8) per descriptor row.
        impl: the underlying object (our :class:`~vision.surf.Surf` or a ``cv2.Feature2D``).
    """

    name: str
    norm: int
    descriptor_size: int
    impl: object = field(repr=False)
    _run: Callable[[np.ndarray, np.ndarray | None], tuple] = field(repr=False, compare=False)

    def detect_and_compute(
        self, gray: np.ndarray, mask: np.ndarray | None = None
    ) -> tuple[list[cv2.KeyPoint], np.ndarray]:
        """Keypoints and descriptors of an image.

        Args:
            gray: ``(H, W)`` uint8 grey or ``(H, W, 3)`` uint8 BGR.
            mask: optional ``(H, W)`` uint8/bool region to detect in.

        Returns:
            ``(keypoints, descriptors)``; descriptors are ``(N, descriptor_size)`` float32
            (surf, sift) or uint8 (orb), and ``(0, descriptor_size)`` when nothing is found
            (OpenCV itself returns None there).
        """
        gray = as_gray_u8(gray)
        mask = check_mask(mask, gray.shape)
        return self._run(gray, mask)

    def matcher(self, cross_check: bool = False) -> cv2.BFMatcher:
        """A brute-force matcher with this detector's norm."""
        return cv2.BFMatcher(self.norm, crossCheck=cross_check)


def _opencv_runner(impl: cv2.Feature2D, dtype: type, dim: int) -> Callable:
    def run(gray: np.ndarray, mask: np.ndarray | None) -> tuple[list[cv2.KeyPoint], np.ndarray]:
        m = None if mask is None else (mask != 0).astype(np.uint8)
        kps, desc = impl.detectAndCompute(gray, m)
        if desc is None:
            desc = np.zeros((0, dim), dtype=dtype)
        return list(kps), desc

    return run


def _surf(**params: object) -> Detector:
    impl = Surf(**params)  # type: ignore[arg-type]
    return Detector("surf", cv2.NORM_L2, impl.descriptor_size(), impl, impl.detect_and_compute)


def _sift(**params: object) -> Detector:
    impl = cv2.SIFT_create(**params)
    return Detector("sift", cv2.NORM_L2, 128, impl, _opencv_runner(impl, np.float32, 128))


def _orb(**params: object) -> Detector:
    impl = cv2.ORB_create(**params)
    return Detector("orb", cv2.NORM_HAMMING, 32, impl, _opencv_runner(impl, np.uint8, 32))


DETECTORS: dict[str, Callable[..., Detector]] = {"surf": _surf, "sift": _sift, "orb": _orb}


def create_detector(name: str = "surf", **params: object) -> Detector:
    """Create a detector by name.

    Args:
        name: ``"surf"`` (ours, :class:`~vision.surf.Surf` keyword arguments such as
            ``hessian_threshold``), ``"sift"`` (``cv2.SIFT_create`` arguments, e.g.
            ``nfeatures``) or ``"orb"`` (``cv2.ORB_create`` arguments).
        **params: passed to the constructor.

    Raises:
        ValueError: unknown name (the message lists the choices) or bad parameters.
    """
    key = name.lower() if isinstance(name, str) else name
    if key not in DETECTORS:
        raise ValueError(f"unknown detector {name!r}; choose one of {sorted(DETECTORS)}")
    try:
        return DETECTORS[key](**params)
    except (TypeError, cv2.error) as exc:  # e.g. a misspelled keyword: say which detector
        raise ValueError(f"bad parameters for detector {name!r}: {exc}") from exc
