"""Mask/region fusion: the paper's Algorithm 1 (lines 6-17).

Every detector mask ``m_i`` is compared with every PointNet depth region ``r_j`` by
pixel IoU (paper eq. 1); the best region ``r_j*`` is a match when ``IoU > tau``, and the
object's position in the camera frame is a robust centroid of the 3D points that lie in
both the mask and the region.

One extension (``join_inside``, on by default): the sampled cloud can cut one object into
pieces (a chair's back and seat), so the best region of a mask is joined with the other
regions that lie almost wholly (``join_inside`` of their pixels) inside the mask, and the
joined region is kept where its IoU with the mask is higher. ``join_inside=None`` is the
paper's single best region.

Box detectors (CenterNet, NanoDet: ``Detection.mask_from_box``) give no mask. For them
eq. 1 is taken on boxes: a detection's IoU with a region is the IoU of its box with the
region's bounding box (the pixels' extent), regions lying ``join_inside`` inside the box
are joined with the best one in the same way (the joined region's bounding box), and the
object's points are those of the matched region inside the box.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from perception.geometry import backproject
from perception.types import Detection, Region
from robot.interface import CameraIntrinsics
from semnav.errors import InputError

__all__ = ["Match", "mask_iou", "iou_matrix", "box_iou_matrix", "join_regions_boxes", "match_masks", "join_regions",
           "robust_centroid", "visible_width_m",
           "fuse", "FallbackMode", "FALLBACK_MODES", "fallback_mode"]

DEFAULT_TAU = 0.8


@dataclass(frozen=True, slots=True, eq=False)
class Match:
    """A detector mask matched with a depth region and the position computed from both."""

    detection: Detection
    region_index: int
    iou: float
    p_camera: NDArray[np.float64]
    n_points: int
    extent_m: float
    joined: tuple[int, ...] = ()
    depth_only: bool = False  # the region came from the depth image alone (no PointNet region on the mask)


def _bbox(mask: NDArray[np.bool_]) -> tuple[int, int, int, int] | None:
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def mask_iou(a: NDArray[np.bool_], b: NDArray[np.bool_]) -> float:
    """``PixelCount(a & b) / PixelCount(a | b)`` (paper eq. 1); 0 when both are empty."""
    if a.shape != b.shape:
        raise InputError(f"masks differ in shape: {a.shape} vs {b.shape}")
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 0.0


def iou_matrix(masks: list[NDArray[np.bool_]], regions: list[NDArray[np.bool_]]) -> NDArray[np.float64]:
    """(len(masks), len(regions)) IoU of every mask with every region (Alg. 1, lines 7-10).

    Intersections are counted only inside the overlap of the two bounding boxes, so a
    frame with many small objects costs little.
    """
    out = np.zeros((len(masks), len(regions)))
    if not masks or not regions:
        return out
    shape = masks[0].shape
    for m in list(masks) + list(regions):
        if m.shape != shape:
            raise InputError(f"all masks must have the image's shape {shape}, got {m.shape}")
    m_area = [int(np.count_nonzero(m)) for m in masks]
    r_area = [int(np.count_nonzero(r)) for r in regions]
    m_box = [_bbox(m) for m in masks]
    r_box = [_bbox(r) for r in regions]
    for i, (mb, ma) in enumerate(zip(m_box, m_area, strict=True)):
        if mb is None:
            continue
        for j, (rb, ra) in enumerate(zip(r_box, r_area, strict=True)):
            if rb is None:
                continue
            r0, r1 = max(mb[0], rb[0]), min(mb[1], rb[1])
            c0, c1 = max(mb[2], rb[2]), min(mb[3], rb[3])
            if r0 >= r1 or c0 >= c1:
                continue
            inter = int(np.count_nonzero(masks[i][r0:r1, c0:c1] & regions[j][r0:r1, c0:c1]))
            out[i, j] = inter / (ma + ra - inter)
    return out


def _box_iou(a: tuple[float, float, float, float], b: tuple[float, float, float, float]) -> float:
    iw = min(a[2], b[2]) - max(a[0], b[0])
    ih = min(a[3], b[3]) - max(a[1], b[1])
    if iw <= 0 or ih <= 0:
        return 0.0
    inter = iw * ih
    return inter / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter)


def _region_box(r: NDArray[np.bool_]) -> tuple[float, float, float, float] | None:
    bb = _bbox(r)
    return None if bb is None else (float(bb[2]), float(bb[0]), float(bb[3]), float(bb[1]))  # x0, y0, x1, y1


def _pixel_box(d: Detection) -> tuple[float, float, float, float] | None:
    """A box detection's box in pixel edges of its mask (the filled box), so it compares with region extents."""
    bb = _bbox(d.mask)
    return None if bb is None else (float(bb[2]), float(bb[0]), float(bb[3]), float(bb[1]))


