"""``robot.yaml``: the real robot's configuration, validated before anything is opened.

Loading is two steps (STYLE §6): ``yaml`` composes the file keeping line numbers, then
pydantic models with ``extra="forbid"`` validate it. Every error names the file, the
line and the key path. :func:`load_robot` then builds the
:class:`robot.pioneer_robot.PioneerRobot`. The JSON schema for editors comes from the
same models (:func:`robot_config_schema`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from semnav.clock import Clock
from semnav.errors import ConfigError
from semnav.yamlsafe import LimitedSafeLoader, read_text_limited, yaml_error_position, yaml_error_problem

if TYPE_CHECKING:
    from robot.pioneer_robot import PioneerRobot

__all__ = [
    "RobotConfig",
    "SerialConfig",
    "LimitsConfig",
    "FootprintConfig",
    "SafetyConfig",
    "GuardConfig",
    "ReconnectConfig",
    "CameraConfig",
    "MountConfig",
    "AudioConfig",
    "MicrophoneConfig",
    "SpeakerConfig",
    "load_robot_config",
    "parse_robot_config",
    "load_robot",
    "robot_config_schema",
    "example_config_path",
]

MAX_FILE_BYTES = 256 * 1024
MAX_DEPTH = 12
MAX_NODES = 20_000  # once aliases are expanded; the example has about 100

PositiveFloat = Annotated[float, Field(gt=0.0)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SerialConfig(_Model):
    """The link to the Pioneer's controller."""

    port: str = Field(description="device path or pyserial URL: /dev/ttyUSB0, socket://localhost:8101, loop://")
    baud: Literal[9600, 19200, 38400, 57600, 115200] = 9600
    sync_timeout_s: Annotated[float, Field(gt=0.0, le=5.0)] = 0.5
    handshake_attempts: Annotated[int, Field(ge=1, le=20)] = 4


class LimitsConfig(_Model):
    """Drive limits; every command is clamped to them (Pioneer-3DX: 0.35 m/s, 1.0 rad/s)."""

    max_v_mps: Annotated[float, Field(gt=0.0, le=1.5)] = 0.35
    max_w_radps: Annotated[float, Field(gt=0.0, le=5.0)] = 1.0
    max_acc_mps2: Annotated[float, Field(gt=0.0, le=3.0)] = 0.5
    max_acc_radps2: Annotated[float, Field(gt=0.0, le=10.0)] = 1.5


class FootprintConfig(_Model):
    """The robot's size (a circle) and wheel geometry."""

    radius_m: Annotated[float, Field(gt=0.0, le=2.0)] = 0.26
    axle_track_m: Annotated[float, Field(gt=0.0, le=2.0)] = 0.33


class GuardConfig(_Model):
    """The depth-based forward guard."""

    enabled: bool = True
    stop_distance_m: Annotated[float, Field(gt=0.0, le=3.0)] = 0.4
    margin_m: Annotated[float, Field(ge=0.0, le=1.0)] = 0.05
    min_height_m: float = 0.05
    max_height_m: float = 1.2
    max_frame_age_s: PositiveFloat = 1.0
    block_when_blind: bool = True

    @model_validator(mode="after")
    def _band(self) -> GuardConfig:
        if self.max_height_m <= self.min_height_m:
            raise ValueError("max_height_m must be greater than min_height_m")
        return self


class ReconnectConfig(_Model):
    """Reconnecting after the serial link is lost."""

    initial_s: PositiveFloat = 0.5
    max_s: PositiveFloat = 8.0
    max_attempts: Annotated[int, Field(ge=0)] = 0
    """0: keep trying."""


class SafetyConfig(_Model):
    """Watchdogs and stop conditions."""

    command_timeout_s: Annotated[float, Field(gt=0.0, le=5.0)] = 0.5
    sip_timeout_s: Annotated[float, Field(gt=0.0, le=5.0)] = 0.5
    link_timeout_s: Annotated[float, Field(gt=0.0, le=30.0)] = 2.0
    pulse_interval_s: Annotated[float, Field(gt=0.0, le=1.5)] = 0.5
    min_battery_v: Annotated[float, Field(ge=0.0, le=30.0)] = 11.0
    stop_on_stall: bool = True
    stop_on_bumper: bool = True
    guard: GuardConfig = GuardConfig()
    reconnect: ReconnectConfig = ReconnectConfig()


