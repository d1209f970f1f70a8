"""The per-object stage diagnostic of a tour (evaluation.perception_stages) on constructed frames."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from evaluation.perception_stages import ObjectStages, _score_frame
from perception.fusion import iou_matrix, join_regions
from perception.types import Detection, Observation, Region


def _obj(iid: int, label: str, centre: tuple[float, float]) -> SimpleNamespace:
    return SimpleNamespace(instance_id=iid, label=label, name=f"{label}_{iid}", center_m=(*centre, 0.4),
                           size_m=(0.5, 0.5, 0.8))


def _frame() -> tuple[SimpleNamespace, np.ndarray]:
    inst = np.zeros((480, 640), np.int32)
    inst[100:200, 100:200] = 1  # a chair, 10000 px
    inst[300:360, 400:460] = 2  # a vase, 3600 px
    inst[0:20, 600:640] = 3  # a tv barely in view (800 px)
    chair = np.zeros((240, 320), bool)
    chair[50:100, 50:100] = True
    vase = np.zeros((240, 320), bool)
    vase[150:180, 200:230] = True
    dets = [Detection(56, "chair", 0.9, np.array([50.0, 50, 100, 100]), chair),
            Detection(39, "bottle", 0.8, np.array([200.0, 150, 230, 180]), vase)]
    region = np.zeros((240, 320), bool)
    region[50:100, 50:95] = True  # the depth region misses a strip of the chair: IoU 0.9
    full = np.repeat(np.repeat(chair, 2, axis=0), 2, axis=1)
    ob = Observation("chair", 0.9, np.zeros(3), np.array([1.1, 0.0, 0.4]), full, dets[0].box_xyxy * 2, 0.9, 0.5)
    return SimpleNamespace(detections=dets, regions=[Region(region, 40, 0.9)], observations=[ob]), inst


def test_each_stage_is_scored_against_the_truth() -> None:
    res, inst = _frame()
    objs = {1: _obj(1, "chair", (1.0, 0.0)), 2: _obj(2, "vase", (2.0, 1.0)), 3: _obj(3, "tv", (3.0, 0.0))}
    st = {i: ObjectStages(o.name, o.label, o.size_m) for i, o in objs.items()}
    _score_frame(res, inst, objs, st, 1500, iou_matrix, join_regions)
    chair, vase, tv = st[1], st[2], st[3]
    assert (chair.sight, chair.det, chair.fused, chair.wrong) == (1, 1, 1, 0)
    assert abs(chair.fuse_ious[0] - 0.9) < 1e-9 and abs(chair.mask_ious[0] - 1.0) < 1e-9
    assert abs(chair.errors_m[0] - 0.1) < 1e-9
    assert (vase.sight, vase.det, vase.wrong, vase.wrong_labels) == (1, 0, 1, {"bottle": 1})
    assert tv.sight == 0  # fewer than 1500 px
    assert vase.lost_at == "detector" and tv.lost_at == "not in sight" and chair.lost_at == "D"
    chair.in_d = True
    assert chair.lost_at == "-"
    far = ObjectStages("bed", "bed", (2.0, 1.6, 0.5), sight=3, det=2, fused=2, errors_m=[0.8, 0.9])
    assert far.lost_at == "position"
    unfused = ObjectStages("tv", "tv", (1.0, 0.1, 0.6), sight=3, det=2, fuse_ious=[0.1, 0.2])
    assert unfused.lost_at == "fusion"
