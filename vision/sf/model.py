"""Structured Forests model: dataclass, the YAML file OpenCV reads, and a validator.

``cv2.ximgproc.createStructuredEdgeDetection`` trusts its file completely: a missing option
reads as 0 (``numberOfTreesToEvaluate = 0`` kills the process with SIGFPE), trees of unequal
length load silently, and a child index out of range reads out of bounds. So every file this
project hands to OpenCV goes through :func:`validate_model` first.

Node layout (per tree, tree-local indices, root 0): ``childs[n] == 0`` is a leaf, otherwise the
children are ``childs[n] - 1`` (taken when ``feature < thresholds[n]``) and ``childs[n]``.
Leaves vote with ``edge_bins[edge_boundaries[g * nb] : edge_boundaries[g * nb + 1]]`` where
``g = t * n_nodes + n`` is the global node index and ``nb = (len(edge_boundaries) - 1) /
(n_trees * n_nodes)`` the number of bands (Dollár stores 3 sharpening bands; OpenCV 5.1 uses
only the first, checked on this machine; our trainer writes 1); a bin is ``col * 16 + row`` in
the 16x16 inner patch.
"""

from __future__ import annotations

import gzip
import re
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from vision.sf.features import INNER, N_FEATURES

ARRAY_KEYS = ("childs", "featureIds", "thresholds", "edgeBoundaries", "edgeBins")


class ModelError(ValueError):
    """A model (or model file) OpenCV cannot be trusted to load; the message names the field."""


@dataclass(frozen=True)
class ForestOptions:
    """The ``options`` block. Defaults are those OpenCV's converter writes for Dollár's model."""

    numberOfTrees: int = 8  # noqa: N815 -- names are the file's keys
    numberOfTreesToEvaluate: int = 4  # noqa: N815
    selfsimilarityGridSize: int = 5  # noqa: N815
    stride: int = 2
    shrinkNumber: int = 2  # noqa: N815
    patchSize: int = 32  # noqa: N815
    patchInnerSize: int = 16  # noqa: N815
    numberOfGradientOrientations: int = 4  # noqa: N815
    gradientSmoothingRadius: int = 0  # noqa: N815
    regFeatureSmoothingRadius: int = 2  # noqa: N815
    ssFeatureSmoothingRadius: int = 8  # noqa: N815
    gradientNormalizationRadius: int = 4  # noqa: N815


OPTION_KEYS = tuple(f.name for f in fields(ForestOptions))


@dataclass(frozen=True)
class Model:
    """A forest in OpenCV's layout.

    ``childs``, ``feature_ids``: ``(n_trees, n_nodes)`` int32; ``thresholds``: same shape,
    float32; ``edge_boundaries``: ``(n_trees * n_nodes * n_bands + 1,)`` int32 cumulative
    offsets;
    ``edge_bins``: ``(E,)`` int32 in [0, 256).
    """

    options: ForestOptions
    childs: np.ndarray
    feature_ids: np.ndarray
    thresholds: np.ndarray
    edge_boundaries: np.ndarray
    edge_bins: np.ndarray

    @property
    def n_trees(self) -> int:
        return int(self.childs.shape[0])

    @property
    def n_nodes(self) -> int:
        return int(self.childs.shape[1])

    @property
    def n_bands(self) -> int:
        return (int(self.edge_boundaries.size) - 1) // max(self.childs.size, 1)

    def with_trees_to_evaluate(self, n: int) -> Model:
        """Same forest, evaluating ``n`` trees per location (speed/quality knob)."""
        return self._with_options(numberOfTreesToEvaluate=int(n))

    def with_stride(self, stride: int) -> Model:
        """Same forest, evaluated every ``stride`` px (a multiple of ``shrinkNumber``; a speed/quality
        knob of inference only: the trees do not depend on it)."""
        return self._with_options(stride=int(stride))

    def _with_options(self, **changes: int) -> Model:
        """The same trees under inference options changed by ``changes``."""
        opts = ForestOptions(**{**vars(self.options), **changes})
        return Model(opts, self.childs, self.feature_ids, self.thresholds, self.edge_boundaries, self.edge_bins)


