"""Hostile YAML for the simulator's files (world.yaml, the importer's --labels): bounded, located errors."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from semnav.errors import ConfigError
from sim.gazebo import LabelTable
from sim.yamlio import load_yaml_with_lines, validate_yaml


def write(tmp_path: Path, text: str, name: str = "labels.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def bomb(levels: int = 10) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def test_an_alias_bomb_is_refused_quickly(tmp_path: Path) -> None:
    start = time.monotonic()
    with pytest.raises(ConfigError, match=r"labels\.yaml:6: invalid YAML: more than 1000000 YAML nodes"):
        load_yaml_with_lines(write(tmp_path, bomb()))  # 10**10 nodes: it hung before
    assert time.monotonic() - start < 30  # a bound against a hang, not a speed test


@pytest.mark.parametrize(("text", "expected"), [
    ("labels: {my_cup: cup}\nwhen: 2001-13-45\n", r"labels\.yaml:2: invalid YAML: cannot read '2001-13-45' as "
                                                   r"!!timestamp \(month must be in 1\.\.12\): expected a date"),
    ("labels: {n: !!int abc}\n", r"labels\.yaml:1: invalid YAML: cannot read 'abc' as !!int: expected an integer"),
    ("labels: {}\n# \0\n", r"labels\.yaml:2: invalid YAML: the character #x0000 is not allowed"),
    ("labels: " + "[" * 50_000, r"labels\.yaml:1: invalid YAML: nesting is deeper than 32 levels"),
])
def test_bad_scalars_nul_bytes_and_deep_nesting_name_the_line(tmp_path: Path, text: str, expected: str) -> None:
    with pytest.raises(ConfigError, match=expected):
        validate_yaml(LabelTable, write(tmp_path, text))


def test_only_regular_files_are_read(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "pipe.yaml")
    with pytest.raises(ConfigError, match=r"pipe\.yaml: is a named pipe, not a regular file"):
        load_yaml_with_lines(tmp_path / "pipe.yaml")
    with pytest.raises(ConfigError, match=r"/dev/zero: is a device, not a regular file"):
        load_yaml_with_lines(Path("/dev/zero"))
    (tmp_path / "folder.yaml").mkdir()
    with pytest.raises(ConfigError, match=r"folder\.yaml: is a directory, not a regular file"):
        load_yaml_with_lines(tmp_path / "folder.yaml")


def test_valid_files_load_as_before(tmp_path: Path) -> None:
    data, lines = load_yaml_with_lines(write(tmp_path, "labels:\n  my_cup: cup\n  n: 3\nwhen: '2001-13-45'\n"))
    assert data == {"labels": {"my_cup": "cup", "n": 3}, "when": "2001-13-45"}
    assert lines[("labels", "n")] == 3


def test_import_with_a_bomb_as_labels_exits_2_without_a_traceback(tmp_path: Path) -> None:
    (tmp_path / "models").mkdir()
    (tmp_path / "x.world").write_text("<sdf version='1.6'><world name='x'></world></sdf>\n")
    run = subprocess.run([sys.executable, "-m", "orchestrator", "world", "import-gazebo", str(tmp_path / "x.world"),
                          "--models", str(tmp_path / "models"), "--labels", str(write(tmp_path, bomb())),
                          "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2, run.stderr + run.stdout
    assert "Traceback" not in run.stderr and "more than 1000000 YAML nodes" in run.stdout + run.stderr