def box_iou_matrix(detections: list[Detection], regions: list[NDArray[np.bool_]]) -> NDArray[np.float64]:
    """(len(detections), len(regions)) IoU of each detection's box with each region's bounding box."""
    out = np.zeros((len(detections), len(regions)))
    rb = [_region_box(r) for r in regions]
    for i, d in enumerate(detections):
        db = _pixel_box(d)
        if db is None:
            continue
        for j, b in enumerate(rb):
            if b is not None:
                out[i, j] = _box_iou(db, b)
    return out


def join_regions_boxes(
    detections: list[Detection], regions: list[NDArray[np.bool_]], ious: NDArray[np.float64], inside: float
) -> tuple[NDArray[np.float64], list[tuple[int, ...]]]:
    """:func:`join_regions` for box detections: the best region joined with those lying ``inside`` the box.

    The joined region's bounding box is compared with the detection's box; it is kept where that IoU is higher.
    """
    out = ious.copy()
    members: list[tuple[int, ...]] = [() for _ in detections]
    if ious.size == 0:
        return out, members
    r_area = [int(np.count_nonzero(r)) for r in regions]
    for i, d in enumerate(detections):
        j = int(np.argmax(ious[i]))
        if ious[i, j] <= 0.0:
            continue
        part = [k for k, r in enumerate(regions)
                if k != j and r_area[k] and np.count_nonzero(r & d.mask) >= inside * r_area[k]]
        if not part:
            continue
        idx = (j, *part)
        union = np.logical_or.reduce([regions[k] for k in idx])
        db, ub = _pixel_box(d), _region_box(union)
        iou = _box_iou(db, ub) if db is not None and ub is not None else 0.0
        if iou > ious[i, j]:
            out[i, j] = iou
            members[i] = idx
    return out, members


def match_masks(ious: NDArray[np.float64], tau: float = DEFAULT_TAU) -> list[tuple[int, int, float]]:
    """``(mask i, region j*, IoU)`` for every mask whose best region has ``IoU > tau``.

    The comparison is strict, as in Alg. 1 line 11. When two masks pick the same region
    (two labels on one object), the one with the higher IoU keeps it.
    """
    if not 0.0 <= tau < 1.0:
        raise InputError(f"tau must lie in [0, 1), got {tau}")
    best: dict[int, tuple[int, float]] = {}
    if ious.size == 0:
        return []
    for i in range(ious.shape[0]):
        j = int(np.argmax(ious[i]))
        iou = float(ious[i, j])
        if iou > tau and (j not in best or iou > best[j][1]):
            best[j] = (i, iou)
    return sorted(((i, j, iou) for j, (i, iou) in best.items()), key=lambda t: t[0])


def join_regions(
    masks: list[NDArray[np.bool_]], regions: list[NDArray[np.bool_]], ious: NDArray[np.float64], inside: float
) -> tuple[NDArray[np.float64], list[tuple[int, ...]]]:
    """Per mask, its best region joined with the regions lying ``inside`` (fraction of pixels) in it.

    Returns ``ious`` with each mask's best entry replaced by the joined region's IoU where
    that is higher, and per mask the region indices joined (empty where joining did not help).
    """
    out = ious.copy()
    members: list[tuple[int, ...]] = [() for _ in masks]
    if ious.size == 0:
        return out, members
    m_area = np.array([np.count_nonzero(m) for m in masks], dtype=np.float64)
    r_area = np.array([np.count_nonzero(r) for r in regions], dtype=np.float64)
    inter = ious * (m_area[:, None] + r_area[None, :]) / (1.0 + ious)
    for i in range(len(masks)):
        j = int(np.argmax(ious[i]))
        if ious[i, j] <= 0.0:
            continue
        part = (inter[i] >= inside * r_area) & (r_area > 0)
        part[j] = False
        if not part.any():
            continue
        idx = (j, *(int(k) for k in np.flatnonzero(part)))
        union = np.logical_or.reduce([regions[k] for k in idx])
        iou = mask_iou(masks[i], union)
        if iou > ious[i, j]:
            out[i, j] = iou
            members[i] = idx
    return out, members


def robust_centroid(points: NDArray[np.floating], k_mad: float = 2.5) -> NDArray[np.float64]:
    """Mean of the points within ``k_mad`` median absolute deviations of the median, per axis.

    Mask edges that bleed onto the wall behind an object give far points; this trims them.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] == 0:
        raise InputError("robust_centroid needs at least one point")
    med = np.median(pts, axis=0)
    mad = np.median(np.abs(pts - med), axis=0) * 1.4826 + 1e-3
    keep = np.all(np.abs(pts - med) <= k_mad * mad, axis=1)
    return pts[keep].mean(axis=0) if keep.any() else med


def visible_width_m(points: NDArray[np.floating]) -> float:
    """Width of the visible part of an object: the larger 5-95 % spread across the view ray.

    Only the camera's x (right) and y (down) axes count: mask pixels that bleed onto the wall
    behind an object spread the points along the ray (z) by metres, but across it hardly.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    spread = np.percentile(pts[:, :2], 95, axis=0) - np.percentile(pts[:, :2], 5, axis=0)
    return float(spread.max())


