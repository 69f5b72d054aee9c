"""numba kernels of :mod:`vision.sf.fast` (Structured Forests inference, bit-identical to OpenCV).

Every floating-point expression below repeats, operation by operation and in float32, the scalar
C++ it replaces (``structured_edge_detection.cpp`` of opencv_contrib 5.1, ``cv::fastAtan2``); the
steps OpenCV does with SIMD code whose rounding depends on the build (``resize``,
``sepFilter2D``) stay with OpenCV and are called between these kernels. Constants are built with
``np.float32(...)`` inside the kernels so that numba keeps the arithmetic in float32 (a Python
int or float operand would promote it to float64). No fastmath, no parallelism: the kernels are
deterministic and their results do not depend on the thread count.

Without numba the decorators are no-ops and these functions run as (correct, very slow) Python;
the fast module then takes the features from OpenCV and traverses with numpy, and only its NMS
still runs them.
"""

from __future__ import annotations

import math

import numpy as np

from vision._numba import njit

_OPTS = {"cache": True, "nogil": True, "boundscheck": False, "error_model": "numpy"}


@njit(**_OPTS)
def rgb2luv(src, table, planes, tmp_k, tmp_u, tmp_v):  # pragma: no cover - compiled
    """OpenCV's ``rgb2luv``: ``src`` ``(H, W, 3)`` float32 RGB -> ``planes`` ``(3, H, W)`` L, U, V.

    Row by row in two loops, so that the first (the arithmetic) vectorises: the table look-up,
    a gather, stays in the second. ``tmp_*``: ``(W,)`` scratch rows (int32, float32, float32).
    """
    h, w = src.shape[0], src.shape[1]
    mx0, mx1, mx2 = np.float32(0.430574), np.float32(0.341550), np.float32(0.178325)
    my0, my1, my2 = np.float32(0.222015), np.float32(0.706655), np.float32(0.071330)
    mz0, mz1, mz2 = np.float32(0.020183), np.float32(0.129553), np.float32(0.939180)
    maxi = np.float32(1.0) / np.float32(270.0)
    minu = np.float32(-88.0) * maxi
    minv = np.float32(-134.0) * maxi
    un13 = np.float32(13.0) * np.float32(0.197833)
    vn13 = np.float32(13.0) * np.float32(0.468331)
    f15, f3, f52, f117 = np.float32(15.0), np.float32(3.0), np.float32(52.0), np.float32(117.0)
    one, f1024 = np.float32(1.0), np.float32(1024.0)
    last = np.int32(table.shape[0] - 1)
    # flat views: constant strides, which the vectoriser needs (3-D indexing uses run-time strides)
    s = src.reshape(h * w * 3)
    p0 = planes[0].reshape(h * w)
    p1 = planes[1].reshape(h * w)
    p2 = planes[2].reshape(h * w)
    for i in range(h):
        row = i * w
        for j in range(w):
            q = 3 * (row + j)
            r, g, b = s[q], s[q + 1], s[q + 2]
            x = mx0 * r + mx1 * g + mx2 * b
            y = my0 * r + my1 * g + my2 * b
            z = mz0 * r + mz1 * g + mz2 * b
            # float(x + 15 y + 3 z + 1e-35): the sum in float, the 1e-35 added in double
            nz = one / np.float32(np.float64(x + f15 * y + f3 * z) + 1e-35)
            k = np.int32(np.floor(f1024 * y))  # cvFloor; clamped (the C++ trusts y in [0, 1])
            tmp_k[j] = max(np.int32(0), min(k, last))
            tmp_u[j] = f52 * x * nz - un13
            tmp_v[j] = f117 * y * nz - vn13
        for j in range(w):
            lum = table[tmp_k[j]]
            p0[row + j] = lum
            p1[row + j] = lum * tmp_u[j] - minu
            p2[row + j] = lum * tmp_v[j] - minv