class MountConfig(_Model):
    """Pose of the camera body (x forward, y left, z up) in ``base_link``."""

    x_m: float = 0.0
    y_m: float = 0.0
    z_m: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0


class CameraConfig(_Model):
    """The RealSense D435i (or a recording of one)."""

    enabled: bool = True
    serial: str | None = None
    width: Literal[424, 480, 640, 848, 1280] = 640
    height: Literal[240, 270, 360, 480, 720] = 480
    fps: Literal[6, 15, 30, 60] = 30
    playback: Path | None = None
    record: Path | None = None
    realtime_playback: bool = True
    mount: MountConfig = MountConfig()

    @model_validator(mode="after")
    def _one_source(self) -> CameraConfig:
        if self.playback is not None and self.record is not None:
            raise ValueError("set either playback or record, not both")
        return self


class MicrophoneConfig(_Model):
    """Capture device: an index, (part of) a name, or null for the system default."""

    device: int | str | None = None
    sample_rate_hz: Literal[8000, 16000, 22050, 44100, 48000] = 16000
    block_ms: Annotated[int, Field(ge=5, le=200)] = 30


class SpeakerConfig(_Model):
    """Speech output: pyttsx3 (espeak-ng on Linux) or just the log."""

    engine: Literal["pyttsx3", "log"] = "pyttsx3"
    voice: str | None = None
    rate_wpm: Annotated[int, Field(ge=60, le=400)] = 170
    volume: Annotated[float, Field(ge=0.0, le=1.0)] = 1.0


class AudioConfig(_Model):
    """Microphone (null: none) and speaker."""

    microphone: MicrophoneConfig | None = MicrophoneConfig()
    speaker: SpeakerConfig = SpeakerConfig()


class PerceptionConfig(_Model):
    """Which detector perception runs on this robot's camera.

    A name of ``perception.pipeline.DETECTORS`` ("centernet": COCO-pretrained, the real
    camera's default; "nanodet"; "centernet-sim" and "yoloseg": trained on renders) or an
    ``.onnx`` file (relative paths from the ``robot.yaml``'s folder).
    """

    detector: str = "centernet"


class RobotConfig(_Model):
    """A whole ``robot.yaml``."""

    kind: Literal["pioneer3dx"] = "pioneer3dx"
    name: str = "pioneer"
    serial: SerialConfig
    limits: LimitsConfig = LimitsConfig()
    footprint: FootprintConfig = FootprintConfig()
    safety: SafetyConfig = SafetyConfig()
    camera: CameraConfig | None = CameraConfig()
    audio: AudioConfig = AudioConfig()
    perception: PerceptionConfig = PerceptionConfig()

    def velocity_limits(self) -> Any:
        from robot.interface import VelocityLimits

        lim = self.limits
        return VelocityLimits(lim.max_v_mps, lim.max_w_radps, lim.max_acc_mps2, lim.max_acc_radps2)


def robot_config_schema() -> dict[str, Any]:
    """JSON schema of ``robot.yaml`` (for editors), from the same models."""
    return RobotConfig.model_json_schema()


def example_config_path() -> Path:
    """The shipped example for a Pioneer-3DX with a D435i."""
    from importlib import resources

    return Path(str(resources.files("robot") / "examples" / "pioneer3dx_d435i.yaml"))


# ---- loading with line numbers ---------------------------------------------------------
def _positions(node: yaml.Node, path: tuple[Any, ...], out: dict[tuple[Any, ...], tuple[int, int]], depth: int) -> None:
    if depth > MAX_DEPTH:
        raise ConfigError(f"line {node.start_mark.line + 1}: nested deeper than {MAX_DEPTH} levels")
    out[path] = (node.start_mark.line + 1, node.start_mark.column + 1)
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            key = k.value if isinstance(k, yaml.ScalarNode) else str(k)
            out[path + (key,) + ("__key__",)] = (k.start_mark.line + 1, k.start_mark.column + 1)
            _positions(v, path + (key,), out, depth + 1)
    elif isinstance(node, yaml.SequenceNode):
        for i, v in enumerate(node.value):
            _positions(v, path + (i,), out, depth + 1)


