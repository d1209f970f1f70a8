"""Alg. 1: IoU matching of detector masks with depth regions, on constructed masks."""

from __future__ import annotations

import numpy as np
import pytest

from perception.fusion import fuse, iou_matrix, join_regions, mask_iou, match_masks, robust_centroid
from perception.geometry import backproject
from perception.types import Detection, Region
from robot.interface import CameraIntrinsics
from semnav.errors import InputError

K = CameraIntrinsics(64, 48, 50.0, 50.0, 32.0, 24.0)


def rect(r0: int, r1: int, c0: int, c1: int, shape: tuple[int, int] = (48, 64)) -> np.ndarray:
    m = np.zeros(shape, bool)
    m[r0:r1, c0:c1] = True
    return m


def det(mask: np.ndarray, label: str = "chair", cid: int = 56) -> Detection:
    return Detection(cid, label, 0.9, np.array([0.0, 0.0, 1.0, 1.0]), mask)


def test_mask_iou_of_known_rectangles() -> None:
    a = rect(0, 10, 0, 10)
    b = rect(0, 10, 5, 15)
    assert mask_iou(a, b) == pytest.approx(50 / 150)
    assert mask_iou(a, a) == 1.0
    assert mask_iou(np.zeros((4, 4), bool), np.zeros((4, 4), bool)) == 0.0


def test_iou_matrix_equals_pairwise_iou() -> None:
    rng = np.random.default_rng(3)
    masks = [rng.random((48, 64)) > 0.7 for _ in range(3)] + [rect(5, 20, 5, 30)]
    regions = [rng.random((48, 64)) > 0.5 for _ in range(2)] + [rect(6, 20, 5, 30), np.zeros((48, 64), bool)]
    M = iou_matrix(masks, regions)
    for i, m in enumerate(masks):
        for j, r in enumerate(regions):
            assert M[i, j] == pytest.approx(mask_iou(m, r))


def test_tau_is_a_strict_threshold() -> None:
    # region = mask minus 20 % of its pixels: IoU exactly 0.8
    m = rect(0, 10, 0, 10)
    r = rect(0, 8, 0, 10)
    ious = iou_matrix([m], [r])
    assert ious[0, 0] == pytest.approx(0.8)
    assert match_masks(ious, tau=0.8) == []  # IoU must exceed tau
    assert match_masks(ious, tau=0.79) == [(0, 0, pytest.approx(0.8))]


def test_each_mask_takes_its_best_region_and_a_region_goes_to_the_best_mask() -> None:
    ious = np.array([[0.2, 0.9, 0.85], [0.0, 0.95, 0.1], [0.3, 0.1, 0.0]])
    # mask 0 and 1 both prefer region 1; mask 1 has the higher IoU; mask 2 is below tau
    assert match_masks(ious, tau=0.8) == [(1, 1, 0.95)]
    assert match_masks(ious, tau=0.1) == [(1, 1, 0.95), (2, 0, 0.3)]


def test_bad_tau_and_shape_raise() -> None:
    with pytest.raises(InputError, match="tau must lie"):
        match_masks(np.zeros((1, 1)), tau=1.0)
    with pytest.raises(InputError, match="shape"):
        iou_matrix([np.zeros((4, 4), bool)], [np.zeros((5, 4), bool)])


def test_fuse_locates_a_box_face_and_ignores_a_poor_match() -> None:
    depth = np.full((48, 64), 3.0, np.float32)  # wall
    obj = rect(10, 30, 20, 40)
    depth[obj] = 2.0
    near_obj = rect(12, 30, 20, 40)  # region a little smaller: IoU 0.9
    other = rect(35, 45, 0, 10)
    d_good = det(obj)
    d_bad = det(rect(30, 45, 0, 30), "tv", 62)  # overlaps 'other' poorly
    regions = [Region(other, 10, 0.9), Region(near_obj, 40, 0.9)]
    out = fuse([d_good, d_bad], regions, depth, K, tau=0.8)
    assert len(out) == 1
    m = out[0]
    assert m.detection is d_good and m.region_index == 1 and m.iou == pytest.approx(0.9)
    pts = backproject(depth, K, np.argwhere(obj & near_obj))
    assert np.allclose(m.p_camera, pts.mean(axis=0), atol=1e-6)
    assert m.p_camera[2] == pytest.approx(2.0)