@njit(**_OPTS)
def deinterleave3(src, planes, chans, c0):  # pragma: no cover - compiled
    """``src`` ``(H, W, 3)`` -> ``planes`` ``(3, H, W)`` and, unless ``c0 < 0``,
    ``chans[:, :, c0 : c0 + 3]`` (``chans`` ``(H, W, C)``)."""
    n = src.shape[0] * src.shape[1]
    nc = chans.shape[2]
    s = src.reshape(n * 3)
    p0 = planes[0].reshape(n)
    p1 = planes[1].reshape(n)
    p2 = planes[2].reshape(n)
    for p in range(n):
        p0[p] = s[3 * p]
        p1[p] = s[3 * p + 1]
        p2[p] = s[3 * p + 2]
    if c0 >= 0:
        ch = chans.reshape(n * nc)
        for p in range(n):
            for c in range(3):
                ch[p * nc + c0 + c] = s[3 * p + c]


@njit(inline="always", **_OPTS)
def _gradient_px(l0, l1, l2, i, iu, idn, j, jl, jr, n_bins, p1, p3, p5, p7, eps):  # pragma: no cover
    """One pixel of ``gradient`` (written with selects only, so that the row loop vectorises)."""
    zero = np.float32(0.0)
    # Sobel ksize 1, BORDER_REFLECT: [-1, 0, 1] along x (y), exact differences
    dx0 = l0[i, jr] - l0[i, jl]
    dy0 = l0[idn, j] - l0[iu, j]
    dx1 = l1[i, jr] - l1[i, jl]
    dy1 = l1[idn, j] - l1[iu, j]
    dx2 = l2[i, jr] - l2[i, jl]
    dy2 = l2[idn, j] - l2[iu, j]
    m0 = dx0 * dx0 + dy0 * dy0
    m1 = dx1 * dx1 + dy1 * dy1
    m2 = dx2 * dx2 + dy2 * dy2
    # the C++ scan starts at -1e-5 with a strict '>': channel 0 always wins the first test,
    # a later channel only when strictly larger
    t1 = m1 > m0
    best = m1 if t1 else m0
    fdx = dx1 if t1 else dx0
    fdy = dy1 if t1 else dy0
    t2 = m2 > best
    best = m2 if t2 else best
    fdx = dx2 if t2 else fdx
    fdy = dy2 if t2 else fdy
    # cv::fastAtan2(fdy, fdx), degrees
    ax = abs(fdx)
    ay = abs(fdy)
    steep = ax < ay
    num = ax if steep else ay
    den = ay if steep else ax
    cc = num / (den + eps)
    c2 = cc * cc
    a = (((p7 * c2 + p5) * c2 + p3) * c2 + p1) * cc
    a = np.float32(90.0) - a if steep else a
    a = np.float32(180.0) - a if fdx < zero else a
    a = np.float32(360.0) - a if fdy < zero else a
    angle = a / np.float32(180.0) - (np.float32(1.0) if fdy < zero else zero)
    angle = np.float32(0.5) if np.float64(ax + ay) < 1e-5 else angle  # the C++ compares in double
    b = np.int32(np.rint(angle * np.float32(n_bins)))  # cvRound: half to even
    b = np.int32(0) if b >= n_bins else b
    return np.sqrt(best), b


@njit(**_OPTS)
def gradient(planes, mag, bins, n_bins):  # pragma: no cover - compiled
    """The first loop of OpenCV's ``gradientHist``, fused with the two Sobel calls it reads and with
    the orientation binning of its last loop.

    ``planes`` ``(3, H, W)`` float32 LUV -> ``mag`` ``(H, W)`` float32 (not yet normalised) and
    ``bins`` ``(H, W)`` int8, the hard orientation bin ``cvRound(phase * n_bins)`` (``n_bins`` -> 0).
    """
    l0, l1, l2 = planes[0], planes[1], planes[2]
    h, w = l0.shape[0], l0.shape[1]
    # cv::fastAtan2's polynomial, in degrees, and (float)DBL_EPSILON
    k = np.float32(180.0 / np.pi)
    p1 = np.float32(0.9997878412794807) * k
    p3 = np.float32(-0.3258083974640975) * k
    p5 = np.float32(0.1555786518463281) * k
    p7 = np.float32(-0.04432655554792128) * k
    eps = np.float32(2.220446049250313e-16)
    for i in range(h):
        iu = i - 1 if i > 0 else 0
        idn = i + 1 if i < h - 1 else h - 1
        m, b = _gradient_px(l0, l1, l2, i, iu, idn, 0, 0, 1 if w > 1 else 0, n_bins, p1, p3, p5, p7, eps)
        mag[i, 0] = m
        bins[i, 0] = b
        for j in range(1, w - 1):
            m, b = _gradient_px(l0, l1, l2, i, iu, idn, j, j - 1, j + 1, n_bins, p1, p3, p5, p7, eps)
            mag[i, j] = m
            bins[i, j] = b
        if w > 1:
            m, b = _gradient_px(l0, l1, l2, i, iu, idn, w - 1, w - 2, w - 1, n_bins, p1, p3, p5, p7, eps)
            mag[i, w - 1] = m
            bins[i, w - 1] = b