#: which detector masks ``fuse`` compares with their depth region when PointNet's regions fail them
FallbackMode = Literal["off", "no-region", "unmatched"]
FALLBACK_MODES: tuple[str, ...] = ("off", "no-region", "unmatched")


def fallback_mode(value: FallbackMode | bool) -> FallbackMode:
    """``depth_fallback`` as a mode: the old booleans mean ``"no-region"`` (True) and ``"off"``."""
    mode = ("no-region" if value else "off") if isinstance(value, bool) else value
    if mode not in FALLBACK_MODES:
        raise InputError(f"depth_fallback must be one of {', '.join(FALLBACK_MODES)}, got {value!r}")
    return mode


def fuse(
    detections: list[Detection],
    regions: list[Region],
    depth_m: NDArray[np.floating],
    K: CameraIntrinsics,
    tau: float = DEFAULT_TAU,
    min_points: int = 20,
    join_inside: float | None = 0.8,
    depth_fallback: FallbackMode | bool = "off",
    fallback_min_confidence: float = 0.0,
) -> list[Match]:
    """Paper Alg. 1 lines 6-17: match masks with depth regions and locate each matched object.

    Args:
        detections: detector output, masks at the depth image's resolution.
        regions: PointNet regions projected to the image (:class:`Region`).
        depth_m: (H, W) metres aligned with the masks; 0 = no measurement.
        K: intrinsics of ``depth_m``.
        tau: IoU threshold (strict ``>``), paper default 0.8.
        min_points: matches with fewer valid depth points in ``mask & region`` are dropped.
        join_inside: join the best region with the regions this much inside the mask (see
            the module doc); ``None`` = the best region alone, as in the paper.
        depth_fallback: which masks are compared with the depth region they lie on
            (:func:`perception.pointnet.depth_region_of_mask`), with the same tau, when
            PointNet's regions fail them: ``"no-region"`` (``True``) those that no region
            overlaps (PointNet labelled the surface background), ``"unmatched"`` every mask
            that no region matched, ``"off"`` (``False``) none, as in the paper.
        fallback_min_confidence: only detections scored at least this are compared with their
            depth surface (the regions' matches are not gated).
    """
    mode = fallback_mode(depth_fallback)
    if join_inside is not None and not 0.0 < join_inside <= 1.0:
        raise InputError(f"join_inside must lie in (0, 1] or be None, got {join_inside}")
    depth = np.asarray(depth_m)
    masks, rmasks = [d.mask for d in detections], [r.mask for r in regions]
    boxed = [i for i, d in enumerate(detections) if d.mask_from_box]
    masked = [i for i, d in enumerate(detections) if not d.mask_from_box]
    ious = np.zeros((len(detections), len(regions)))
    joined: list[tuple[int, ...]] = [() for _ in masks]
    for idx, by_box in ((masked, False), (boxed, True)):
        if not idx:
            continue
        sub = [detections[i] for i in idx]
        m = box_iou_matrix(sub, rmasks) if by_box else iou_matrix([d.mask for d in sub], rmasks)
        js: list[tuple[int, ...]] = [() for _ in sub]
        if join_inside is not None:
            m, js = (join_regions_boxes(sub, rmasks, m, join_inside) if by_box
                     else join_regions([d.mask for d in sub], rmasks, m, join_inside))
        for k, i in enumerate(idx):
            ious[i] = m[k]
            joined[i] = js[k]
    out: list[Match] = []
    pairs = [(i, j, iou, rmasks[j] if not joined[i] else np.logical_or.reduce([rmasks[k] for k in joined[i]]))
             for i, j, iou in match_masks(ious, tau)]
    if mode != "off":
        from perception.pointnet import depth_region_of_mask

        matched = {i for i, *_ in pairs}
        for i, d in enumerate(detections):
            if i in matched or (mode == "no-region" and ious.shape[1] and ious[i].max() > 0.0):
                continue
            if d.confidence < fallback_min_confidence:
                continue
            region = depth_region_of_mask(d.mask, depth)
            iou = mask_iou(d.mask, region)
            if iou > tau:
                pairs.append((i, -1, iou, region))
    for i, j, iou, region in pairs:
        both = detections[i].mask & region & (depth > 0) & np.isfinite(depth)
        vu = np.argwhere(both)
        if vu.shape[0] < min_points:
            continue
        pts = backproject(depth, K, vu)
        out.append(Match(detections[i], j, iou, robust_centroid(pts), int(vu.shape[0]), visible_width_m(pts),
                         joined[i], depth_only=j < 0))
    return sorted(out, key=lambda m: detections.index(m.detection))
