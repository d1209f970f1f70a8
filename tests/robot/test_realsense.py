"""RealSense playback through the real pipeline (recording made with rs.software_device)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from robot.realsense import RealSenseCamera, camera_mount_transform, list_cameras
from semnav.clock import WallClock
from semnav.errors import DriverError
from tests.robot.rs_recording import CX, FX, H, W, wall_at, write_recording


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rs") / "wall.db3"
    return write_recording(path, wall_at(1.5), n_frames=6)


def test_playback_gives_aligned_metric_rgbd_frames(recording: Path) -> None:
    T = camera_mount_transform(0.1, 0.0, 0.5)
    cam = RealSenseCamera(clock=WallClock(), T_base_camera=T, playback=recording, realtime_playback=False)
    try:
        assert cam.depth_scale_m == pytest.approx(0.001)
        assert (cam.intrinsics.width, cam.intrinsics.height) == (W, H)
        assert (cam.intrinsics.fx, cam.intrinsics.cx) == pytest.approx((FX, CX))
        frames = []
        while (f := cam.wait(1.0)) is not None:
            frames.append(f)
        # poll() drains to the newest frame, so a busy machine may skip some of the 6 recorded ones
        assert 1 <= len(frames) <= 6
        assert all(a.stamp_ns < b.stamp_ns for a, b in zip(frames, frames[1:], strict=False))
        f = frames[-1]
        assert f.color.shape == (H, W, 3) and f.color.dtype == np.uint8
        assert f.depth_m.shape == (H, W) and f.depth_m.dtype == np.float32
        assert f.depth_m[H // 2, W // 2] == pytest.approx(1.5, abs=1e-3)
        assert tuple(f.color[10, 10]) == (200, 0, 100) and tuple(f.color[10, W - 10]) == (200, 0, 0)
        np.testing.assert_allclose(f.T_base_camera, T)
    finally:
        cam.close()


def test_missing_recording_and_no_camera_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(DriverError, match="does not exist"):
        RealSenseCamera(clock=WallClock(), T_base_camera=np.eye(4), playback=tmp_path / "none.db3")
    with pytest.raises(DriverError, match="play back and record"):
        RealSenseCamera(clock=WallClock(), T_base_camera=np.eye(4), playback=tmp_path / "a", record=tmp_path / "b")
    if not list_cameras():  # this machine has no D435i plugged in
        with pytest.raises(DriverError, match="no RealSense camera found"):
            RealSenseCamera(clock=WallClock(), T_base_camera=np.eye(4))


def test_mount_transform_maps_the_optical_axis_forward() -> None:
    T = camera_mount_transform(0.12, 0.0, 0.75)
    ahead = T @ np.array([0.0, 0.0, 2.0, 1.0])  # 2 m along the optical axis
    assert ahead[:3] == pytest.approx([2.12, 0.0, 0.75])
    right = T @ np.array([1.0, 0.0, 0.0, 1.0])  # optical x is to the right: base -y
    assert right[1] == pytest.approx(-1.0)
    tilted = camera_mount_transform(0.0, 0.0, 1.0, pitch_rad=math.radians(30))
    p = tilted @ np.array([0.0, 0.0, 2.0, 1.0])  # pitched down: the ray drops
    assert p[2] == pytest.approx(1.0 - 2.0 * math.sin(math.radians(30)))
