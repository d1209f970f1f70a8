"""``SimRobot``: a simulated Pioneer-3DX with a D435i, a microphone and a speaker.

It implements :class:`robot.interface.Robot`. ``update(now_ns)`` integrates the drive at
``physics_hz`` (>= 100 Hz) up to ``now_ns``, checks the footprint against the world,
marks camera frames due at ``camera.rate_hz`` and advances the microphone. A frame is
rendered when ``rgbd()`` asks for it, from the pose the robot had at the frame's stamp,
with noise drawn from a generator seeded by (robot seed, frame index): the result does
not depend on when or whether earlier frames were read, so runs stay bit-for-bit
deterministic. Ground truth (pose in ``map``, collisions, masks) is on
``robot.ground_truth`` and is for evaluation and training code only.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from robot.interface import Fault, FaultKind, Odometry, RGBDFrame, VelocityLimits
from semnav.clock import NS_PER_S, Clock
from semnav.errors import ConfigError
from semnav.geometry import Pose2D, se3_from_pose2d
from sim.audio import SimMicrophone, SimSpeaker
from sim.camera import CameraConfig, apply_depth_noise
from sim.collision import CollisionField
from sim.drive import DriveConfig, WheelOdometry, integrate_arc, ramp
from sim.ground_truth import GroundTruth
from sim.render import DEFAULT_BLOCK_PX, Lighting, Renderer, RenderResult
from sim.shading import grain_kernel
from sim.world import World

__all__ = ["SimRobot", "SimConfig"]

log = logging.getLogger(__name__)

_STALL_S = 1.0


class SimConfig(BaseModel):
    """Everything configurable about the simulated robot."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    drive: DriveConfig = DriveConfig()
    camera: CameraConfig = CameraConfig()
    render_threads: int = Field(1, ge=0, description="ray-casting threads; 0 = all cores")
    render_block_px: int = Field(DEFAULT_BLOCK_PX, ge=1, le=64,
                                 description="block-adaptive ray casting (sim.render.Renderer); 1 = a ray per pixel")
    mic_noise_rms: float = Field(0.003, ge=0)
    speaker_audio: bool = Field(True, description="synthesise what the robot says (espeak-ng)")


@dataclass
class _Frame:
    index: int
    stamp_ns: int
    pose: Pose2D


