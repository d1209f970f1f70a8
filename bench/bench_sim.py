"""Simulator speed: a 60 s drive with the camera at 5 Hz (real-time factor) and render time per frame.

Run: ``OMP_NUM_THREADS=1 python bench/bench_sim.py [--world apartment] [--seconds 60] [--drive-only]
[--profile]``. ``--drive-only`` times just the drive that reads every frame, after a 2 s warm-up; run
it with ``PYTHONPATH=OTHER_TREE`` to time another checkout's ``sim`` with the same harness.
``--profile`` (with ``--drive-only``) also splits that drive's CPU time per frame over the camera's
kernels and ``cast_rays`` (timers around each call; the total is then a little higher).
Everything runs on one core (ray casting with one thread). Prints the machine.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from semnav.clock import SimClock  # noqa: E402
from semnav.geometry import se3_from_pose2d  # noqa: E402
from sim.render import DEFAULT_BLOCK_PX  # noqa: E402
from sim.robot import SimConfig, SimRobot  # noqa: E402
from sim.world import load_world  # noqa: E402

S = 1_000_000_000


def drive(world, seconds: float, read_camera: bool, seed: int = 0,
          block_px: int = DEFAULT_BLOCK_PX) -> tuple[float, float, int, SimRobot]:
    """Lockstep at 10 Hz like the tick loop; returns wall and CPU seconds, frames read, robot."""
    clock = SimClock()
    robot = SimRobot(world, clock, np.random.default_rng(seed),
                     SimConfig(render_threads=1, render_block_px=block_px, speaker_audio=False))
    # build the scene and load the kernels outside the timing (done once per run), away from the spawn pose
    p = world.spawn_pose
    warm = robot.ground_truth.render(type(p)(p.x_m, p.y_m, p.yaw_rad + 1.0))
    if read_camera:  # and the noise kernels (numba compiles them on first use after an edit)
        from sim.camera import apply_depth_noise
        from sim.shading import grain_kernel

        cam = robot.config.camera
        apply_depth_noise(warm.depth_m, warm.cos_incidence, cam, np.random.default_rng(0))
        grain_kernel()(warm.color, np.uint64(1), np.float32(cam.color_noise), np.empty_like(warm.color))
    frames = 0
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(int(seconds * 10)):
        robot.send_velocity(0.3, 0.8 * np.sin(k / 25.0))
        clock.advance_ns(S // 10)
        robot.update(clock.now_ns())
        if read_camera and robot.rgbd() is not None:
            frames += 1
        robot.faults()
    return time.perf_counter() - t0, time.process_time() - c0, frames, robot


def render_times(world, n: int, threads: int = 1, block_px: int = DEFAULT_BLOCK_PX) -> dict[str, list[float]]:
    """Render ``n`` views from the spawn point (random headings): wall and CPU seconds per frame,
    the fraction of pixels whose rays were cast, and the bare ``cast_rays`` of every pixel."""
    import open3d as o3d

    from sim.camera import CameraConfig
    from sim.render import Renderer

    renderer = Renderer.from_world(world, nthreads=threads, block_px=block_px)
    cam = CameraConfig()
    K = cam.intrinsics()
    rng = np.random.default_rng(1)
    out: dict[str, list[float]] = {"wall": [], "cpu": [], "fraction": [], "cast_all": []}
    base = world.spawn_pose
    T = se3_from_pose2d(base) @ cam.T_base_camera()
    renderer.render(T, K)  # compile / load the kernels outside the timing
    for _ in range(n):
        pose = type(base)(base.x_m, base.y_m, float(rng.uniform(-np.pi, np.pi)))
        T = se3_from_pose2d(pose) @ cam.T_base_camera()
        t, c = time.perf_counter(), time.process_time()
        renderer.render(T, K)
        out["wall"].append(time.perf_counter() - t)
        out["cpu"].append(time.process_time() - c)
        out["fraction"].append(renderer.last_cast_fraction)
        d, _ = renderer._directions(K)
        rays = np.concatenate([np.broadcast_to(T[:3, 3], d.shape), d @ T[:3, :3].T], axis=1).astype(np.float32)
        tensor = o3d.core.Tensor.from_numpy(rays)
        t = time.perf_counter()
        renderer._scene.cast_rays(tensor, nthreads=threads)
        out["cast_all"].append(time.perf_counter() - t)
    return out


def _time_kernels(world) -> dict[str, float]:
    """Wrap the camera's compiled kernels and the world's ray-casting scene with CPU timers;
    returns the dict they add their seconds to."""
    from sim.render import DEFAULT_BLOCK_PX
    from sim.shading import kernels

    kern = kernels()
    spent: dict[str, float] = {}

    def timed(name, f):
        def call(*a, **k):
            t = time.process_time()
            try:
                return f(*a, **k)
            finally:
                spent[name] = spent.get(name, 0.0) + time.process_time() - t
        return call

    for name in ("project_vertices", "level_corners", "scatter_corners", "block_flags", "spread_kept", "gather",
                 "shade_blocks", "depth_noise", "add_grain"):
        setattr(kern, name, timed(name, getattr(kern, name)))
    renderer = world.derived(("renderer", 1, DEFAULT_BLOCK_PX), lambda: None)  # the drive's, built by the warm-up
    scene = renderer._scene

    class _TimedScene:
        def cast_rays(self, *a, **k):
            return timed("cast_rays", scene.cast_rays)(*a, **k)

    renderer._scene = _TimedScene()
    return spent


def _ms(values: list[float]) -> str:
    return f"median {1000 * statistics.median(values):.1f} ms (min {1000 * min(values):.1f})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--world", default="apartment")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--renders", type=int, default=20)
    ap.add_argument("--drive-only", action="store_true", help="time only the drive that reads every frame")
    ap.add_argument("--profile", action="store_true", help="with --drive-only: CPU per frame of each camera kernel")
    args = ap.parse_args()
    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, python {platform.python_version()}, "
          f"OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']}, "
          f"load average {os.getloadavg()[0]:.1f} (other processes share these cores)")
    world = load_world(args.world)
    n_tri = sum(len(g.mesh.triangles) for g in world.geometries if g.visual)
    print(f"world: {world.name}, {n_tri} visual triangles")
    if args.drive_only:
        import sim

        drive(world, 2.0, read_camera=True)  # compiles / loads every kernel the drive uses
        spent = _time_kernels(world) if args.profile else None
        wall, cpu, frames, _ = drive(world, args.seconds, read_camera=True)
        print(f"sim from {Path(sim.__file__).parent}: camera at 5 Hz, every frame read: {args.seconds:.0f} s "
              f"simulated in CPU {cpu:.2f} s = {args.seconds / cpu:.1f}x real time "
              f"({1000 * cpu / max(frames, 1):.1f} ms CPU per frame, {frames} frames; wall {wall:.2f} s); "
              f"load average after: {os.getloadavg()[0]:.1f}")
        if spent is not None:
            parts = ", ".join(f"{name} {1000 * t / max(frames, 1):.2f}" for name, t in
                              sorted(spent.items(), key=lambda kv: -kv[1]))
            rest = cpu - sum(spent.values())
            print(f"CPU ms per frame: {parts}; everything else (physics, Python, robot) "
                  f"{1000 * rest / max(frames, 1):.2f}")
        return
    wall, cpu, _, robot = drive(world, args.seconds, read_camera=False)
    print(f"physics only: {args.seconds:.0f} s simulated in {wall:.2f} s = {args.seconds / wall:.0f}x real time "
          f"(CPU {cpu:.2f} s = {args.seconds / cpu:.0f}x; {len(robot.ground_truth.trajectory)} steps at "
          f"{robot.config.drive.physics_hz:.0f} Hz)")
    for label, block in ((f"block-adaptive rendering ({DEFAULT_BLOCK_PX} px)", DEFAULT_BLOCK_PX),
                         ("every pixel cast (block_px=1, as before)", 1)):
        wall, cpu, frames, robot = drive(world, args.seconds, read_camera=True, block_px=block)
        print(f"camera at 5 Hz, every frame read, {label}: {args.seconds:.0f} s simulated in {wall:.2f} s = "
              f"{args.seconds / wall:.1f}x real time (CPU {cpu:.2f} s = {args.seconds / cpu:.1f}x; "
              f"{1000 * cpu / max(frames, 1):.1f} ms CPU per frame; {frames} frames of 640x480, "
              f"{robot.ground_truth.collision_count} collisions)")
    from sim.view import draw_top_down

    out = Path("out")
    out.mkdir(exist_ok=True)
    png = draw_top_down(robot, out / "bench_sim_drive.png", robot.config.camera.hfov_deg, trajectory=True)
    print(f"drive drawn in {png}")
    for label, kw in ((f"block-adaptive ({DEFAULT_BLOCK_PX} px blocks, the default)", {}),
                      ("every pixel cast (block_px=1, as before)", {"block_px": 1}),
                      (f"block-adaptive, all {os.cpu_count()} cores casting", {"threads": 0})):
        r = render_times(world, args.renders, **kw)
        print(f"render 640x480, {label}: wall {_ms(r['wall'])}, CPU {_ms(r['cpu'])}; "
              f"rays cast for {100 * statistics.mean(r['fraction']):.0f} % of the pixels "
              f"(bare cast_rays of all 307200 pixels: {_ms(r['cast_all'])}) over {args.renders} frames")
    print(f"load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