@njit(**_OPTS)
def normalise_hist(mag, smooth, bins, cell, n_bins, out_mag, c_mag, hist, c0):  # pragma: no cover
    """The rest of ``gradientHist``: the normalised magnitude ``mag / (smooth + 0.01)`` and the
    orientation histogram.

    ``mag``, ``smooth``, ``bins``: ``(H, W)``; the magnitude goes to ``out_mag`` ``(H, W)`` (may be
    ``mag`` itself). ``cell`` 1: ``hist`` is ``(H, W, C)`` and gets the magnitude in channel
    ``c_mag`` too, and the histogram in ``c0 .. c0 + n_bins``. ``cell`` 2: ``hist`` is
    ``(ceil(H / 2), ceil(W / 2), C)`` and gets the histogram in ``c0 .. c0 + n_bins``.

    The C++ adds ``magnitude / cell**2`` to bin ``bins[i, j]`` of cell ``(i // cell, j // cell)``
    pixel by pixel in row-major order, from 0. Here every bin of a cell adds its pixels' terms in
    that same order, with 0 for the pixels of other bins: adding +0.0 leaves a non-negative
    float32 unchanged, so the sums are the same bits (and the loops have no data-dependent stores).
    """
    h, w = mag.shape[0], mag.shape[1]
    nc = hist.shape[2]
    hw = hist.shape[1]
    f001 = np.float32(0.01)
    zero = np.float32(0.0)
    mg = mag.reshape(h * w)
    sm = smooth.reshape(h * w)
    bn = bins.reshape(h * w)
    hs = hist.reshape(hist.shape[0] * hw * nc)
    om = out_mag.reshape(h * w)
    for p in range(h * w):  # in place when out_mag is mag
        om[p] = mg[p] / (sm[p] + f001)
    if cell == 1:
        for p in range(h * w):
            m = om[p]
            b = bn[p]
            q0 = p * nc
            hs[q0 + c_mag] = m
            for q in range(n_bins):
                hs[q0 + c0 + q] = zero + (m if b == q else zero)
        return
    area = np.float32(4.0)
    for a in range(hist.shape[0]):
        r0 = 2 * a * w
        r1 = r0 + w if 2 * a + 1 < h else r0  # a missing row or column adds nothing (bin -1)
        has_row = 2 * a + 1 < h
        for c in range(hw):
            p0 = r0 + 2 * c
            p1 = r1 + 2 * c
            has_col = 2 * c + 1 < w
            d = 1 if has_col else 0
            s00 = om[p0] / area
            s01 = om[p0 + d] / area
            s10 = om[p1] / area
            s11 = om[p1 + d] / area
            b00 = bn[p0]
            b01 = bn[p0 + d] if has_col else -1
            b10 = bn[p1] if has_row else -1
            b11 = bn[p1 + d] if (has_row and has_col) else -1
            q0 = (a * hw + c) * nc + c0
            for q in range(n_bins):
                acc = zero + (s00 if b00 == q else zero)
                acc = acc + (s01 if b01 == q else zero)
                acc = acc + (s10 if b10 == q else zero)
                acc = acc + (s11 if b11 == q else zero)
                hs[q0 + q] = acc


