"""Reference bank: 10-15 images of one runway with the runway polygon marked, features cached.

Features are computed once per image with a named detector (:func:`vision.features.create_detector`)
at a working scale (the same one the frame is detected at, so keypoint scales agree and matching
stays cheap), and stored in image coordinates of the full-size reference. On disk a bank is a
folder::

    manifest.json   format version, detector name and parameters, work scale, meta, one entry
                    per reference: name, image shape, polygon, digest, keypoint count
    features.npz    per entry i: e{i}_kp (N, 7) float32 [x, y, size, angle, response, octave,
                    class_id] and e{i}_desc (N, D) descriptors (float32 or uint8)

Each entry's digest hashes the image pixels, the polygon, the detector, its parameters and the
work scale: :meth:`ReferenceBank.build` with ``cache_dir`` reuses exactly the entries whose digest
still matches and recomputes the rest.

A bank may carry a view mask (``mask.png`` beside the manifest: the frame's size, non-zero where
the outside world is seen, 0 on the airframe: a nose, a boom, a wiper's rest position). No feature
is detected on the airframe, in the references or in the live frame (:class:`vision.roi.RoiDetector`
applies the bank's mask), nor within :data:`MASK_MARGIN_PX` of it. Why: the airframe is fixed in
the camera, so its features match between any reference and any frame with no displacement; where
the world offers few features (1.2 km fog with CLAHE), those matches carried the homography and put
the runway where the reference had it (paper-tables-robust, EGFD 05: every re-detected RoI beyond
600 m missed the runway, their inliers on the nose's outline and shading).

A bank also fixes the contrast normalisation applied to the grey image before detection
(``contrast``: ``"none"`` or ``"clahe"``, see :func:`normalise_contrast`). It belongs to the bank, not
to the matcher, because descriptors only match when the reference and the live frame were
normalised the same way: :class:`vision.roi.RoiDetector` applies the bank's setting to each frame.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from vision.features import DETECTORS, Detector, create_detector
from vision.geometry import polygon_area
from vision.surf import as_gray_u8

__all__ = ["CONTRASTS", "DEFAULT_PARAMS", "MASK_MARGIN_PX", "BankError", "Reference", "ReferenceBank",
           "check_mask", "check_polygon", "fit_mask", "normalise_contrast"]

FORMAT_VERSION = 1
MANIFEST = "manifest.json"
FEATURES = "features.npz"
MASK = "mask.png"
# Keypoints closer than this to the airframe (working-scale px) are dropped too: SURF's smallest
# descriptor window is 20 x 1.2 px wide, so a keypoint within its half-width of the outline still
# describes the outline.
MASK_MARGIN_PX = 12

# Chosen for the re-detection budget (<= 120 ms at 1280x720 against 12 references, see
# bench/bench_vision.py): a few hundred strong keypoints per image are plenty for a homography.
# SURF's floor (min_hessian_threshold, vision.surf.Surf): an image with fewer than max_keypoints
# keypoints above the threshold keeps the strongest down to 10. Measured on the paper-tables
# approaches in 1.2 km fog (CLAHE on): at 100 alone the fog references held 20-60 keypoints and the
# frames 20-70 from 600 m out, no reference reached 15 homography inliers beyond ~450 m; with the
# floor both fill their 400 and the runway is found from 1,200 m. Clear-weather images fill 400
# above 100 and keep their keypoints.
DEFAULT_PARAMS: dict[str, dict[str, object]] = {
    "surf": {"hessian_threshold": 100.0, "upright": True, "max_keypoints": 400, "min_hessian_threshold": 10.0},
    "sift": {"nfeatures": 600},
    "orb": {"nfeatures": 1000},
}


# Contrast normalisation before detection. CLAHE (contrast-limited adaptive histogram equalisation)
# stretches each 8x8 tile of the grey image to its own histogram, with the clip limit bounding how
# much noise is amplified: in fog the runway keeps only a few grey levels of contrast and at night
# the scene sits in the bottom few levels, and both are lifted back into the range SURF's
# Hessian threshold was tuned for. Tiles are sized to the (work-scale) image, so the result does not
# depend on the frame size.
CONTRASTS = ("none", "clahe")
CLAHE_CLIP = 3.0
CLAHE_TILES = (8, 8)


def normalise_contrast(gray: np.ndarray, contrast: str) -> np.ndarray:
    """``gray`` (uint8 ``(H, W)``) with the named contrast normalisation applied (a new array for
    ``"clahe"``, the same one for ``"none"``)."""
    if contrast == "none":
        return gray
    if contrast == "clahe":
        return cv2.createCLAHE(clipLimit=CLAHE_CLIP, tileGridSize=CLAHE_TILES).apply(gray)
    raise ValueError(f"contrast must be one of {', '.join(CONTRASTS)}, got {contrast!r}")


class BankError(ValueError):
    """A reference bank that is empty, malformed or built differently from what was asked; the
    message names the path (or argument) and what is wrong."""


def check_polygon(polygon: np.ndarray, shape: tuple[int, int], what: str = "polygon") -> np.ndarray:
    """Validate a runway polygon: ``(4, 2)`` finite, convex, non-degenerate, overlapping the image.

    Returns it as float64. Order: near-left, near-right, far-right, far-left.
    """
    p = np.asarray(polygon, dtype=np.float64)
    if p.shape != (4, 2) or not np.all(np.isfinite(p)):
        raise BankError(f"{what} must be (4, 2) finite corners near-left, near-right, far-right, far-left; "
                        f"got shape {p.shape}")
    if not cv2.isContourConvex(p.astype(np.float32).reshape(-1, 1, 2)):
        raise BankError(f"{what} is not convex (corners must go near-left, near-right, far-right, far-left): "
                        f"{p.round(1).tolist()}")
    if polygon_area(p) < 4.0:
        raise BankError(f"{what} has area {polygon_area(p):.2f} px^2; it is degenerate")
    h, w = shape
    if p[:, 0].max() < 0 or p[:, 1].max() < 0 or p[:, 0].min() > w or p[:, 1].min() > h:
        raise BankError(f"{what} {p.round(1).tolist()} lies outside the {w}x{h} image")
    return p


def _canonical_params(name: str, params: Mapping[str, object] | None) -> dict[str, object]:
    base = dict(DEFAULT_PARAMS.get(name, {}))
    base.update(params or {})
    return json.loads(json.dumps(base, sort_keys=True))  # plain JSON types, stable order


def _digest(gray: np.ndarray, polygon: np.ndarray, detector: str, params: Mapping[str, object],
            work_scale: float, contrast: str = "none", mask: np.ndarray | None = None) -> str:
    h = hashlib.sha256()
    h.update(f"v{FORMAT_VERSION}|{detector}|{json.dumps(params, sort_keys=True)}|{work_scale!r}|".encode())
    if contrast != "none":  # banks without normalisation keep the digests they always had
        h.update(f"contrast={contrast}|".encode())
    if mask is not None:  # nor do banks without a mask
        h.update(f"mask={MASK_MARGIN_PX}|{mask.shape}|".encode())
        h.update(np.ascontiguousarray(mask).tobytes())
    h.update(f"{gray.shape}".encode())
    h.update(np.ascontiguousarray(gray).tobytes())
    h.update(np.asarray(polygon, dtype=np.float64).tobytes())
    return h.hexdigest()


def keypoints_to_array(kps: Sequence[cv2.KeyPoint], scale: float = 1.0) -> np.ndarray:
    """``(N, 7)`` float32 [x, y, size, angle, response, octave, class_id]; x, y, size divided by
    ``scale`` (keypoints found in an image resized by ``scale``)."""
    a = np.array([(k.pt[0], k.pt[1], k.size, k.angle, k.response, k.octave, k.class_id) for k in kps],
                 dtype=np.float64).reshape(-1, 7)
    if scale != 1.0:  # pixel centres stay on integers: p_full = (p_work + 0.5) / s - 0.5
        a[:, :2] = (a[:, :2] + 0.5) / scale - 0.5
        a[:, 2] /= scale
    return a.astype(np.float32)


def check_mask(mask: np.ndarray, what: str = "mask") -> np.ndarray:
    """A view mask as ``(H, W)`` uint8, 255 where the world is seen and 0 on the airframe
    (BankError naming ``what`` for anything else, or a mask that hides the whole view)."""
    m = np.asarray(mask)
    if m.ndim == 3 and m.shape[2] in (1, 3, 4):
        m = m[..., 0]
    if m.ndim != 2 or m.size == 0 or m.dtype not in (np.uint8, np.bool_):
        raise BankError(f"{what}: expected an (H, W) uint8 or bool image (non-zero where the world is seen), "
                        f"got {m.dtype} {m.shape}")
    keep = np.where(m != 0, 255, 0).astype(np.uint8)
    if not keep.any():
        raise BankError(f"{what}: every pixel is 0 (airframe); non-zero marks where the world is seen")
    return keep


def fit_mask(mask: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``mask`` (uint8, see :func:`check_mask`) resized to an image of ``shape`` (nearest pixel)."""
    if mask.shape[:2] == tuple(shape[:2]):
        return mask
    return cv2.resize(mask, (int(shape[1]), int(shape[0])), interpolation=cv2.INTER_NEAREST)


