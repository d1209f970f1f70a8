"""Skills over the semantic table D: look an object up, keep re-detecting while driving.

``look_up_object`` is lines 1-5 of the paper's Algorithm 4 (search D for the label, take
its coordinates); ``re_detect`` is lines 13-14 (run the detector on the camera while
driving, update D with what it sees, and move the goal when the target's estimate moves).
``verify_object`` looks at the object on arrival; when it is not there D forgets the entry
and ``look_up_object`` (``reject_current``) picks the next candidate.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from py_trees.common import Status
from pydantic import Field

from orchestrator.skill import Skill, SkillParams
from semnav.channels import Box2D, image_annotations
from semnav.clock import NS_PER_S
from semnav.geometry import se3_from_pose2d

__all__ = ["LookUpObject", "ReDetect", "VerifyObject", "observe_frame"]

logger = logging.getLogger(__name__)


def observe_frame(services: Any, frame: Any) -> list[Any]:
    """Run perception on one RGB-D frame at the robot's map pose and fold it into D.

    Objects in view that were not detected count as misses in D (negative evidence).
    Returns the observations (map positions filled in).
    """
    T_map_base = se3_from_pose2d(services.get("navigator").pose())
    result = services.get("perception").process_full(frame, T_map_base=T_map_base)
    observe_result(services, frame, T_map_base, result)
    return result.observations


def observe_result(services: Any, frame: Any, T_map_base: Any, result: Any) -> None:
    """Publish one frame's perception result on ``/detections`` and fold it into D."""
    services.telemetry.publish("/detections", _annotations(result, frame), frame.stamp_ns)
    services.get("semantic_map").update(result.observations, stamp_ns=frame.stamp_ns,
                                        T_map_camera=T_map_base @ frame.T_base_camera, depth=frame.depth_m,
                                        intrinsics=frame.intrinsics)


def _annotations(result: Any, frame: Any) -> Any:
    """``/detections``: every detector box of the frame (fused or not), in the frame's pixels."""
    boxes = []
    for d in result.detections:
        x0, y0, x1, y1 = (float(v) * _box_scale(d, frame) for v in d.box_xyxy)
        boxes.append(Box2D(d.label, float(d.confidence), x0, y0, x1, y1))
    return image_annotations(boxes, frame.stamp_ns)


class LookUpObject(Skill):
    """Search D for ``target_label``: SUCCESS with ``object_xy``, FAILURE when it is not in the map.

    With several entries of the label (three potted plants), the candidates are D's
    (:meth:`mapping.semantic.SemanticMap.candidates`: seen at least
    ``min_relative_observations`` times as often as the most-seen one); of those, ``nearest``
    takes the one with the shortest path from the robot (the navigator's planner, with the
    goal selection it will drive to), skipping unreachable ones; otherwise the most
    confident one.

    With ``reject_current`` it is the "next candidate" step after a candidate turned out
    wrong (``verify_object`` did not see it) or could not be reached: ``object_xy`` is
    added to ``rejected_xy`` first, and entries within ``reject_radius_m`` of a rejected
    position are skipped.
    """

    type_name = "look_up_object"

    class Params(SkillParams):
        nearest: bool = Field(True, description="of several entries of the label, the nearest reachable one")
        min_relative_observations: float = Field(
            0.25, ge=0.0, le=1.0,
            description="candidates are the entries seen at least this fraction as often as the most-seen one")
        reject_current: bool = Field(False, description="reject object_xy first, then look up the next candidate")
        reject_radius_m: float = Field(1.0, gt=0.0, le=10.0,
                                       description="an entry this close to a rejected position is skipped")
        max_tried: int | None = Field(None, ge=1, le=100,
                                      description="with reject_current: once this many candidates were rejected, "
                                                  "look up no other (the mission's `candidates`)")

    params: Params
    READS = {"target_label": str}
    WRITES = {"object_xy": list, "object_found": bool}
    _CANDIDATE_KEYS = {"object_xy": list, "rejected_xy": list}

    @classmethod
    def reads_for(cls, params: SkillParams) -> Mapping[str, Any]:
        assert isinstance(params, cls.Params)
        return {**cls.READS, **(cls._CANDIDATE_KEYS if params.reject_current else {})}

    @classmethod
    def writes_for(cls, params: SkillParams) -> Mapping[str, Any]:
        assert isinstance(params, cls.Params)
        return {**cls.WRITES, **({"rejected_xy": list} if params.reject_current else {})}

    def update(self) -> Status:
        label = self.read("target_label")
        services = self.require_services()
        rejected: list[list[float]] = []
        if self.params.reject_current:
            rejected = [list(map(float, xy)) for xy in (self.read("rejected_xy") or [])]
            current = self.read("object_xy")
            if current is not None:
                rejected.append([float(current[0]), float(current[1])])
            self.write("rejected_xy", rejected)
        entry = None
        if self.params.max_tried is not None and len(rejected) >= self.params.max_tried:
            self.write("object_found", False)
            self.write("object_xy", None)
            self.feedback_message = f"tried {len(rejected)} '{label}' entries of the semantic map; no more"
            return Status.FAILURE
        if label:
            table = services.get("semantic_map")
            filters = {"min_relative_observations": self.params.min_relative_observations,
                       "exclude_xy": rejected, "exclude_radius_m": self.params.reject_radius_m}
            cands = table.candidates(label, **filters)
            entry = cands[0] if cands else None  # the most confident
            if entry is not None and self.params.nearest and len(cands) > 1:
                navigator = services.get("navigator")
                entry = table.query(label, path_length_m=navigator.path_length_m,
                                    lower_bound_m=navigator.path_length_bound_m, **filters) or entry
        self.write("object_found", entry is not None)
        if entry is None:
            self.write("object_xy", None)
            self.feedback_message = (f"no other '{label}' in the semantic map" if rejected
                                     else f"no '{label}' in the semantic map")
            return Status.FAILURE
        xy = [float(entry.xy[0]), float(entry.xy[1])]
        self.write("object_xy", xy)
        self.feedback_message = f"'{label}' at ({xy[0]:.2f}, {xy[1]:.2f}) m, seen {entry.n_observations} times"
        if rejected:
            self.feedback_message += f" ({len(rejected)} rejected)"
        return Status.SUCCESS


