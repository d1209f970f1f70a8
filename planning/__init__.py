"""semnav planning: costmap, A* global planner, DWA controller, progress checking, recoveries, navigator.

Modules (imported by name; this package imports none of them, so ``semnav --help`` stays fast):
``planning.navigator`` (the facade skills use), ``planning.costmap``, ``planning.astar``,
``planning.dwa``, ``planning.progress``, ``planning.recovery``, ``planning.movingai``.
The navigator's Foxglove messages come from :mod:`semnav.channels`. See docs/navigation.md.
"""

__all__: list[str] = []