class SimRobot:
    """The simulated robot (see the module docstring).

    Args:
        world: what it drives in.
        clock: the run's clock (a ``SimClock`` in lockstep runs).
        rng: seeds every random process of the robot (odometry, camera, microphone).
        config: body, drive, camera and audio settings.
        start_pose: where it starts in ``map``; the world's spawn pose by default.
    """

    def __init__(self, world: World, clock: Clock, rng: np.random.Generator, config: SimConfig | None = None,
                 start_pose: Pose2D | None = None) -> None:
        self.config = cfg = config or SimConfig()
        self.world = world
        self._clock = clock
        d = cfg.drive
        self._field = world.derived(("collision", d.ground_clearance_m, d.height_m),
                                    lambda: CollisionField(world, d.ground_clearance_m, d.height_m))
        pose = start_pose or world.spawn_pose
        if self._field.clearance_m(pose.x_m, pose.y_m) < d.footprint_radius_m:
            raise ConfigError(f"start pose ({pose.x_m:.2f}, {pose.y_m:.2f}) of world '{world.name}' is not free "
                              f"for a robot of radius {d.footprint_radius_m} m")
        self._pose = pose
        self._clearance_m = self._field.clearance_m(pose.x_m, pose.y_m)  # at self._pose
        self._t_ns = clock.now_ns()
        self._dt_ns = int(round(NS_PER_S / d.physics_hz))
        self._dt_s = self._dt_ns / NS_PER_S
        self._v = self._w = 0.0
        self._cmd = (0.0, 0.0)
        self._cmd_ns = self._t_ns
        self._odom = WheelOdometry(d.wheel_base_m, d.odometry_noise, np.random.default_rng(rng.integers(2**63)))
        self._odom_v = self._odom_w = 0.0
        self._camera_seed = int(rng.integers(2**63))
        self._intrinsics = cfg.camera.intrinsics()
        self._T_base_camera = cfg.camera.T_base_camera()
        self._frame_period_ns = int(round(NS_PER_S / cfg.camera.rate_hz))
        self._next_frame_ns = self._t_ns
        self._frame_index = 0
        self._pending: _Frame | None = None
        self._renderer: Renderer | None = None
        self._last_render: tuple[tuple[int, Pose2D, Lighting], RenderResult] | None = None
        self.lighting = Lighting()
        self._mic = SimMicrophone(np.random.default_rng(rng.integers(2**63)), cfg.mic_noise_rms)
        self._mic.advance(self._t_ns)
        self._speaker = SimSpeaker(clock, synthesize=cfg.speaker_audio)
        self._faults: list[Fault] = []
        self._in_contact = False
        self._blocked_s = 0.0
        self._closed = False
        self.ground_truth = GroundTruth(self)
        self._mark_frame_due()

    # -- Robot interface -------------------------------------------------------------
    @property
    def clock(self) -> Clock:
        return self._clock

    @property
    def limits(self) -> VelocityLimits:
        d = self.config.drive
        return VelocityLimits(d.max_v_mps, d.max_w_radps, d.max_acc_mps2, d.max_acc_radps2)

    @property
    def footprint_radius_m(self) -> float:
        return self.config.drive.footprint_radius_m

    @property
    def microphone(self) -> SimMicrophone:
        return self._mic

    @property
    def speaker(self) -> SimSpeaker:
        return self._speaker

    def update(self, now_ns: int) -> None:
        """Simulate up to ``now_ns`` in steps of ``1 / physics_hz``."""
        while self._t_ns + self._dt_ns <= now_ns:
            self._step()
            self._t_ns += self._dt_ns
            self.ground_truth._record(self._t_ns, self._pose)
            self._mark_frame_due()
        self._mic.advance(now_ns)

    def send_velocity(self, v_mps: float, w_radps: float) -> None:
        d = self.config.drive
        if self._closed or not (np.isfinite(v_mps) and np.isfinite(w_radps)):
            v_mps = w_radps = 0.0
        self._cmd = (min(max(float(v_mps), -d.max_v_mps), d.max_v_mps),
                     min(max(float(w_radps), -d.max_w_radps), d.max_w_radps))
        self._cmd_ns = self._clock.now_ns()

    def stop(self) -> None:
        self._cmd = (0.0, 0.0)
        self._cmd_ns = self._clock.now_ns()

    def odometry(self) -> Odometry:
        return Odometry(self._t_ns, self._odom.pose, self._odom_v, self._odom_w)

    def rgbd(self) -> RGBDFrame | None:
        frame, self._pending = self._pending, None
        if frame is None:
            return None
        rendered = self.ground_truth._render_frame(frame.pose)
        color, depth = self._sensor_noise(rendered, np.random.default_rng([self._camera_seed, frame.index]))
        self.ground_truth._last_frame = (frame.stamp_ns, rendered)
        return RGBDFrame(frame.stamp_ns, color, depth, self._intrinsics, self._T_base_camera.copy())

    def start_camera(self) -> None:
        """Get the camera ready now (what starting the RealSense stream is to the real robot).

        Builds the renderer and renders the view from where the robot stands (kept: a robot
        that has not moved reads that render). Otherwise both happen on the first frame read
        (0.1-0.4 s to build in the AWS worlds, 0.3 s more to load the compiled kernels in a
        new process), inside whatever the caller was timing: the mission's first driving
        tick, in its response time. The sensor-noise kernels run once on that render too
        (their own random draws, thrown away: frames are unchanged), since compiling them on
        a fresh install took 4 s of the first frame read.
        """
        self._sensor_noise(self._render(self._pose), np.random.default_rng(0))

    def _sensor_noise(self, rendered: RenderResult, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """The D435i's colour and depth of an exact render: depth noise, then colour grain
        (one draw per pixel, luminance), both drawn from ``rng``."""
        cam = self.config.camera
        depth = apply_depth_noise(rendered.depth_m, rendered.cos_incidence, cam, rng)
        if cam.color_noise <= 0:
            return rendered.color.copy(), depth
        color = np.empty_like(rendered.color)
        grain_kernel()(rendered.color, np.uint64(rng.integers(2**63)), np.float32(cam.color_noise), color)
        return color, depth

    def faults(self) -> list[Fault]:
        out, self._faults = self._faults, []
        return out

    def close(self) -> None:
        self.stop()
        self._v = self._w = 0.0
        self._closed = True

    def replace_world(self, world: World) -> None:
        """Simulation only (tests, evaluation): the world changes around the robot, e.g. an
        obstacle is taken away. Collisions and the camera use ``world`` from now on."""
        d = self.config.drive
        self.world = world
        self._field = world.derived(("collision", d.ground_clearance_m, d.height_m),
                                    lambda: CollisionField(world, d.ground_clearance_m, d.height_m))
        self._clearance_m = self._field.clearance_m(self._pose.x_m, self._pose.y_m)
        self._renderer = None
        self._last_render = None

    # -- internals -----------------------------------------------------------------------
    def _mark_frame_due(self) -> None:
        if self._t_ns >= self._next_frame_ns:
            self._pending = _Frame(self._frame_index, self._next_frame_ns, self._pose)
            self._frame_index += 1
            self._next_frame_ns += self._frame_period_ns

    def _renderer_for_world(self) -> Renderer:
        if self._renderer is None:
            n, b = self.config.render_threads, self.config.render_block_px
            self._renderer = self.world.derived(("renderer", n, b),
                                                lambda: Renderer.from_world(self.world, nthreads=n, block_px=b))
        return self._renderer

    def _step(self) -> None:
        d = self.config.drive
        dt = self._dt_s
        stale = (self._t_ns - self._cmd_ns) > d.cmd_timeout_s * NS_PER_S
        v_cmd, w_cmd = (0.0, 0.0) if (stale or self._closed) else self._cmd
        self._v = ramp(self._v, v_cmd, d.max_acc_mps2 * dt)
        self._w = ramp(self._w, w_cmd, d.max_acc_radps2 * dt)
        if self._v == 0.0 and self._w == 0.0:
            self._odom_v = self._odom_w = 0.0
            return
        new = integrate_arc(self._pose, self._v, self._w, dt)
        radius = d.footprint_radius_m
        c_new = self._field.clearance_m(new.x_m, new.y_m)
        if c_new < radius and c_new < self._clearance_m - 1e-9:
            self._blocked(c_new)  # the bumper stops the translation; turning in place stays possible
            new = Pose2D(self._pose.x_m, self._pose.y_m, integrate_arc(self._pose, 0.0, self._w, dt).yaw_rad)
        else:
            self._clearance_m = c_new
        if c_new >= radius + 0.01:
            self._in_contact = False
            self._blocked_s = 0.0
        half = d.wheel_base_m / 2
        v = self._v if self._pose.x_m != new.x_m or self._pose.y_m != new.y_m else 0.0
        ds, dth = self._odom.step((v - self._w * half) * dt, (v + self._w * half) * dt)
        self._odom_v, self._odom_w = ds / dt, dth / dt
        self._pose = new

    def _blocked(self, clearance_m: float) -> None:
        d = self.config.drive
        self._v = 0.0
        self._blocked_s += self._dt_s
        gt = self.ground_truth
        if not self._in_contact:
            self._in_contact = True
            gt.collision_count += 1
            self._faults.append(Fault(FaultKind.BUMPER, f"bumper hit at ({self._pose.x_m:.2f}, "
                                      f"{self._pose.y_m:.2f}): an obstacle is {max(clearance_m, 0):.2f} m from the "
                                      f"centre of the {d.footprint_radius_m} m footprint", self._t_ns))
            log.info("collision %d at %s", gt.collision_count, self._pose)
        elif self._blocked_s >= _STALL_S and self._blocked_s - self._dt_s < _STALL_S:
            gt.stall_count += 1
            self._faults.append(Fault(FaultKind.STALL, "wheels stalled: the robot has pushed against an obstacle "
                                      f"for {_STALL_S:.0f} s", self._t_ns))

    def _render(self, pose: Pose2D, lighting: Lighting | None = None) -> RenderResult:
        """Render from ``pose``; a robot standing still (same pose, same light) reuses the last render."""
        light = lighting or self.lighting
        key = (id(self.world), pose, light)
        if self._last_render is not None and self._last_render[0] == key:
            return self._last_render[1]
        T = se3_from_pose2d(pose) @ self._T_base_camera
        out = self._renderer_for_world().render(T, self._intrinsics, light)
        for a in (out.color, out.depth_m, out.cos_incidence, out.instance_id, out.class_id):
            a.setflags(write=False)  # shared by frames and ground truth
        self._last_render = (key, out)
        return out