class _FrameSkill(Skill):
    """A skill that runs perception on the navigator's camera frames, at most ``params.rate_hz`` a second.

    Perception and D load in ``setup`` (the detector takes a while), not in the first tick
    that sees.
    """

    params: Any

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        if self.services is not None:
            self.services.get("perception")
            self.services.get("semantic_map")

    def initialise(self) -> None:
        self.next_ns = self.require_services().clock.now_ns()
        self.frames = 0

    def next_frame(self) -> Any:
        """The navigator's newest frame when one is due, else None."""
        services = self.require_services()
        now = services.clock.now_ns()
        if now < self.next_ns:
            return None
        frame = services.get("navigator").take_frame()  # the navigator reads the camera
        if frame is not None:
            self.next_ns = now + round(NS_PER_S / self.params.rate_hz)
            self.frames += 1
        return frame


class VerifyObject(_FrameSkill):
    """At the goal, look for the target: SUCCESS when perception sees it, FAILURE when it is not there.

    The robot stands at a pose facing ``object_xy``. Over ``frames`` camera frames it runs
    perception (and folds them into D, as ``re_detect`` does); a detection of the label
    whose fused position lies within ``radius_m`` of ``object_xy``, or whose box holds the
    entry's projected position, confirms it. When none does although the entry's centre was
    in view and not hidden (``SemanticMap.view``), D forgets that entry (a close look
    contradicts it) and the skill fails, so that the mission can try the next one. When D
    lost the entry on the way (re-detection contradicted it) it fails at once. When the
    entry was never in view from here (a tv above the camera's field of view when the robot
    stands close), nothing contradicts D: SUCCESS. When the robot itself stands on the
    entry's position (within its footprint radius) the object cannot be there: FAILURE, and
    D forgets the entry.
    """

    type_name = "verify_object"

    class Params(SkillParams):
        frames: int = Field(3, ge=1, le=30, description="camera frames to look at before giving up")
        rate_hz: float = Field(2.0, gt=0.0, le=30.0, description="frames per second")
        radius_m: float = Field(1.0, gt=0.0, le=5.0,
                                description="a detection this close to object_xy is the object")
        forget: bool = Field(True, description="remove D's entry when the object is not seen")

    params: Params
    READS = {"target_label": str, "object_xy": list}

    def initialise(self) -> None:
        super().initialise()
        self.in_view = 0
        self.feedback_message = "looking for it"

    def update(self) -> Status:
        services = self.require_services()
        label, xy = self.read("target_label"), self.read("object_xy")
        if not label or xy is None:
            self.feedback_message = "nothing to look for"
            return Status.FAILURE
        table = services.get("semantic_map")
        entry = _entry_near(table, label, xy, self.params.radius_m)
        if entry is None:
            self.feedback_message = (f"D no longer has a {label} near ({xy[0]:.2f}, {xy[1]:.2f}): "
                                     "views on the way contradicted it")
            return Status.FAILURE
        navigator = services.get("navigator")
        navigator.poll()  # standing still: odometry, camera, localization, costmap
        pose = navigator.pose()
        if self.frames == 0 and math.dist((pose.x_m, pose.y_m), entry.xy) < services.robot.footprint_radius_m:
            # the robot stands where D has the object: nothing is there (an object, or what holds
            # it up, would be in the way); the camera could not see a point under the robot anyway
            self.feedback_message = f"I am standing where D has the {label}: it is not there"
            return self._reject(table, entry, label, services.clock.now_ns(), "the robot stands on its position")
        frame = self.next_frame()
        if frame is None:
            return Status.RUNNING
        T_map_base = se3_from_pose2d(navigator.pose())
        T_map_camera = T_map_base @ frame.T_base_camera
        if table.view(entry.id, T_map_camera, frame.depth_m, frame.intrinsics) in ("clear", "centre"):
            self.in_view += 1  # frames that could have shown it
        result = services.get("perception").process_full(frame, T_map_base=T_map_base)
        observe_result(services, frame, T_map_base, result)
        for o in result.observations:
            if o.label == label and o.p_map is not None and math.dist(o.p_map[:2], xy) <= self.params.radius_m:
                self.feedback_message = f"saw the {label} {math.dist(o.p_map[:2], xy):.2f} m from where D has it"
                return Status.SUCCESS
        for d in result.detections:
            if d.label == label and _box_holds(d, frame, T_map_camera, entry.position_m):
                self.feedback_message = f"saw the {label} where D has it (detector box, frame {self.frames})"
                return Status.SUCCESS
        if self.frames < self.params.frames:
            self.feedback_message = f"frame {self.frames}: no {label} in sight yet"
            return Status.RUNNING
        if not self.in_view:
            self.feedback_message = f"the {label} is not in view from here; nothing contradicts D"
            return Status.SUCCESS
        self.feedback_message = f"no {label} at ({xy[0]:.2f}, {xy[1]:.2f}) in {self.frames} frames"
        return self._reject(table, entry, label, frame.stamp_ns,
                            f"not detected in {self.frames} frames that had it in view")

    def _reject(self, table: Any, entry: Any, label: str, stamp_ns: int, reason: str) -> Status:
        if self.params.forget and any(e.id == entry.id for e in table.entries(label, include_tentative=True)):
            table.remove(entry.id, stamp_ns, reason=reason)
            self.feedback_message += f"; forgot entry #{entry.id}"
        logger.info("verify: %s", self.feedback_message)
        return Status.FAILURE


