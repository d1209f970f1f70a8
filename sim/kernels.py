"""The numba kernels of the simulated camera: block-adaptive ray casting, shading, noise.

Importing this module imports numba; :mod:`sim.shading` does that lazily and turns a
missing numba into a clear error. Arrays are flat per pixel (row-major, ``i = v * W + u``).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["depth_noise", "standard_normal", "project_vertices", "block_flags", "level_corners",
           "scatter_corners", "spread_kept", "gather", "shade_blocks", "add_grain"]


def _quantile_tables() -> tuple[np.ndarray, np.ndarray, float]:
    """The standard normal's quantile function on 4096 bins of probability: bin ``b`` covers
    p in [b / 4096, (b + 1) / 4096) and starts at ``q[b]`` with slope ``dq[b]`` (float32, linear
    inside the bin: the draws' CDF is within 2e-5 of the normal's everywhere); the two tail bins,
    beyond +-``tail`` (3.49), are drawn exactly (:func:`_normal_tail`)."""
    from statistics import NormalDist

    nd = NormalDist()
    knots = np.array([nd.inv_cdf(i / _BINS) for i in range(1, _BINS)])  # p = 1/4096 ... 4095/4096
    q, dq = np.zeros(_BINS, np.float32), np.zeros(_BINS, np.float32)
    q[1:-1] = knots[:-1]
    dq[1:-1] = np.diff(knots)
    return q, dq, float(-knots[0])


_BINS = 4096
_Q, _DQ, _TAIL = _quantile_tables()
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_UNIT = np.arange(256) / 255.0  # texel value / 255, looked up (the same float64 as the division)


@numba.njit(cache=True, nogil=True)
def _mix64(x):  # pragma: no cover (compiled)
    """SplitMix64's finaliser: a well-mixed 64-bit hash of ``x`` (Steele et al. 2014)."""
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


