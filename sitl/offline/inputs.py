"""Reading what users give the vision tools: intrinsics files, RoIs (one box or polygon, or a
per-frame table), folders of stills, the Structured Forests model. Every error names the file or
option and what was expected."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import cv2
import numpy as np

from sitl.config.yamlio import load_yaml
from sitl.errors import InputError
from vision.io import IMAGE_EXTENSIONS
from vision.pipeline import roi_from_polygon
from vision.types import Intrinsics, Roi


def load_intrinsics(path: str | None, width: int, height: int, hfov_deg: float | None = None) -> Intrinsics:
    """Intrinsics from a JSON/YAML file, else from the horizontal field of view with the principal
    point at the centre. Size must match the frames. The file::

        K: [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]
        model: fisheye          # pinhole | brown (OpenCV k1 k2 p1 p2 [k3 ...]) | fisheye (Kannala-Brandt k1..k4)
        dist: [k1, k2, k3, k4]  # also D or dist_coeffs
        width: 320
        height: 240

    Without ``model``, all-zero (or no) coefficients mean pinhole and others Brown-Conrady, as
    OpenCV's calibration writes them; ``camera: {K, dist_coeffs}`` as ``render``'s truth JSON has it
    works too."""
    if path is None:
        try:
            return Intrinsics.from_fov(width, height, 60.0 if hfov_deg is None else hfov_deg)
        except ValueError as exc:
            raise InputError("--hfov", str(hfov_deg), str(exc)) from None
    p = Path(path)
    if not p.is_file():
        raise InputError(path, "", "intrinsics file not found")
    doc = load_yaml(p)  # JSON is YAML
    if isinstance(doc, dict) and isinstance(doc.get("camera"), dict) and "K" not in doc:
        doc = {**doc["camera"], "width": doc.get("width_px"), "height": doc.get("height_px")}
    if not isinstance(doc, dict) or "K" not in doc:
        raise InputError(path, "K", "missing: expected K (3x3 camera matrix) and dist (distortion coefficients)")
    dist = doc.get("dist", doc.get("dist_coeffs", doc.get("D")))
    model = doc.get("model")
    if model is not None and model not in ("pinhole", "brown", "fisheye"):
        raise InputError(path, "model", f"expected pinhole, brown or fisheye, got {model!r}")
    w = doc.get("width", doc.get("width_px")) or width
    h = doc.get("height", doc.get("height_px")) or height
    try:
        K = np.asarray(doc["K"], dtype=np.float64)
        if model == "fisheye":
            d = np.zeros(4) if dist is None else np.asarray(dist, dtype=np.float64).reshape(-1)
        else:
            d = np.zeros(5) if dist is None else np.asarray(dist, dtype=np.float64).reshape(-1)
            if d.size < 4:
                d = np.concatenate([d, np.zeros(5 - d.size)])
        intr = Intrinsics(K, d, int(w), int(h), model)
    except (ValueError, TypeError) as exc:
        raise InputError(path, "K/dist", str(exc)) from None
    if (intr.width, intr.height) != (width, height):
        raise InputError(path, "width/height", f"the intrinsics are for {intr.width}x{intr.height} but the frames "
                         f"are {width}x{height}")
    return intr


def load_roi_table(path: str, width: int, height: int) -> dict[int, Roi]:
    """Per-frame RoIs from a CSV with a header: ``frame`` and either ``x,y,w,h`` (a box) or
    ``x1,y1,...,x4,y4`` (the runway polygon near-left, near-right, far-right, far-left)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(path, "", "RoI table not found")
    with p.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        cols = [c.strip() for c in (reader.fieldnames or [])]
        poly_cols = [f"{a}{i}" for i in range(1, 5) for a in ("x", "y")]
        if "frame" not in cols or not ({"x", "y", "w", "h"} <= set(cols) or set(poly_cols) <= set(cols)):
            raise InputError(path, "header", f"needs 'frame' and x,y,w,h or {','.join(poly_cols)}; got {cols}")
        box = {"x", "y", "w", "h"} <= set(cols)
        out: dict[int, Roi] = {}
        for n, row in enumerate(reader, start=2):
            row = {k.strip(): v for k, v in row.items() if k is not None}
            try:
                frame = int(row["frame"])
                vals = [float(row[c]) for c in (("x", "y", "w", "h") if box else poly_cols)]
            except (TypeError, ValueError):
                raise InputError(path, f"line {n}", "expected an integer frame and numbers") from None
            if frame < 0 or frame in out:
                raise InputError(path, f"line {n}", f"frame {frame} is negative or given twice")
            out[frame] = roi_from_values(vals, width, height, f"{path}: line {n}")
    if not out:
        raise InputError(path, "", "the RoI table has no rows")
    return out