def _entry_near(table: Any, label: str, xy: Any, radius_m: float) -> Any:
    """D's entry of ``label`` nearest to ``xy`` within ``radius_m`` (tentative ones included), or None."""
    near = [e for e in table.entries(label, include_tentative=True) if math.dist(e.xy, xy) <= radius_m]
    return min(near, key=lambda e: math.dist(e.xy, xy), default=None)


def _box_scale(d: Any, frame: Any) -> float:
    """Factor from a detection's pixel coordinates to the frame's."""
    return frame.intrinsics.width / d.mask.shape[1] if d.mask is not None and d.mask.ndim == 2 else 1.0


def _box_holds(d: Any, frame: Any, T_map_camera: Any, p_map: Any) -> bool:
    """Does detection ``d``'s box hold the image of the map point ``p_map``?"""
    T = np.linalg.inv(np.asarray(T_map_camera, dtype=np.float64))
    pc = T[:3, :3] @ np.asarray(p_map, dtype=np.float64) + T[:3, 3]
    if pc[2] <= 0.1:
        return False
    K = frame.intrinsics
    u, v = pc[0] * K.fx / pc[2] + K.cx, pc[1] * K.fy / pc[2] + K.cy
    x0, y0, x1, y1 = (float(c) * _box_scale(d, frame) for c in d.box_xyxy)
    return x0 <= u <= x1 and y0 <= v <= y1


class ReDetect(_FrameSkill):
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
        start_delay_s: float = Field(0.1, ge=0.0, le=5.0,
                                     description="first frame this long after the drive starts, so the tick "
                                                 "that sends the first motion command does not also run perception")

    params: Params
    READS = {"target_label": str, "object_xy": list}
    WRITES = {"object_xy": list}

    def initialise(self) -> None:
        super().initialise()
        self.next_ns += round(self.params.start_delay_s * NS_PER_S)
        self.feedback_message = "watching"

    def update(self) -> Status:
        services = self.require_services()
        frame = self.next_frame()  # the navigator reads the camera while driving
        if frame is None:
            return Status.RUNNING
        observations = observe_frame(services, frame)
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