@functools.lru_cache(maxsize=8)
def _work_masks(mask_bytes: bytes, mask_shape: tuple[int, int], image_shape: tuple[int, int],
                work_size: tuple[int, int] | None) -> tuple[np.ndarray, np.ndarray]:
    """The view mask fitted to an image of ``image_shape`` and resized to ``work_size`` (None: no
    resize): ``(seen, keep)``, the bool pixels of the view and the uint8 keypoint mask eroded by
    :data:`MASK_MARGIN_PX`. Cached: a camera's mask is the same every frame (the erosion alone costs
    ~3 ms at 640x360)."""
    keep = fit_mask(np.frombuffer(mask_bytes, np.uint8).reshape(mask_shape), image_shape)
    if work_size is not None:
        keep = cv2.resize(keep, work_size, interpolation=cv2.INTER_NEAREST)
    seen = keep != 0
    if MASK_MARGIN_PX > 0:
        k = 2 * MASK_MARGIN_PX + 1  # the frame's border is not airframe: erode pads with the maximum
        keep = cv2.erode(keep, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    seen.flags.writeable = keep.flags.writeable = False
    return seen, keep


def _median_u8(gray: np.ndarray, seen: np.ndarray) -> int:
    """``np.uint8(np.median(gray[seen]))`` from a masked histogram (~5x faster): the two middle
    values' mean, rounded down."""
    hist = cv2.calcHist([gray], [0], seen.view(np.uint8), [256], [0, 256]).ravel()
    cum = np.cumsum(hist)
    n = int(cum[-1])
    lo, hi = np.searchsorted(cum, [(n - 1) // 2 + 1, n // 2 + 1])
    return (int(lo) + int(hi)) // 2


def detect_features(detector: Detector, image: np.ndarray, work_scale: float,
                    contrast: str = "none", mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Keypoint array ``(N, 7)`` (full-image coordinates) and descriptors ``(N, D)`` of an image,
    detected on a copy area-resized by ``work_scale`` and contrast-normalised (``contrast``, after
    the resize: the tiles then cover the same part of the view at any frame size). ``mask``: a
    view mask (:func:`check_mask`, resized to the image if needed): its zeros are filled with the
    median grey of the rest before the normalisation, and no keypoint lies on them or within
    :data:`MASK_MARGIN_PX` working-scale pixels of them."""
    gray = as_gray_u8(image)
    work_size = None
    if work_scale != 1.0:
        work_size = (max(8, round(gray.shape[1] * work_scale)), max(8, round(gray.shape[0] * work_scale)))
    keep = None
    if mask is not None:
        seen, keep = _work_masks(mask.tobytes(), mask.shape, gray.shape, work_size)
    if work_size is not None:
        gray = cv2.resize(gray, work_size, interpolation=cv2.INTER_AREA)
    if keep is not None:
        # the airframe painted over with the view's median grey: CLAHE's tiles then stretch the view
        # alone, and descriptors whose window reaches the airframe see no outline (in 1.2 km fog:
        # 16 of 50 frames found instead of 11, median best inliers 10 instead of 7)
        gray = np.where(seen, gray, np.uint8(_median_u8(gray, seen)))
    gray = normalise_contrast(gray, contrast)
    kps, desc = detector.detect_and_compute(gray, keep)
    return keypoints_to_array(kps, work_scale), desc


@dataclass(frozen=True)
class Reference:
    """One reference image's cached features.

    ``keypoints`` ``(N, 7)`` float32 (see :func:`keypoints_to_array`); ``descriptors`` ``(N, D)``;
    ``polygon`` ``(4, 2)`` float64; ``shape`` the image's ``(H, W)``."""

    name: str
    shape: tuple[int, int]
    polygon: np.ndarray
    keypoints: np.ndarray
    descriptors: np.ndarray
    digest: str

    @property
    def points(self) -> np.ndarray:
        """``(N, 2)`` float32 keypoint positions."""
        return self.keypoints[:, :2]


@dataclass
class ReferenceBank:
    """Reference images of one runway with features from one detector configuration."""

    detector_name: str
    detector_params: dict[str, object]
    work_scale: float
    references: list[Reference] = field(default_factory=list)
    meta: dict[str, object] = field(default_factory=dict)
    contrast: str = "none"
    mask: np.ndarray | None = field(default=None, repr=False, compare=False)  # the view mask (module docstring)
    _detector: Detector | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.detector_name not in DETECTORS:
            raise BankError(f"unknown detector {self.detector_name!r}; choose one of {sorted(DETECTORS)}")
        if not (isinstance(self.work_scale, (int, float)) and 0 < self.work_scale <= 1):
            raise BankError(f"work_scale must be in (0, 1], got {self.work_scale!r}")
        self.work_scale = float(self.work_scale)
        if self.contrast not in CONTRASTS:
            raise BankError(f"contrast must be one of {', '.join(CONTRASTS)}, got {self.contrast!r}")
        self.detector_params = _canonical_params(self.detector_name, self.detector_params)
        if self.mask is not None:
            self.mask = check_mask(self.mask, "bank mask")

    def __len__(self) -> int:
        return len(self.references)

    @property
    def detector(self) -> Detector:
        """The detector the bank's features were made with (created once)."""
        if self._detector is None:
            self._detector = create_detector(self.detector_name, **self.detector_params)
        return self._detector

    # ------------------------------------------------------------ building

    @classmethod
    def build(
        cls,
        images: Sequence[np.ndarray],
        polygons: Sequence[np.ndarray],
        detector: str = "surf",
        params: Mapping[str, object] | None = None,
        work_scale: float = 0.5,
        names: Sequence[str] | None = None,
        meta: Mapping[str, object] | None = None,
        cache_dir: str | Path | None = None,
        contrast: str = "none",
        mask: np.ndarray | None = None,
    ) -> ReferenceBank:
        """Compute (or reuse from ``cache_dir``) features of every reference image.

        Args:
            images: uint8 ``(H, W)`` grey or ``(H, W, 3)`` BGR images of the runway.
            polygons: one ``(4, 2)`` runway polygon per image (near-left, near-right, far-right,
                far-left).
            detector: ``"surf"``, ``"sift"`` or ``"orb"``; ``params`` override :data:`DEFAULT_PARAMS`.
            work_scale: resize factor for detection, in (0, 1].
            names: one name per image (default ``ref00`` ...); meta: free JSON-able information
                (airport, runway, source of the images).
            cache_dir: a bank folder; entries whose digest matches are loaded instead of recomputed,
                and the result is saved there.
            contrast: normalisation before detection, ``"none"`` or ``"clahe"`` (the live frame gets
                the same).
            mask: the camera's view mask (module docstring), applied to every reference (resized
                to one of another size) and, by the RoI detector, to every frame.

        Raises:
            BankError: no images, counts differ, a bad polygon, or a bad detector/parameters.
        """
        if len(images) == 0:
            raise BankError("build: no reference images given; a bank needs at least one (10-15 recommended)")
        if len(polygons) != len(images):
            raise BankError(f"build: {len(images)} images but {len(polygons)} polygons; give one polygon per image")
        if names is not None and len(names) != len(images):
            raise BankError(f"build: {len(images)} images but {len(names)} names")
        bank = cls(detector, dict(params or {}), work_scale, meta=dict(meta or {}), contrast=contrast, mask=mask)
        try:
            bank.detector  # noqa: B018 -- fail now on bad parameters, naming the detector
        except ValueError as exc:
            raise BankError(f"build: {exc}") from exc
        cached: dict[str, Reference] = {}
        if cache_dir is not None and (Path(cache_dir) / MANIFEST).exists():
            try:
                old = cls.load(cache_dir)
                cached = {r.digest: r for r in old.references}
            except BankError:
                cached = {}  # a broken or different cache is rebuilt, not trusted
        for i, img in enumerate(images):
            bank._add(img, polygons[i], names[i] if names is not None else f"ref{i:02d}", cached)
        if cache_dir is not None:
            bank.save(cache_dir)
        return bank

    def add(self, image: np.ndarray, polygon: np.ndarray, name: str | None = None) -> Reference:
        """Add one reference image (features computed now) and return it."""
        return self._add(image, polygon, name or f"ref{len(self.references):02d}", {})

    def _add(self, image: np.ndarray, polygon: np.ndarray, name: str, cached: Mapping[str, Reference]) -> Reference:
        where = f"reference {name!r}"
        try:
            gray = as_gray_u8(image, where)
        except ValueError as exc:
            raise BankError(str(exc)) from exc
        poly = check_polygon(polygon, gray.shape, f"{where} polygon")
        mask = None if self.mask is None else fit_mask(self.mask, gray.shape)
        digest = _digest(gray, poly, self.detector_name, self.detector_params, self.work_scale, self.contrast, mask)
        if digest in cached:
            ref = cached[digest]
            ref = Reference(name, ref.shape, ref.polygon, ref.keypoints, ref.descriptors, digest)
        else:
            kp, desc = detect_features(self.detector, gray, self.work_scale, self.contrast, mask)
            ref = Reference(name, (int(gray.shape[0]), int(gray.shape[1])), poly, kp, desc, digest)
        if len(ref.keypoints) < 8:
            raise BankError(f"{where}: only {len(ref.keypoints)} keypoints with {self.detector_name} "
                            f"{self.detector_params}; a homography needs many more (textureless image?)")
        self.references.append(ref)
        return ref

    # ------------------------------------------------------------ disk

    def save(self, directory: str | Path) -> Path:
        """Write ``manifest.json`` and ``features.npz`` into ``directory`` (created)."""
        if not self.references:
            raise BankError(f"save: the bank is empty; nothing to write to {directory}")
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, np.ndarray] = {}
        entries = []
        for i, r in enumerate(self.references):
            arrays[f"e{i}_kp"] = r.keypoints
            arrays[f"e{i}_desc"] = r.descriptors
            entries.append({"name": r.name, "shape": list(r.shape), "polygon": r.polygon.tolist(),
                            "digest": r.digest, "n_keypoints": int(len(r.keypoints))})
        manifest = {"format_version": FORMAT_VERSION, "detector": self.detector_name,
                    "params": self.detector_params, "work_scale": self.work_scale,
                    "descriptor_size": int(self.references[0].descriptors.shape[1]),
                    "meta": self.meta, "entries": entries}
        if self.contrast != "none":  # absent means "none": banks saved before the option still load
            manifest["contrast"] = self.contrast
        if self.mask is not None:
            manifest["mask"] = MASK
            tmp_mask = d / (MASK + ".tmp.png")
            if not cv2.imwrite(str(tmp_mask), self.mask):
                raise OSError(f"could not write {tmp_mask}")
            tmp_mask.replace(d / MASK)
        tmp = d / (FEATURES + ".tmp.npz")
        np.savez(tmp, **arrays)
        tmp.replace(d / FEATURES)  # the manifest is written last: a half-written bank has none
        (d / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
        return d

    @classmethod
    def load(
        cls,
        directory: str | Path,
        detector: str | None = None,
        params: Mapping[str, object] | None = None,
        work_scale: float | None = None,
        contrast: str | None = None,
    ) -> ReferenceBank:
        """Read a bank folder, checking it is complete and, if given, built as expected.

        Raises:
            BankError: folder or files missing, unreadable or inconsistent (naming the path and the
                entry), an empty bank, or a detector / parameters / work scale other than asked.
        """
        d = Path(directory)
        mpath, fpath = d / MANIFEST, d / FEATURES
        if not d.is_dir():
            raise BankError(f"reference bank {d} does not exist or is not a folder")
        if not mpath.exists():
            raise BankError(f"reference bank {d} has no {MANIFEST}: not a bank, or saving was interrupted")
        try:
            m = json.loads(mpath.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise BankError(f"{mpath}: unreadable manifest ({exc})") from exc
        for key in ("format_version", "detector", "params", "work_scale", "entries"):
            if key not in m:
                raise BankError(f"{mpath}: manifest lacks {key!r}")
        if m["format_version"] != FORMAT_VERSION:
            raise BankError(f"{mpath}: format_version {m['format_version']}, this code reads {FORMAT_VERSION}; "
                            "rebuild the bank")
        if not m["entries"]:
            raise BankError(f"reference bank {d} is empty (0 entries in {MANIFEST}); add 10-15 reference images")
        mask = None
        if m.get("mask") is not None:
            mask_path = d / str(m["mask"])
            mask = cv2.imread(str(mask_path), cv2.IMREAD_GRAYSCALE) if mask_path.is_file() else None
            if mask is None:
                raise BankError(f"{mpath}: names the view mask {m['mask']!r}, but {mask_path} is missing or unreadable")
        try:
            bank = cls(m["detector"], m["params"], m["work_scale"], meta=m.get("meta", {}),
                       contrast=m.get("contrast", "none"), mask=mask)
        except BankError as exc:
            raise BankError(f"{mpath}: {exc}") from exc
        _check_expected(bank, d, detector, params, work_scale)
        if contrast is not None and contrast != bank.contrast:
            raise BankError(f"reference bank {d} was built with contrast {bank.contrast!r}, asked for {contrast!r}; "
                            "rebuild it")
        if not fpath.exists():
            raise BankError(f"reference bank {d} has a manifest but no {FEATURES}")
        try:
            npz = np.load(fpath, allow_pickle=False)
            arrays = {k: npz[k] for k in npz.files}
        except Exception as exc:  # zip/format errors come in many types; all mean the same here
            raise BankError(f"{fpath}: unreadable features ({exc})") from exc
        dsize = m.get("descriptor_size")
        for i, e in enumerate(m["entries"]):
            kp, desc = arrays.get(f"e{i}_kp"), arrays.get(f"e{i}_desc")
            name = e.get("name", f"#{i}")
            if kp is None or desc is None:
                raise BankError(f"{fpath}: entry {i} ({name!r}) missing from the features file: "
                                f"it does not match {MANIFEST} ({len(m['entries'])} entries)")
            if kp.ndim != 2 or kp.shape[1] != 7 or desc.ndim != 2 or len(desc) != len(kp):
                raise BankError(f"{fpath}: entry {i} ({name!r}) has keypoints {kp.shape} and descriptors "
                                f"{desc.shape}; expected (N, 7) and (N, D)")
            if len(kp) != e.get("n_keypoints", len(kp)) or (dsize is not None and desc.shape[1] != dsize):
                raise BankError(f"{fpath}: entry {i} ({name!r}) has {len(kp)} keypoints x {desc.shape[1]} "
                                f"but {MANIFEST} says {e.get('n_keypoints')} x {dsize}: files do not belong together")
            shape = tuple(int(s) for s in e["shape"])
            poly = check_polygon(np.asarray(e["polygon"]), shape, f"{mpath}: entry {i} ({name!r}) polygon")
            bank.references.append(Reference(name, shape, poly, kp, desc, str(e["digest"])))
        want = bank.detector.descriptor_size
        got = bank.references[0].descriptors.shape[1]
        if got != want:
            raise BankError(f"{fpath}: descriptors are {got} wide but {bank.detector_name} "
                            f"{bank.detector_params} makes {want}")
        return bank


def _check_expected(bank: ReferenceBank, d: Path, detector: str | None, params: Mapping[str, object] | None,
                    work_scale: float | None) -> None:
    if detector is not None and detector != bank.detector_name:
        raise BankError(f"reference bank {d} was built with detector {bank.detector_name!r}, "
                        f"but {detector!r} was asked for; rebuild it with {detector!r}")
    if params is not None:
        want = _canonical_params(bank.detector_name, params)
        if want != bank.detector_params:
            diff = sorted(k for k in set(want) | set(bank.detector_params)
                          if want.get(k) != bank.detector_params.get(k))
            raise BankError(f"reference bank {d} was built with {bank.detector_name} parameters "
                            f"{bank.detector_params}, asked for {want} (differ in {diff}); rebuild it")
    if work_scale is not None and not math.isclose(work_scale, bank.work_scale):
        raise BankError(f"reference bank {d} was built at work_scale {bank.work_scale}, asked for {work_scale}")