@njit(**_OPTS)
def traverse(buf, nodes, thr, gh, gw, bi, bj, nte, n_trees, n_nodes, leaves, lanes):  # pragma: no cover
    """Leaf reached by every (location, tree) work item, ``lanes`` items in flight at a time.

    Work item ``w = (i * gw + j) * nte + k`` is location ``(i, j)`` of the ``gh`` x ``gw`` grid and
    tree ``((i + j) % (2 nte) + k) % n_trees`` (OpenCV's rule). Its features start at
    ``buf[i * bi + j * bj]``. ``nodes[g]`` = (left child's global index or -1 at a leaf, offset a,
    offset b or -1 for a regular feature, -); ``thr[g]`` the threshold (a float32 view of
    ``nodes[:, 3]``, so one cache line per visited node). A regular feature is ``buf[base + a]``,
    a self-similarity one ``buf[base + a] - buf[base + b]``; ``feature < thr`` goes left.
    Several independent traversals are interleaved so that their cache misses overlap; the leaf
    of each item does not depend on the order. Writes ``leaves[w]``.
    """
    n_items = gh * gw * nte
    lnode = np.empty(lanes, np.int64)
    lbase = np.empty(lanes, np.int64)
    litem = np.empty(lanes, np.int64)
    nxt = 0
    active = 0
    two = 2 * nte
    for g in range(lanes):
        if nxt < n_items:
            w = nxt
            nxt += 1
            active += 1
            loc = w // nte
            i = loc // gw
            j = loc - i * gw
            lnode[g] = (((i + j) % two + (w - loc * nte)) % n_trees) * n_nodes
            lbase[g] = i * bi + j * bj
            litem[g] = w
        else:
            lnode[g] = -1
    while active > 0:
        for g in range(lanes):
            nd = lnode[g]
            if nd < 0:
                continue
            left = nodes[nd, 0]
            if left < 0:
                leaves[litem[g]] = nd
                if nxt < n_items:
                    w = nxt
                    nxt += 1
                    loc = w // nte
                    i = loc // gw
                    j = loc - i * gw
                    lnode[g] = (((i + j) % two + (w - loc * nte)) % n_trees) * n_nodes
                    lbase[g] = i * bi + j * bj
                    litem[g] = w
                else:
                    lnode[g] = -1
                    active -= 1
            else:
                base = lbase[g]
                oa = nodes[nd, 1]
                ob = nodes[nd, 2]
                is_ss = ob >= 0
                x = buf[base + oa]
                y = buf[base + (ob if is_ss else oa)]  # both loads unconditional: no branch
                v = x - y if is_ss else x
                lnode[g] = left + (0 if v < thr[nd] else 1)


@njit(**_OPTS)
def vote(leaves, nodes, gh, gw, nte, oi, oj, bin_off, counts):  # pragma: no cover - compiled
    """Vote counts: the leaf of item ``(i, j, k)`` adds 1 at ``counts[i * oi + j * oj +
    bin_off[p]]`` for each of its bins ``p`` in ``nodes[leaf, 1] .. nodes[leaf, 2]``."""
    w = 0
    for i in range(gh):
        for j in range(gw):
            ob = i * oi + j * oj
            for _k in range(nte):
                nd = leaves[w]
                w += 1
                for p in range(nodes[nd, 1], nodes[nd, 2]):
                    counts[ob + bin_off[p]] += 1


@njit(**_OPTS)
def counts_to_edges(counts, table, out):  # pragma: no cover - compiled
    """``out = table[counts]`` (the float32 sum of that many votes, see ``vote_sum_table``) and
    ``counts`` reset to 0 for the next image. ``counts`` may be a strided view."""
    h, w = out.shape
    for i in range(h):
        for j in range(w):
            out[i, j] = table[counts[i, j]]
            counts[i, j] = 0


@njit(inline="always", **_OPTS)
def _orientation_px(oxx, oxy, oyy):  # pragma: no cover - compiled
    """``computeOrientation`` at one pixel, in double like the C++:
    ``atan(oyy * xysign / (oxx + 1e-5))`` folded into [0, pi) with ``fmod``."""
    s = np.float32(-1.0) if oxy > 0 else (np.float32(1.0) if oxy < 0 else np.float32(0.0))
    a = math.atan(np.float64(oyy * s) / (np.float64(oxx) + 1e-5))
    if a > 0:
        return np.float32(a)  # fmod(a, pi) == a on (0, pi/2)
    x = a + math.pi
    return np.float32(x if x < math.pi else 0.0)  # fmod(x, pi) on (pi/2, pi]


