"""The Robot implementation against the pty controller: drive, watchdogs, E-STOP, unplug, guard."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from robot.audio import LogSpeaker, SilentMicrophone
from robot.config import parse_robot_config
from robot.interface import FaultKind, Robot
from robot.pioneer.driver import PioneerDriver
from robot.pioneer.fake import FakeArcos
from robot.pioneer.protocol import Command
from robot.pioneer_robot import PioneerRobot
from robot.realsense import RealSenseCamera, camera_mount_transform
from semnav.clock import WallClock
from tests.robot.robot_helpers import wait_for
from tests.robot.rs_recording import wall_at, write_recording


def make_robot(port: str, extra: str = "", camera: RealSenseCamera | None = None) -> PioneerRobot:
    text = f"""
serial: {{port: "{port}"}}
camera: null
audio: {{microphone: null, speaker: {{engine: log}}}}
safety:
  link_timeout_s: 1.0
  reconnect: {{initial_s: 0.2, max_s: 0.4}}
{extra}
"""
    cfg = parse_robot_config(text)
    return PioneerRobot(cfg, WallClock(), camera=camera, microphone=SilentMicrophone(), speaker=LogSpeaker())


@pytest.fixture
def robot(fake: FakeArcos) -> Iterator[PioneerRobot]:
    r = make_robot(fake.port)
    try:
        yield r
    finally:
        r.close()


def drive(r: PioneerRobot, v: float, w: float, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        r.update(r.clock.now_ns())
        r.send_velocity(v, w)
        time.sleep(0.05)


def kinds(faults: list) -> list[FaultKind]:  # type: ignore[type-arg]
    return [f.kind for f in faults]


def test_it_is_a_robot_and_drives(robot: PioneerRobot, fake: FakeArcos) -> None:
    assert isinstance(robot, Robot)
    assert robot.identity.subclass == "p3dx-sh"
    drive(robot, 0.3, 0.0, 1.2)
    odo = robot.odometry()
    assert odo.pose.x_m > 0.1 and abs(odo.pose.y_m) < 0.01
    assert odo.v_mps == pytest.approx(0.3, abs=0.02)
    robot.stop()
    assert wait_for(lambda: fake.state.target_v_mmps == 0.0, 1.0)


def test_commands_are_clamped_to_the_limits(robot: PioneerRobot, fake: FakeArcos) -> None:
    drive(robot, 5.0, -9.0, 0.3)
    assert max(a for a in fake.commands(Command.VEL) if a is not None) == 350
    assert min(a for a in fake.commands(Command.RVEL) if a is not None) == -57
    drive(robot, float("nan"), 0.5, 0.3)
    assert fake.commands(Command.VEL)[-1] == 0


def test_the_watchdog_stops_a_robot_the_tree_forgot(robot: PioneerRobot, fake: FakeArcos) -> None:
    drive(robot, 0.3, 0.0, 0.6)
    assert fake.state.target_v_mmps == 300.0
    last_cmd = time.monotonic()
    assert wait_for(lambda: fake.state.target_v_mmps == 0.0, 2.0, 0.005)
    latency_s = time.monotonic() - last_cmd
    assert 0.45 <= latency_s <= 0.75, latency_s
    faults = robot.faults()
    assert FaultKind.WATCHDOG in kinds(faults)
    assert "no velocity command for 0.5 s" in faults[kinds(faults).index(FaultKind.WATCHDOG)].message


def test_an_exception_triggers_e_stop_and_says_why(fake: FakeArcos) -> None:
    r = make_robot(fake.port)
    with pytest.raises(RuntimeError, match="planner blew up"), r:
        drive(r, 0.3, 0.0, 0.4)
        raise RuntimeError("planner blew up")
    assert wait_for(lambda: fake.commands(Command.E_STOP) == [None], 1.0)
    faults = r.faults()
    estop = [f for f in faults if f.kind is FaultKind.ESTOP]
    assert estop and estop[0].fatal and "RuntimeError: planner blew up" in estop[0].message
    assert wait_for(lambda: fake.commands(Command.CLOSE) == [None], 1.0)  # and it closed the controller


def test_ctrl_c_triggers_e_stop(fake: FakeArcos) -> None:
    r = make_robot(fake.port)
    with pytest.raises(KeyboardInterrupt), r:
        drive(r, 0.2, 0.0, 0.2)
        raise KeyboardInterrupt
    assert wait_for(lambda: fake.commands(Command.E_STOP) == [None], 1.0)
    assert "interrupted (Ctrl-C)" in [f for f in r.faults() if f.kind is FaultKind.ESTOP][0].message


def test_unplug_mid_run_stops_reports_and_reconnects(robot: PioneerRobot, fake: FakeArcos) -> None:
    drive(robot, 0.3, 0.3, 1.0)
    before = robot.odometry().pose
    fake.unplug()
    assert wait_for(lambda: not robot.status().connected, 2.0)
    # the driver's reader sees the link go before the control thread has reported it
    assert wait_for(lambda: any(f.kind is FaultKind.LINK_LOST for f in robot.pending_faults()), 2.0)
    faults = robot.faults()
    lost = [f for f in faults if f.kind is FaultKind.LINK_LOST]
    assert lost and not lost[0].fatal
    assert "lost the serial link to the robot" in lost[0].message and "told to stop" in lost[0].message
    assert robot.status().wanted == (0.0, 0.0)  # nothing will be re-sent when the link comes back
    fake.replug()
    assert wait_for(lambda: robot.reconnects == 1 and robot.status().connected, 4.0)
    assert wait_for(lambda: fake.sips_sent > 2, 2.0)
    assert fake.state.target_v_mmps == 0.0  # it came back stopped
    after = robot.odometry().pose
    assert after.distance_to(before) < 0.1 and abs(after.yaw_rad - before.yaw_rad) < 0.1  # continuous
    drive(robot, 0.2, 0.0, 0.6)
    assert robot.odometry().pose.distance_to(after) > 0.02  # and drives again


def test_it_gives_up_after_the_configured_attempts(fake: FakeArcos) -> None:
    cfg = parse_robot_config(
        f'serial: {{port: "{fake.port}"}}\ncamera: null\naudio: {{microphone: null, speaker: {{engine: log}}}}\n'
        "safety: {reconnect: {initial_s: 0.1, max_s: 0.1, max_attempts: 2}}\n"
    )
    r = PioneerRobot(cfg, WallClock(), camera=None, microphone=SilentMicrophone(), speaker=LogSpeaker())
    try:
        fake.unplug()
        assert wait_for(lambda: r.status().link_dead, 10.0)  # generous: a loaded CI machine is slow to fail
        fatal = [f for f in r.faults() if f.fatal]
        assert fatal and fatal[0].kind is FaultKind.LINK_LOST and "gave up reconnecting" in fatal[0].message
    finally:
        r.close()


def test_a_stale_sip_stream_stops_the_robot_then_counts_as_a_lost_link(robot: PioneerRobot, fake: FakeArcos) -> None:
    drive(robot, 0.2, 0.0, 0.3)
    fake.stop()  # the controller hangs: the port stays open, nothing comes
    t0 = time.monotonic()
    assert wait_for(lambda: FaultKind.STALE_SENSOR in kinds(robot.pending_faults()), 2.0)
    assert time.monotonic() - t0 < 1.0
    assert robot.status().sent == (0.0, 0.0)
    assert wait_for(lambda: FaultKind.LINK_LOST in kinds(robot.pending_faults()), 3.0)
    msg = [f.message for f in robot.faults() if f.kind is FaultKind.STALE_SENSOR][0]
    assert "no SIP from the controller" in msg


def test_stall_and_bumper_stop_and_report(robot: PioneerRobot, fake: FakeArcos) -> None:
    drive(robot, 0.2, 0.0, 0.4)
    fake.set_stall(True, False)
    assert wait_for(lambda: FaultKind.STALL in kinds(robot.pending_faults()), 1.0)
    assert robot.status().wanted == (0.0, 0.0)
    fake.set_stall(False, False)
    fake.set_bumpers(front=0b100)
    assert wait_for(lambda: FaultKind.BUMPER in kinds(robot.pending_faults()), 1.0)
    msgs = {f.kind: f.message for f in robot.faults()}
    assert "left wheel stalled" in msgs[FaultKind.STALL] and "front bumper" in msgs[FaultKind.BUMPER]


def test_low_battery_is_reported(tmp_path: Path) -> None:
    with FakeArcos(battery_v=10.4, link_path=tmp_path / "p") as f:
        r = make_robot(f.port)
        try:
            assert wait_for(lambda: FaultKind.LOW_BATTERY in kinds(r.pending_faults()), 1.5)
            assert "10.4 V" in r.faults()[0].message
        finally:
            r.close()


@pytest.mark.parametrize(("wall_m", "blocked"), [(0.3, True), (2.0, False)])
def test_the_depth_guard_blocks_forward_motion_only(fake: FakeArcos, tmp_path: Path, wall_m: float,
                                                     blocked: bool) -> None:
    rec = write_recording(tmp_path / "wall.db3", wall_at(wall_m), n_frames=4)
    cam = RealSenseCamera(clock=WallClock(), T_base_camera=camera_mount_transform(0.0, 0.0, 0.4), playback=rec)
    r = make_robot(fake.port, "  guard: {stop_distance_m: 0.4, max_frame_age_s: 30.0}\n", camera=cam)
    try:
        assert wait_for(lambda: (r.update(r.clock.now_ns()), r.status().guard.kind != "startup")[1]
                        and not math.isnan(r.status().guard.clearance_m), 3.0)
        drive(r, 0.3, 0.4, 0.5)
        assert r.rgbd() is not None or r.status().guard.clearance_m == pytest.approx(wall_m, abs=0.01)
        assert r.status().guard.clearance_m == pytest.approx(wall_m, abs=0.01)
        if blocked:
            assert fake.state.target_v_mmps == 0.0  # no forward motion, whatever was asked ...
            assert fake.state.target_w_radps == pytest.approx(math.radians(23), abs=0.01)  # ... turning is fine
            assert FaultKind.OBSTACLE_GUARD in kinds(r.faults())
            drive(r, -0.1, 0.0, 0.3)
            assert fake.state.target_v_mmps == -100.0  # and so is backing away
        else:
            assert fake.state.target_v_mmps == 300.0
            assert FaultKind.OBSTACLE_GUARD not in kinds(r.faults())
    finally:
        r.close()


def test_without_depth_frames_the_guard_is_blind_and_blocks(fake: FakeArcos, tmp_path: Path) -> None:
    rec = write_recording(tmp_path / "wall.db3", wall_at(2.0), n_frames=2)
    cam = RealSenseCamera(clock=WallClock(), T_base_camera=camera_mount_transform(0.0, 0.0, 0.4), playback=rec)
    r = make_robot(fake.port, "  guard: {max_frame_age_s: 0.3}\n", camera=cam)
    try:
        drive(r, 0.3, 0.0, 1.2)  # the 2-frame recording ends at once; then no depth for > 0.3 s
        assert fake.state.target_v_mmps == 0.0
        msgs = [f.message for f in r.faults() if f.kind is FaultKind.OBSTACLE_GUARD]
        assert any("blind" in m for m in msgs)
    finally:
        r.close()


def test_the_real_robot_refuses_a_simulated_clock(fake: FakeArcos) -> None:
    from semnav.clock import SimClock
    from semnav.errors import DriverError

    cfg = parse_robot_config(f'serial: {{port: "{fake.port}"}}\ncamera: null\n'
                             "audio: {microphone: null, speaker: {engine: log}}\n")
    with pytest.raises(DriverError, match="runs in real time"):
        PioneerRobot(cfg, SimClock(), camera=None, microphone=SilentMicrophone(), speaker=LogSpeaker())


def test_close_while_reconnecting_returns_promptly(robot: PioneerRobot, fake: FakeArcos) -> None:
    fake.unplug()
    assert wait_for(lambda: not robot.status().connected, 2.0)
    t0 = time.monotonic()
    robot.close()
    assert time.monotonic() - t0 < 1.5


def test_sonar_ranges_come_through_when_present(tmp_path: Path) -> None:
    with FakeArcos(sonar_mm={0: 2500, 3: 480, 7: 5000}, link_path=tmp_path / "p") as f:
        r = make_robot(f.port)
        try:
            assert wait_for(lambda: len(r.sonar_m()) == 3, 1.5)
            assert r.sonar_m() == {0: 2.5, 3: 0.48, 7: 5.0}
        finally:
            r.close()


def test_load_robot_builds_everything_from_robot_yaml(fake: FakeArcos, tmp_path: Path) -> None:
    from robot.config import load_robot

    write_recording(tmp_path / "run.db3", wall_at(1.0), n_frames=3)
    cfg = tmp_path / "robot.yaml"
    cfg.write_text(
        f'serial: {{port: "{fake.port}"}}\n'
        "camera: {playback: run.db3, realtime_playback: false, mount: {x_m: 0.1, z_m: 0.5}}\n"
        "audio: {microphone: null, speaker: {engine: log}}\n"
    )
    r = load_robot(cfg, WallClock())
    try:
        assert isinstance(r, Robot)
        frame = None
        for _ in range(50):
            r.update(r.clock.now_ns())
            frame = frame or r.rgbd()
            if frame is not None:
                break
            time.sleep(0.02)
        assert frame is not None and frame.depth_m.shape == (480, 640)
        assert frame.T_base_camera[:3, 3] == pytest.approx([0.1, 0.0, 0.5])
        assert r.status().guard is not None and r.status().guard.clearance_m == pytest.approx(1.1, abs=0.01)
    finally:
        r.close()


def test_load_robot_says_which_device_is_missing(fake: FakeArcos, tmp_path: Path) -> None:
    from robot.config import load_robot
    from semnav.errors import DriverError

    cfg = tmp_path / "robot.yaml"
    cfg.write_text(f'serial: {{port: "{tmp_path / "ttyUSB3"}"}}\ncamera: null\n'
                   "audio: {microphone: null, speaker: {engine: log}}\n")
    with pytest.raises(DriverError, match="cannot open the Pioneer serial port"):
        load_robot(cfg, WallClock())


def test_an_idle_robot_keeps_the_link_alive_with_pulse(robot: PioneerRobot, fake: FakeArcos) -> None:
    n0 = len(fake.commands(Command.PULSE))
    time.sleep(1.3)  # stopped, no commands from the tree: PULSE every 0.5 s
    assert len(fake.commands(Command.PULSE)) - n0 >= 2


def test_if_semnav_dies_the_controller_stops_by_itself(tmp_path: Path) -> None:
    with FakeArcos(watchdog_s=0.5, link_path=tmp_path / "p") as f:
        d = PioneerDriver(f.port, clock=WallClock())
        d.connect()
        d.enable_motors(True)
        d.set_velocity(0.2, 0.0)
        assert wait_for(lambda: f.state.target_v_mmps == 200.0, 1.0)
        d.abort()  # the process vanishes: no CLOSE, no more PULSE
        assert wait_for(lambda: f.state.target_v_mmps == 0.0, 2.0)


def test_stop_in_a_finally_after_a_crash_is_an_e_stop(robot: PioneerRobot, fake: FakeArcos) -> None:
    # the orchestrator's tick loop: try: tick... finally: robot.stop()
    with pytest.raises(ZeroDivisionError):
        try:
            drive(robot, 0.3, 0.0, 0.3)
            _ = 1 / 0
        finally:
            robot.stop()
    assert wait_for(lambda: fake.commands(Command.E_STOP) == [None], 1.0)
    msg = [f.message for f in robot.faults() if f.kind is FaultKind.ESTOP][0]
    assert "ZeroDivisionError" in msg
    robot.stop()  # an ordinary stop is just zero velocity
    time.sleep(0.1)
    assert fake.commands(Command.E_STOP) == [None]