def test_robust_centroid_ignores_outliers() -> None:
    rng = np.random.default_rng(0)
    pts = rng.normal([1.0, 0.5, 2.0], 0.02, size=(200, 3))
    pts[:20, 2] = 5.0  # mask bled onto the far wall
    c = robust_centroid(pts)
    assert np.allclose(c, [1.0, 0.5, 2.0], atol=0.01)
    assert abs(pts.mean(axis=0)[2] - 2.0) > 0.2  # the plain mean would not


def test_fuse_drops_matches_without_depth() -> None:
    depth = np.zeros((48, 64), np.float32)
    m = rect(10, 30, 20, 40)
    assert fuse([det(m)], [Region(m, 10, 1.0)], depth, K) == []


def test_pieces_inside_a_mask_are_joined_and_pass_tau() -> None:
    depth = np.full((48, 64), 3.0, np.float32)
    chair = rect(10, 40, 20, 40)
    depth[chair] = 2.0
    back, seat = rect(10, 24, 20, 40), rect(24, 40, 20, 40)  # the cloud cut the object in two
    wall = rect(0, 48, 44, 64)
    regions = [Region(back, 10, 0.9), Region(wall, 50, 0.9), Region(seat, 12, 0.9)]
    # the paper's single best region: IoU 16/30 < tau, no match
    assert fuse([det(chair)], regions, depth, K, tau=0.8, join_inside=None) == []
    (m,) = fuse([det(chair)], regions, depth, K, tau=0.8)
    assert m.iou == pytest.approx(1.0) and set(m.joined) == {0, 2} and m.region_index == 2
    assert m.p_camera[2] == pytest.approx(2.0)


def test_a_region_reaching_outside_the_mask_is_not_joined() -> None:
    mask = rect(10, 40, 20, 40)
    best = rect(10, 36, 20, 40)  # IoU 26/30
    spill = rect(36, 48, 20, 40)  # 4 of its 12 rows inside the mask: 33 %
    ious = iou_matrix([mask], [best, spill])
    joined, members = join_regions([mask], [best, spill], ious, inside=0.8)
    assert members == [()] and np.array_equal(joined, ious)
    with pytest.raises(InputError, match="join_inside"):
        fuse([det(mask)], [Region(best, 1, 1.0)], np.ones((48, 64), np.float32), K, join_inside=0.0)


def test_a_mask_without_any_region_matches_the_depth_surface_it_lies_on() -> None:
    # a box 1.5 m away in front of a wall at 3 m; the detector mask bleeds 2 px onto the wall
    # and PointNet gave no region at all (it labelled the box background)
    depth = np.full((48, 64), 3.0, np.float32)
    depth[10:30, 20:40] = 1.5
    mask = rect(8, 32, 18, 42)
    from perception.pointnet import depth_region_of_mask

    region = depth_region_of_mask(mask, depth)
    assert (region == rect(10, 30, 20, 40)).all()  # the wall pixels of the mask go to the background
    d = det(mask, "suitcase", 28)
    assert fuse([d], [], depth, K, tau=0.6) == []  # the paper's fusion: no region, no match
    (m,) = fuse([d], [], depth, K, tau=0.6, depth_fallback=True)
    assert m.depth_only and m.region_index == -1 and m.iou == pytest.approx(400 / 576)
    assert m.p_camera[2] == pytest.approx(1.5, abs=1e-3)
    assert fuse([d], [], depth, K, tau=0.8, depth_fallback=True) == []  # the same tau applies
    # a mask that overlaps a PointNet region is left to the regions
    reg = Region(rect(10, 30, 20, 30), 10, 0.9)
    assert all(not x.depth_only for x in fuse([d], [reg], depth, K, tau=0.1, depth_fallback=True))
    # "unmatched": a mask whose best region fails tau (PointNet covered half the box) is compared
    # with its depth surface too; one the regions match keeps the region's match
    assert fuse([d], [reg], depth, K, tau=0.6, depth_fallback="no-region") == []
    (u,) = fuse([d], [reg], depth, K, tau=0.6, depth_fallback="unmatched")
    assert u.depth_only and u.iou == pytest.approx(400 / 576)
    whole = Region(rect(10, 30, 20, 40), 20, 0.9)
    (r,) = fuse([d], [whole], depth, K, tau=0.6, depth_fallback="unmatched")
    assert not r.depth_only and r.region_index == 0
    # a confidence gate on the depth-surface matches only (the detection scores 0.9)
    assert fuse([d], [reg], depth, K, tau=0.6, depth_fallback="unmatched", fallback_min_confidence=0.95) == []
    (g,) = fuse([d], [reg], depth, K, tau=0.6, depth_fallback="unmatched", fallback_min_confidence=0.9)
    assert g.depth_only
    (r2,) = fuse([d], [whole], depth, K, tau=0.6, depth_fallback="unmatched", fallback_min_confidence=0.95)
    assert not r2.depth_only and r2.region_index == 0
    with pytest.raises(InputError, match="depth_fallback"):
        fuse([d], [], depth, K, depth_fallback="always")
    # on a flat wall with no depth edge the region stops between the two seeds: about the mask
    flat = np.full((48, 64), 2.0, np.float32)
    on_wall = depth_region_of_mask(rect(10, 30, 20, 40), flat)
    assert 0.8 < mask_iou(on_wall, rect(10, 30, 20, 40)) <= 1.0


