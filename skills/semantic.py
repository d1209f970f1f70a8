"""Skills over the semantic table D: look an object up, keep re-detecting while driving.

``look_up_object`` is lines 1-5 of the paper's Algorithm 4 (search D for the label, take
its coordinates); ``re_detect`` is lines 13-14 (run the detector on the camera while
driving, update D with what it sees, and move the goal when the target's estimate moves).
"""

from __future__ import annotations

import logging
import math
from typing import Any

from py_trees.common import Status
from pydantic import Field

from orchestrator.skill import Skill, SkillParams
from semnav.channels import Box2D, image_annotations
from semnav.clock import NS_PER_S
from semnav.geometry import se3_from_pose2d

__all__ = ["LookUpObject", "ReDetect", "observe_frame"]

logger = logging.getLogger(__name__)


def observe_frame(services: Any, frame: Any) -> list[Any]:
    """Run perception on one RGB-D frame at the robot's map pose and fold it into D.

    Objects in view that were not detected count as misses in D (negative evidence).
    Returns the observations (map positions filled in).
    """
    T_map_base = se3_from_pose2d(services.get("navigator").pose())
    result = services.get("perception").process_full(frame, T_map_base=T_map_base)
    observations = result.observations
    services.telemetry.publish("/detections", _annotations(result, frame), frame.stamp_ns)
    services.get("semantic_map").update(observations, stamp_ns=frame.stamp_ns,
                                        T_map_camera=T_map_base @ frame.T_base_camera, depth=frame.depth_m,
                                        intrinsics=frame.intrinsics)
    return observations


def _annotations(result: Any, frame: Any) -> Any:
    """``/detections``: every detector box of the frame (fused or not), in the frame's pixels."""
    boxes = []
    for d in result.detections:
        scale = frame.intrinsics.width / d.mask.shape[1] if d.mask is not None and d.mask.ndim == 2 else 1.0
        x0, y0, x1, y1 = (float(v) * scale for v in d.box_xyxy)
        boxes.append(Box2D(d.label, float(d.confidence), x0, y0, x1, y1))
    return image_annotations(boxes, frame.stamp_ns)


class LookUpObject(Skill):
    """Search D for ``target_label``: SUCCESS with ``object_xy``, FAILURE when it is not in the map.

    With several entries of the label (three potted plants), ``nearest`` takes the one with
    the shortest path from the robot (the navigator's planner, with the goal selection it
    will drive to), skipping unreachable ones; otherwise the most confident one.
    """

    type_name = "look_up_object"

    class Params(SkillParams):
        nearest: bool = Field(True, description="of several entries of the label, the nearest reachable one")

    params: Params
    READS = {"target_label": str}
    WRITES = {"object_xy": list, "object_found": bool}

    def update(self) -> Status:
        label = self.read("target_label")
        services = self.require_services()
        table = services.get("semantic_map")
        entry = None
        if label:
            entry = table.query(label)
            if entry is not None and self.params.nearest and len(table.entries(label)) > 1:
                entry = table.query(label, path_length_m=services.get("navigator").path_length_m) or entry
        self.write("object_found", entry is not None)
        if entry is None:
            self.write("object_xy", None)
            self.feedback_message = f"no '{label}' in the semantic map"
            return Status.FAILURE
        xy = [float(entry.xy[0]), float(entry.xy[1])]
        self.write("object_xy", xy)
        self.feedback_message = f"'{label}' at ({xy[0]:.2f}, {xy[1]:.2f}) m, seen {entry.n_observations} times"
        return Status.SUCCESS


class ReDetect(Skill):
    """Detect objects in new camera frames while driving, update D, track the target.

    Runs at most ``rate_hz`` frames a second. When D's entry for the target (the one of
    its label nearest to ``object_xy``, within ``same_object_m``) moves more than
    ``move_threshold_m`` from ``object_xy``, writes the new position there (the
    ``navigate`` skill then re-plans to it). Stays RUNNING; it is meant to run beside
    ``navigate`` in a parallel that finishes with navigation.
    """

    type_name = "re_detect"

    class Params(SkillParams):
        rate_hz: float = Field(2.0, gt=0.0, le=30.0, description="frames per second to run perception on")
        move_threshold_m: float = Field(0.25, ge=0.0, le=5.0,
                                        description="move the goal when the estimate moves this far")
        same_object_m: float = Field(1.0, gt=0.0, le=10.0,
                                     description="an entry this close to the goal is the same object")

    params: Params
    READS = {"target_label": str, "object_xy": list}
    WRITES = {"object_xy": list}

    def initialise(self) -> None:
        self.next_ns = self.require_services().clock.now_ns()
        self.frames = 0
        self.feedback_message = "watching"

    def update(self) -> Status:
        services = self.require_services()
        now = services.clock.now_ns()
        if now < self.next_ns:
            return Status.RUNNING
        frame = services.get("navigator").take_frame()  # the navigator reads the camera while driving
        if frame is None:
            return Status.RUNNING
        self.next_ns = now + round(NS_PER_S / self.params.rate_hz)
        observations = observe_frame(services, frame)
        self.frames += 1
        label = self.read("target_label")
        seen = sorted({o.label for o in observations})
        self.feedback_message = f"frame {self.frames}: saw {', '.join(seen) if seen else 'nothing'}"
        old = self.read("object_xy")
        if label and old is not None:
            # follow the same object: the entry of this label nearest to the current goal
            entries = services.get("semantic_map").entries(label)
            near = min(entries, key=lambda e: math.dist(e.xy, old), default=None)
            if near is not None and math.dist(near.xy, old) <= self.params.same_object_m:
                new = [float(near.xy[0]), float(near.xy[1])]
                moved = math.dist(new, old)
                if moved > self.params.move_threshold_m:
                    self.write("object_xy", new)
                    self.feedback_message += f"; '{label}' estimate moved {moved:.2f} m, goal updated"
                    logger.info("target %s moved %.2f m to (%.2f, %.2f)", label, moved, *new)
        return Status.RUNNING


