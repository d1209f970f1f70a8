"""``navigate``: drive to the target object through the navigator facade (paper Alg. 4, lines 5-11).

The skill only starts, polls and cancels ``services.get("navigator")``; planning,
control, localization and progress checking live in :mod:`planning`.
"""

from __future__ import annotations

import logging
import math
from typing import Any

from py_trees.common import Status
from pydantic import Field

from orchestrator.skill import Skill, SkillParams
from semnav.geometry import Pose2D

__all__ = ["Navigate"]

logger = logging.getLogger(__name__)


class Navigate(Skill):
    """Drive to ``object_xy`` (the navigator resolves it to a free pose facing the object).

    RUNNING while driving, with the distance left in ``distance_left_m`` and the goal
    pose in ``goal``; SUCCESS on arrival; FAILURE when the navigator gives up (no path,
    stuck), with the reason in ``nav_failure`` for the recovery subtree and the report.
    When ``object_xy`` changes while driving (``re_detect`` moved it), the navigator is
    sent the new goal.
    """

    type_name = "navigate"

    class Params(SkillParams):
        replan_threshold_m: float = Field(0.05, ge=0.0, le=5.0,
                                          description="send a new goal when object_xy moves this far")

    params: Params
    READS = {"object_xy": list}
    WRITES = {"goal": Pose2D, "distance_left_m": float, "nav_failure": str}

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        if self.services is not None:
            self.navigator = self.services.get("navigator")
            self.navigator.warm_up()

    def _send(self, xy: tuple[float, float]) -> None:
        self.target_xy = (float(xy[0]), float(xy[1]))
        self.navigator.start(self.target_xy)
        self.write("goal", self.navigator.goal)

    def initialise(self) -> None:
        self.target_xy: tuple[float, float] | None = None
        self.write("nav_failure", None)
        xy = self.read("object_xy")
        if xy is not None:
            self._send(xy)
            self.feedback_message = f"driving to ({xy[0]:.2f}, {xy[1]:.2f})"

    def update(self) -> Status:
        xy = self.read("object_xy")
        if xy is None:
            self.feedback_message = "no object position to drive to"
            self.write("nav_failure", "planning")
            return Status.FAILURE
        if self.target_xy is None or math.dist(xy, self.target_xy) > self.params.replan_threshold_m:
            self._send(xy)
        progress = self.navigator.poll()
        self.write("distance_left_m", float(progress.distance_left_m))
        if progress.done and progress.succeeded:
            self.feedback_message = f"arrived ({progress.distance_left_m:.2f} m from the goal)"
            return Status.SUCCESS
        if progress.done:
            self.write("nav_failure", progress.reason)
            self.feedback_message = f"navigation failed ({progress.reason}): {progress.message}"
            return Status.FAILURE
        self.feedback_message = f"{progress.distance_left_m:.2f} m left"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and getattr(self, "navigator", None) is not None:
            self.navigator.cancel()