def _where(
    source: str, loc: tuple[Any, ...], pos: dict[tuple[Any, ...], tuple[int, int]], at_key: bool = False
) -> str:
    probe = tuple(loc)
    # an unknown key points at the key; a bad value at the value; a missing key at its parent
    if at_key and probe + ("__key__",) in pos:
        line, col = pos[probe + ("__key__",)]
    elif probe in pos:
        line, col = pos[probe]
    else:
        while probe and probe not in pos:
            probe = probe[:-1]
        line, col = pos.get(probe, (1, 1))
    return f"{source}:{line}:{col}"


def parse_robot_config(text: str, source: str = "<robot.yaml>", base_dir: Path | None = None) -> RobotConfig:
    """Validate YAML text into a :class:`RobotConfig`.

    Relative ``camera.playback``/``camera.record`` paths are taken relative to
    ``base_dir`` (the file's folder).

    Raises:
        ConfigError: bad YAML or a value that does not validate; the message lists every
            problem as ``file:line:column: key.path: what was expected``.
    """
    if len(text.encode("utf-8", errors="replace")) > MAX_FILE_BYTES:
        raise ConfigError(f"{source}: larger than {MAX_FILE_BYTES // 1024} KiB; is this really a robot.yaml?")
    loader: LimitedSafeLoader | None = None
    try:  # one pass: depth and alias expansion bounded while composing, bad scalars located
        loader = LimitedSafeLoader(text, max_depth=MAX_DEPTH, max_nodes=MAX_NODES)
        node = loader.get_single_node()
        data = loader.construct_document(node) if node is not None else None
    except yaml.YAMLError as exc:
        at = yaml_error_position(exc, text)
        where = f"{source}:{at[0]}:{at[1]}" if at is not None else source
        raise ConfigError(f"{where}: not valid YAML: {yaml_error_problem(exc)}") from None
    finally:
        if loader is not None:
            loader.dispose()
    if node is None or data is None:
        raise ConfigError(f"{source}: the file is empty; it needs at least 'serial: {{port: /dev/ttyUSB0}}'")
    pos: dict[tuple[Any, ...], tuple[int, int]] = {}
    _positions(node, (), pos, 0)
    if not isinstance(data, dict):
        raise ConfigError(f"{_where(source, (), pos)}: the top level must be a mapping of keys (serial, limits, ...)")
    try:
        cfg = RobotConfig.model_validate(data)
    except ValidationError as exc:
        lines = []
        for err in exc.errors():
            loc = tuple(err["loc"])
            key = ".".join(str(p) for p in loc) or "(top level)"
            msg = err["msg"]
            if err["type"] == "extra_forbidden":
                msg = "unknown key (check the spelling; see 'semnav doctor --robot' or the schema)"
            elif err["type"] == "missing":
                msg = "required key is missing"
            lines.append(f"{_where(source, loc, pos, at_key=err['type'] == 'extra_forbidden')}: {key}: {msg}")
        raise ConfigError("invalid robot config:\n  " + "\n  ".join(lines)) from None
    if base_dir is not None and cfg.camera is not None:
        cam = cfg.camera
        updates = {}
        for field in ("playback", "record"):
            p = getattr(cam, field)
            if p is not None and not p.is_absolute():
                updates[field] = (base_dir / p).resolve()
        if updates:
            cfg = cfg.model_copy(update={"camera": cam.model_copy(update=updates)})
    det = cfg.perception.detector
    if base_dir is not None and det.endswith(".onnx") and not Path(det).is_absolute():
        cfg = cfg.model_copy(update={"perception": cfg.perception.model_copy(
            update={"detector": str((base_dir / det).resolve())})})
    return cfg


def load_robot_config(path: str | Path) -> RobotConfig:
    """Read and validate ``robot.yaml``.

    Raises:
        ConfigError: the file cannot be read or is invalid (file, line and key named).
    """
    p = Path(path)
    try:
        text = read_text_limited(p, MAX_FILE_BYTES)  # regular files only, size checked before reading
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such robot config file") from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read the robot config: {exc}") from None
    return parse_robot_config(text, source=str(p), base_dir=p.resolve().parent)


def load_robot(path: str | Path, clock: Clock) -> PioneerRobot:
    """Build the real robot described by ``robot.yaml``: connect, start the camera and audio.

    This is what ``semnav run --robot robot.yaml`` calls. The returned object implements
    :class:`robot.interface.Robot` and is a context manager (E-STOP on an exception).

    Raises:
        ConfigError: the file is invalid.
        DriverError: a device is missing or cannot be opened (the message says which).
    """
    from robot.pioneer_robot import build_robot

    return build_robot(load_robot_config(path), clock)