def test_the_visible_width_ignores_points_spread_along_the_view_ray() -> None:
    rng = np.random.default_rng(3)
    obj = np.column_stack([rng.uniform(-0.2, 0.2, 500), rng.uniform(-0.1, 0.1, 500), rng.normal(2.0, 0.01, 500)])
    wall = np.column_stack([rng.uniform(-0.2, 0.2, 150), rng.uniform(-0.1, 0.1, 150), np.full(150, 4.5)])
    from perception.fusion import visible_width_m

    w = visible_width_m(np.vstack([obj, wall]))
    assert 0.3 < w < 0.42  # 0.4 m wide; the wall 2.5 m behind would make the 3-D spread 2.5 m
    full = np.percentile(np.vstack([obj, wall]), 95, axis=0) - np.percentile(np.vstack([obj, wall]), 5, axis=0)
    assert full.max() > 2.0


def box_det(r0: int, r1: int, c0: int, c1: int, label: str = "chair", cid: int = 56) -> Detection:
    """A box detector's detection (CenterNet, NanoDet): its mask is the filled box."""
    return Detection(cid, label, 0.9, np.array([c0, r0, c1, r1], float), rect(r0, r1, c0, c1), mask_from_box=True)


def test_a_box_matches_the_region_whose_extent_it_covers_not_by_pixels() -> None:
    depth = np.full((48, 64), 3.0, np.float32)
    ring = rect(10, 30, 20, 40) & ~rect(14, 26, 24, 36)  # a chair seen through: few pixels, full extent
    depth[ring] = 2.0
    d = box_det(10, 30, 20, 40)
    # by pixels the ring fills too little of the box to pass tau (IoU 0.64) ...
    assert mask_iou(d.mask, ring) < 0.8
    (m,) = fuse([d], [Region(ring, 30, 0.9)], depth, K, tau=0.8)
    # ... by extent it is the box: IoU 1, and the points are the region's inside the box
    assert m.iou == pytest.approx(1.0) and m.p_camera[2] == pytest.approx(2.0)
    # a box twice the object's size fails tau
    assert fuse([box_det(10, 30, 10, 50)], [Region(ring, 30, 0.9)], depth, K, tau=0.8) == []


def test_pieces_inside_a_box_are_joined() -> None:
    depth = np.full((48, 64), 3.0, np.float32)
    back, seat = rect(10, 24, 20, 40), rect(24, 40, 20, 40)
    depth[back | seat] = 2.0
    regions = [Region(back, 10, 0.9), Region(rect(0, 48, 44, 64), 50, 0.9), Region(seat, 12, 0.9)]
    assert fuse([box_det(10, 40, 20, 40)], regions, depth, K, tau=0.8, join_inside=None) == []
    (m,) = fuse([box_det(10, 40, 20, 40)], regions, depth, K, tau=0.8)
    assert m.iou == pytest.approx(1.0) and set(m.joined) == {0, 2}


def test_mask_and_box_detections_fuse_in_one_frame() -> None:
    depth = np.full((48, 64), 3.0, np.float32)
    a, b = rect(5, 20, 5, 20), rect(25, 45, 30, 60)
    depth[a | b] = 2.0
    out = fuse([det(a), box_det(25, 45, 30, 60, "tv", 62)], [Region(a, 10, 0.9), Region(b, 10, 0.9)], depth, K)
    assert [m.detection.label for m in out] == ["chair", "tv"] and [m.region_index for m in out] == [0, 1]
