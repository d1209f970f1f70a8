"""``semnav`` sub-commands of this package (see :mod:`semnav.commands`).

``semnav plan --map FILE.map --scen FILE.scen`` runs the A* planner with unit costs and
no smoothing on every scenario of a Moving AI map/scenario pair and prints, per
scenario, the planned length, the optimal length and the relative error, then a summary.
"""

from __future__ import annotations

import argparse

from semnav.commands import EXIT_FAILURE, EXIT_INVALID, EXIT_OK, Command

__all__ = ["COMMANDS"]


def _configure_plan(p: argparse.ArgumentParser) -> None:
    p.add_argument("--map", required=True, help="Moving AI .map file")
    p.add_argument("--scen", required=True, help="Moving AI .scen file for that map")
    p.add_argument("--every", type=int, default=1, help="run only every n-th scenario (default: all)")
    p.add_argument("--quiet", action="store_true", help="print only the summary line")


def _decimals(text: str) -> int:
    return len(text.split(".", 1)[1]) if "." in text else 0


def _run_plan(args: argparse.Namespace) -> int:
    import time

    from planning.astar import astar_grid
    from planning.movingai import load_movingai_map, load_movingai_scen
    from semnav.errors import ConfigError

    if args.every < 1:
        print(f"--every must be >= 1, got {args.every}")
        return EXIT_INVALID
    try:
        blocked = load_movingai_map(args.map)
        scenarios = load_movingai_scen(args.scen)[:: args.every]
    except ConfigError as exc:
        print(f"error: {exc}")
        return EXIT_INVALID
    if not scenarios:
        print(f"error: {args.scen}: no scenarios (an empty file, or only its 'version' line)")
        return EXIT_FAILURE
    h, w = blocked.shape
    worst_rel = 0.0
    failures = 0
    times: list[float] = []
    if not args.quiet:
        print(f"{'#':>6} {'start':>12} {'goal':>12} {'planned':>14} {'optimal':>14} {'rel_error':>10}")
    for i, sc in enumerate(scenarios):
        for name, (r, c) in (("start", sc.start_rc), ("goal", sc.goal_rc)):
            if not (0 <= r < h and 0 <= c < w) or blocked[r, c]:
                print(f"error: {args.scen}: scenario {i}: the {name} (x={c}, y={r}) is outside the map or blocked")
                return EXIT_INVALID
        t0 = time.perf_counter()
        path = astar_grid(blocked, sc.start_rc, sc.goal_rc)
        times.append(time.perf_counter() - t0)
        rel = abs(path.cost - sc.optimal) / max(sc.optimal, 1e-12) if sc.optimal > 0 else abs(path.cost)
        # the file rounds the optimum to its printed digits: allow half a unit of the last one
        tol = max(1e-6 * max(sc.optimal, 1e-12), 0.5 * 10.0 ** -_decimals(sc.optimal_text))
        ok = abs(path.cost - sc.optimal) <= tol + 1e-12
        failures += 0 if ok else 1
        worst_rel = max(worst_rel, rel)
        if not args.quiet:
            flag = "" if ok else "  MISMATCH"
            print(f"{i:>6} {str((sc.start_rc[1], sc.start_rc[0])):>12} {str((sc.goal_rc[1], sc.goal_rc[0])):>12} "
                  f"{path.cost:>14.8f} {sc.optimal_text:>14} {rel:>10.2e}{flag}")
    times.sort()
    median_ms = 1e3 * times[len(times) // 2] if times else 0.0
    print(f"summary: {len(scenarios)} scenarios, {len(scenarios) - failures} match the optimum "
          f"(within 1e-6 relative or the file's printed precision), worst relative error {worst_rel:.2e}, "
          f"median {median_ms:.2f} ms per query")
    return EXIT_OK if failures == 0 else EXIT_FAILURE


COMMANDS: list[Command] = [
    Command(("plan",), "run A* on every scenario of a Moving AI map and compare with the optimal lengths",
            _configure_plan, _run_plan),
]
