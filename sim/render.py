"""CPU ray-cast rendering of a world (open3d ``RaycastingScene``): colour, depth, masks.

The :class:`Renderer` takes any list of :class:`sim.world.Geometry` (a loaded world or a
scene assembled in code), so training code can render arbitrary scenes from arbitrary
camera poses. Colour is the material's albedo (texture looked up with the hit's UV, or the
base colour) lit by an ambient term, a directional "sun" and a headlight at the camera
(Lambert). Depth is the exact z distance in the optical frame; noise is added by
:func:`sim.camera.apply_depth_noise`. Rays are cast where they are needed only: see the
``block_px`` argument of :class:`Renderer` (the image is the one a ray per pixel gives).
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robot.interface import CameraIntrinsics
from semnav.errors import MissingDependencyError
from sim.shading import kernels
from sim.world import Geometry, World

__all__ = ["Renderer", "Lighting", "RenderResult", "BACKGROUND_CLASS", "DEFAULT_BLOCK_PX"]

#: value of class-mask pixels that hit no object (walls, floor, nothing)
BACKGROUND_CLASS = 255

#: block side of the adaptive ray casting (pixels); 1 casts one ray per pixel
DEFAULT_BLOCK_PX = 4

#: triangle edges closer to the camera than this (m) are clipped for the block test
_Z_NEAR_M = 1e-4

#: the block test starts on blocks 2**_COARSE_LEVELS times ``block_px`` and splits the flagged ones
_COARSE_LEVELS = 2

#: pixels of a block split by one edge (``sim.kernels.plan_splits``) this close to the edge's
#: image (pixels) get a ray of their own; float rounding of the rays is far below it
_SPLIT_BAND_PX = 0.02


@dataclass(frozen=True, slots=True)
class Lighting:
    """Simple lighting; randomise the fields for domain randomisation."""

    ambient: float = 0.5
    sun: float = 0.35
    sun_dir: tuple[float, float, float] = (0.3, 0.2, -1.0)  # direction the light travels, map
    headlight: float = 0.25
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)
    background: tuple[int, int, int] = (200, 200, 205)


@dataclass(frozen=True, slots=True, eq=False)
class RenderResult:
    """One rendered view.

    Attributes:
        color: (H, W, 3) uint8 RGB, noise-free.
        depth_m: (H, W) float32 exact z depth in ``camera_color_optical``; 0 where nothing is hit.
        cos_incidence: (H, W) float32 cosine between ray and surface normal (0 for misses).
        instance_id: (H, W) int32, the world's object ``instance_id`` (0 = no object).
        class_id: (H, W) uint8 COCO class id, :data:`BACKGROUND_CLASS` for no object.
    """

    color: NDArray[np.uint8]
    depth_m: NDArray[np.float32]
    cos_incidence: NDArray[np.float32]
    instance_id: NDArray[np.int32]
    class_id: NDArray[np.uint8]


class Renderer:
    """Renders the visual geometry of a scene.

    Args:
        geometries: meshes in ``map`` with their instance ids (only ``visual`` ones are drawn).
        class_of_instance: COCO class id of each instance id (instance 0 is background).
        nthreads: ray-casting threads (1 keeps the simulator on one core; 0 = all).
        block_px: block-adaptive ray casting. Rays go through the corners of blocks 4 x
            ``block_px`` wide (16 px by default), then of the 2 x and 1 x ``block_px`` blocks
            inside the flagged ones; a block is
            flagged where its corners hit different planar patches or a triangle edge in front
            of them crosses it, and only the pixels of flagged ``block_px`` blocks get a ray of
            their own; every other pixel is intersected in closed form with its block's plane.
            The image is the one a ray per pixel gives (up to float rounding, see
            ``tests/sim/test_render.py`` and docs/sim.md); ``block_px=1`` casts every pixel.
    """

    def __init__(self, geometries: Sequence[Geometry], class_of_instance: dict[int, int] | None = None,
                 nthreads: int = 1, block_px: int = DEFAULT_BLOCK_PX) -> None:
        if not 1 <= int(block_px) <= 64:
            raise ValueError(f"block_px must be 1..64 pixels, got {block_px}")
        self._block = int(block_px)
        try:
            import open3d as o3d
        except ImportError as exc:
            raise MissingDependencyError("open3d", purpose="rendering the simulated camera") from exc
        self._o3d = o3d
        self._nthreads = int(nthreads)
        self._scene = o3d.t.geometry.RaycastingScene()
        visual = [g for g in geometries if g.visual and len(g.mesh.triangles)]
        self._textures: list[NDArray[np.uint8]] = []
        tex_index: dict[int, int] = {}
        offsets, colors, uvs, tex_ids, inst = [0], [], [], [], []
        verts, tris, edges, boxes, geom_verts = [], [], [], [], [0]
        for g in visual:
            m = g.mesh
            v32 = m.vertices.astype(np.float32)  # what Embree intersects
            t = m.triangles.astype(np.int64)
            verts.append(v32.astype(np.float64))
            tris.append(v32[t].astype(np.float64))
            boxes.append(np.stack([v32.min(axis=0), v32.max(axis=0)]).astype(np.float64))
            edges.append(t + geom_verts[-1])  # triangles by global vertex index, for the edge list below
            geom_verts.append(geom_verts[-1] + len(v32))
            gid = self._scene.add_triangles(o3d.core.Tensor(m.vertices.astype(np.float32)),
                                            o3d.core.Tensor(m.triangles.astype(np.uint32)))
            assert gid == len(offsets) - 1, "open3d geometry ids are expected to count from 0"
            n = len(m.triangles)
            offsets.append(offsets[-1] + n)
            colors.append(np.repeat(m.color[None].astype(np.float32) / 255.0, n, axis=0))
            if m.texture is not None and m.uv is not None:
                key = id(m.texture)
                if key not in tex_index:
                    tex_index[key] = len(self._textures)
                    self._textures.append(m.texture)
                uvs.append(m.uv)
                tex_ids.append(np.full(n, tex_index[key], np.int32))
            else:
                uvs.append(np.zeros((n, 3, 2), np.float32))
                tex_ids.append(np.full(n, -1, np.int32))
            inst.append(g.instance_id)
        self._offsets = np.array(offsets, np.int64)
        self._tri_color = np.concatenate(colors) if colors else np.zeros((0, 3), np.float32)
        self._tri_uv = np.concatenate(uvs) if uvs else np.zeros((0, 3, 2), np.float32)
        self._tri_tex = np.concatenate(tex_ids) if tex_ids else np.zeros(0, np.int32)
        self._geom_instance = np.array([*inst, 0], np.int32)  # last entry: misses
        lut = np.full(max([0, *inst]) + 1, 255, np.uint8)
        for k, c in (class_of_instance or {}).items():
            if 0 < k < len(lut):
                lut[k] = c
        self._class_lut = lut
        tex = self._textures or [np.zeros((1, 1, 3), np.uint8)]
        self._tex_data = np.concatenate([t.reshape(-1) for t in tex]).astype(np.uint8)
        self._tex_off = np.cumsum([0] + [t.size for t in tex[:-1]]).astype(np.int64)
        self._tex_w = np.array([t.shape[1] for t in tex], np.int64)
        self._tex_h = np.array([t.shape[0] for t in tex], np.int64)
        self._tri_uv = np.ascontiguousarray(self._tri_uv, np.float32)
        self._tri_color = np.ascontiguousarray(self._tri_color, np.float32)
        self._verts = np.concatenate(verts) if verts else np.zeros((0, 3))
        self._tri_v = np.ascontiguousarray(np.concatenate(tris)) if tris else np.zeros((0, 3, 3))
        self._geom_box = np.array(boxes, np.float64).reshape(-1, 2, 3)
        self._geom_verts = np.array(geom_verts, np.int64)
        self._edges, self._tri_patch = edges_and_patches(
            np.concatenate(edges) if edges else np.zeros((0, 3), np.int64), self._tri_v, self._tri_uv, self._tri_tex)
        self._geom_edges = np.searchsorted(self._edges[:, 0], self._geom_verts).astype(np.int64)
        self._ray_cache: dict[CameraIntrinsics, tuple[NDArray[np.float32], NDArray[np.float32]]] = {}
        self._scratch: dict[str, NDArray[Any]] = {}  # per-frame work arrays, kept (fresh pages cost faults)
        self._lock = threading.Lock()  # the work arrays are shared by the renders of this renderer
        self.last_cast_fraction = 1.0  # rays cast / pixels in the last render
        self.last_split_blocks = 0  # blocks of the last render shaded from two sides of one edge
        self.triangle_count = int(self._offsets[-1])

    @classmethod
    def from_world(cls, world: World, nthreads: int = 1, block_px: int = DEFAULT_BLOCK_PX) -> Renderer:
        return cls(world.geometries, {o.instance_id: o.class_id for o in world.objects}, nthreads, block_px)

    def _directions(self, k: CameraIntrinsics) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """(H*W, 3) ray directions in the optical frame with z = 1, and their inverse lengths."""
        if k not in self._ray_cache:
            u, v = np.meshgrid(np.arange(k.width, dtype=np.float32), np.arange(k.height, dtype=np.float32))
            d = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)], axis=-1).reshape(-1, 3)
            self._ray_cache[k] = (d.astype(np.float32), (1.0 / np.linalg.norm(d, axis=1)).astype(np.float32))
        return self._ray_cache[k]

    def _work(self, name: str, shape: tuple[int, ...], dtype: Any) -> NDArray[Any]:
        """A work array kept between renders (its content is whatever the last render left)."""
        a = self._scratch.get(name)
        if a is None or a.shape != shape or a.dtype != dtype:
            a = self._scratch[name] = np.empty(shape, dtype)
        return a

    def _corners_coarse_to_fine(self, k: CameraIntrinsics, R: NDArray[np.float64], origin: NDArray[np.float64],
                                invalid: np.uint32, d_cam: NDArray[np.float32], R32: NDArray[np.float32],
                                o32: NDArray[np.float32]) -> tuple[NDArray[Any], ...]:
        """Block flags and corner hits on the grid of ``block_px`` blocks, found coarse to fine.

        Corner rays are cast on blocks ``2**_COARSE_LEVELS`` times larger first; only the
        blocks flagged there are split (their new corners cast) and tested again, down to
        ``block_px``. Blocks inside a kept coarse block are kept, with its corner's hit.
        At the finest level, blocks that one edge splits between two patches get flag 3 (see
        :func:`sim.kernels.plan_splits`). Returns flags (nby, nbx), the corners' geometry ids,
        primitive ids, t, barycentrics and normals (row-major over the (nby + 1) x (nbx + 1)
        corners), the split blocks' lines and side corners, and the number of rays cast.
        """
        o3d = self._o3d
        kern = kernels()
        q_top = 1 << _COARSE_LEVELS
        s = self._block
        nbx = -(-k.width // (s * q_top)) * q_top  # whole coarse blocks; the excess lies outside the image
        nby = -(-k.height // (s * q_top)) * q_top
        shape = (nby + 1, nbx + 1)
        gid = self._work("gid", shape, np.uint32)
        gid.fill(invalid)
        prim = self._work("prim", shape, np.uint32)
        prim.fill(0)
        t_hit = self._work("t_hit", shape, np.float32)
        t_hit.fill(0)
        uv = self._work("uv", (*shape, 2), np.float32)
        uv.fill(0)
        normal = self._work("normal", (*shape, 3), np.float32)
        normal.fill(0)
        known = self._work("known", shape, np.bool_)
        known.fill(False)
        rays = self._work("corner_rays", (shape[0] * shape[1], 6), np.float32)
        ys = self._work("ys", (len(rays),), np.int64)
        xs = self._work("xs", (len(rays),), np.int64)
        fx, fy, cx, cy = float(k.fx), float(k.fy), float(k.cx), float(k.cy)
        cam = self._work("cam", (len(self._verts), 3), np.float64)  # vertices in view, in the camera frame
        code = self._work("code", (len(self._verts),), np.uint8)
        seen = self._work("seen", (len(self._geom_box),), np.bool_)
        r = q_top * s / 4.0 + 0.5  # the widest margin of the levels below
        kern.project_vertices(self._verts, self._geom_verts, self._geom_box, R, origin, fx, fy, cx, cy, -r,
                              nbx * s + r, -r, nby * s + r, _Z_NEAR_M, cam, code, seen)
        parent = np.zeros((0, 0), np.uint8)
        no_cand = np.zeros((0, 0), np.int64)
        cand = self._work("cand", (nby, nbx), np.int64)
        n_cast = 0
        for level in range(_COARSE_LEVELS, -1, -1):
            q = 1 << level
            flags = self._work(f"flags{level}", (nby // q, nbx // q), np.uint8)
            m = kern.level_corners(parent, q, s, known, fx, fy, cx, cy, R, origin, d_cam, R32, o32, k.width, k.height,
                                   flags, rays, ys, xs)
            if m:
                res = self._scene.cast_rays(o3d.core.Tensor.from_numpy(rays[:m]), nthreads=self._nthreads)
                kern.scatter_corners(ys[:m], xs[:m], res["geometry_ids"].numpy(), res["primitive_ids"].numpy(),
                                     res["t_hit"].numpy(), res["primitive_uvs"].numpy(),
                                     res["primitive_normals"].numpy(), gid, prim, t_hit, uv, normal)
                n_cast += m
            kern.block_flags(gid, prim, t_hit, q, q_top // q, flags.shape[1], flags.shape[0], invalid, cam, code,
                             self._edges, self._geom_edges, seen, self._offsets, self._tri_patch, fx, fy, cx, cy,
                             float(q * s), _Z_NEAR_M, flags, cand if q == 1 else no_cand, self._tri_v, R, origin)
            if q > 1:
                kern.spread_kept(flags, q, gid, prim, normal)
            parent = flags
        c_gid, c_prim = gid.ravel(), prim.ravel()
        line = self._work("split_line", (nby, nbx, 3), np.float64)
        side_corner = self._work("split_corner", (nby, nbx, 2), np.int64)
        samples = self._work("split_samples", (nby, nbx, 4), np.int64)
        seg_ray = self._work("split_seg_ray", (2, nby + 1, nbx + 1, 2), np.int64)
        seg_edge = self._work("split_seg_edge", (2, nby + 1, nbx + 1, 2), np.int64)
        split_rays = self._work("split_rays", (4 * nby * nbx, 6), np.float32)
        m = kern.plan_splits(flags, cand, self._edges, cam, c_gid, c_prim, self._offsets, self._tri_patch, fx, fy, cx,
                             cy, s, _Z_NEAR_M, _SPLIT_BAND_PX, k.width, k.height, R, origin, line, side_corner,
                             split_rays, samples, seg_ray, seg_edge)
        if m:
            res = self._scene.cast_rays(o3d.core.Tensor.from_numpy(split_rays[:m]), nthreads=self._nthreads)
            kern.confirm_splits(flags, side_corner, samples, res["geometry_ids"].numpy(),
                                res["primitive_ids"].numpy(), c_gid, c_prim, self._offsets, self._tri_patch, invalid)
            n_cast += m
        return (flags, c_gid, c_prim, t_hit.ravel(), uv.reshape(-1, 2), normal.reshape(-1, 3), line, side_corner,
                n_cast)

    def render(self, T_map_camera: NDArray[np.float64], intrinsics: CameraIntrinsics,
               lighting: Lighting = Lighting()) -> RenderResult:
        """Render from the optical-frame pose ``T_map_camera`` (4x4, camera -> map)."""
        o3d = self._o3d
        h, w = intrinsics.height, intrinsics.width
        d_cam, inv_len = self._directions(intrinsics)
        n = len(d_cam)
        R32 = np.ascontiguousarray(T_map_camera[:3, :3], np.float32)
        o32 = np.ascontiguousarray(T_map_camera[:3, 3], np.float32)
        invalid = np.uint32(o3d.t.geometry.RaycastingScene.INVALID_ID)
        sun = -np.asarray(lighting.sun_dir, np.float32)
        sun /= np.linalg.norm(sun)
        color = np.empty((n, 3), np.uint8)
        depth = np.empty(n, np.float32)
        cos_inc = np.empty(n, np.float32)
        instance = np.empty(n, np.int32)
        class_id = np.empty(n, np.uint8)
        material = (self._offsets, self._tri_color, self._tri_uv, self._tri_tex, self._tex_data, self._tex_off,
                    self._tex_w, self._tex_h, self._geom_instance, self._class_lut,
                    np.asarray(lighting.background, np.uint8), np.float32(lighting.ambient), np.float32(lighting.sun),
                    sun, np.float32(lighting.headlight), np.asarray(lighting.tint, np.float32))
        outputs = (color, depth, cos_inc, instance, class_id)
        with self._lock:
            self._render_blocks(T_map_camera, R32, o32, intrinsics, d_cam, inv_len, invalid, material, outputs)
        return RenderResult(color.reshape(h, w, 3), depth.reshape(h, w), cos_inc.reshape(h, w),
                            instance.reshape(h, w), class_id.reshape(h, w))

    def _render_blocks(self, T: NDArray[np.float64], R32: NDArray[np.float32], o32: NDArray[np.float32],
                       k: CameraIntrinsics, d_cam: NDArray[np.float32], inv_len: NDArray[np.float32],
                       invalid: np.uint32, material: tuple[Any, ...], outputs: tuple[NDArray[Any], ...]) -> None:
        """Block-adaptive ray casting (see the class docstring): corner rays, the flagged blocks'
        rays, closed-form hits in the kept blocks, all shaded into ``outputs``."""
        o3d = self._o3d
        kern = kernels()
        s = max(self._block, 1)
        w, h = k.width, k.height
        n = w * h
        nbx, nby = -(-w // s), -(-h // s)
        R = np.ascontiguousarray(T[:3, :3], np.float64)
        origin = np.ascontiguousarray(T[:3, 3], np.float64)
        fx, fy, cx, cy = float(k.fx), float(k.fy), float(k.cx), float(k.cy)
        if s == 1:  # every pixel cast
            flags = np.ones((nby, nbx), np.uint8)
            nc = 0
            c_gid = c_prim = np.zeros(0, np.uint32)
            c_t = np.zeros(0, np.float32)
            c_uv = np.zeros((0, 2), np.float32)
            c_normal = np.zeros((0, 3), np.float32)
            line = np.zeros((nby, nbx, 3))
            side_corner = np.zeros((nby, nbx, 2), np.int64)
        else:
            flags, c_gid, c_prim, c_t, c_uv, c_normal, line, side_corner, nc = self._corners_coarse_to_fine(
                k, R, origin, invalid, d_cam, R32, o32)
            nby, nbx = flags.shape
        idx = self._work("idx", (n,), np.int64)
        rays = self._work("rays", (n, 6), np.float32)
        tl_pix = self._work("tl_pix", (len(flags.ravel()),), np.int64)
        tl_corner = self._work("tl_corner", (len(flags.ravel()),), np.int64)
        m, n_tl = kern.gather(flags, s, w, h, d_cam, R32, o32, line, _SPLIT_BAND_PX, side_corner, idx, rays, tl_pix,
                              tl_corner)
        if m:
            fres = self._scene.cast_rays(o3d.core.Tensor.from_numpy(rays[:m]), nthreads=self._nthreads)
            cast = (fres["t_hit"].numpy(), fres["geometry_ids"].numpy(), fres["primitive_ids"].numpy(),
                    fres["primitive_uvs"].numpy(), fres["primitive_normals"].numpy())
        else:
            cast = (np.zeros(0, np.float32), np.zeros(0, np.uint32), np.zeros(0, np.uint32),
                    np.zeros((0, 2), np.float32), np.zeros((0, 3), np.float32))
        self.last_cast_fraction = (m + nc) / n
        self.last_split_blocks = int(np.count_nonzero(flags == 3))
        kern.shade_blocks(flags, s, w, h, c_gid, c_prim, c_t, c_uv, c_normal, self._tri_patch, invalid, d_cam, R32,
                          inv_len, R, origin, fx, fy, cx, cy, self._tri_v, tl_pix[:n_tl], tl_corner[:n_tl], idx[:m],
                          *cast, *material, line, _SPLIT_BAND_PX, side_corner, *outputs)


def edges_and_patches(tris: NDArray[np.int64], tri_v: NDArray[np.float64], tri_uv: NDArray[np.float32],
                      tri_tex: NDArray[np.int32]) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """The edges the block test must watch, and the planar patch of every triangle.

    Two triangles that share an edge, lie in one plane and carry one affine texture mapping
    (the same texture and UVs that continue across the edge) belong to one patch: inside it,
    any of its triangles gives the same depth, normal and colour, so their shared edge (a box
    face's diagonal) hides nothing and is left out. Returns the other edges, sorted, as
    (E, 2) global vertex ids, and (N,) patch ids.

    Args:
        tris: (N, 3) global vertex ids of every triangle (vertices are not shared between meshes).
        tri_v: (N, 3, 3) vertex positions; tri_uv: (N, 3, 2) UVs per corner; tri_tex: (N,) texture or -1.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(tris)
    if n == 0:
        return np.zeros((0, 2), np.int32), np.zeros(0, np.int32)
    tri_id = np.tile(np.arange(n), 3)
    k = np.repeat(np.arange(3), n)  # the edge from corner k to corner k + 1
    a, b = tris[tri_id, k], tris[tri_id, (k + 1) % 3]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    keep = lo != hi
    tri_id, k, lo, hi = tri_id[keep], k[keep], lo[keep], hi[keep]
    key = lo * (int(tris.max()) + 1) + hi
    order = np.argsort(key, kind="stable")
    key, tri_id, k, lo, hi = key[order], tri_id[order], k[order], lo[order], hi[order]
    first = np.r_[True, key[1:] != key[:-1]]
    run = np.cumsum(first) - 1
    count = np.bincount(run)
    # edges with exactly two triangles: entries j (first of the run) and j + 1
    j = np.flatnonzero(first & (count[run] == 2))
    t1, t2 = tri_id[j], tri_id[j + 1]
    e1, e2 = tri_v[:, 1] - tri_v[:, 0], tri_v[:, 2] - tri_v[:, 0]
    normal = np.cross(e1, e2)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    flat = np.abs(np.einsum("ij,ij->i", normal[t1], normal[t2])) > 1.0 - 1e-10
    same_tex = tri_tex[t1] == tri_tex[t2]
    # the texture mapping of t1, continued: the UVs of t2's corners must follow from it
    uv_ok = np.ones(len(j), bool)
    tex = np.flatnonzero(flat & same_tex & (tri_tex[t1] >= 0))
    if len(tex):
        p1, q2 = t1[tex], t2[tex]
        ea, eb = e1[p1], e2[p1]
        g11, g12, g22 = (ea * ea).sum(1), (ea * eb).sum(1), (eb * eb).sum(1)
        det = np.maximum(g11 * g22 - g12 * g12, 1e-300)
        uv1 = tri_uv[p1].astype(np.float64)
        for corner in range(3):
            d = tri_v[q2, corner] - tri_v[p1, 0]
            r1, r2 = (ea * d).sum(1), (eb * d).sum(1)
            b1, b2 = (g22 * r1 - g12 * r2) / det, (g11 * r2 - g12 * r1) / det
            pred = uv1[:, 0] + b1[:, None] * (uv1[:, 1] - uv1[:, 0]) + b2[:, None] * (uv1[:, 2] - uv1[:, 0])
            actual = tri_uv[q2, corner].astype(np.float64)
            uv_ok[tex] &= np.all(np.abs(pred - actual) <= 1e-6 + 1e-6 * np.abs(actual), axis=1)
    merge = flat & same_tex & uv_ok
    graph = coo_matrix((np.ones(int(merge.sum())), (t1[merge], t2[merge])), shape=(n, n))
    _, patch = connected_components(graph, directed=False)
    watched = first.copy()
    watched[j[merge]] = False  # an edge between two triangles of one patch
    edges = np.stack([lo[watched], hi[watched]], axis=1).astype(np.int32)
    return np.ascontiguousarray(edges), patch.astype(np.int32)
