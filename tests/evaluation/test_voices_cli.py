"""``--voice`` / ``--voices`` reach the commander from ``semnav run``, ``semnav eval`` and ``semnav eval intent``."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import numpy as np
import pytest

from evaluation.report import TrialRecord
from evaluation.trials import _voice_fields
from orchestrator.cli import build_parser, main
from orchestrator.services import Services
from semnav.clock import SimClock
from skills import runtime


@pytest.mark.skipif(shutil.which("flite") is None, reason="flite is not installed (apt-get install flite)")
def test_run_voice_reaches_the_commander_and_the_record() -> None:
    args = build_parser().parse_args(["run", "trees/mission.yaml", "--voice", "flite:slt", "--say", "find a cup"])
    assert args.voice == ("flite:slt",)
    services = Services(clock=SimClock(0), rng=np.random.default_rng(0))
    runtime.prepare(args, services)
    utt = services.config["utterance"]
    assert utt.voice == "flite:slt" and utt.pitch is not None
    lo, hi = runtime.COMMANDER_PITCH
    assert lo <= utt.pitch <= hi
    fields = _voice_fields(services)
    assert fields == {"voice": "flite:slt", "rate_wpm": utt.rate_wpm, "pitch": utt.pitch}
    record = TrialRecord(seed=1, world="apartment", target_label="cup", command="find a cup", heard=None,
                         predicted_label=None, success=False, ne_m=None, spl=0.0, rt_s=None, path_length_m=0.0,
                         shortest_path_m=None, collisions=0, failure="speech", **fields)
    assert TrialRecord.from_json(record.to_json()).voice == "flite:slt"


def test_default_run_keeps_espeak_voices() -> None:
    args = build_parser().parse_args(["run", "trees/mission.yaml"])
    assert args.voice is None
    services = Services(clock=SimClock(0), rng=np.random.default_rng(0))
    runtime.prepare(args, services)
    assert _voice_fields(services)["voice"].startswith("espeak-ng:")
    assert services.config["utterance"].pitch is None


def test_eval_options_parse_and_refuse_bad_voices(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    parser = build_parser()
    assert parser.parse_args(["eval", "--voices", "en-us,flite:slt"]).voices == ("en-us", "flite:slt")
    assert parser.parse_args(["eval"]).voices is None
    got = parser.parse_args(["eval", "intent", "--speech", "4", "--voices", "festival:cmu_us_slt_arctic_hts"])
    assert got.voices == ("festival:cmu_us_slt_arctic_hts",) and got.speech == 4
    with pytest.raises(SystemExit):
        parser.parse_args(["eval", "--voices", "flite:bob"])
    assert "known voices: flite:kal" in capsys.readouterr().err
    monkeypatch.setenv("PATH", str(tmp_path))  # no engine is installed: refused before any model loads
    assert main(["eval", "intent", "--speech", "2", "--voices", "flite:slt"]) == 2
    assert "apt-get install flite" in capsys.readouterr().err
    assert main(["eval", "--trials", "1", "--voices", "festival:kal_diphone", "--out", str(tmp_path / "e")]) == 2
    assert "apt-get install festival festvox-kallpc16k" in capsys.readouterr().err
    assert not (tmp_path / "e").exists()


def test_voice_list_is_the_argparse_type() -> None:
    p = argparse.ArgumentParser()
    runtime.add_run_arguments(p)
    assert p.parse_args(["--voice", "flite:awb,en-gb"]).voice == ("flite:awb", "en-gb")
