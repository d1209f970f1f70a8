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
        choices=(1, 2),
        default=1,
        help="version of the rendered rooms: 1 (default) what the shipped weights were trained on; 2 hangs the "
        "AWS clock and pictures on walls facing the room and adds the pictures as distractors (docs/perception.md)",
    )
    p.add_argument(
        "--data-seeds",
        type=int,
        nargs="+",
        default=None,
        help="train on the frame caches of these render seeds (--frames each; default: --seed)",
    )


def _configure_detector(p: argparse.ArgumentParser) -> None:
    _common(p, 10.0)
    p.add_argument(
        "--out", type=Path, default=_WEIGHTS / "detector.pt", help="weights file (an .onnx is written beside it)"
    )
    p.add_argument("--init", type=Path, default=None, help="continue from these weights instead of from scratch")
    p.add_argument("--lr", type=float, default=3e-3, help="peak learning rate of the cosine schedule (default 3e-3)")


def _configure_pointnet(p: argparse.ArgumentParser) -> None:
    _common(p, 4.0)
    p.add_argument("--out", type=Path, default=_WEIGHTS / "pointnet.pt", help="weights file")
    p.add_argument("--init", type=Path, default=None, help="continue from these weights instead of from scratch")


def _frames(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from rich.progress import Progress

    from perception.datagen import generate_cache
    from perception.train import load_cache

    paths = []
    for seed in args.data_seeds or [args.seed]:
        version = "" if args.renders == 1 else f"_v{args.renders}"
        path = args.cache / f"frames_sim{version}_s{seed}_n{args.frames}.npz"
        if not path.is_file():
            worlds = args.worlds
            if worlds is None:
                print("no --worlds folder: the rooms get procedural objects only, no Gazebo meshes")
            with Progress() as bar:
                task = bar.add_task(f"rendering {args.frames} randomized frames (seed {seed}, version {args.renders})",
                                    total=args.frames)
                generate_cache(path, args.frames, seed, worlds, progress=lambda n, t=task: bar.update(t, completed=n),
                               version=args.renders)
        paths.append(path)
    return load_cache(paths)


def _validate(args: argparse.Namespace) -> str | None:
    if args.frames < 1 or args.frames > 100_000:
        return f"--frames must lie in 1..100000, got {args.frames}"
    if not 0 < args.minutes <= 600:
        return f"--minutes must lie in (0, 600], got {args.minutes}"
    if args.worlds is not None and not args.worlds.is_dir():
        return f"--worlds {args.worlds} is not a folder (give the folder that holds the Gazebo worlds)"
    return None


def _train(args: argparse.Namespace, what: str, trainer: Any) -> Any:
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
        )


def _run_detector(args: argparse.Namespace) -> int:
    if (err := _validate(args)) is not None:
        print(f"error: {err}")
        return EXIT_INVALID
    from perception.detector import TorchDetector
    from perception.onnx_runtime import export_onnx
    from perception.train import train_detector

    rep = _train(args, "detector", train_detector)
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