def roi_from_values(vals: list[float], width: int, height: int, where: str) -> Roi:
    if len(vals) == 4:
        x, y, w, h = vals
        if not (w >= 4 and h >= 4 and math.isfinite(x + y + w + h)):
            raise InputError(where, "roi", f"box {vals} must be at least 4x4 px")
        if x < 0 or y < 0 or x + w > width or y + h > height:
            raise InputError(where, "roi", f"box {vals} is not inside the {width}x{height} frame")
        poly = np.array([[x, y + h], [x + w, y + h], [x + w, y], [x, y]], dtype=np.float64)
    else:
        poly = np.asarray(vals, dtype=np.float64).reshape(4, 2)
        if not cv2.isContourConvex(poly.astype(np.float32).reshape(-1, 1, 2)):
            raise InputError(where, "roi", "polygon is not convex (near-left, near-right, far-right, far-left)")
    try:
        return roi_from_polygon(poly, width, height)
    except ValueError as exc:
        raise InputError(where, "roi", str(exc)) from None


def check_folder_sizes(folder: Path) -> tuple[int, int] | None:
    """Every image of a folder has the same size (read from the headers); the size, or None."""
    from PIL import Image, UnidentifiedImageError

    size = None
    first = None
    for p in sorted(q for q in folder.iterdir() if q.is_file() and q.suffix.lower() in IMAGE_EXTENSIONS):
        try:
            with Image.open(p) as im:
                s = im.size
        except (UnidentifiedImageError, OSError):
            continue  # unreadable: counted as a bad frame when its turn comes
        if size is None:
            size, first = s, p.name
        elif s != size:
            raise InputError(str(p), "", f"is {s[0]}x{s[1]} but {first} is {size[0]}x{size[1]}: all frames "
                             "must have one size")
    return size


def sf_model_path(path: str | None) -> str:
    """The Structured Forests model: ``--sf-model``, else the shipped ``vision.edges.DEFAULT_SF_MODEL``."""
    if path is not None:
        if not Path(path).is_file():
            raise InputError("--sf-model", path, "no such file")
        return path
    from vision.edges import DEFAULT_SF_MODEL
    if not Path(DEFAULT_SF_MODEL).is_file():
        raise InputError("--edges", "sf", f"the shipped model {DEFAULT_SF_MODEL} is missing; pass --sf-model FILE "
                         "(or train one: runway-sitl train-edges)")
    return str(DEFAULT_SF_MODEL)


def size_from_intrinsics(path: str) -> tuple[int, int]:
    """The image size an intrinsics file gives (``width``/``height`` or ``width_px``/``height_px``)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(path, "", "intrinsics file not found")
    doc = load_yaml(p)
    w = doc.get("width", doc.get("width_px")) if isinstance(doc, dict) else None
    h = doc.get("height", doc.get("height_px")) if isinstance(doc, dict) else None
    if not (isinstance(w, int) and isinstance(h, int)):
        raise InputError(path, "width/height", "not in the file: give the image size with --size WxH")
    return w, h
