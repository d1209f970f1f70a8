"""robot.yaml validation: every error names the file, the line and the key."""

from __future__ import annotations

import os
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


def test_an_alias_bomb_is_refused_while_composing(tmp_path: Path) -> None:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 10)]  # 10**10 nodes
    with pytest.raises(ConfigError, match=r"robot\.yaml:5:5: not valid YAML: more than 20000 YAML nodes"):
        load_robot_config(write(tmp_path, "\n".join(lines) + "\nserial: {port: loop://}\n"))
    with pytest.raises(ConfigError, match=r"robot\.yaml:1:13: not valid YAML: an alias refers to a node"):
        load_robot_config(write(tmp_path, "serial: &s [*s]\n"))


@pytest.mark.parametrize(("text", "expected"), [
    ("serial: {port: loop://, baud: 2001-13-45}\n", r"robot\.yaml:1:31: not valid YAML: cannot read '2001-13-45' "
                                                    r"as !!timestamp \(month must be in 1\.\.12\): expected a date"),
    ("serial: {port: !!int x}\n", r"robot\.yaml:1:16: not valid YAML: cannot read 'x' as !!int: expected an integer"),
    ("serial: {port: loop://}\n# \0\n", r"robot\.yaml:2:3: not valid YAML: the character #x0000 is not allowed"),
    ("serial: " + "[" * 50_000, r"robot\.yaml:1:21: not valid YAML: nesting is deeper than 12 levels"),
])
def test_bad_scalars_nul_bytes_and_deep_nesting_name_the_line(tmp_path: Path, text: str, expected: str) -> None:
    with pytest.raises(ConfigError, match=expected):
        load_robot_config(write(tmp_path, text))


def test_only_a_regular_file_of_bounded_size_is_read(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "pipe.yaml")
    with pytest.raises(ConfigError, match=r"pipe\.yaml: is a named pipe, not a regular file"):
        load_robot_config(tmp_path / "pipe.yaml")  # before the fix: blocked until a writer came
    with pytest.raises(ConfigError, match=r"/dev/zero: is a device, not a regular file"):
        load_robot_config("/dev/zero")
    with pytest.raises(ConfigError, match=r"robot\.yaml: larger than 262144 bytes"):
        load_robot_config(write(tmp_path, "#" * 300_000))
