"""``semnav`` sub-commands of this package (see :mod:`semnav.commands`).

``semnav train detector`` and ``semnav train pointnet`` render randomized training rooms
(:mod:`perception.datagen`), train for a fixed wall-time budget and write the weights that
ship in ``perception/weights`` (the detector also as ONNX).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from semnav.commands import EXIT_INVALID, EXIT_OK, Command

_WEIGHTS = Path(__file__).resolve().parent / "weights"


def _common(p: argparse.ArgumentParser, minutes: float) -> None:
    p.add_argument(
        "--worlds",
        type=Path,
        default=None,
        help="folder with Gazebo worlds (aws-small-house/, aws-bookstore/) whose COCO meshes are placed "
        "in random rooms; not given = procedural objects only (the shipped weights used them)",
    )
    p.add_argument("--frames", type=int, default=1400, help="randomized frames to render (default 1400)")
    p.add_argument("--minutes", type=float, default=minutes, help=f"training wall time (default {minutes})")
    p.add_argument("--seed", type=int, default=101, help="seed of the renders and the training (default 101)")
    p.add_argument(
        "--cache",
        type=Path,
        default=Path("cache/perception"),
        help="where rendered frames are kept between runs (default cache/perception)",
    )
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    p.add_argument(
        "--renders",
        type=int,
        choices=(1, 2, 3),
        default=1,
        help="version of the rendered rooms: 1 (default) what the shipped weights were trained on; 2 hangs the "
        "AWS clock and pictures on walls facing the room and adds the pictures as distractors; 3 is 2 with every "
        "COCO class placed equally often (docs/perception.md)",
    )
    p.add_argument(
        "--data-seeds",
        type=int,
        nargs="+",
        default=None,
        help="train on the frame caches of these render seeds (--frames each; default: --seed)",
    )
    p.add_argument(
        "--render-workers",
        type=int,
        default=1,
        help="render the missing frame caches of --data-seeds in this many processes at once (default 1); "
        "each cache is the same as rendered alone",
    )


SHIPPED_CHANNELS = (12, 24, 48, 96)  # the shipped detector's widths (0.83 M parameters)


def _configure_detector(p: argparse.ArgumentParser) -> None:
    _common(p, 10.0)
    p.add_argument(
        "--out", type=Path, default=_WEIGHTS / "detector.pt", help="weights file (an .onnx is written beside it)"
    )
    p.add_argument("--init", type=Path, default=None, help="continue from these weights instead of from scratch")
    p.add_argument("--lr", type=float, default=3e-3, help="peak learning rate of the cosine schedule (default 3e-3)")
    p.add_argument(
        "--device", default="cpu", help="torch device: cpu (default), cuda, cuda:N, or auto (cuda when there is one)"
    )
    p.add_argument("--batch", type=int, default=8, help="images per step (default 8)")
    p.add_argument(
        "--channels",
        type=int,
        nargs=4,
        default=None,
        metavar="C",
        help="widths of the network's four stages, even numbers (default: the shipped 12 24 48 96; "
        "with --init: the init weights' own)",
    )
    p.add_argument(
        "--steps",
        type=int,
        default=None,
        help="train this many steps, the cosine schedule over them (the same run on any machine); "
        "--minutes still caps the wall time",
    )


def _configure_pointnet(p: argparse.ArgumentParser) -> None:
    _common(p, 4.0)
    p.add_argument("--out", type=Path, default=_WEIGHTS / "pointnet.pt", help="weights file")
    p.add_argument("--init", type=Path, default=None, help="continue from these weights instead of from scratch")


def _cache_path(args: argparse.Namespace, seed: int) -> Path:
    version = "" if args.renders == 1 else f"_v{args.renders}"
    return args.cache / f"frames_sim{version}_s{seed}_n{args.frames}.npz"


def _render_one(path: Path, frames: int, seed: int, worlds: Path | None, version: int, report: Any) -> Path:
    """One frame cache, rendered in a worker process; progress goes to ``report`` (a queue)."""
    from perception.datagen import generate_cache

    return generate_cache(path, frames, seed, worlds, progress=lambda n: report.put((seed, n)), version=version)


def _frames(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from rich.progress import Progress

    from perception.datagen import generate_cache
    from perception.train import load_cache

    seeds = list(dict.fromkeys(args.data_seeds or [args.seed]))
    missing = [s for s in seeds if not _cache_path(args, s).is_file()]
    if missing and args.worlds is None:
        print("no --worlds folder: the rooms get procedural objects only, no Gazebo meshes")
    workers = min(args.render_workers, len(missing) or 1)
    with Progress() as bar:
        tasks = {s: bar.add_task(f"rendering {args.frames} randomized frames (seed {s}, version {args.renders})",
                                 total=args.frames) for s in missing}
        if workers == 1:
            for s in missing:
                generate_cache(_cache_path(args, s), args.frames, s, args.worlds,
                               progress=lambda n, t=tasks[s]: bar.update(t, completed=n), version=args.renders)
        else:
            _render_parallel(args, missing, workers, lambda s, n: bar.update(tasks[s], completed=n))
    return load_cache([_cache_path(args, s) for s in seeds])


def _render_parallel(args: argparse.Namespace, seeds: list[int], workers: int, show: Any) -> None:
    """Render the caches of ``seeds`` in ``workers`` spawned processes, showing their progress."""
    import multiprocessing
    import queue
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = multiprocessing.get_context("spawn")  # torch's and numba's threads do not survive a fork
    with ctx.Manager() as manager, ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        report = manager.Queue()
        pending = {pool.submit(_render_one, _cache_path(args, s), args.frames, s, args.worlds, args.renders, report)
                   for s in seeds}
        while pending:
            done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            for f in done:
                f.result()  # a worker's exception stops the command here
            while True:
                try:
                    show(*report.get_nowait())
                except queue.Empty:
                    break


def _validate(args: argparse.Namespace) -> str | None:
    if args.frames < 1 or args.frames > 100_000:
        return f"--frames must lie in 1..100000, got {args.frames}"
    if not 0 < args.minutes <= 600:
        return f"--minutes must lie in (0, 600], got {args.minutes}"
    if args.worlds is not None and not args.worlds.is_dir():
        return f"--worlds {args.worlds} is not a folder (give the folder that holds the Gazebo worlds)"
    if not 1 <= args.render_workers <= 256:
        return f"--render-workers must lie in 1..256, got {args.render_workers}"
    if getattr(args, "batch", 1) < 1 or getattr(args, "batch", 1) > 1024:
        return f"--batch must lie in 1..1024, got {args.batch}"
    if getattr(args, "steps", None) is not None and args.steps < 1:
        return f"--steps must be at least 1, got {args.steps}"
    channels = getattr(args, "channels", None)
    if channels is not None and any(c < 4 or c % 2 for c in channels):
        return f"--channels must be four even numbers of at least 4, got {' '.join(map(str, channels))}"
    if channels is not None and getattr(args, "init", None) is not None:
        return "--channels and --init exclude each other: training goes on with the init weights' own widths"
    return None


def _train(args: argparse.Namespace, what: str, trainer: Any, **extra: Any) -> Any:
    """Render (or reuse) the frame cache and run ``trainer`` with a progress bar; its report."""
    import torch
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    torch.set_num_threads(args.threads)
    cache = _frames(args)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with Progress(
        TextColumn(f"training {what}"), BarColumn(), TextColumn("{task.fields[msg]}"), TimeRemainingColumn()
    ) as bar:
        task = bar.add_task("train", total=1.0, msg="")
        return trainer(
            cache,
            args.out,
            args.minutes,
            args.seed,
            init=args.init,
            progress=lambda s, f, m: bar.update(task, completed=f, msg=f"step {s} {m}"),
            **({"lr": args.lr} if getattr(args, "lr", None) is not None else {}),
            **extra,
        )


def _run_detector(args: argparse.Namespace) -> int:
    if (err := _validate(args)) is not None:
        print(f"error: {err}")
        return EXIT_INVALID
    from perception.detector import DetectorConfig, TorchDetector
    from perception.onnx_runtime import export_onnx
    from perception.train import resolve_device, train_detector
    from semnav.errors import InputError

    try:
        device = resolve_device(args.device)
    except InputError as e:
        print(f"error: {e}")
        return EXIT_INVALID
    cfg = None if args.init else DetectorConfig(channels=tuple(args.channels or SHIPPED_CHANNELS))
    print(f"training on {device}, batch {args.batch}" + (f", {args.steps} steps" if args.steps else ""))
    rep = _train(args, "detector", train_detector, device=device, batch=args.batch, steps=args.steps, cfg=cfg)
    onnx_path = export_onnx(TorchDetector.load(args.out), args.out.with_suffix(".onnx"))
    print(f"{rep.steps} steps, {rep.images_seen} images in {rep.seconds:.0f} s, final loss {rep.final_loss:.3f}")
    print(f"wrote {args.out} and {onnx_path}")
    return EXIT_OK


def _run_pointnet(args: argparse.Namespace) -> int:
    if (err := _validate(args)) is not None:
        print(f"error: {err}")
        return EXIT_INVALID
    from perception.train import train_pointnet

    rep = _train(args, "PointNet", train_pointnet)
    print(f"{rep.steps} steps in {rep.seconds:.0f} s, final loss {rep.final_loss:.3f}; wrote {args.out}")
    return EXIT_OK


COMMANDS: list[Command] = [
    Command(
        ("train", "detector"),
        "train the YOLO-seg detector on randomized renders and export it to ONNX",
        _configure_detector,
        _run_detector,
    ),
    Command(
        ("train", "pointnet"), "train the PointNet segmenter on randomized renders", _configure_pointnet, _run_pointnet
    ),
]