def pad_trees(
    trees: list[tuple[np.ndarray, np.ndarray, np.ndarray, list[np.ndarray]]],
    options: ForestOptions,
) -> Model:
    """Assemble per-tree ``(childs, feature_ids, thresholds, bins_per_node)`` into one model,
    zero-padding every tree to the longest (padding nodes are unreachable leaves)."""
    n_nodes = max(t[0].size for t in trees)
    nt = len(trees)
    childs = np.zeros((nt, n_nodes), np.int32)
    fids = np.zeros((nt, n_nodes), np.int32)
    thrs = np.zeros((nt, n_nodes), np.float32)
    counts = np.zeros(nt * n_nodes, np.int64)
    bins: list[np.ndarray] = []
    for t, (c, f, th, node_bins) in enumerate(trees):
        childs[t, : c.size], fids[t, : c.size], thrs[t, : c.size] = c, f, th
        for n, b in enumerate(node_bins):
            counts[t * n_nodes + n] = b.size
        bins.extend(node_bins)  # padding nodes have count 0: they vote nothing
    eb = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
    ebins = np.concatenate(bins).astype(np.int32) if bins else np.zeros(0, np.int32)
    return Model(options, childs, fids, thrs, eb, ebins)


# ---------------------------------------------------------------- writing

_ROW = 256  # values per written row; rows are concatenated on load, so any split is fine


def _rows(values: np.ndarray, fmt) -> list[str]:
    vals = [fmt(v) for v in values.tolist()]
    if not vals:
        return ["   - []"]
    return ["   - [ " + ", ".join(vals[i : i + _ROW]) + " ]" for i in range(0, len(vals), _ROW)]


def _fmt_float(v: float) -> str:
    # repr of the float64 value of a float32 round-trips exactly through OpenCV's double parse.
    s = repr(float(v))
    return s if ("." in s or "e" in s) else s + ".0"


def save_model(model: Model, path: str | Path) -> Path:
    """Write ``model`` as OpenCV-readable YAML (``.yml`` or ``.yml.gz``), after validating it.

    Every option key is written (a missing one reads as 0 in OpenCV), trees are already padded
    to equal length by construction, and list items are indented (OpenCV rejects column-0
    items with "Incorrect indent").
    """
    validate_model(model)
    path = Path(path)
    lines = ["%YAML:1.0", "options:"]
    lines += [f"   {k}: {int(getattr(model.options, k))}" for k in OPTION_KEYS]
    arrays = {
        "childs": (model.childs.ravel(), str),
        "featureIds": (model.feature_ids.ravel(), str),
        "thresholds": (model.thresholds.ravel(), _fmt_float),
        "edgeBoundaries": (model.edge_boundaries, str),
        "edgeBins": (model.edge_bins, str),
    }
    for key, (vals, fmt) in arrays.items():
        lines.append(f"{key}:")
        lines += _rows(vals, fmt)
    text = "\n".join(lines) + "\n"
    if path.name.endswith(".gz"):
        with gzip.open(path, "wt", encoding="ascii") as fh:
            fh.write(text)
    else:
        path.write_text(text, encoding="ascii")
    return path


# ---------------------------------------------------------------- reading

