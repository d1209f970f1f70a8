"""The language commands of the ``semnav`` CLI."""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np
import pytest

from language.tts import TextToSpeech, write_wav
from orchestrator.cli import main


def test_intent_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["intent", "Hi robot, can you help me find my cellphone?", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["label"] == "cell phone" and len(out["top3"]) == 3
    assert set(out) == {"text", "label", "probability", "top3"}


def test_intent_from_stdin(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("sys.stdin", io.StringIO("take me to the fridge\n\nwhat's the weather?\nwhere is the sofa\n"))
    assert main(["intent", "-"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3
    assert re.fullmatch(r"refrigerator [01]\.\d\d", lines[0])
    assert lines[1].startswith("not understood")
    assert re.fullmatch(r"couch [01]\.\d\d", lines[2])


def test_intent_refuses_text_that_was_not_utf8(capsys: pytest.CaptureFixture[str],
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    # argv and stdin bytes that are not UTF-8 arrive as lone surrogates (surrogateescape)
    assert main(["intent", "\udcff cup"]) == 2
    assert "character 1 is the byte 0xff" in capsys.readouterr().err
    monkeypatch.setattr("sys.stdin", io.StringIO("take me to the fridge\nthe \udcfe\udcff sofa\n"))
    assert main(["intent", "-"]) == 2  # the bad line is refused, the good one still answered
    out, err = capsys.readouterr()
    assert re.fullmatch(r"refrigerator [01]\.\d\d", out.strip())
    assert "a command must be UTF-8 text; character 5 is the byte 0xfe" in err and "Traceback" not in err


def test_intent_stdin_not_utf8_exits_2_without_a_traceback() -> None:
    env = {**os.environ, "PYTHONIOENCODING": "utf-8:strict"}  # a strict reader, as under a UTF-8 locale
    run = subprocess.run([sys.executable, "-m", "orchestrator", "intent", "-"], input=b"\xff\xfe find the cup\n",
                         capture_output=True, env=env, timeout=300)
    assert run.returncode == 2 and b"Traceback" not in run.stderr, run.stderr
    assert b"a command must be UTF-8 text" in run.stderr


def test_listen_refuses_truncated_wavs_and_folders(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    mono = tmp_path / "mono.wav"
    write_wav(mono, np.zeros(1600, np.float32), 16_000)
    (tmp_path / "mono_cut.wav").write_bytes(mono.read_bytes()[:-1])
    stereo = tmp_path / "stereo.wav"
    with wave.open(str(stereo), "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(16_000)
        w.writeframes(bytes(6400))
    (tmp_path / "stereo_cut.wav").write_bytes(stereo.read_bytes()[:-2])
    (tmp_path / "x.wav").mkdir()
    for name, expected in [("mono_cut.wav", "is truncated: its audio data ends inside a sample frame (3199 bytes "
                                            "is not a whole number of 2-byte frames)"),
                           ("stereo_cut.wav", "is truncated: its audio data ends inside a sample frame (6398 bytes "
                                              "is not a whole number of 4-byte frames)"),
                           ("x.wav", "x.wav is not a WAV file but a folder")]:
        assert main(["listen", str(tmp_path / name)]) == 2
        err = capsys.readouterr().err
        assert expected in err and "Traceback" not in err, err


def test_listen(voice: TextToSpeech, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    wav = voice.to_wav("where is the television", tmp_path / "tv.wav")
    assert main(["listen", str(wav), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "television" in out["text"].lower() and out["engine"] == "whisper"
    assert main(["listen", str(tmp_path / "missing.wav")]) == 2
    assert "does not exist" in capsys.readouterr().err
