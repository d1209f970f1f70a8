"""The simulated D435i: intrinsics, depth at known geometry within the noise model, masks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from semnav.clock import SimClock
from semnav.geometry import Pose2D, se3_from_pose2d, transform_points
from sim import SimConfig, SimRobot
from sim.camera import CameraConfig, apply_depth_noise
from sim.render import BACKGROUND_CLASS, Renderer
from sim.spec import ObjectSpec, PartSpec, SpawnSpec, WorldSpec
from sim.world import World


def test_intrinsics_match_the_d435i_fov():
    k = CameraConfig().intrinsics()
    assert (k.width, k.height) == (640, 480)
    assert math.degrees(2 * math.atan(k.width / 2 / k.fx)) == pytest.approx(69.4, abs=0.1)
    assert math.degrees(2 * math.atan(k.height / 2 / k.fy)) == pytest.approx(42.5, abs=0.1)
    T = CameraConfig(mount_rpy_rad=(0, 0, 0)).T_base_camera()
    assert np.allclose(T[:3, :3] @ [0, 0, 1], [1, 0, 0])  # optical z looks forward
    assert np.allclose(T[:3, :3] @ [1, 0, 0], [0, -1, 0])  # optical x is to the right


def test_depth_of_a_wall_follows_the_noise_model(box_room):
    """Facing the east wall (inner face x = 5.95) from x = 3.0: z = 2.95 m on the optical axis rows."""
    cam = CameraConfig(mount_rpy_rad=(0, 0, 0))
    clock = SimClock()
    robot = SimRobot(box_room, clock, np.random.default_rng(3), SimConfig(camera=cam), start_pose=Pose2D(3.0, 3.0, 0))
    frame = robot.rgbd()
    assert frame is not None and frame.depth_m.dtype == np.float32 and frame.depth_m.shape == (480, 640)
    assert frame.color.shape == (480, 640, 3) and frame.color.dtype == np.uint8
    assert np.allclose(frame.T_base_camera, cam.T_base_camera())
    z_true = 5.95 - 3.0 - cam.mount_xyz_m[0]
    band = frame.depth_m[200:280, 100:540]  # all wall, facing it squarely
    valid = band[band > 0]
    assert valid.size > 0.95 * band.size
    sigma = cam.noise.sigma_m(z_true)
    assert sigma == pytest.approx(0.08 * z_true**2 / (447 * 0.05))
    err = valid - z_true
    assert abs(err.mean()) < 0.2 * sigma
    assert err.std() == pytest.approx(sigma, rel=0.15)
    # beyond the range: missing
    far = SimRobot(box_room, clock, np.random.default_rng(3),
                   SimConfig(camera=cam.model_copy(update={"max_range_m": 2.0})), start_pose=Pose2D(3.0, 3.0, 0))
    f2 = far.rgbd()
    assert f2 is not None and np.all(f2.depth_m[200:280, 100:540] == 0.0)


def test_exact_depth_back_projects_onto_the_geometry(box_room):
    cam = CameraConfig(noise={"enabled": False}, width=160, height=120)
    r = Renderer.from_world(box_room)
    T = se3_from_pose2d(Pose2D(2.0, 3.0, 0.3)) @ cam.T_base_camera()
    out = r.render(T, cam.intrinsics())
    k = cam.intrinsics()
    v, u = np.nonzero(out.depth_m > 0)
    z = out.depth_m[v, u]
    pts = np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z], axis=1)
    world = transform_points(T, pts)
    # every point lies on a wall face or the floor
    on_wall = (np.minimum.reduce([np.abs(world[:, 0] - 0.05), np.abs(world[:, 0] - 5.95),
                                  np.abs(world[:, 1] - 0.05), np.abs(world[:, 1] - 5.95)]) < 1e-3)
    on_floor = np.abs(world[:, 2]) < 1e-3
    assert np.all(on_wall | on_floor)


def test_masks_name_the_objects():
    spec = WorldSpec(name="one_ball", spawn=SpawnSpec(pose=(0, 0, 0)),
                     static=[PartSpec(box=(0.1, 4, 2), pose=(3, 0, 1, 0, 0, 0))],
                     objects=[ObjectSpec(name="b", label="sports ball", shape="ball", size=(0.5, 0.5, 0.5),
                                         pose=(1.5, 0, 0.2, 0, 0, 0), color=(250, 100, 0))])
    world = World.from_spec(spec)
    cam = CameraConfig(width=160, height=120, mount_rpy_rad=(0, 0, 0))
    out = Renderer.from_world(world).render(se3_from_pose2d(Pose2D(0, 0, 0)) @ cam.T_base_camera(), cam.intrinsics())
    ball = out.instance_id == 1
    assert ball.sum() > 100
    assert np.all(out.class_id[ball] == 32)  # COCO "sports ball"
    assert np.all(out.class_id[~ball] == BACKGROUND_CLASS)
    assert out.color[ball].mean(axis=0)[0] > 150  # orange
    assert out.depth_m[ball].min() == pytest.approx(1.5 - 0.25 - cam.mount_xyz_m[0], abs=0.02)


def test_the_per_pixel_normals_are_standard_normal():
    from scipy import stats

    from sim.shading import kernels as compiled

    kernels = compiled()
    x = np.empty(400_000, np.float32)
    kernels.standard_normal(np.uint64(7), x)
    assert abs(x.mean()) < 0.01 and x.std() == pytest.approx(1.0, abs=0.01)
    assert stats.kurtosis(x, fisher=False) == pytest.approx(3.0, abs=0.05)
    assert stats.kstest(x, "norm").pvalue > 1e-3
    assert (np.abs(x) > 3).mean() == pytest.approx(2 * stats.norm.sf(3), rel=0.15)
    # the tail bins (|z| > 3.49, drawn exactly) and their signs
    beyond = x[np.abs(x) > 3.5]
    assert len(beyond) == pytest.approx(len(x) * 2 * stats.norm.sf(3.5), rel=0.25)
    assert 0.3 < (beyond > 0).mean() < 0.7
    assert abs(np.corrcoef(x[:-1], x[1:])[0, 1]) < 0.01
    y = np.empty(1000, np.float32)
    kernels.standard_normal(np.uint64(7), y)
    assert np.array_equal(y, x[:1000])
    kernels.standard_normal(np.uint64(8), y)
    assert not np.array_equal(y, x[:1000])


def test_depth_noise_on_a_flat_wall_is_seeded_and_follows_the_model():
    cam = CameraConfig()
    depth = np.full((480, 640), 2.0, np.float32)
    cos = np.ones_like(depth)
    a = apply_depth_noise(depth, cos, cam, np.random.default_rng(5))
    assert np.array_equal(a, apply_depth_noise(depth, cos, cam, np.random.default_rng(5)))
    assert not np.array_equal(a, apply_depth_noise(depth, cos, cam, np.random.default_rng(6)))
    missing = a == 0
    assert missing.mean() == pytest.approx(cam.noise.random_dropout, rel=0.2)
    err = a[~missing] - 2.0
    assert abs(err.mean()) < 0.02 * cam.noise.sigma_m(2.0)
    assert err.std() == pytest.approx(np.hypot(cam.noise.sigma_m(2.0), 0.001 / np.sqrt(12)), rel=0.03)


def test_depth_goes_missing_at_edges_out_of_range_and_at_grazing_angles():
    """A step from 1 m to 3 m: next to it pixels drop out at ``edge_dropout``; pixels beyond
    ``max_range``, nearer than ``min_range`` or seen at grazing angles are all missing; the
    error grows with distance squared."""
    cam = CameraConfig()
    n = cam.noise
    depth = np.full((480, 640), 1.0, np.float32)
    depth[:, 320:] = 3.0
    depth[:40] = cam.max_range_m + 0.5
    depth[40:80] = cam.min_range_m * 0.5
    cos = np.ones_like(depth)
    cos[80:120] = n.grazing_cos * 0.5
    out = apply_depth_noise(depth, cos, cam, np.random.default_rng(9))
    assert np.all(out[:120] == 0)
    body = out[122:]
    edge = body[:, 319:321]  # the two columns next to the step
    assert (edge == 0).mean() == pytest.approx(n.edge_dropout + (1 - n.edge_dropout) * n.random_dropout, abs=0.05)
    near, far = body[:, :300], body[:, 340:]
    for z, part in ((1.0, near), (3.0, far)):
        valid = part[part > 0]
        assert (part == 0).mean() == pytest.approx(n.random_dropout, abs=0.001)
        assert valid.std() == pytest.approx(np.hypot(n.sigma_m(z), 0.001 / np.sqrt(12)), rel=0.05)
    assert far[far > 0].std() > 5 * near[near > 0].std()  # 9x the variance of the noise at 1 m


@pytest.mark.parametrize("sigma", [2.0, 0.7, 6.5])
def test_the_colour_grain_is_sigma_times_a_normal_rounded_and_seeded(sigma):
    """The grain kernel draws the integer k = floor(sigma * N(0, 1) + 0.5) from its distribution:
    the offsets' frequencies match it (chi-square), the three channels move together (luminance),
    values clip at 0 and 255, and a seed gives the same image."""
    from scipy import stats

    from sim.shading import grain_kernel

    add_grain = grain_kernel()
    color = np.full((480, 640, 3), 128, np.uint8)
    out = np.empty_like(color)
    add_grain(color, np.uint64(11), np.float32(sigma), out)
    assert np.array_equal(out[..., 0], out[..., 1]) and np.array_equal(out[..., 0], out[..., 2])
    k = out[..., 0].astype(np.int64).ravel() - 128
    ks = np.arange(k.min(), k.max() + 1)
    p = stats.norm.cdf((ks + 0.5) / sigma) - stats.norm.cdf((ks - 0.5) / sigma)
    observed = np.array([(k == v).sum() for v in ks])
    expected = p / p.sum() * k.size
    big = expected > 20  # pool the sparse tails into one bin
    obs, exp = observed[big], expected[big]
    if (~big).any():
        obs, exp = np.r_[obs, observed[~big].sum()], np.r_[exp, expected[~big].sum()]
    assert stats.chisquare(obs, exp * obs.sum() / exp.sum()).pvalue > 1e-3
    assert k.std() == pytest.approx(math.sqrt(sigma**2 + 1 / 12), rel=0.02)
    again = np.empty_like(color)
    add_grain(color, np.uint64(11), np.float32(sigma), again)
    assert np.array_equal(out, again)
    add_grain(color, np.uint64(12), np.float32(sigma), again)
    assert not np.array_equal(out, again)
    edges = np.zeros((100, 100, 3), np.uint8)
    edges[50:] = 255
    clipped = np.empty_like(edges)
    add_grain(edges, np.uint64(3), np.float32(sigma), clipped)
    assert clipped[:50].min() == 0 and clipped[50:].max() == 255
    assert (clipped[:50] > 0).any() and (clipped[50:] < 255).any()


def test_starting_the_camera_early_changes_no_frame(box_room):
    frames = []
    for early in (False, True):
        robot = SimRobot(box_room, SimClock(), np.random.default_rng(3))
        if early:
            robot.start_camera()  # renders the standing view now; the first frame reuses it
        first = robot.rgbd()
        assert first is not None
        frames.append(first)
    assert np.array_equal(frames[0].color, frames[1].color)
    assert np.array_equal(frames[0].depth_m, frames[1].depth_m, equal_nan=True)
