"""Perception benchmark on the two AWS worlds (held-out: training never rendered their layouts).

Measures, with the shipped weights (or ``--detector FILE.onnx``):
  1. detector box and mask AP@0.5 (COCO-style, mean over the classes present) on random views;
  2. fusion precision/recall and position error for tau = 0.5 .. 0.9;
  3. table D after a look-around tour of each world: recall/precision within 0.5 m, mean position error;
  4. throughput of detector + PointNet + fusion at 640x480 on this machine's CPU threads.

Worlds are imported from ../shared/worlds with sim's Gazebo importer into cache/worlds.
Run: nice .venv/bin/python bench/bench_perception.py [--views 60] [--threads 2] [--png out/perception]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO / ".." / "shared" / "worlds"
WORLDS = {
    "aws-small-house": ("aws-small-house/worlds/small_house.world", "aws-small-house/models"),
    "aws-bookstore": ("aws-bookstore/worlds/bookstore.world", "aws-bookstore/models"),
}
MIN_GT_PIXELS = 400  # smaller visible parts are "ignore" regions (neither TP nor FP)
CLEAR_GT_PIXELS = 1500  # objects this visible count for fusion recall and "seen by the tour"


def load_aws(name: str):  # type: ignore[no-untyped-def]
    from sim.gazebo import import_gazebo_world
    from sim.world import load_world

    out = REPO / "cache" / "worlds" / name
    if not (out / "world.yaml").is_file():
        wf, md = WORLDS[name]
        import_gazebo_world(SHARED / wf, SHARED / md, out)
    return load_world(out)


@dataclass
class View:
    pose: object
    frame: object  # RGBDFrame
    instance: np.ndarray
    exact_depth: np.ndarray
    classes: dict[int, int]


def free_poses(world, rng: np.random.Generator, n: int, clearance_m: float = 0.4):  # type: ignore[no-untyped-def]
    from scipy import ndimage

    from semnav.geometry import Pose2D

    g = world.occupancy_grid()
    free = g.free_mask()
    dist = ndimage.distance_transform_edt(free) * g.resolution_m
    rows, cols = np.nonzero(dist > clearance_m)
    pick = rng.choice(len(rows), size=n, replace=len(rows) < n)
    xs, ys = g.grid_to_world(rows[pick], cols[pick])
    return [Pose2D(float(x), float(y), float(rng.uniform(-math.pi, math.pi))) for x, y in zip(xs, ys, strict=True)]


def render_view(world, renderer, cam, pose, rng, stamp_ns: int = 0) -> View:  # type: ignore[no-untyped-def]
    from robot.interface import RGBDFrame
    from semnav.geometry import se3_from_pose2d
    from sim.camera import apply_depth_noise

    T_base_cam = cam.T_base_camera()
    T = se3_from_pose2d(pose) @ T_base_cam
    r = renderer.render(T, cam.intrinsics())
    depth = apply_depth_noise(r.depth_m, r.cos_incidence, cam, rng)
    color = np.clip(r.color.astype(np.float32) + rng.normal(0, cam.color_noise, r.color.shape), 0, 255).astype(np.uint8)
    frame = RGBDFrame(stamp_ns, color, depth, cam.intrinsics(), T_base_cam)
    return View(pose, frame, r.instance_id, r.depth_m, {o.instance_id: o.class_id for o in world.objects})


def ap50(scores: list[float], tp: list[bool], n_gt: int) -> float:
    """COCO-style 101-point interpolated average precision."""
    if n_gt == 0:
        return float("nan")
    if not scores:
        return 0.0
    order = np.argsort(-np.asarray(scores))
    t = np.asarray(tp)[order]
    ctp, cfp = np.cumsum(t), np.cumsum(~t)
    rec = ctp / n_gt
    prec = ctp / np.maximum(ctp + cfp, 1)
    prec = np.maximum.accumulate(prec[::-1])[::-1]
    return float(np.mean([prec[rec >= r].max() if (rec >= r).any() else 0.0 for r in np.linspace(0, 1, 101)]))


def gt_instances(v: View, min_px: int):  # type: ignore[no-untyped-def]
    ids, counts = np.unique(v.instance[v.instance > 0], return_counts=True)
    big = [(int(i), int(c)) for i, c in zip(ids, counts, strict=True) if v.classes.get(int(i), -1) >= 0]
    return {i: c for i, c in big if c >= min_px}, {i for i, c in big if c < min_px}


def eval_detector(detector, views: list[View]) -> dict[str, float]:  # type: ignore[no-untyped-def]
    from perception.fusion import mask_iou

    per_class: dict[int, dict[str, list]] = {}
    n_gt: dict[int, int] = {}
    for v in views:
        gts, ignore = gt_instances(v, MIN_GT_PIXELS)
        dets = detector.detect(v.frame.color)
        gmask = {i: v.instance == i for i in list(gts) + list(ignore)}
        gbox = {}
        for i, m in gmask.items():
            ys, xs = np.nonzero(m)
            gbox[i] = np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], float)
        for i in gts:
            n_gt[v.classes[i]] = n_gt.get(v.classes[i], 0) + 1
        for kind in ("box", "mask"):
            used: set[int] = set()
            for d in sorted(dets, key=lambda d: -d.confidence):
                best, best_iou = None, 0.5
                for i in gmask:
                    if v.classes[i] != d.class_id or (i in used and i in gts):
                        continue
                    iou = mask_iou(d.mask, gmask[i]) if kind == "mask" else _box_iou(d.box_xyxy, gbox[i])
                    if iou >= best_iou:
                        best, best_iou = i, iou
                if best is not None and best in ignore:
                    continue
                rec = per_class.setdefault(d.class_id, {"box_s": [], "box_t": [], "mask_s": [], "mask_t": []})
                rec[f"{kind}_s"].append(d.confidence)
                rec[f"{kind}_t"].append(best is not None)
                if best is not None:
                    used.add(best)
    out = {}
    for kind in ("box", "mask"):
        aps = [
            ap50(per_class.get(c, {}).get(f"{kind}_s", []), per_class.get(c, {}).get(f"{kind}_t", []), n)
            for c, n in n_gt.items()
        ]
        out[f"{kind}_ap50"] = float(np.mean(aps)) if aps else float("nan")
    out["classes"] = len(n_gt)
    out["gt_instances"] = sum(n_gt.values())
    return out


def _box_iou(a: np.ndarray, b: np.ndarray) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    u = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / u if u > 0 else 0.0


def eval_fusion(perception, views: list[View], taus: list[float]) -> list[dict[str, float]]:  # type: ignore[no-untyped-def]
    """Precision/recall of fused observations (label + mask on the right object) per tau."""
    from perception.fusion import fuse
    from perception.geometry import backproject

    cache = []
    for v in views:
        f = v.frame
        dets = [d for d in perception.detector.detect(f.color) if d.confidence >= perception.params.conf_thr]
        regions = perception.pointnet.segment(f.color, f.depth_m, f.intrinsics, f.T_base_camera) if dets else []
        cache.append((dets, regions))
    rows = []
    for tau in taus:
        tp = fp = 0
        errs = []
        found = 0
        total = 0
        for v, (dets, regions) in zip(views, cache, strict=True):
            f = v.frame
            gts, _ = gt_instances(v, CLEAR_GT_PIXELS)
            total += len(gts)
            hit: set[int] = set()
            for m in fuse(dets, regions, f.depth_m, f.intrinsics, tau):
                under = v.instance[m.detection.mask]
                ids, cnt = np.unique(under[under > 0], return_counts=True)
                ok = False
                if ids.size:
                    i = int(ids[np.argmax(cnt)])
                    if v.classes.get(i, -1) == m.detection.class_id:
                        ok = True
                        if i in gts:
                            hit.add(i)
                        pts = backproject(v.exact_depth, f.intrinsics, np.argwhere(v.instance == i))
                        errs.append(float(np.linalg.norm(m.p_camera - pts.mean(axis=0))))
                tp += ok
                fp += not ok
            found += len(hit)
        rows.append(
            {
                "tau": tau,
                "precision": tp / max(tp + fp, 1),
                "recall": found / max(total, 1),
                "matches": tp + fp,
                "pos_err_m": float(np.mean(errs)) if errs else float("nan"),
            }
        )
    return rows


def tour(world, spacing_m: float = 1.5, headings: int = 8, clearance_m: float = 0.45):  # type: ignore[no-untyped-def]
    """A look-around route: lattice points in free space, ``headings`` views at each."""
    from scipy import ndimage

    from semnav.geometry import Pose2D

    g = world.occupancy_grid()
    free = g.free_mask()
    dist = ndimage.distance_transform_edt(free) * g.resolution_m
    step = max(1, int(round(spacing_m / g.resolution_m)))
    poses = []
    for r in range(step // 2, free.shape[0], step):
        for c in range(step // 2, free.shape[1], step):
            # nearest cell with clearance within half a step
            r0, r1, c0, c1 = max(r - step // 2, 0), r + step // 2, max(c - step // 2, 0), c + step // 2
            sub = dist[r0:r1, c0:c1]
            if sub.size == 0 or sub.max() < clearance_m:
                continue
            rr, cc = np.unravel_index(np.argmax(sub), sub.shape)
            x, y = g.grid_to_world(r0 + rr, c0 + cc)
            for k in range(headings):
                poses.append(Pose2D(float(x), float(y), -math.pi + 2 * math.pi * k / headings))
    return poses


def eval_map(perception, world, renderer, cam, rng, max_views: int | None = None):  # type: ignore[no-untyped-def]
    from evaluation.mapscore import score_table
    from mapping.semantic import SemanticMap
    from perception.geometry import T_map_camera
    from semnav.geometry import se3_from_pose2d

    D = SemanticMap()
    poses = tour(world)
    if max_views is not None and len(poses) > max_views:
        poses = poses[:: int(math.ceil(len(poses) / max_views))]
    seen: set[int] = set()
    for k, pose in enumerate(poses):
        v = render_view(world, renderer, cam, pose, rng, stamp_ns=k * 200_000_000)
        gts, _ = gt_instances(v, CLEAR_GT_PIXELS)
        seen |= set(gts)
        T_mb = se3_from_pose2d(pose)
        obs = perception.process(v.frame, T_mb)
        D.update(obs, v.frame.stamp_ns, T_map_camera(T_mb, v.frame.T_base_camera), v.frame.depth_m, v.frame.intrinsics)
    score = score_table(world, D.entries(), seen=seen, views=len(poses))
    return {
        "views": len(poses),
        "objects_seen": score.objects_counted,
        "entries": score.entries,
        "recall": score.recall,
        "precision": score.precision,
        "mean_err_m": score.mean_error_m if score.mean_error_m is not None else float("nan"),
        "score": score,
        "D": D,
    }


def throughput_all_stages(perception, frames, repeat: int = 2) -> float:  # type: ignore[no-untyped-def]
    """Frames/s with every stage run on every frame (PointNet even when nothing was detected)."""
    import cv2

    from perception.fusion import fuse
    from perception.geometry import scale_intrinsics

    n, t = 0, time.perf_counter()
    for _ in range(repeat):
        for f in frames:
            depth = f.depth_m[::2, ::2]
            color = cv2.resize(f.color, (depth.shape[1], depth.shape[0]), interpolation=cv2.INTER_AREA)
            K = scale_intrinsics(f.intrinsics, depth.shape[1], depth.shape[0])
            dets = perception.detector.detect(color)
            regions = perception.pointnet.segment(color, depth, K, f.T_base_camera)
            fuse(dets, regions, depth, K, perception.params.tau)
            n += 1
    return n / (time.perf_counter() - t)


def throughput(perception, frames, repeat: int = 2) -> float:  # type: ignore[no-untyped-def]
    perception.process(frames[0])
    t = time.perf_counter()
    n = 0
    for _ in range(repeat):
        for f in frames:
            perception.process(f)
            n += 1
    return n / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--views", type=int, default=60, help="held-out views per world for mAP and the tau sweep")
    ap.add_argument("--tour-views", type=int, default=None, help="cap on the tour's views per world")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--png", type=Path, default=REPO / "out" / "perception")
    ap.add_argument("--skip-map", action="store_true")
    ap.add_argument("--only-throughput", action="store_true", help="only the throughput figures")
    ap.add_argument("--worlds", nargs="+", default=list(WORLDS), choices=[*WORLDS, "apartment"],
                    help="worlds to measure (default: the two AWS worlds; 'apartment' is the built-in one)")
    ap.add_argument("--detector", type=Path, nargs="+", default=None,
                    help="detector .onnx file(s) to measure on the same views (default: the simulated camera's)")
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    import torch
    from rich.console import Console
    from rich.table import Table

    from perception.onnx_runtime import load_detector
    from perception.pipeline import Perception, PerceptionParams, default_weights, draw
    from sim.camera import CameraConfig
    from sim.render import Renderer
    from sim.world import load_world

    torch.set_num_threads(args.threads)
    con = Console()
    con.print(
        f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} CPUs, torch/onnxruntime threads {args.threads}"
    )
    det_paths = args.detector or [default_weights()[0]]
    percs = [Perception.from_files(d, default_weights()[1], PerceptionParams(threads=args.threads))
             for d in det_paths]
    perc = percs[0]
    cam = CameraConfig()
    args.png.mkdir(parents=True, exist_ok=True)
    taus = [0.5, 0.6, 0.7, 0.8, 0.9]
    all_frames = []
    for name in args.worlds:
        rng = np.random.default_rng(args.seed)
        world = load_world("apartment") if name == "apartment" else load_aws(name)
        renderer = Renderer.from_world(world)
        views = []
        for pose in free_poses(world, rng, args.views * 3):
            v = render_view(world, renderer, cam, pose, rng)
            if gt_instances(v, CLEAR_GT_PIXELS)[0]:
                views.append(v)
            if len(views) >= args.views:
                break
        all_frames += [v.frame for v in views[:10]]
        if args.only_throughput:
            continue
        for det_path, p_det in zip(det_paths, percs, strict=True):
            det = eval_detector(load_detector(det_path, conf_thr=0.05, threads=args.threads), views)
            con.print(
                f"[bold]{name}[/] ({det_path.name}): {len(views)} views, {det['gt_instances']} objects of "
                f"{det['classes']} classes; box AP50 {det['box_ap50']:.3f}, mask AP50 {det['mask_ap50']:.3f}"
            )
            t = Table("tau", "precision", "recall", "matches", "pos. error (m)",
                      title=f"{name} ({det_path.name}): fusion tau sweep")
            for r in eval_fusion(p_det, views, taus):
                t.add_row(
                    f"{r['tau']:.1f}",
                    f"{r['precision']:.3f}",
                    f"{r['recall']:.3f}",
                    str(r["matches"]),
                    f"{r['pos_err_m']:.3f}",
                )
            con.print(t)
        import cv2

        for k, v in enumerate(views[:4]):
            img = draw(v.frame.color, perc.process_full(v.frame))
            cv2.imwrite(str(args.png / f"{name}_view{k}.png"), img[:, :, ::-1])
        if not args.skip_map:
            m = eval_map(perc, world, renderer, cam, np.random.default_rng(args.seed + 1), args.tour_views)
            con.print(
                f"{name}: table D after a {m['views']}-view tour: {m['entries']} entries, "
                f"{m['objects_seen']} objects > 0.2 m seen; recall {m['recall']:.3f}, "
                f"precision {m['precision']:.3f}, mean position error {m['mean_err_m']:.3f} m"
            )
            m["D"].save(args.png / f"{name}_D.json")
            from evaluation.mapscore import plot_score

            plot_score(world, m["score"], args.png / f"{name}_D.png")
    for th in sorted({1, args.threads}):
        torch.set_num_threads(th)
        for det_path in det_paths:
            p_th = Perception.from_files(det_path, default_weights()[1], PerceptionParams(threads=th))
            fps = throughput(p_th, all_frames)
            fps_all = throughput_all_stages(p_th, all_frames)
            n_det = np.mean([len(p_th.process_full(f).detections) for f in all_frames[:6]])
            con.print(
                f"throughput of {det_path.name} (detector + PointNet + fusion, 640x480 frames, {th} thread(s)): "
                f"{fps:.1f} frames/s ({n_det:.1f} detections per frame); {fps_all:.1f} frames/s with PointNet on "
                f"every frame (load average {os.getloadavg()[0]:.1f})"
            )


if __name__ == "__main__":
    main()
