"""The commander speaks in any :mod:`language.voices` voice; the default is espeak-ng's, as before."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from semnav.clock import NS_PER_S
from semnav.errors import InputError
from sim.audio import SimMicrophone
from sim.commander import VOICES, Commander


def test_default_voices_draw_no_pitch() -> None:
    commander = Commander(SimMicrophone(np.random.default_rng(0)), np.random.default_rng(1))
    utt = commander.say("take me to the sink", 0)
    assert utt.voice in VOICES and utt.pitch is None


@pytest.mark.skipif(shutil.which("flite") is None, reason="flite is not installed (apt-get install flite)")
def test_flite_voice_with_pitch_reaches_the_microphone() -> None:
    mic = SimMicrophone(np.random.default_rng(0), noise_rms=0.0)
    mic.advance(0)
    commander = Commander(mic, np.random.default_rng(2), voices=("flite:slt",), pitch=(35, 65))
    utt = commander.say("take me to the sink", 0)
    assert utt.voice == "flite:slt" and utt.pitch is not None and 35 <= utt.pitch <= 65
    assert 0.5 < (utt.voiced_s or 0.0) <= utt.duration_s
    mic.advance(round((utt.duration_s + 0.1) * NS_PER_S))
    assert np.abs(mic.read()).max() > 0.1  # the sentence is in the 16 kHz stream


def test_unknown_voice_fails_at_construction() -> None:
    with pytest.raises(InputError, match="known voices: flite:kal"):
        Commander(SimMicrophone(np.random.default_rng(0)), np.random.default_rng(1), voices=("en-us", "flite:bob"))
    with pytest.raises(InputError, match="at least one voice"):
        Commander(SimMicrophone(np.random.default_rng(0)), np.random.default_rng(1), voices=())
