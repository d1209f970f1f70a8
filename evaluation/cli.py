"""``semnav eval``: the paper's simulation experiment (Table I) on a world (see :mod:`semnav.commands`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from semnav.commands import EXIT_INVALID, EXIT_OK, Command

__all__ = ["COMMANDS", "evaluate"]


def _configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--world", default="apartment", help="built-in world name or world folder (default: apartment)")
    p.add_argument("--trials", type=int, default=100, help="number of trials (default: 100, as in the paper)")
    p.add_argument("--seed", type=int, default=0, help="seed of the trial draw (default: 0)")
    p.add_argument("--out", default=None, help="output folder (default: eval/<world>-seed<S>)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default: 1)")
    p.add_argument("--backend", choices=("process", "ray"), default="process",
                   help="process: a local process pool; ray: Ray actors (local cluster, or RAY_ADDRESS)")
    p.add_argument("--success-radius", type=float, default=0.5,
                   help="success radius around the goal position, m (default 0.5; the paper's real robot 0.8)")
    p.add_argument("--max-duration", type=float, default=180.0, help="simulated seconds per trial (default 180)")
    p.add_argument("--maps", default=None, help="folder of cached mapping-tour results (default: the user cache)")
    p.add_argument("--oracle-map", action="store_true",
                   help="DIAGNOSTIC, not the method: build table D from the world's ground-truth objects instead "
                        "of the mapping tour, to measure navigation alone (outputs say 'diagnostic: oracle D')")


def evaluate(*, world: str, trials: int, seed: int, out: Path, workers: int = 1, backend: str = "process",
             success_radius_m: float = 0.5, max_duration_s: float = 180.0, maps: str | None = None,
             oracle_map: bool = False, console: Any = None, cache: Any = None) -> Any:
    """Run the trials and write ``out/trials.json``, ``out/table.md``, ``out/trajectories.png``.

    With ``oracle_map`` (a diagnostic, not the method) D is the world's ground-truth
    objects (:mod:`evaluation.oracle`, written to ``out/oracle-maps``) and every output
    says "diagnostic: oracle D".

    Returns the :class:`evaluation.report.Summary`.
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from evaluation.oracle import ORACLE_LABEL, write_oracle_maps
    from evaluation.report import TrialRecord, plot_trajectories, summarize, write_table_md, write_trials_json
    from evaluation.runner import run_trials
    from evaluation.trials import TrialConfig, WorldCache, plan_trials
    from skills import runtime

    console = console or Console(stderr=True)
    cache = cache or WorldCache()
    w, space = cache.world(world)
    source = "mapping tour"
    if oracle_map:  # no tour needed: M is the world's exported map, D the ground truth
        tour = write_oracle_maps(w, runtime.maps_for(w, maps), out / "oracle-maps")
        maps, source = str(tour.directory), ORACLE_LABEL
        console.print(f"[bold yellow]{ORACLE_LABEL}[/]: table D is the world's ground-truth objects "
                      f"({tour.objects_path}); this measures navigation alone, not the method")
    else:
        tour = runtime.ensure_mapping_tour(world, maps, console=console)
    config = TrialConfig(world=world, seed=seed, success_radius_m=success_radius_m, max_duration_s=max_duration_s,
                         maps_dir=maps, semantic_map=source)
    console.print(f"world '{w.name}': map {tour.grid_path}, objects {tour.objects_path}")
    plans = plan_trials(w, space, seed, trials)
    ok = 0
    with Progress(TextColumn("[bold]eval[/] {task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=console) as progress:
        task = progress.add_task(f"{w.name}: 0 ok", total=len(plans))

        def done(r: TrialRecord) -> None:
            nonlocal ok
            ok += r.success
            outcome = "success" if r.success else f"FAILED ({r.failure})"
            ne = f", NE {r.ne_m:.2f} m" if r.ne_m is not None else ""
            progress.console.print(f"trial {r.seed}: {r.target_label!r}, heard {r.heard!r} -> "
                                   f"{r.predicted_label!r}: {outcome}{ne}")
            progress.update(task, advance=1, description=f"{w.name}: {ok} ok")

        records = run_trials(plans, config, workers=workers, backend=backend, cache=cache, on_done=done)
    summary = summarize(records, world=w.name, success_radius_m=success_radius_m)
    write_trials_json(records, out / "trials.json")
    flag = " --oracle-map" if oracle_map else ""
    write_table_md(summary, out / "table.md", extra_lines=[
        f"Command: `semnav eval --world {world} --trials {trials} --seed {seed}"
        f" --success-radius {success_radius_m:g}{flag}` (workers {workers}, backend {backend})."])
    n_ok = sum(r.success for r in records)
    title = f"{len(records)} trials: {n_ok} succeeded (green), {len(records) - n_ok} failed (red)"
    plot_trajectories(space.grid, records, out / "trajectories.png",
                      objects=[(o.label, *o.position_2d) for o in w.objects],
                      title=f"{title} [{ORACLE_LABEL}]" if oracle_map else "")
    return summary


def _run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.markdown import Markdown

    console = Console(stderr=True)
    if args.trials < 1 or args.workers < 1:
        console.print("semnav eval: error: --trials and --workers must be at least 1")
        return EXIT_INVALID
    if not 0.0 < args.success_radius <= 0.8:
        console.print("semnav eval: error: --success-radius must be in (0, 0.8] m (the paper's radius is 0.8 m)")
        return EXIT_INVALID
    if args.max_duration <= 0:
        console.print("semnav eval: error: --max-duration must be > 0 s")
        return EXIT_INVALID
    out = Path(args.out or f"eval/{Path(args.world).name}-seed{args.seed}")
    evaluate(world=args.world, trials=args.trials, seed=args.seed, out=out, workers=args.workers,
             backend=args.backend, success_radius_m=args.success_radius, max_duration_s=args.max_duration,
             maps=args.maps, oracle_map=args.oracle_map, console=console)
    console.print(Markdown((out / "table.md").read_text()))
    console.print(f"wrote {out / 'trials.json'}, {out / 'table.md'} and {out / 'trajectories.png'}")
    return EXIT_OK


COMMANDS: list[Command] = [
    Command(path=("eval",), help="run the paper's simulation trials on a world and write Table I",
            configure=_configure, run=_run),
]
