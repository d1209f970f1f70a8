"""Small typed results passed between the perception stages."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["Detection", "Region", "Observation"]


@dataclass(frozen=True, slots=True, eq=False)
class Detection:
    """One instance found by the detector in the colour image.

    Attributes:
        class_id: COCO class index 0..79.
        label: COCO class name.
        confidence: score in [0, 1].
        box_xyxy: (4,) float pixels of the full-resolution image (x0, y0, x1, y1).
        mask: (H, W) bool, full resolution.
        mask_from_box: the detector gives boxes only (CenterNet, NanoDet) and ``mask`` is the
            filled box; fusion then compares boxes, not pixels (:func:`perception.fusion.fuse`).
    """

    class_id: int
    label: str
    confidence: float
    box_xyxy: NDArray[np.float64]
    mask: NDArray[np.bool_]
    mask_from_box: bool = False


@dataclass(frozen=True, slots=True, eq=False)
class Region:
    """One object region of the point cloud, projected into the image as a depth-region mask.

    Attributes:
        mask: (H, W) bool, full resolution: the pixels whose depth points belong to the region.
        n_points: how many of PointNet's sampled points fell in the region.
        score: mean object probability PointNet gave the region's points.
    """

    mask: NDArray[np.bool_]
    n_points: int
    score: float


@dataclass(frozen=True, slots=True, eq=False)
class Observation:
    """A detected object with its position (paper: ``o_c`` and ``o_g``).

    Attributes:
        label: COCO class name.
        confidence: detector score times match quality, in [0, 1].
        p_camera: (3,) metres in ``camera_color_optical``.
        p_map: (3,) metres in ``map`` (None when no map pose was given).
        mask: (H, W) bool, the detector mask.
        box: (4,) x0, y0, x1, y1 pixels.
        iou: IoU of the detector mask with the matched depth region.
        extent_m: width of the visible part: the larger 5-95 % spread of the matched points across
            the view ray (camera x or y, m; :func:`perception.fusion.visible_width_m`).
    """

    label: str
    confidence: float
    p_camera: NDArray[np.float64]
    p_map: NDArray[np.float64] | None
    mask: NDArray[np.bool_]
    box: NDArray[np.float64]
    iou: float
    extent_m: float