@njit(**_OPTS)
def orientation(oxx, oxy, oyy, out):  # pragma: no cover - compiled
    """OpenCV's ``computeOrientation`` from its three Sobel images: ``out`` ``(H, W)`` float32."""
    h, w = out.shape
    for i in range(h):
        for j in range(w):
            out[i, j] = _orientation_px(oxx[i, j], oxy[i, j], oyy[i, j])


@njit(**_OPTS)
def nms_prepare(e_img, sel, o_img, oxx, oxy, oyy, gate, xs, ys, cs, sn):  # pragma: no cover - compiled
    """First pass of OpenCV's ``edgesNms``: the pixels it examines and their orientation.

    Pixels of ``e_img`` ``(H, W)`` with ``value > gate`` and ``value != 0`` (OpenCV skips zeros) are
    listed in row-major order: column ``xs[k]``, row ``ys[k]``, and the float32 ``cos`` / ``sin`` of
    their orientation (computed in double, like the C++: ``cos(o_ptr[y])`` with a float argument
    calls the double ``::cos``; the float32 ``cosf`` differs in the last bit for some angles).
    The orientation is ``o_img`` if it has the shape of ``e_img``, else ``computeOrientation``'s,
    from its Sobel images ``oxx``, ``oxy``, ``oyy``, only where needed. ``sel`` (uint8, the shape
    of ``e_img``, or empty for every pixel): only the pixels where it is nonzero. Returns the count.
    """
    h, w = e_img.shape
    have_o = o_img.shape[0] == h and o_img.shape[1] == w
    have_sel = sel.shape[0] == h and sel.shape[1] == w
    e = e_img.reshape(h * w)
    zero = np.float32(0.0)
    n = 0
    for y in range(h):
        for x in range(w):
            v = e[y * w + x]
            if v > gate and v != zero and (not have_sel or sel[y, x] != 0):
                o = o_img[y, x] if have_o else _orientation_px(oxx[y, x], oxy[y, x], oyy[y, x])
                cs[n] = np.float32(math.cos(np.float64(o)))
                sn[n] = np.float32(math.sin(np.float64(o)))
                xs[n] = x
                ys[n] = y
                n += 1
    return n


@njit(**_OPTS)
def nms_suppress(e_img, n, xs, ys, cs, sn, r, m, keep):  # pragma: no cover - compiled
    """Second pass: ``keep[k]`` unless an interpolated neighbour at distance ``d`` in ``1..r``
    along the orientation (both ways) exceeds ``m`` times the pixel. OpenCV loops over the
    transposed images; with ``x`` the column and ``y`` the row its float32 arithmetic is this one.
    It stops at the first neighbour that suppresses; all are computed here (the same decision),
    so that the loop vectorises."""
    h, w = e_img.shape
    e = e_img.reshape(h * w)
    wl = np.float32(w) - np.float32(1.001)
    hl = np.float32(h) - np.float32(1.001)
    zero = np.float32(0.0)
    one = np.float32(1.0)
    for k in range(n):
        x = xs[k]
        y = ys[k]
        v = e[y * w + x] * m
        co = cs[k]
        si = sn[k]
        sup = False
        for d in range(-r, r + 1):
            if d == 0:
                continue
            fd = np.float32(d)
            xd = np.float32(x) + fd * co
            yd = np.float32(y) + fd * si
            xd = zero if xd < zero else (wl if xd > wl else xd)
            yd = zero if yd < zero else (hl if yd > hl else yd)
            x0 = np.int32(xd)
            y0 = np.int32(yd)
            dx0 = xd - np.float32(x0)
            dy0 = yd - np.float32(y0)
            dx1 = one - dx0
            dy1 = one - dy0
            q = y0 * w + x0
            e0 = e[q] * dx1 * dy1 + e[q + 1] * dx0 * dy1 + e[q + w] * dx1 * dy0 + e[q + w + 1] * dx0 * dy0
            sup = sup | (v < e0)
        keep[k] = not sup


