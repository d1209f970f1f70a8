"""Speech synthesis by ``engine:voice`` name: espeak-ng, flite and festival."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import numpy as np
import pytest

from language.tts import TextToSpeech
from language.voices import (
    ENGINES,
    KNOWN_VOICES,
    Voice,
    check_voice,
    parse_voice,
    parse_voices,
    render,
    synthesize,
    voice_list,
)
from semnav.errors import DriverError, InputError

SENTENCE = "take me to the refrigerator"
EVERY_ENGINE = ("espeak-ng:en-us+f2", *KNOWN_VOICES)


def _needs(spec: str) -> None:
    v = parse_voice(spec)
    engine = ENGINES[v.engine]
    # .ci/setup installs every engine: a missing one is a setup fault, not a reason to skip
    assert shutil.which(engine.program) is not None, (
        f"{engine.program} is not installed: apt-get install {engine.package_of(v.name)} (.ci/setup does)")


def _voiced_s(audio: np.ndarray, rate: int = 16_000) -> float:
    """Seconds of 10 ms frames louder than 5 % of the loudest (the speech, not the padding)."""
    n = rate // 100
    frames = audio[: len(audio) // n * n].reshape(-1, n)
    rms = np.sqrt(np.mean(frames.astype(np.float64) ** 2, axis=1))
    return float(np.sum(rms > 0.05 * rms.max()) / 100)


@pytest.mark.parametrize("spec", EVERY_ENGINE)
def test_every_voice_speaks_a_sentence_at_16_khz(spec: str) -> None:
    _needs(spec)
    audio = synthesize(SENTENCE, spec, rate_wpm=160, pitch=50)
    assert audio.dtype == np.float32 and audio.ndim == 1
    assert 0.8 < len(audio) / 16_000 < 6.0
    assert 0.05 < float(np.abs(audio).max()) <= 1.0
    assert 0.5 < _voiced_s(audio) < 4.0  # speech, not silence or a click
    assert np.array_equal(audio, synthesize(SENTENCE, spec, rate_wpm=160, pitch=50))  # deterministic


@pytest.mark.parametrize("spec", ["espeak-ng:en-us", "flite:slt", "festival:cmu_us_slt_arctic_hts",
                                  "festival:kal_diphone"])
def test_rate_changes_the_length(spec: str) -> None:
    _needs(spec)
    slow, fast = synthesize(SENTENCE, spec, rate_wpm=120), synthesize(SENTENCE, spec, rate_wpm=240)
    assert _voiced_s(fast) < 0.8 * _voiced_s(slow)


@pytest.mark.parametrize("spec", ["espeak-ng:en-us", "flite:slt", "flite:kal", "festival:kal_diphone"])
def test_pitch_changes_the_sound(spec: str) -> None:
    _needs(spec)
    low, high = synthesize(SENTENCE, spec, 160, 35), synthesize(SENTENCE, spec, 160, 65)
    assert not np.array_equal(low, high)


def test_a_bare_name_is_espeak_ng_as_before() -> None:
    _needs("en-us")
    assert parse_voice("en-gb+f3") == Voice("espeak-ng", "en-gb+f3")
    assert np.array_equal(synthesize(SENTENCE, "en-gb+f3", 150), synthesize(SENTENCE, "espeak-ng:en-gb+f3", 150))
    audio, rate = render(SENTENCE, "en-us", 160, 50)
    native, native_rate = TextToSpeech(speak_aloud=False).synthesize(SENTENCE, "en-us", 160, 50)
    assert rate == native_rate == 22050 and np.array_equal(audio, native)  # TextToSpeech renders through it


def test_name_parsing() -> None:
    assert parse_voice("flite:slt").spec == "flite:slt"
    assert parse_voice(" festival:cmu_us_slt_arctic_hts ") == Voice("festival", "cmu_us_slt_arctic_hts")
    assert str(parse_voice("en-us")) == "espeak-ng:en-us"
    assert parse_voices("en-us, flite:awb,festival:kal_diphone") == ("en-us", "flite:awb", "festival:kal_diphone")
    with pytest.raises(InputError, match="unknown speech engine 'mbrola'.*espeak-ng, flite, festival"):
        parse_voice("mbrola:us1")
    with pytest.raises(InputError, match="unknown flite voice 'joe'.*known voices: flite:kal, flite:kal16, "
                                         "flite:awb, flite:rms, flite:slt"):
        parse_voice("flite:joe")
    with pytest.raises(InputError, match="festival:cmu_us_slt_arctic_hts"):
        parse_voice("festival:slt")
    with pytest.raises(InputError, match="non-empty"):
        parse_voice("")
    with pytest.raises(InputError, match="unknown espeak-ng voice"):
        parse_voice("--help")
    with pytest.raises(InputError, match="comma-separated"):
        parse_voices("en-us,,flite:slt")
    with pytest.raises(argparse.ArgumentTypeError, match="unknown flite voice"):
        voice_list("flite:nobody")


def test_bad_requests() -> None:
    with pytest.raises(InputError, match="limit is 1000"):
        synthesize("a" * 1001, "flite:slt")
    with pytest.raises(InputError, match="rate_wpm must be between"):
        synthesize("hello", "flite:slt", rate_wpm=10)
    with pytest.raises(InputError, match="pitch must be between 0 and 99"):
        synthesize("hello", "flite:slt", pitch=120)


@pytest.mark.parametrize(("spec", "package"), [("flite:slt", "apt-get install flite"),
                                                ("festival:cmu_us_slt_arctic_hts",
                                                 "apt-get install festival festvox-us-slt-hts"),
                                                ("festival:kal_diphone", "apt-get install festival festvox-kallpc16k"),
                                                ("en-us", "apt-get install espeak-ng")])
def test_a_missing_engine_names_its_debian_package(spec: str, package: str, tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))  # no program is found
    with pytest.raises(DriverError, match=f"not installed; install it with: {package}$"):
        check_voice(spec)
    with pytest.raises(DriverError, match=package):
        synthesize("hello", spec)