@numba.njit(cache=True, nogil=True)
def _uniform(x):  # pragma: no cover (compiled)
    """[0, 1) from the top 53 bits."""
    return np.float64(x >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _normal_fast(x):  # pragma: no cover (compiled)
    """N(0, 1) from the top 32 bits of the 64-bit hash ``x`` by the tabulated quantile (no
    branch; wrong, and to be replaced by :func:`_normal_tail`, where :func:`_in_tail`)."""
    t = np.uint32(x >> np.uint64(32))
    b = np.int64(t >> np.uint32(20))
    frac = (np.float32(np.int32(t & np.uint32(0xFFFFF))) + np.float32(0.5)) * np.float32(1.0 / 1048576.0)
    return _Q[b] + frac * _DQ[b]


@numba.njit(cache=True, nogil=True)
def _in_tail(x):  # pragma: no cover (compiled)
    """The top 12 bits of ``x`` pick one of the two tail bins (p < 1/4096 or p >= 4095/4096)."""
    b = x >> np.uint64(52)
    return (b == np.uint64(0)) | (b == np.uint64(_BINS - 1))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _normal_tail(x):  # pragma: no cover (compiled)
    """N(0, 1) conditioned on |z| > ``_TAIL`` (sign from the tail bin of ``x``), by Marsaglia's
    tail method (1964) with uniforms from re-hashing ``x``."""
    sign = -1.0 if (x >> np.uint64(52)) == np.uint64(0) else 1.0
    while True:
        x = _mix64(x + _GOLDEN)
        u1 = 1.0 - _uniform(x)  # (0, 1]
        x = _mix64(x + _GOLDEN)
        u2 = 1.0 - _uniform(x)
        a = -np.log(u1) / _TAIL
        if -2.0 * np.log(u2) > a * a:
            return np.float32(sign * (_TAIL + a))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _normal(x):  # pragma: no cover (compiled)
    """N(0, 1) from the 64-bit hash ``x`` (its top 32 bits; see :func:`_normal_fast`)."""
    return _normal_tail(x) if _in_tail(x) else _normal_fast(x)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def standard_normal(seed, out):  # pragma: no cover (compiled)
    """Fill ``out`` (flat float32) with N(0, 1): value ``i`` comes from the hash of (seed, i)."""
    s = np.uint64(seed)
    for i in range(out.shape[0]):
        out[i] = _normal(_mix64(s + np.uint64(i) * _GOLDEN))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _draws(seed, i0, gauss, uni, tail):  # pragma: no cover (compiled)
    """Pixels ``i0 + j``: one 64-bit hash of (seed, pixel) gives a normal (:func:`_normal`, the
    top 32 bits) and a uniform (the low 24 bits).

    The first loop has no branch (the compiler vectorises it); the draws that fall in a tail bin
    (1 in 2048) are finished in a second loop."""
    s = np.uint64(seed)
    n = gauss.shape[0]
    for j in range(n):
        x = _mix64(s + np.uint64(i0 + j) * _GOLDEN)
        uni[j] = np.float32(np.int32(x & np.uint64(0xFFFFFF))) * np.float32(1.0 / 16777216.0)
        gauss[j] = _normal_fast(x)
        tail[j] = _in_tail(x)
    for j in range(n):
        if tail[j]:
            gauss[j] = _normal_tail(_mix64(s + np.uint64(i0 + j) * _GOLDEN))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _row_jumps(a, b, jump_ratio, out):  # pragma: no cover (compiled)
    """out[c] = a depth jump between a[c] and b[c]."""
    for c in range(out.shape[0]):
        out[c] = abs(b[c] - a[c]) > jump_ratio * min(a[c], b[c])


@numba.njit(cache=True, nogil=True, error_model="numpy")
def depth_noise(depth, cos_inc, seed, z_min, z_max, k_sigma, jump_ratio, edge_dropout, grazing_cos,
                keep_below, quantum, out):  # pragma: no cover (compiled)
    """D435-like depth per pixel: one uniform (dropouts) and one normal (error) per pixel, both
    from one 64-bit hash of (seed, pixel), so a frame's noise depends on its seed alone.

    A row at a time, every loop without branches: the row's draws (:func:`_draws`), the depth
    jumps to the row below (kept for the next row) and along the row, then the pixels."""
    h, w = depth.shape
    gauss = np.empty(w, np.float32)
    uni = np.empty(w, np.float32)
    tail = np.empty(w, np.bool_)
    up = np.zeros(w, np.bool_)  # jumps between row r - 1 and row r
    down = np.zeros(w, np.bool_)  # between row r and row r + 1
    side = np.zeros(w + 1, np.bool_)  # side[c + 1]: between (r, c) and (r, c + 1); the ends stay False
    inv_quantum = 1.0 / quantum if quantum > 0 else 0.0
    for r in range(h):
        _draws(seed, r * w, gauss, uni, tail)
        row = depth[r]
        if r + 1 < h:
            _row_jumps(row, depth[r + 1], jump_ratio, down)
        else:
            down[:] = False
        _row_jumps(row[:w - 1], row[1:], jump_ratio, side[1:w])
        cos_row = cos_inc[r]
        out_row = out[r]
        for c in range(w):
            z = row[c]
            u = uni[c]
            edge = side[c] | side[c + 1] | up[c] | down[c]
            # combined without branching on u (a branch on u < edge_dropout is mispredicted often)
            ok = ((z >= z_min) & (z <= z_max) & (abs(cos_row[c]) >= grazing_cos) & (u < keep_below)
                  & ~(edge & (u < edge_dropout)))
            zz = z + gauss[c] * k_sigma * z * z
            if quantum > 0:
                zz = np.floor(zz * inv_quantum + 0.5) * quantum
            out_row[c] = zz if ok else np.float32(0.0)
        up, down = down, up


@numba.njit(cache=True, nogil=True, error_model="numpy")
def block_flags(c_gid, c_prim, c_t, q, group, nbx, nby, invalid_id, cam, code, edges, geom_edges, geom_seen,
                offsets, tri_patch, fx, fy, cx, cy, step, z_near, flags, cand, tri_v, R, origin):  # pragma: no cover
    """flags[by, bx] = 0 where every pixel of the block must see what its four corner rays hit, else 1
    (blocks that come in as 2 were kept at a coarser level and stay 0).

    A block is kept (0) when its four corner rays hit the same planar patch (or all miss) and
    no watched edge in front of that hit passes through the block, widened by half a pixel:
    then no other surface can show inside it (a patch that covers part of the block has an
    edge in it; one that covers all of it lies behind the hit at the four corners and so,
    both being planes, everywhere in the block). Patches and watched edges: see
    :func:`sim.render.edges_and_patches`. The corners are ``c_*[by * q, bx * q]`` of grids of
    the finest level; ``cam``, ``code``, ``geom_seen``: see :func:`project_vertices`. An edge
    behind every corner hit of the ``group`` x ``group`` block cells it spans is skipped.

    ``cand`` (nby, nbx), or empty to skip this: the blocks whose corners hit one or two planar
    patches (no miss) are split candidates for :func:`plan_splits`. The edge test of a block
    with two uses the farther of the two planes at the four corners (the farthest either
    plane gets inside the block), and ``cand`` ends as the one watched edge in front that
    passes through the block (edges with the same two end points count as one), -2 for
    several, -3 for none; -1 marks the other blocks.
    """
    bmax = np.empty((nby, nbx), np.float64)
    splitting = cand.shape[0] > 0
    for by in range(nby):
        for bx in range(nbx):
            if splitting:
                cand[by, bx] = -1
            if flags[by, bx] == 2:  # kept at a coarser level: nothing to test
                flags[by, bx] = 0
                bmax[by, bx] = -np.inf
                continue
            y0, x0 = by * q, bx * q
            g = c_gid[y0, x0]
            p = tri_patch[offsets[g] + c_prim[y0, x0]] if g != invalid_id else -1
            same = True
            zmax = 0.0
            for y, x in ((y0, x0), (y0, x0 + q), (y0 + q, x0), (y0 + q, x0 + q)):
                if c_gid[y, x] != g or (g != invalid_id and tri_patch[offsets[g] + c_prim[y, x]] != p):
                    same = False
                zmax = max(zmax, c_t[y, x])
            flags[by, bx] = 0 if same else 1
            bmax[by, bx] = np.inf if g == invalid_id else zmax
            if splitting and same and g != invalid_id:
                cand[by, bx] = -3  # one plane: the corner hits bound it over the block
            elif splitting and not same:
                z2 = _two_patch_zmax(c_gid, c_prim, y0, x0, q, invalid_id, offsets, tri_patch, tri_v, R, origin, fx,
                                     fy, cx, cy, step)
                if z2 > 0.0:
                    cand[by, bx] = -3
                    bmax[by, bx] = z2
    r = step / 4.0 + 0.5  # a segment point lies within step/4 of a sample; +0.5 px margin
    lo_u, lo_v = -r, -r
    hi_u, hi_v = nbx * step + r, nby * step + r
    ncy, ncx = -(-nby // group), -(-nbx // group)
    cell = np.full((ncy, ncx), -np.inf)  # the farthest corner hit of the blocks to test in each cell
    for by in range(nby):
        for bx in range(nbx):
            if flags[by, bx] == 0 or (splitting and cand[by, bx] != -1):
                cell[by // group, bx // group] = max(cell[by // group, bx // group], bmax[by, bx])
    for gi in range(geom_edges.shape[0] - 1):
        if geom_seen[gi]:
            _flag_edges(edges, geom_edges[gi], geom_edges[gi + 1], cam, code, bmax, cell, group, nbx, nby, fx, fy,
                        cx, cy, step, z_near, r, lo_u, hi_u, lo_v, hi_v, flags, cand)


@numba.njit(cache=True, nogil=True)
def _same_edge(edges, cam, e1, e2):  # pragma: no cover (compiled)
    """Edges ``e1`` and ``e2`` join the same two points (meshes that do not share vertices
    between faces have two edges along each crease)."""
    a1, b1, a2, b2 = edges[e1, 0], edges[e1, 1], edges[e2, 0], edges[e2, 1]
    same_ab = cam[a1, 0] == cam[a2, 0] and cam[a1, 1] == cam[a2, 1] and cam[a1, 2] == cam[a2, 2] and (
        cam[b1, 0] == cam[b2, 0] and cam[b1, 1] == cam[b2, 1] and cam[b1, 2] == cam[b2, 2])
    same_ba = cam[a1, 0] == cam[b2, 0] and cam[a1, 1] == cam[b2, 1] and cam[a1, 2] == cam[b2, 2] and (
        cam[b1, 0] == cam[a2, 0] and cam[b1, 1] == cam[a2, 1] and cam[b1, 2] == cam[a2, 2])
    return same_ab or same_ba


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _plane_z(tri, tri_v, R, origin, u, v, fx, fy, cx, cy):  # pragma: no cover (compiled)
    """z depth (optical frame) at pixel (u, v) of the plane of triangle ``tri``; <= 0 where the
    ray through the pixel meets it behind the camera or not at all."""
    dx, dy = (u - cx) / fx, (v - cy) / fy
    d0 = R[0, 0] * dx + R[0, 1] * dy + R[0, 2]
    d1 = R[1, 0] * dx + R[1, 1] * dy + R[1, 2]
    d2 = R[2, 0] * dx + R[2, 1] * dy + R[2, 2]
    ax, ay, az = tri_v[tri, 0, 0], tri_v[tri, 0, 1], tri_v[tri, 0, 2]
    e1x, e1y, e1z = tri_v[tri, 1, 0] - ax, tri_v[tri, 1, 1] - ay, tri_v[tri, 1, 2] - az
    e2x, e2y, e2z = tri_v[tri, 2, 0] - ax, tri_v[tri, 2, 1] - ay, tri_v[tri, 2, 2] - az
    nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
    den = nx * d0 + ny * d1 + nz * d2
    num = nx * (ax - origin[0]) + ny * (ay - origin[1]) + nz * (az - origin[2])
    if den == 0.0:
        return -1.0
    return num / den


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _two_patch_zmax(c_gid, c_prim, y0, x0, q, invalid_id, offsets, tri_patch, tri_v, R, origin, fx, fy, cx, cy,
                    step):  # pragma: no cover (compiled)
    """For a block whose four corners hit exactly two planar patches (no miss): the farthest z
    either patch's plane has at the four corners (and so anywhere in the block: 1/z is affine
    in the pixel coordinates); 0 for any other block or a plane seen edge-on or from behind."""
    pa = pb = -1
    ta = tb = -1
    for y, x in ((y0, x0), (y0, x0 + q), (y0 + q, x0), (y0 + q, x0 + q)):
        g = c_gid[y, x]
        if g == invalid_id:
            return 0.0
        tri = offsets[g] + c_prim[y, x]
        p = tri_patch[tri]
        if pa == -1 or p == pa:
            pa, ta = p, tri
        elif pb == -1 or p == pb:
            pb, tb = p, tri
        else:
            return 0.0
    if pb == -1:
        return 0.0
    zmax = 0.0
    for y, x in ((y0, x0), (y0, x0 + q), (y0 + q, x0), (y0 + q, x0 + q)):
        u, v = float(x) * step / q, float(y) * step / q
        for tri in (ta, tb):
            z = _plane_z(tri, tri_v, R, origin, u, v, fx, fy, cx, cy)
            if not z > 0.0:
                return 0.0
            zmax = max(zmax, z)
    return zmax


@numba.njit(cache=True, nogil=True, error_model="numpy")
def project_vertices(verts, geom_verts, geom_box, R, origin, fx, fy, cx, cy, lo_u, hi_u, lo_v, hi_v, z_near, cam,
                     code, geom_seen):  # pragma: no cover (compiled)
    """Once per frame: vertices in the camera frame (``cam``) and their view-frustum outcodes
    (``code``, the image widened to [lo, hi]) for every geometry whose bounding box is in view
    (``geom_seen``); the others are left alone."""
    box = np.empty(3, np.float64)
    for gi in range(geom_verts.shape[0] - 1):
        all_out = np.uint8(31)
        for corner in range(8):  # the bounding box against the view frustum (planes through the eye, near)
            for c in range(3):
                box[c] = geom_box[gi, (corner >> c) & 1, c] - origin[c]
            x = R[0, 0] * box[0] + R[1, 0] * box[1] + R[2, 0] * box[2]
            y = R[0, 1] * box[0] + R[1, 1] * box[1] + R[2, 1] * box[2]
            z = R[0, 2] * box[0] + R[1, 2] * box[1] + R[2, 2] * box[2]
            all_out &= _outcode(x, y, z, fx, fy, cx, cy, lo_u, hi_u, lo_v, hi_v, z_near)
        geom_seen[gi] = all_out == 0
        if all_out != 0:
            continue
        for k in range(geom_verts[gi], geom_verts[gi + 1]):  # map -> camera: R^T (p - origin)
            px, py, pz = verts[k, 0] - origin[0], verts[k, 1] - origin[1], verts[k, 2] - origin[2]
            for c in range(3):
                cam[k, c] = R[0, c] * px + R[1, c] * py + R[2, c] * pz
            code[k] = _outcode(cam[k, 0], cam[k, 1], cam[k, 2], fx, fy, cx, cy, lo_u, hi_u, lo_v, hi_v, z_near)


@numba.njit(cache=True, nogil=True)
def level_corners(parent, q, s, known, fx, fy, cx, cy, R, origin, d_cam, R32, o32, width, height, flags, rays, ys,
                  xs):  # pragma: no cover (compiled)
    """One level of the coarse-to-fine block test: ``flags`` (ny, nx) starts at 0 (to test) for the
    top level (``parent`` empty) and the children of flagged ``parent`` blocks, 2 (kept) for the
    rest; the rays of the corners still to cast go to ``rays``, their grid cells to ``ys, xs``.
    A corner inside the image gets the very ray :func:`gather` would give its pixel (so its hit
    can stand for the pixel's). Returns how many."""
    ny, nx = flags.shape
    n = 0
    for by in range(ny):
        for bx in range(nx):
            test = parent.shape[0] == 0 or parent[by // 2, bx // 2] == 1
            flags[by, bx] = 0 if test else 2
            if not test:
                continue
            for y, x in ((by * q, bx * q), (by * q, bx * q + q), (by * q + q, bx * q), (by * q + q, bx * q + q)):
                if known[y, x]:
                    continue
                known[y, x] = True
                if x * s < width and y * s < height:
                    i = y * s * width + x * s
                    px, py, pz = d_cam[i, 0], d_cam[i, 1], d_cam[i, 2]
                    for c in range(3):
                        rays[n, c] = o32[c]
                        rays[n, 3 + c] = R32[c, 0] * px + R32[c, 1] * py + R32[c, 2] * pz
                else:
                    dx, dy = (x * s - cx) / fx, (y * s - cy) / fy
                    for c in range(3):
                        rays[n, c] = origin[c]
                        rays[n, 3 + c] = R[c, 0] * dx + R[c, 1] * dy + R[c, 2]
                ys[n], xs[n] = y, x
                n += 1
    return n


@numba.njit(cache=True, nogil=True)
def scatter_corners(ys, xs, r_gid, r_prim, r_t, r_uv, r_normal, gid, prim, t_hit, uv, normal):  # pragma: no cover
    """Put the cast corner hits into the finest-level grids."""
    for k in range(ys.shape[0]):
        y, x = ys[k], xs[k]
        gid[y, x] = r_gid[k]
        prim[y, x] = r_prim[k]
        t_hit[y, x] = r_t[k]
        uv[y, x, 0] = r_uv[k, 0]
        uv[y, x, 1] = r_uv[k, 1]
        for c in range(3):
            normal[y, x, c] = r_normal[k, c]


@numba.njit(cache=True, nogil=True)
def spread_kept(flags, q, gid, prim, normal):  # pragma: no cover (compiled)
    """Every finest-level corner inside a block kept at level ``q`` takes the block's corner hit."""
    ny, nx = flags.shape
    for by in range(ny):
        for bx in range(nx):
            if flags[by, bx] != 0:
                continue
            y0, x0 = by * q, bx * q
            for y in range(y0, y0 + q):
                for x in range(x0, x0 + q):
                    gid[y, x] = gid[y0, x0]
                    prim[y, x] = prim[y0, x0]
                    for c in range(3):
                        normal[y, x, c] = normal[y0, x0, c]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _outcode(x, y, z, fx, fy, cx, cy, lo_u, hi_u, lo_v, hi_v, z_near):  # pragma: no cover (compiled)
    """Bits of the view-frustum half-spaces (u = fx x / z + cx outside [lo_u, hi_u], ...) a point is outside."""
    code = np.uint8(0)
    if z < z_near:
        code |= 1
    if fx * x + (cx - lo_u) * z < 0.0:
        code |= 2
    if fx * x + (cx - hi_u) * z > 0.0:
        code |= 4
    if fy * y + (cy - lo_v) * z < 0.0:
        code |= 8
    if fy * y + (cy - hi_v) * z > 0.0:
        code |= 16
    return code


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _project_edge(cam, a, b, z_near, fx, fy, cx, cy):  # pragma: no cover (compiled)
    """The image of edge (a, b) (camera-frame vertices ``cam``), clipped ``z_near`` in front of the
    camera: (in front at all, ua, va, za, ub, vb, zb)."""
    xa, ya, za = cam[a, 0], cam[a, 1], cam[a, 2]
    xb, yb, zb = cam[b, 0], cam[b, 1], cam[b, 2]
    if za < z_near and zb < z_near:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if za < z_near:
        s = (z_near - za) / (zb - za)
        xa, ya, za = xa + s * (xb - xa), ya + s * (yb - ya), z_near
    elif zb < z_near:
        s = (z_near - zb) / (za - zb)
        xb, yb, zb = xb + s * (xa - xb), yb + s * (ya - yb), z_near
    return True, fx * xa / za + cx, fy * ya / za + cy, za, fx * xb / zb + cx, fy * yb / zb + cy, zb


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _flag_edges(edges, e_lo, e_hi, cam, code, bmax, cell, group, nbx, nby, fx, fy, cx, cy, step, z_near, r, lo_u,
                hi_u, lo_v, hi_v, flags, cand):  # pragma: no cover (compiled)
    """Flag the blocks that edges ``e_lo:e_hi`` pass through in front of the blocks' corner hits
    (and note them in the split candidates' ``cand``, see :func:`block_flags`)."""
    splitting = cand.shape[0] > 0
    half = step / 2.0
    for e in range(e_lo, e_hi):
        a, b = edges[e, 0], edges[e, 1]
        if code[a] & code[b]:
            continue  # both ends outside the same side of the view
        ok, ua, va, za, ub, vb, zb = _project_edge(cam, a, b, z_near, fx, fy, cx, cy)
        if not ok:
            continue
        du, dv = ub - ua, vb - va
        t0, t1 = 0.0, 1.0  # Liang-Barsky clip to the block grid
        ok = True
        for pp, qq in ((-du, ua - lo_u), (du, hi_u - ua), (-dv, va - lo_v), (dv, hi_v - va)):
            if pp == 0.0:
                if qq < 0.0:
                    ok = False
            elif pp < 0.0:
                t0 = max(t0, qq / pp)
            else:
                t1 = min(t1, qq / pp)
        if not ok or t0 > t1:
            continue
        # behind every corner hit of the cells the clipped segment spans: it cannot hide anything
        cell_px = group * step
        u0, u1 = ua + du * t0, ua + du * t1
        v0, v1 = va + dv * t0, va + dv * t1
        cx0 = max(int(np.floor((min(u0, u1) - r) / cell_px)), 0)
        cx1 = min(int(np.floor((max(u0, u1) + r) / cell_px)), cell.shape[1] - 1)
        cy0 = max(int(np.floor((min(v0, v1) - r) / cell_px)), 0)
        cy1 = min(int(np.floor((max(v0, v1) + r) / cell_px)), cell.shape[0] - 1)
        far = -np.inf
        for yy in range(cy0, cy1 + 1):
            for xx in range(cx0, cx1 + 1):
                far = max(far, cell[yy, xx])
        if min(za, zb) > far * (1.0 + 1e-5) + 1e-6:
            continue
        length = np.hypot(du, dv) * (t1 - t0)
        ns = int(length / half) + 1
        dl = (t1 - t0) / (2.0 * ns)
        ia, ib = 1.0 / za, 1.0 / zb  # 1/z is linear along the projected segment
        for k in range(ns + 1):
            lam = t0 + (t1 - t0) * k / ns
            l0, l1 = max(t0, lam - dl), min(t1, lam + dl)
            zmin = min(1.0 / (ia + l0 * (ib - ia)), 1.0 / (ia + l1 * (ib - ia)))
            u, v = ua + du * lam, va + dv * lam
            bx0 = max(int(np.floor((u - r) / step)), 0)
            bx1 = min(int(np.floor((u + r) / step)), nbx - 1)
            by0 = max(int(np.floor((v - r) / step)), 0)
            by1 = min(int(np.floor((v + r) / step)), nby - 1)
            for by in range(by0, by1 + 1):
                for bx in range(bx0, bx1 + 1):
                    f = flags[by, bx]
                    c = cand[by, bx] if splitting else -1
                    if f != 0 and (c == -1 or c == -2 or c == e):
                        continue  # flagged already, and nothing more to note
                    if zmin <= bmax[by, bx] * (1.0 + 1e-5) + 1e-6:
                        if f == 0:
                            flags[by, bx] = 1
                        if c == -3:
                            cand[by, bx] = e
                        elif c >= 0 and c != e and not _same_edge(edges, cam, c, e):
                            cand[by, bx] = -2

@numba.njit(cache=True, nogil=True, error_model="numpy")
def plan_splits(flags, cand, edges, cam, c_gid, c_prim, offsets, tri_patch, fx, fy, cx, cy, step, z_near, band,
                width, height, R, origin, line, side_corner, rays, samples, seg_ray,
                seg_edge):  # pragma: no cover (compiled)
    """Blocks of the finest level split by one edge: their pixels outside a band along the edge
    are shaded in closed form from the patch on their side, and only the band is cast.

    A candidate of :func:`block_flags` with exactly one watched edge in front qualifies when the
    edge's image crosses the whole block (its ends a pixel beyond it), every corner lies more
    than ``band`` pixels from the edge's line and the corners on each side of it hit one patch.
    Then nothing else can show outside the band on a side with corners: another surface would
    need an edge in the block, or cover that side's part of the block, lying behind that side's
    patch at the vertices of that part (its corners and the points where the band's border
    crosses the block's border) and so, both being planes, everywhere in it. A side without
    corners is cast. The border points are not known yet: their rays go to ``rays`` for
    :func:`confirm_splits`, ``samples[by, bx]`` listing the block's (2 x ray + side, 0 = the
    line's positive side; -1 unused). A point on a border between two blocks split by the same
    edge serves both (``seg_ray``, ``seg_edge``: per border segment, horizontal then vertical,
    and side, the ray and the edge it was made for; ``seg_edge`` is reset here to -1, none).
    Qualifying blocks get flag 3, ``line[by, bx]`` = (a, b, c) with a u + b v + c the signed
    distance to the line in pixels, and ``side_corner[by, bx]`` = the
    corners (row-major over the corner grid) whose hits stand for the positive and the negative
    side, -1 for a side without corners. Returns how many rays."""
    nby, nbx = flags.shape
    nc = nbx + 1
    n = 0
    su = np.empty(4)
    sv = np.empty(4)
    ss = np.empty(4)
    ci = np.empty(4, np.int64)
    seg_edge[:] = -1  # a segment's ray counts only where its edge was noted this frame
    for by in range(nby):
        for bx in range(nbx):
            e = cand[by, bx]
            if e < 0 or flags[by, bx] != 1:
                continue
            u0, v0 = float(bx * step), float(by * step)
            if u0 >= width or v0 >= height:
                continue
            ok, ua, va, _, ub, vb, _ = _project_edge(cam, edges[e, 0], edges[e, 1], z_near, fx, fy, cx, cy)
            if not ok:
                continue
            length = np.hypot(ub - ua, vb - va)
            if not length > 1e-9:
                continue
            ex, ey = (ub - ua) / length, (vb - va) / length
            la, lb = -ey, ex  # the line's unit normal
            lc = -(la * ua + lb * va)
            # corners counter-clockwise around the block: (u0, v0), (u1, v0), (u1, v1), (u0, v1)
            su[0], sv[0], ci[0] = u0, v0, by * nc + bx
            su[1], sv[1], ci[1] = u0 + step, v0, by * nc + bx + 1
            su[2], sv[2], ci[2] = u0 + step, v0 + step, (by + 1) * nc + bx + 1
            su[3], sv[3], ci[3] = u0, v0 + step, (by + 1) * nc + bx
            t_lo, t_hi = np.inf, -np.inf
            ok = True
            pos = neg = -1
            p_pos = p_neg = -1
            for k in range(4):
                t = ex * (su[k] - ua) + ey * (sv[k] - va)
                t_lo, t_hi = min(t_lo, t), max(t_hi, t)
                ss[k] = la * su[k] + lb * sv[k] + lc
                if abs(ss[k]) <= band:
                    ok = False
                j = ci[k]
                p = tri_patch[offsets[c_gid[j]] + c_prim[j]]
                if ss[k] > 0:
                    if p_pos == -1:
                        p_pos, pos = p, j
                    elif p != p_pos:
                        ok = False
                else:
                    if p_neg == -1:
                        p_neg, neg = p, j
                    elif p != p_neg:
                        ok = False
            if not ok or t_lo < 1.0 or t_hi > length - 1.0:
                continue
            m = 0
            for side in range(2):  # where the band's borders s = +band, -band cross the block's border
                if (pos if side == 0 else neg) == -1:
                    continue  # no corner on this side: its pixels are cast
                target = band if side == 0 else -band
                for k in range(4):
                    k2 = (k + 1) % 4
                    da, db = ss[k] - target, ss[k2] - target
                    if (da > 0) != (db > 0):
                        # the border segment: top, right, bottom, left (horizontal ones kind 0)
                        kind = k % 2
                        sy = by + (1 if k == 2 else 0)
                        sx = bx + (1 if k == 1 else 0)
                        if seg_edge[kind, sy, sx, side] == e:
                            r = seg_ray[kind, sy, sx, side]
                        else:
                            lam = da / (da - db)
                            pu = su[k] + lam * (su[k2] - su[k])
                            pv = sv[k] + lam * (sv[k2] - sv[k])
                            dx, dy = (pu - cx) / fx, (pv - cy) / fy
                            for c in range(3):
                                rays[n, c] = origin[c]
                                rays[n, 3 + c] = R[c, 0] * dx + R[c, 1] * dy + R[c, 2]
                            r = n
                            n += 1
                            seg_ray[kind, sy, sx, side] = r
                            seg_edge[kind, sy, sx, side] = e
                        if m < 4:
                            samples[by, bx, m] = 2 * r + side
                        m += 1
            if m % 2 or m > 4:  # a border through a corner (cannot happen: corners are off the band)
                continue
            for j in range(m, 4):
                samples[by, bx, j] = -1
            flags[by, bx] = 3
            line[by, bx, 0], line[by, bx, 1], line[by, bx, 2] = la, lb, lc
            side_corner[by, bx, 0], side_corner[by, bx, 1] = pos, neg
    return n


@numba.njit(cache=True, nogil=True)
def confirm_splits(flags, side_corner, samples, r_gid, r_prim, c_gid, c_prim, offsets, tri_patch,
                   invalid_id):  # pragma: no cover (compiled)
    """A split block whose band-border rays (:func:`plan_splits`) do not all hit their side's
    patch goes back to flag 1 (every pixel cast)."""
    nby, nbx = flags.shape
    for by in range(nby):
        for bx in range(nbx):
            if flags[by, bx] != 3:
                continue
            for m in range(4):
                code = samples[by, bx, m]
                if code < 0:
                    break
                k, side = code // 2, code % 2
                j = side_corner[by, bx, side]
                g = r_gid[k]
                if g == invalid_id or tri_patch[offsets[g] + r_prim[k]] != tri_patch[offsets[c_gid[j]] + c_prim[j]]:
                    flags[by, bx] = 1
                    break


@numba.njit(cache=True, nogil=True)
def gather(flags, step, width, height, d_cam, R, origin, line, band, side_corner, idx, rays, tl_pix,
           tl_corner):  # pragma: no cover (compiled)
    """Rays (origin, direction in ``map``) of every pixel of the flagged blocks but their top-left
    one, whose corner ray was cast already (unless ``step`` is 1: no corners), and of the pixels
    of split blocks (flag 3, :func:`plan_splits`) within ``band`` pixels of their ``line`` or on
    a side without corners;
    ``idx[k]`` = the pixel of ray ``k``, ``tl_pix[j]`` = a top-left pixel, ``tl_corner[j]`` = its
    corner (row-major, ``nbx + 1`` per row). Returns how many rays and how many top-left pixels."""
    nby, nbx = flags.shape
    n = n_tl = 0
    for by in range(nby):
        for bx in range(nbx):
            f = flags[by, bx]
            if f == 0:
                continue
            if step > 1 and by * step < height and bx * step < width:
                tl_pix[n_tl] = by * step * width + bx * step
                tl_corner[n_tl] = by * (nbx + 1) + bx
                n_tl += 1
            for v in range(by * step, min((by + 1) * step, height)):
                for u in range(bx * step, min((bx + 1) * step, width)):
                    if step > 1 and u == bx * step and v == by * step:
                        continue
                    if f == 3:
                        sd = line[by, bx, 0] * u + line[by, bx, 1] * v + line[by, bx, 2]
                        if abs(sd) > band and side_corner[by, bx, 0 if sd > 0 else 1] >= 0:
                            continue  # shaded from its side's patch
                    i = v * width + u
                    idx[n] = i
                    x, y, z = d_cam[i, 0], d_cam[i, 1], d_cam[i, 2]
                    for c in range(3):
                        rays[n, c] = origin[c]
                        rays[n, 3 + c] = R[c, 0] * x + R[c, 1] * y + R[c, 2] * z
                    n += 1
    return n, n_tl


@numba.njit(cache=True, nogil=True, error_model="numpy")
def shade_blocks(flags, step, width, height, c_gid, c_prim, c_t, c_uv, c_normal, tri_patch, invalid_id, d_cam, R32,
                 inv_len, R, origin, fx, fy, cx, cy, tri_v, tl_pix, tl_corner, idx, f_t, f_gid, f_prim, f_uv, f_normal,
                 offsets, tri_color, tri_uv, tri_tex, tex_data, tex_off, tex_w, tex_h, geom_instance, class_lut,
                 background, ambient, sun_w, sun, headlight, tint, line, band, side_corner, color_out, depth_out,
                 cos_out, inst_out, cls_out):  # pragma: no cover (compiled)
    """Colour, z depth, incidence cosine and masks of every pixel.

    Pixels of flagged blocks take their hit from open3d's ``cast_rays`` (row ``k`` of ``f_*``
    is pixel ``idx[k]``; pixel ``tl_pix[j]``, a block's top-left, from its corner ``tl_corner[j]``'s
    ray, ``c_*``); pixels of
    kept blocks meet the triangle their block's corners hit, in closed form: Moller-Trumbore,
    with the barycentrics open3d reports (u weighs vertex 1, v vertex 2). The ray through
    pixel (u, v) is D = d0 + u du + v dv, so every term is a dot product of D with a
    per-block vector. Colour: albedo (texture at the hit's UV, nearest texel, or the base
    colour) x (ambient + sun + headlight Lambert) x tint.
    """
    miss = geom_instance[geom_instance.shape[0] - 1]
    m = idx.shape[0]
    for k in range(m + tl_pix.shape[0]):  # the cast pixels, then the flagged blocks' top-left ones
        if k < m:
            i, g, prim, t = idx[k], f_gid[k], f_prim[k], f_t[k]
            uv0, uv1, n0, n1, n2 = f_uv[k, 0], f_uv[k, 1], f_normal[k, 0], f_normal[k, 1], f_normal[k, 2]
        else:
            i, j = tl_pix[k - m], tl_corner[k - m]
            g, prim, t = c_gid[j], c_prim[j], c_t[j]
            uv0, uv1, n0, n1, n2 = c_uv[j, 0], c_uv[j, 1], c_normal[j, 0], c_normal[j, 1], c_normal[j, 2]
        if g == invalid_id:
            depth_out[i] = 0.0
            cos_out[i] = 0.0
            inst_out[i] = miss
            cls_out[i] = class_lut[miss]
            for c in range(3):
                color_out[i, c] = background[c]
            continue
        depth_out[i] = t
        nx, ny, nz = n0, n1, n2
        ux, uy, uz = d_cam[i, 0], d_cam[i, 1], d_cam[i, 2]  # the ray in map: R @ d_cam
        dn = (nx * (R32[0, 0] * ux + R32[0, 1] * uy + R32[0, 2] * uz)
              + ny * (R32[1, 0] * ux + R32[1, 1] * uy + R32[1, 2] * uz)
              + nz * (R32[2, 0] * ux + R32[2, 1] * uy + R32[2, 2] * uz)) * inv_len[i]
        if dn > 0:  # seen from behind: light the side facing the camera
            nx, ny, nz, dn = -nx, -ny, -nz, -dn
        cos_out[i] = -dn
        tri = offsets[g] + prim
        r, gg, b = tri_color[tri, 0], tri_color[tri, 1], tri_color[tri, 2]
        tex = tri_tex[tri]
        if tex >= 0:
            b1, b2 = uv0, uv1
            u0, v0 = tri_uv[tri, 0, 0], tri_uv[tri, 0, 1]
            tu = u0 + (tri_uv[tri, 1, 0] - u0) * b1 + (tri_uv[tri, 2, 0] - u0) * b2
            tv = v0 + (tri_uv[tri, 1, 1] - v0) * b1 + (tri_uv[tri, 2, 1] - v0) * b2
            tu -= np.floor(tu)
            tv -= np.floor(tv)
            w, h = tex_w[tex], tex_h[tex]
            base = tex_off[tex] + (min(int((1.0 - tv) * h), h - 1) * w + min(int(tu * w), w - 1)) * 3
            r *= _UNIT[tex_data[base]]
            gg *= _UNIT[tex_data[base + 1]]
            b *= _UNIT[tex_data[base + 2]]
        light = ambient + sun_w * max(nx * sun[0] + ny * sun[1] + nz * sun[2], 0.0) - headlight * dn
        vals = (r * light * tint[0], gg * light * tint[1], b * light * tint[2])
        for c in range(3):
            x = vals[c] * 255.0 + 0.5
            color_out[i, c] = 255 if x >= 255.0 else (0 if x <= 0.0 else np.uint8(x))
        ins = geom_instance[g]
        inst_out[i] = ins
        cls_out[i] = class_lut[ins]

    d0 = np.empty(3)
    du = np.empty(3)
    dv = np.empty(3)
    for c in range(3):  # the map ray through pixel (u, v), z = 1 in the optical frame
        du[c] = R[c, 0] / fx
        dv[c] = R[c, 1] / fy
        d0[c] = R[c, 2] - cx * du[c] - cy * dv[c]
    nby, nbx = flags.shape
    nc = nbx + 1
    run_end = np.empty(nbx, np.int64)  # per block row: kept runs [bx, run_end[bx]) of one patch
    coef = np.empty((nbx, 20))
    rgb0 = np.empty(3, np.float32)
    light = np.empty(width)  # scratch of the kept runs
    texel = np.empty(width, np.int64)
    plane = np.empty((3, width), np.uint8)
    for by in range(nby):  # the kept blocks, a block row at a time
        v_lo, v_hi = by * step, min((by + 1) * step, height)
        bx = 0
        while bx < nbx:
            if flags[by, bx] != 0:
                run_end[bx] = -1
                bx += 1
                continue
            i0 = by * nc + bx
            g = c_gid[i0]
            tri = offsets[g] + c_prim[i0] if g != invalid_id else -1
            patch = tri_patch[tri] if g != invalid_id else -1
            e = bx + 1
            while e < nbx and flags[by, e] == 0 and c_gid[i0 + e - bx] == g and (
                    g == invalid_id or tri_patch[offsets[g] + c_prim[i0 + e - bx]] == patch):
                e += 1
            run_end[bx] = e
            if g != invalid_id:  # one plane and one texture mapping over the run: the first triangle's
                _plane_terms(tri, i0, tri_v, origin, c_normal, d0, du, dv, sun, coef[bx])
            bx = e
        for v in range(v_lo, v_hi):
            bx = 0
            while bx < nbx:
                e = run_end[bx]
                if e < 0:
                    bx += 1
                    continue
                i0 = by * nc + bx
                g = c_gid[i0]
                u_lo, u_hi = bx * step, min(e * step, width)
                if g == invalid_id:
                    for u in range(u_lo, u_hi):
                        i = v * width + u
                        depth_out[i] = 0.0
                        cos_out[i] = 0.0
                        inst_out[i] = miss
                        cls_out[i] = class_lut[miss]
                        for c in range(3):
                            color_out[i, c] = background[c]
                    bx = e
                    continue
                cf = coef[bx]
                det_v0 = cf[0] + v * cf[2]
                bu_v0 = cf[3] + v * cf[5]
                bv_v0 = cf[6] + v * cf[8]
                nd_v0 = cf[9] + v * cf[11]
                det_u, bu_u, bv_u, nd_u, t_num = cf[1], cf[4], cf[7], cf[10], cf[12]
                tri = offsets[g] + c_prim[i0]
                lit = ambient + sun_w * cf[13]
                r0, g0, b0 = tri_color[tri, 0] * tint[0], tri_color[tri, 1] * tint[1], tri_color[tri, 2] * tint[2]
                tex = tri_tex[tri]
                ins = geom_instance[g]
                cls = class_lut[ins]
                # the run's texture mapping, read once (the compiler cannot hoist these loads
                # past the stores below: the arrays might alias)
                t = max(tex, 0)
                u0, v0 = tri_uv[tri, 0, 0], tri_uv[tri, 0, 1]
                u1, u2 = tri_uv[tri, 1, 0] - u0, tri_uv[tri, 2, 0] - u0
                v1, v2 = tri_uv[tri, 1, 1] - v0, tri_uv[tri, 2, 1] - v0
                w, h, t_off = tex_w[t], tex_h[t], tex_off[t]
                i0 = v * width + u_lo
                n = u_hi - u_lo
                rgb0[0], rgb0[1], rgb0[2] = r0, g0, b0
                _shade_run(float(u_lo), det_v0, det_u, bu_v0, bu_u, bv_v0, bv_u, nd_v0, nd_u, t_num, lit, headlight,
                           rgb0, tex >= 0, u0, v0, u1, u2, v1, v2, w, h, t_off, tex_data, ins, cls, light, texel,
                           plane, inv_len[i0:i0 + n], depth_out[i0:i0 + n], cos_out[i0:i0 + n], color_out[i0:i0 + n],
                           inst_out[i0:i0 + n], cls_out[i0:i0 + n])
                bx = e
    split_coef = np.empty((2, 20))
    s_rgb, s_uv, s_tex, s_lit = np.empty((2, 3)), np.empty((2, 6)), np.zeros((2, 4), np.int64), np.empty(2)
    s_ins, s_cls = np.zeros(2, np.int64), np.zeros(2, np.int64)
    # split blocks (flag 3): each side of the band from its patch, in closed form
    _shade_splits(flags, step, width, height, line, band, side_corner, c_gid, c_prim, c_normal, tri_v, origin, d0, du,
                  dv, sun, split_coef, inv_len, offsets, tri_color, tri_uv, tri_tex, tex_data, tex_off, tex_w, tex_h,
                  geom_instance, class_lut, ambient, sun_w, headlight, tint, s_rgb, s_uv, s_tex, s_lit, s_ins, s_cls,
                  color_out, depth_out, cos_out, inst_out, cls_out)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _shade_splits(flags, step, width, height, line, band, side_corner, c_gid, c_prim, c_normal, tri_v, origin, d0,
                  du, dv, sun, cf, inv_len, offsets, tri_color, tri_uv, tri_tex, tex_data, tex_off, tex_w, tex_h,
                  geom_instance, class_lut, ambient, sun_w, headlight, tint, rgb, tex_uv, tex_i, lit, ins, cls,
                  color_out, depth_out, cos_out, inst_out, cls_out):  # pragma: no cover (compiled)
    """The pixels of every split block (flag 3) off its band on a side with corners, but its top-left
    one: the plane and texture mapping of the triangle hit by that side's corner, as
    :func:`_shade_run` does it. ``cf`` (2, 20), ``rgb`` (2, 3), ``tex_uv`` (2, 6), ``tex_i`` (2, 4:
    texture or -1, width, height, offset), ``lit``, ``ins``, ``cls`` (2,): scratch, the two sides'
    terms; a pixel picks its side's row by index (a branch on the side would be mispredicted
    half the time)."""
    nby, nbx = flags.shape
    for by in range(nby):
        for bx in range(nbx):
            if flags[by, bx] != 3:
                continue
            la, lb, lc = line[by, bx, 0], line[by, bx, 1], line[by, bx, 2]
            for side in range(2):
                j0 = side_corner[by, bx, side]
                if j0 < 0:
                    continue  # no corner on this side: cast
                g = c_gid[j0]
                tri = offsets[g] + c_prim[j0]
                _plane_terms(tri, j0, tri_v, origin, c_normal, d0, du, dv, sun, cf[side])
                lit[side] = ambient + sun_w * cf[side, 13]
                for c in range(3):
                    rgb[side, c] = tri_color[tri, c] * tint[c]
                tex = tri_tex[tri]
                t = max(tex, 0)
                u0, v0 = tri_uv[tri, 0, 0], tri_uv[tri, 0, 1]
                tex_uv[side, 0], tex_uv[side, 1] = u0, v0
                tex_uv[side, 2], tex_uv[side, 3] = tri_uv[tri, 1, 0] - u0, tri_uv[tri, 2, 0] - u0
                tex_uv[side, 4], tex_uv[side, 5] = tri_uv[tri, 1, 1] - v0, tri_uv[tri, 2, 1] - v0
                tex_i[side, 0], tex_i[side, 1], tex_i[side, 2], tex_i[side, 3] = tex, tex_w[t], tex_h[t], tex_off[t]
                ins[side] = geom_instance[g]
                cls[side] = class_lut[geom_instance[g]]
            has_pos, has_neg = side_corner[by, bx, 0] >= 0, side_corner[by, bx, 1] >= 0
            for v in range(by * step, min((by + 1) * step, height)):
                for u in range(bx * step, min((bx + 1) * step, width)):
                    sd = la * u + lb * v + lc
                    side = 0 if sd > 0 else 1
                    off = abs(sd) <= band or not (has_pos if side == 0 else has_neg)
                    if off or (u == bx * step and v == by * step):
                        continue  # cast (the band, a side without corners) or the top-left pixel (its corner)
                    k = cf[side]
                    i = v * width + u
                    fu = float(u)
                    inv_det = 1.0 / ((k[0] + v * k[2]) + fu * k[1])
                    depth_out[i] = k[12] * inv_det
                    cos_i = abs((k[9] + v * k[11]) + fu * k[10]) * inv_len[i]
                    cos_out[i] = cos_i
                    light = lit[side] + headlight * cos_i
                    r0, g0, b0 = rgb[side, 0] * light, rgb[side, 1] * light, rgb[side, 2] * light
                    if tex_i[side, 0] >= 0:
                        b1 = ((k[3] + v * k[5]) + fu * k[4]) * inv_det
                        b2 = ((k[6] + v * k[8]) + fu * k[7]) * inv_det
                        tu = tex_uv[side, 0] + tex_uv[side, 2] * b1 + tex_uv[side, 3] * b2
                        tv = tex_uv[side, 1] + tex_uv[side, 4] * b1 + tex_uv[side, 5] * b2
                        tu -= np.floor(tu)
                        tv -= np.floor(tv)
                        w, h = tex_i[side, 1], tex_i[side, 2]
                        texel = tex_i[side, 3] + (min(int((1.0 - tv) * h), h - 1) * w + min(int(tu * w), w - 1)) * 3
                        x0 = r0 * _UNIT[tex_data[texel]] * 255.0 + 0.5
                        x1 = g0 * _UNIT[tex_data[texel + 1]] * 255.0 + 0.5
                        x2 = b0 * _UNIT[tex_data[texel + 2]] * 255.0 + 0.5
                    else:
                        x0 = r0 * 255.0 + 0.5
                        x1 = g0 * 255.0 + 0.5
                        x2 = b0 * 255.0 + 0.5
                    color_out[i, 0] = np.int32(min(max(x0, 0.0), 255.0))
                    color_out[i, 1] = np.int32(min(max(x1, 0.0), 255.0))
                    color_out[i, 2] = np.int32(min(max(x2, 0.0), 255.0))
                    inst_out[i] = ins[side]
                    cls_out[i] = cls[side]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _shade_run(u_lo, det_v0, det_u, bu_v0, bu_u, bv_v0, bv_u, nd_v0, nd_u, t_num, lit, headlight, rgb0, textured,
               u0, v0, u1, u2, v1, v2, w, h, t_off, tex_data, ins, cls, light, texel, plane, inv_len, depth_out,
               cos_out, color_out, inst_out, cls_out):  # pragma: no cover (compiled)
    """The pixels of one kept run along a pixel row (the slices start at its first pixel).

    Every loop counts from 0, has no branch and stores to one stride, so the compiler
    vectorises it: geometry and light (into the scratch ``light``, and the texel offsets into
    ``texel``), then each colour channel on its own (into the scratch ``plane``, 8-bit, clipped),
    then the interleaved colour and the masks."""
    n = depth_out.shape[0]
    if textured:
        for j in range(n):
            u = u_lo + j
            inv_det = 1.0 / (det_v0 + u * det_u)
            depth_out[j] = t_num * inv_det
            cos_i = abs(nd_v0 + u * nd_u) * inv_len[j]
            cos_out[j] = cos_i
            light[j] = lit + headlight * cos_i
            b1 = (bu_v0 + u * bu_u) * inv_det
            b2 = (bv_v0 + u * bv_u) * inv_det
            tu = u0 + u1 * b1 + u2 * b2
            tv = v0 + v1 * b1 + v2 * b2
            tu -= np.floor(tu)
            tv -= np.floor(tv)
            texel[j] = t_off + (min(int((1.0 - tv) * h), h - 1) * w + min(int(tu * w), w - 1)) * 3
        for c in range(3):
            k = rgb0[c]
            for j in range(n):
                x = k * light[j] * _UNIT[tex_data[texel[j] + c]] * 255.0 + 0.5
                plane[c, j] = np.int32(min(max(x, 0.0), 255.0))
    else:
        for j in range(n):
            u = u_lo + j
            inv_det = 1.0 / (det_v0 + u * det_u)
            depth_out[j] = t_num * inv_det
            cos_i = abs(nd_v0 + u * nd_u) * inv_len[j]
            cos_out[j] = cos_i
            light[j] = lit + headlight * cos_i
        for c in range(3):
            k = rgb0[c]
            for j in range(n):
                x = k * light[j] * 255.0 + 0.5
                plane[c, j] = np.int32(min(max(x, 0.0), 255.0))
    for j in range(n):  # interleaved here: stores three bytes apart do not vectorise above
        color_out[j, 0] = plane[0, j]
        color_out[j, 1] = plane[1, j]
        color_out[j, 2] = plane[2, j]
    for j in range(n):
        inst_out[j] = ins
        cls_out[j] = cls


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _plane_terms(tri, i0, tri_v, origin, c_normal, d0, du, dv, sun, out):  # pragma: no cover (compiled)
    """Per-triangle terms of the closed-form hit: with the ray D = d0 + u du + v dv,
    det = D.(e2 x e1), b1 = D.(e2 x T) / det, b2 = D.(T x e1) / det, t = e2.(T x e1) / det,
    n.D (Moller-Trumbore, T = origin - vertex 0); each dot product as (at 0, per u, per v).
    out[13]: the sun's cosine on the side the camera sees."""
    ax, ay, az = tri_v[tri, 0, 0], tri_v[tri, 0, 1], tri_v[tri, 0, 2]
    e1x, e1y, e1z = tri_v[tri, 1, 0] - ax, tri_v[tri, 1, 1] - ay, tri_v[tri, 1, 2] - az
    e2x, e2y, e2z = tri_v[tri, 2, 0] - ax, tri_v[tri, 2, 1] - ay, tri_v[tri, 2, 2] - az
    tx, ty, tz = origin[0] - ax, origin[1] - ay, origin[2] - az
    qx, qy, qz = ty * e1z - tz * e1y, tz * e1x - tx * e1z, tx * e1y - ty * e1x  # T x e1
    nx, ny, nz = c_normal[i0, 0], c_normal[i0, 1], c_normal[i0, 2]
    vec = ((e2y * e1z - e2z * e1y, e2z * e1x - e2x * e1z, e2x * e1y - e2y * e1x),  # e2 x e1
           (e2y * tz - e2z * ty, e2z * tx - e2x * tz, e2x * ty - e2y * tx),  # e2 x T
           (qx, qy, qz), (np.float64(nx), np.float64(ny), np.float64(nz)))
    for j in range(4):
        a, b, c = vec[j]
        out[3 * j] = a * d0[0] + b * d0[1] + c * d0[2]
        out[3 * j + 1] = a * du[0] + b * du[1] + c * du[2]
        out[3 * j + 2] = a * dv[0] + b * dv[1] + c * dv[2]
    out[12] = qx * e2x + qy * e2y + qz * e2z
    s = nx * sun[0] + ny * sun[1] + nz * sun[2]
    # the camera is on one side of the plane: n.D has one sign for every ray that meets it
    seen_from_front = (nx * tx + ny * ty + nz * tz) > 0
    out[13] = max(s if seen_from_front else -s, 0.0)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def add_grain(color, seed, lut, k_min, out):  # pragma: no cover (compiled)
    """Sensor noise, one draw per pixel (luminance): ``out = clip(color + k)`` with the integer
    ``k`` that rounding ``sigma * N(0, 1)`` gives, drawn directly from its distribution at 16-bit
    resolution (see :func:`grain_table`): ``k = k_min + lut[x]`` for a 16-bit uniform ``x``.
    One 64-bit hash of (seed, pixel group) gives the uniforms of four pixels of a row."""
    h, w = color.shape[0], color.shape[1]
    s = np.uint64(seed)
    src = color.reshape(h, w * 3)
    dst = out.reshape(h, w * 3)
    nq = (w + 3) // 4
    hs = np.empty(nq, np.uint64)  # a row's hashes: in a loop of their own (vectorised)
    kk = np.empty(nq * 4, np.int32)
    k = np.empty(w * 3, np.int32)  # a row's offsets, per channel: the add below runs without branches
    for r in range(h):
        for q in range(nq):
            hs[q] = _mix64(s + np.uint64(r * nq + q) * _GOLDEN)
        for q in range(nq):
            x = hs[q]
            kk[4 * q] = lut[np.int64(x & np.uint64(0xFFFF))]
            kk[4 * q + 1] = lut[np.int64((x >> np.uint64(16)) & np.uint64(0xFFFF))]
            kk[4 * q + 2] = lut[np.int64((x >> np.uint64(32)) & np.uint64(0xFFFF))]
            kk[4 * q + 3] = lut[np.int64(x >> np.uint64(48))]
        for c in range(w):
            k[3 * c] = k[3 * c + 1] = k[3 * c + 2] = kk[c] + k_min
        for m in range(w * 3):
            dst[r, m] = np.uint8(min(max(np.int32(src[r, m]) + k[m], 0), 255))


def grain_table(sigma: float) -> tuple[np.ndarray, int]:
    """The distribution of the colour grain ``k = floor(sigma * N(0, 1) + 0.5)`` (what adding
    ``sigma * N`` to an 8-bit value and rounding gives) at 16-bit resolution: ``lut[x] = j`` for
    the uniform ``x`` in [0, 65536) such that k = ``k_min`` + j has P(k <= k_min + j) the nearest
    multiple of 2**-16 above x (:func:`add_grain`). Probabilities are exact to 2**-17; values
    rarer than that (beyond about 4.4 sigma) are not drawn, nor offsets beyond +-127."""
    import math

    k_max = min(int(math.ceil(5.0 * sigma + 1.0)), 127)
    ks = np.arange(-k_max, k_max + 1)
    cdf = np.array([0.5 * math.erfc(-(k + 0.5) / (sigma * math.sqrt(2.0))) for k in ks])
    thresholds = np.round(cdf * 65536.0).astype(np.int64)
    thresholds[-1] = 65536
    lut = np.searchsorted(thresholds, np.arange(65536), side="right").astype(np.uint8)  # k_max <= 127
    return lut, -k_max