@njit(**_OPTS)
def nms_write(e_img, sel, gate, n, xs, ys, keep, out):  # pragma: no cover - compiled
    """Third pass: ``out`` = the edge value where it exceeds ``gate`` (0 elsewhere, and where ``sel``,
    unless empty, is 0), 0 where suppressed."""
    h, w = e_img.shape
    have_sel = sel.shape[0] == h and sel.shape[1] == w
    e = e_img.reshape(h * w)
    o = out.reshape(h * w)
    zero = np.float32(0.0)
    if have_sel:
        s = sel.reshape(h * w)
        for p in range(h * w):
            v = e[p]
            o[p] = v if (v > gate and s[p] != 0) else zero
    else:
        for p in range(h * w):
            v = e[p]
            o[p] = v if v > gate else zero
    for k in range(n):
        if not keep[k]:
            o[ys[k] * w + xs[k]] = zero



@njit(**_OPTS)
def _needed_from(ni, nj, need):  # pragma: no cover - compiled
    """The first location at or after ``(ni, nj)`` (row-major) where ``need`` is nonzero; ``ni`` is
    ``need``'s height when there is none."""
    gh, gw = need.shape
    while ni < gh and need[ni, nj] == 0:
        nj += 1
        if nj == gw:
            nj = 0
            ni += 1
    return ni, nj


@njit(**_OPTS)
def _next_item(ni, nj, nk, nte, need):  # pragma: no cover - compiled
    """The item after tree ``nk`` of location ``(ni, nj)``: the next tree there, else tree 0 of the
    next needed location."""
    nk += 1
    if nk < nte:
        return ni, nj, nk
    nj += 1
    if nj == need.shape[1]:
        nj = 0
        ni += 1
    ni, nj = _needed_from(ni, nj, need)
    return ni, nj, 0


@njit(**_OPTS)
def traverse_grid(buf, nodes, thr, need, bi, bj, nte, n_trees, n_nodes, leaves, lanes):  # pragma: no cover
    """:func:`traverse` at the locations ``(i, j)`` where ``need[i, j]`` (``(gh, gw)`` uint8) is
    nonzero only, in the same order; the other items' ``leaves`` are left as they were. Each
    item's leaf does not depend on which other items run."""
    gh, gw = need.shape
    lnode = np.empty(lanes, np.int64)
    lbase = np.empty(lanes, np.int64)
    litem = np.empty(lanes, np.int64)
    two = 2 * nte
    # the next item: location (ni, nj), tree k = nk; ni == gh when none is left
    ni, nj = _needed_from(0, 0, need)
    nk = 0
    active = 0
    for g in range(lanes):
        lnode[g] = -1
        if ni < gh:
            lnode[g] = (((ni + nj) % two + nk) % n_trees) * n_nodes
            lbase[g] = ni * bi + nj * bj
            litem[g] = (ni * gw + nj) * nte + nk
            active += 1
            ni, nj, nk = _next_item(ni, nj, nk, nte, need)
    while active > 0:
        for g in range(lanes):
            nd = lnode[g]
            if nd < 0:
                continue
            left = nodes[nd, 0]
            if left < 0:
                leaves[litem[g]] = nd
                if ni < gh:
                    lnode[g] = (((ni + nj) % two + nk) % n_trees) * n_nodes
                    lbase[g] = ni * bi + nj * bj
                    litem[g] = (ni * gw + nj) * nte + nk
                    ni, nj, nk = _next_item(ni, nj, nk, nte, need)
                else:
                    lnode[g] = -1
                    active -= 1
            else:
                base = lbase[g]
                oa = nodes[nd, 1]
                ob = nodes[nd, 2]
                is_ss = ob >= 0
                x = buf[base + oa]
                y = buf[base + (ob if is_ss else oa)]
                v = x - y if is_ss else x
                lnode[g] = left + (0 if v < thr[nd] else 1)


@njit(**_OPTS)
def vote_grid(leaves, nodes, need, nte, oi, oj, bin_off, counts):  # pragma: no cover - compiled
    """:func:`vote` for the locations where ``need`` is nonzero (their leaves from
    :func:`traverse_grid`)."""
    gh, gw = need.shape
    for i in range(gh):
        for j in range(gw):
            if need[i, j] == 0:
                continue
            ob = i * oi + j * oj
            w = (i * gw + j) * nte
            for k in range(nte):
                nd = leaves[w + k]
                for p in range(nodes[nd, 1], nodes[nd, 2]):
                    counts[ob + bin_off[p]] += 1