_NUM = re.compile(r"(?<![\w.])-?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_TOP = re.compile(r"^([A-Za-z_]\w*)\s*:(.*)$")


def _read_text(path: Path) -> str:
    if not path.exists():
        raise ModelError(f"model file {path} does not exist")
    raw = path.read_bytes()
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (EOFError, OSError) as exc:
            raise ModelError(f"{path}: truncated or corrupt gzip stream ({exc})") from exc
    return raw.decode("ascii", errors="replace")


def _parse_raw(path: Path) -> tuple[dict[str, int], dict[str, np.ndarray]]:
    """Parse the subset of OpenCV YAML this format uses: a flat ``options`` mapping and
    top-level number sequences (rows ``- [..]`` or one flat list). Reports what is missing."""
    text = _read_text(path)
    blocks: dict[str, list[str]] = {}
    current = None
    for ln in text.splitlines():
        if not ln.strip() or ln.lstrip().startswith("#") or ln.startswith("%") or ln == "---":
            continue
        m = _TOP.match(ln)
        if m:
            current = m.group(1)
            blocks[current] = [m.group(2)]
        elif current is not None:
            blocks[current].append(ln)
    missing = [k for k in ("options",) + ARRAY_KEYS if k not in blocks]
    if missing:
        raise ModelError(f"{path}: missing top-level key(s) {missing}; expected all of "
                         f"{['options', *ARRAY_KEYS]}")
    options: dict[str, int] = {}
    for ln in blocks["options"][1:]:
        key, sep, val = ln.strip().partition(":")
        if sep:
            try:
                options[key.strip()] = int(float(val))
            except ValueError as exc:
                raise ModelError(f"{path}: options.{key.strip()} = {val.strip()!r} is not a "
                                 "number") from exc
    arrays: dict[str, np.ndarray] = {}
    for key in ARRAY_KEYS:
        body = "\n".join(blocks[key])
        if body.count("[") != body.count("]"):
            raise ModelError(f"{path}: '{key}' has unbalanced brackets: the file is truncated "
                             "or corrupt")
        nums = _NUM.findall(body)
        dtype = np.float64 if key == "thresholds" else np.int64
        arrays[key] = np.array([float(x) for x in nums], dtype=np.float64).astype(dtype)
    return options, arrays


def _model_from_raw(options: dict[str, int], arrays: dict[str, np.ndarray], where: str) -> Model:
    missing = [k for k in OPTION_KEYS if k not in options]
    if missing:
        raise ModelError(f"{where}: options missing key(s) {missing}; OpenCV reads a missing "
                         "key as 0 (numberOfTreesToEvaluate = 0 crashes it with SIGFPE)")
    unknown = sorted(set(options) - set(OPTION_KEYS))
    if unknown:
        raise ModelError(f"{where}: unknown option key(s) {unknown}; expected {list(OPTION_KEYS)}")
    opts = ForestOptions(**{k: int(options[k]) for k in OPTION_KEYS})
    nt = opts.numberOfTrees
    if nt < 1:
        raise ModelError(f"{where}: options.numberOfTrees = {nt}; expected >= 1")
    n = arrays["childs"].size
    for key in ("featureIds", "thresholds"):
        if arrays[key].size != n:
            raise ModelError(f"{where}: '{key}' has {arrays[key].size} values but 'childs' has "
                             f"{n}; expected one per node")
    if n == 0 or n % nt:
        raise ModelError(f"{where}: 'childs' has {n} values, not a positive multiple of "
                         f"numberOfTrees = {nt}; every tree must be padded to equal length")
    shape = (nt, n // nt)
    return Model(
        opts,
        arrays["childs"].reshape(shape).astype(np.int32),
        arrays["featureIds"].reshape(shape).astype(np.int32),
        arrays["thresholds"].reshape(shape).astype(np.float32),
        arrays["edgeBoundaries"].astype(np.int32),
        arrays["edgeBins"].astype(np.int32),
    )


def load_model(path: str | Path, validate: bool = True) -> Model:
    """Read a model file (.yml / .yml.gz) written by :func:`save_model` or OpenCV's converter."""
    path = Path(path)
    model = _model_from_raw(*_parse_raw(path), where=str(path))
    if validate:
        validate_model(model)
    return model


# ---------------------------------------------------------------- validation

_REQUIRED = {  # what this project's feature layout (7228 ids) is built for
    "patchSize": 32,
    "patchInnerSize": INNER,
    "shrinkNumber": 2,
    "numberOfGradientOrientations": 4,
    "selfsimilarityGridSize": 5,
}


def _validate_options(o: ForestOptions, where: str) -> None:
    for key, want in _REQUIRED.items():
        got = getattr(o, key)
        if got != want:
            raise ModelError(f"{where}: options.{key} = {got}; expected {want} (the 13-channel, "
                             f"{N_FEATURES}-feature layout)")
    if o.numberOfTrees < 1:
        raise ModelError(f"{where}: options.numberOfTrees = {o.numberOfTrees}; expected >= 1")
    if not 1 <= o.numberOfTreesToEvaluate <= o.numberOfTrees:
        raise ModelError(f"{where}: options.numberOfTreesToEvaluate = "
                         f"{o.numberOfTreesToEvaluate}; expected 1..numberOfTrees "
                         f"({o.numberOfTrees}); 0 crashes OpenCV with SIGFPE")
    if o.stride < 1 or o.stride % o.shrinkNumber:
        raise ModelError(f"{where}: options.stride = {o.stride}; expected a positive multiple "
                         f"of shrinkNumber ({o.shrinkNumber})")
    for key in ("gradientSmoothingRadius", "regFeatureSmoothingRadius",
                "ssFeatureSmoothingRadius", "gradientNormalizationRadius"):
        v = getattr(o, key)
        if not 0 <= v <= 32:
            raise ModelError(f"{where}: options.{key} = {v}; expected 0..32")


def validate_model(model_or_path: Model | str | Path) -> Model:
    """Check everything OpenCV's loader and ``detectEdges`` silently assume; return the model.

    Raises :class:`ModelError` naming the field and what was expected. Checks: all option keys
    present and supported; equal-length trees; child indices inside the tree and pointing
    forward (so traversal terminates); every node has at most one parent; feature ids in
    [0, 7228) and finite thresholds at split nodes; ``edgeBoundaries`` of length
    ``n_trees * n_nodes * n_bands + 1``, starting at 0, non-decreasing, ending at ``len(edgeBins)``;
    edge bins in [0, 256).
    """
    if isinstance(model_or_path, (str, Path)):
        where = str(model_or_path)
        model = _model_from_raw(*_parse_raw(Path(model_or_path)), where=where)
    else:
        model, where = model_or_path, "model"
    o = model.options
    _validate_options(o, where)
    c, f, th = model.childs, model.feature_ids, model.thresholds
    if c.ndim != 2 or c.shape[0] != o.numberOfTrees:
        raise ModelError(f"{where}: childs has shape {c.shape}; expected (numberOfTrees = "
                         f"{o.numberOfTrees}, n_nodes)")
    for name, arr in (("featureIds", f), ("thresholds", th)):
        if arr.shape != c.shape:
            raise ModelError(f"{where}: {name} has shape {arr.shape}; expected {c.shape}")
    nt, nn = c.shape
    node = np.arange(nn)[None, :]
    split = c != 0
    bad = split & ((c - 1 <= node) | (c >= nn))
    if bad.any():
        t, n = map(int, np.argwhere(bad)[0])
        raise ModelError(f"{where}: childs[tree {t}, node {n}] = {int(c[t, n])}; expected 0 "
                         f"(leaf) or a value in [{n + 2}, {nn - 1}] (children after the parent, "
                         "inside the tree): trees are misaligned or unequal in length")
    for t in range(nt):
        kids = np.concatenate([c[t][split[t]] - 1, c[t][split[t]]])
        indeg = np.bincount(kids, minlength=nn)
        if indeg.max(initial=0) > 1 or indeg[0] != 0:
            n = int(np.argmax(indeg > 1)) if indeg.max() > 1 else 0
            raise ModelError(f"{where}: tree {t} node {n} has {int(indeg[n])} parents; expected "
                             "a tree (one parent per node, none for the root)")
    badf = split & ((f < 0) | (f >= N_FEATURES))
    if badf.any():
        t, n = map(int, np.argwhere(badf)[0])
        raise ModelError(f"{where}: featureIds[tree {t}, node {n}] = {int(f[t, n])}; expected "
                         f"0..{N_FEATURES - 1}")
    if not np.isfinite(th[split]).all():
        raise ModelError(f"{where}: thresholds contain NaN/inf at split nodes; expected finite")
    eb, bins = model.edge_boundaries, model.edge_bins
    if eb.ndim != 1 or eb.size < 2 or (eb.size - 1) % (nt * nn):
        raise ModelError(f"{where}: edgeBoundaries has {eb.size} values; expected n_trees * "
                         f"n_nodes * n_bands + 1 = {nt * nn} * n_bands + 1")
    if eb[0] != 0 or (np.diff(eb) < 0).any():
        raise ModelError(f"{where}: edgeBoundaries must start at 0 and never decrease")
    if eb[-1] != bins.size:
        raise ModelError(f"{where}: edgeBoundaries ends at {int(eb[-1])}; expected "
                         f"len(edgeBins) = {bins.size}")
    if bins.size and (bins.min() < 0 or bins.max() >= o.patchInnerSize**2):
        raise ModelError(f"{where}: edgeBins values in [{int(bins.min())}, {int(bins.max())}]; "
                         f"expected 0..{o.patchInnerSize**2 - 1} (col * 16 + row)")
    return model


def random_model(
    rng: np.random.Generator,
    n_trees: int = 4,
    depth: int = 6,
    n_trees_eval: int | None = None,
    bins_per_leaf: int = 24,
) -> Model:
    """A random but well-formed forest (complete trees of ``depth``), for tests and baselines.

    Thresholds are drawn where the features live (regular channels ~[0, 1], self-similarity
    differences ~[-0.2, 0.2]) so that both branches are taken; each leaf votes a random set of
    ``bins_per_leaf`` pixels.
    """
    n_nodes = 2 ** (depth + 1) - 1
    trees = []
    for _ in range(n_trees):
        childs = np.zeros(n_nodes, np.int32)
        n_split = 2**depth - 1
        # heap order: node n's children 2n+1, 2n+2, i.e. childs[n] = 2n + 2
        childs[:n_split] = 2 * np.arange(n_split) + 2
        fids = rng.integers(0, N_FEATURES, n_nodes).astype(np.int32)
        thr = np.where(fids < N_FEATURES - 3900, rng.uniform(0.0, 0.6, n_nodes),
                       rng.uniform(-0.2, 0.2, n_nodes)).astype(np.float32)
        fids[n_split:] = 0
        thr[n_split:] = 0
        node_bins = [np.zeros(0, np.int32)] * n_split + [
            np.sort(rng.choice(INNER * INNER, bins_per_leaf, replace=False)).astype(np.int32)
            for _ in range(n_nodes - n_split)
        ]
        trees.append((childs, fids, thr, node_bins))
    nte = n_trees if n_trees_eval is None else n_trees_eval
    return pad_trees(trees, ForestOptions(numberOfTrees=n_trees, numberOfTreesToEvaluate=nte))
