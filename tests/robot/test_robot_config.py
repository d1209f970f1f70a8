"""robot.yaml validation: every error names the file, the line and the key."""

from __future__ import annotations

from pathlib import Path

import pytest

from robot.config import example_config_path, load_robot_config, parse_robot_config, robot_config_schema
from semnav.errors import ConfigError


def test_the_shipped_example_is_valid() -> None:
    cfg = load_robot_config(example_config_path())
    assert cfg.serial.port == "/dev/ttyUSB0" and cfg.limits.max_v_mps == 0.35
    assert cfg.camera is not None and (cfg.camera.width, cfg.camera.height) == (640, 480)
    assert cfg.safety.command_timeout_s == 0.5
    lim = cfg.velocity_limits()
    assert (lim.max_v_mps, lim.max_w_radps) == (0.35, 1.0)


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "robot.yaml"
    p.write_text(text)
    return p


def test_unknown_key_names_file_line_and_path(tmp_path: Path) -> None:
    p = write(tmp_path, "serial:\n  port: /dev/ttyUSB0\nlimits:\n  max_v_mps: 0.3\n  max_speed: 2\n")
    with pytest.raises(ConfigError, match=r"robot\.yaml:5:3: limits\.max_speed: unknown key"):
        load_robot_config(p)


def test_bad_value_points_at_the_value(tmp_path: Path) -> None:
    p = write(tmp_path, "serial:\n  port: /dev/ttyUSB0\n  baud: 1234\nlimits: {max_v_mps: -1}\n")
    with pytest.raises(ConfigError) as info:
        load_robot_config(p)
    text = str(info.value)
    assert "robot.yaml:3:9: serial.baud:" in text
    assert "robot.yaml:4:21: limits.max_v_mps: Input should be greater than 0" in text


def test_missing_required_key(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"robot\.yaml:1:1: serial: required key is missing"):
        load_robot_config(write(tmp_path, "name: r1\n"))
    with pytest.raises(ConfigError, match=r"robot\.yaml:1:9: serial\.port: required key is missing"):
        load_robot_config(write(tmp_path, "serial: {baud: 9600}\n"))


def test_yaml_syntax_and_shape_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"robot\.yaml:\d+:\d+: not valid YAML"):
        load_robot_config(write(tmp_path, "serial:\n  port: [unclosed\n"))
    with pytest.raises(ConfigError, match="the file is empty"):
        load_robot_config(write(tmp_path, "# nothing\n"))
    with pytest.raises(ConfigError, match="must be a mapping"):
        load_robot_config(write(tmp_path, "- a\n- b\n"))
    with pytest.raises(ConfigError, match="no such robot config file"):
        load_robot_config(tmp_path / "missing.yaml")


def test_cross_field_rules(tmp_path: Path) -> None:
    text = "serial: {port: loop://}\ncamera:\n  playback: a.db3\n  record: b.db3\n"
    with pytest.raises(ConfigError, match=r"robot\.yaml:3:3: camera: Value error, set either playback or record"):
        load_robot_config(write(tmp_path, text))
    text = "serial: {port: loop://}\nsafety:\n  guard: {min_height_m: 1.0, max_height_m: 0.5}\n"
    with pytest.raises(ConfigError, match=r"safety\.guard: Value error, max_height_m must be greater"):
        load_robot_config(write(tmp_path, text))


def test_relative_recording_paths_are_relative_to_the_file(tmp_path: Path) -> None:
    cfg = load_robot_config(write(tmp_path, "serial: {port: loop://}\ncamera: {playback: runs/a.db3}\n"))
    assert cfg.camera is not None and cfg.camera.playback == (tmp_path / "runs" / "a.db3").resolve()


def test_audio_can_be_switched_off_explicitly() -> None:
    cfg = parse_robot_config("serial: {port: loop://}\ncamera: null\naudio: {microphone: null, speaker: {engine: log}}")
    assert cfg.camera is None and cfg.audio.microphone is None and cfg.audio.speaker.engine == "log"
    with pytest.raises(ConfigError, match="audio.speaker.engine"):
        parse_robot_config("serial: {port: loop://}\naudio: {speaker: {engine: festival}}")


def test_schema_comes_from_the_models() -> None:
    schema = robot_config_schema()
    assert "serial" in schema["required"] and schema["additionalProperties"] is False
    assert "SafetyConfig" in schema["$defs"]


def test_the_detector_is_chosen_in_robot_yaml(tmp_path: Path) -> None:
    assert load_robot_config(example_config_path()).perception.detector == "centernet"  # COCO-pretrained
    (tmp_path / "models").mkdir()
    p = write(tmp_path, "serial: {port: /dev/ttyUSB0}\nperception: {detector: models/mine.onnx}\n")
    assert load_robot_config(p).perception.detector == str((tmp_path / "models" / "mine.onnx").resolve())
    with pytest.raises(ConfigError, match=r"robot.yaml:2:.*perception.detectr"):
        load_robot_config(write(tmp_path, "serial: {port: /dev/ttyUSB0}\nperception: {detectr: x}\n"))
