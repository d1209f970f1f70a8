"""Speech-to-text: whisper transcribes speech synthesized here; bad audio gets a clear error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from language.stt import Endpointer, create_stt, prepare_audio
from language.tts import TextToSpeech, read_wav
from semnav.errors import ConfigError, DriverError, InputError


@pytest.fixture(scope="module")
def fridge_wav(voice: TextToSpeech, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("stt") / "fridge.wav"
    return voice.to_wav("Hi robot, please take me to the refrigerator.", path, voice="en-us", rate_wpm=150)


def test_transcribes_a_synthesized_wav(whisper, classifier, fridge_wav: Path) -> None:
    audio, rate = read_wav(fridge_wav)
    assert rate == 22050  # resampled to 16 kHz inside
    heard = whisper.transcribe(audio, rate)
    assert "refrigerator" in heard.text.lower()
    assert "robot" in heard.text.lower()
    assert 0.3 < heard.confidence <= 1.0
    assert heard.language == "en"
    assert heard.audio_s == pytest.approx(audio.size / rate, abs=0.01)
    assert heard.decode_s > 0 and heard.segments
    assert classifier.classify(heard.text).label == "refrigerator"
    again = whisper.transcribe(audio, rate)
    assert again.text == heard.text  # temperature 0: the same audio gives the same words


def test_both_windows_and_alternatives(whisper, fridge_wav: Path) -> None:
    from language.stt import WhisperSpeechToText

    audio, rate = read_wav(fridge_wav)
    assert whisper.window == "speech"
    full = WhisperSpeechToText(window="full", model_path=whisper.model_path)
    heard_full = full.transcribe(audio, rate)
    assert "refrigerator" in heard_full.text.lower()
    assert heard_full.alternatives == ((heard_full.text, heard_full.confidence),)
    several = WhisperSpeechToText(alternatives=3, model_path=whisper.model_path)
    heard = several.transcribe(audio, rate)
    assert heard.alternatives[0] == (heard.text, heard.confidence)
    assert 1 <= len(heard.alternatives) <= 3
    assert all(0.0 < c <= 1.0 for _, c in heard.alternatives)
    assert heard.alternatives[0][1] >= max(c for _, c in heard.alternatives[1:]) - 1e-6 if len(heard.alternatives) > 1 \
        else True
    assert heard.as_dict()["alternatives"][0][0] == heard.text


def test_speech_window_does_not_repeat_a_short_command(whisper, voice: TextToSpeech) -> None:
    audio, rate = voice.synthesize("drop the vase", voice="en-us", rate_wpm=170)
    heard = whisper.transcribe(audio, rate)
    assert 2 <= len(heard.text.split()) <= 5  # the speech only, not "drop the vase, drop the vase, ..."


@pytest.mark.parametrize(
    ("options", "message"),
    [({"window": "half"}, "unknown whisper window 'half'"), ({"tail_s": -1.0}, "tail_s must be between"),
     ({"alternatives": 6}, "alternatives must be between 1 and beam_size \\(5\\)"),
     ({"beam_size": 0}, "beam_size must be at least 1"), ({"end_pad_s": 3.0}, "end_pad_s must be between 0 and 2")],
)
def test_bad_whisper_options(options: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        create_stt("whisper", **options)


def test_silence_gives_no_words(whisper) -> None:
    heard = whisper.transcribe(np.zeros(16000, dtype=np.float32), 16000)
    assert heard.text == ""
    assert heard.confidence == 0.0


@pytest.mark.parametrize(
    ("audio", "rate", "message"),
    [
        (np.zeros(0, dtype=np.float32), 16000, "audio is empty"),
        (np.zeros(1600, dtype=np.int16), 16000, "must be float32.*divide int16"),
        (np.zeros(1600, dtype=np.float64), 16000, "must be float32"),
        (np.zeros(16000 * 31, dtype=np.float32), 16000, "31.0 s long; at most 30.0 s"),
        (np.full(1600, np.nan, dtype=np.float32), 16000, "NaN or infinite"),
        (np.zeros((1600, 2), dtype=np.float32), 16000, "must be mono"),
        (np.zeros(1600, dtype=np.float32), 100, "sample rate must be between"),
        (np.zeros(1600, dtype=np.float32), 16000.0, "integer number of Hz"),
        ([0.0, 0.1], 16000, "numpy array"),
    ],
)
def test_bad_audio(whisper, audio, rate, message: str) -> None:
    with pytest.raises(InputError, match=message):
        whisper.transcribe(audio, rate)


def test_resampling() -> None:
    tone = np.sin(2 * np.pi * 440 * np.arange(44100) / 44100).astype(np.float32)
    out = prepare_audio(tone, 44100)
    assert out.dtype == np.float32 and out.size == 16000
    spectrum = np.abs(np.fft.rfft(out))
    assert abs(np.argmax(spectrum) - 440) <= 1  # 1 Hz bins: the tone is still at 440 Hz


def test_engine_registry() -> None:
    with pytest.raises(ConfigError, match="unknown speech-to-text engine 'vosk' \\(known: google, whisper\\)"):
        create_stt("vosk")
    with pytest.raises(ConfigError, match="bad option for the 'whisper'"):
        create_stt("whisper", colour="blue")


def test_google_without_its_package_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "google.cloud.speech", None)  # as if google-cloud-speech were absent
    if "google.cloud" in sys.modules:  # an earlier import left the module as an attribute of its package
        monkeypatch.delattr(sys.modules["google.cloud"], "speech", raising=False)
    with pytest.raises(DriverError, match=r"google-cloud-speech.*semnav\[cloud\]"):
        create_stt("google")


@pytest.mark.parametrize("vad", ["silero", "energy"])
def test_endpointer_finds_the_end_of_speech(voice: TextToSpeech, vad: str) -> None:
    speech, rate = voice.synthesize("go to the couch", voice="en-gb", rate_wpm=170)
    lead, tail = np.zeros(rate // 2, np.float32), np.zeros(2 * rate, np.float32)
    stream = np.concatenate([lead, speech, tail])
    ep = Endpointer(rate, vad=vad)
    chunk = rate // 50  # 20 ms chunks, as a microphone delivers them
    ended_at = None
    for start in range(0, stream.size, chunk):
        if ep.feed(stream[start:start + chunk]):
            ended_at = (start + chunk) / rate
            break
    assert ended_at is not None and ep.speech_started
    voiced = np.flatnonzero(np.abs(speech) > 0.01)
    speech_end_s = (lead.size + voiced[-1]) / rate
    assert speech_end_s < ended_at < speech_end_s + 0.8
    utterance = ep.utterance()
    assert utterance.dtype == np.float32
    assert (voiced[-1] - voiced[0]) / rate < utterance.size / 16000 < speech.size / rate + 0.6
    ep.reset()
    assert not ep.feed(np.zeros(chunk, np.float32)) and not ep.speech_started


def test_endpointer_ignores_silence_and_rejects_bad_chunks() -> None:
    ep = Endpointer(16000, vad="energy")
    for _ in range(100):
        assert not ep.feed(np.zeros(320, np.float32))
    assert ep.utterance().size == 0
    with pytest.raises(InputError, match="1-D float32"):
        ep.feed(np.zeros(320, np.int16))
    with pytest.raises(ConfigError, match="unknown voice activity detector"):
        Endpointer(16000, vad="webrtc")


def test_streaming_recognizer_drops_a_guess_when_speech_resumes(whisper, voice: TextToSpeech) -> None:
    from language.stt import StreamingRecognizer

    first, rate = voice.synthesize("take me to the", voice="en-us", rate_wpm=160)
    second, _ = voice.synthesize("refrigerator", voice="en-us", rate_wpm=160)
    trim = lambda a: a[: np.flatnonzero(np.abs(a) > 0.01)[-1] + 1]  # noqa: E731
    pause = np.zeros(int(0.3 * rate), np.float32)  # longer than the guess delay, shorter than the end
    stream = np.concatenate([np.zeros(rate // 4, np.float32), trim(first), pause, second,
                             np.zeros(rate, np.float32)])
    rec = StreamingRecognizer(whisper, Endpointer(rate, min_silence_ms=400.0), speculate_after_ms=150.0)
    chunk = rate // 50
    future = None
    for start in range(0, stream.size, chunk):
        future = rec.submit(stream[start:start + chunk])  # never waits for the recogniser
        if future is not None:
            break
    assert future is not None
    heard = future.result(timeout=60)
    rec.close()
    assert "refrigerator" in heard.text.lower() and "take me" in heard.text.lower()
    assert rec.speculations >= 2  # one guess during the pause (dropped), one at the end
    with pytest.raises(ConfigError, match="must be below the endpointer's min_silence_ms"):
        StreamingRecognizer(whisper, Endpointer(rate, min_silence_ms=100.0), speculate_after_ms=150.0)


class _Gated:
    """The real whisper engine behind a gate: the first ``hold`` calls wait for ``gate`` (so the
    order of guesses is fixed whatever the machine's speed); counts the recognitions run."""

    def __init__(self, engine, hold: int) -> None:
        import threading

        self.engine, self.hold = engine, hold
        self.gate = threading.Event()
        self.calls = 0
        self.type_name = engine.type_name

    def transcribe(self, audio: np.ndarray, rate: int):
        self.calls += 1
        if self.calls <= self.hold:
            assert self.gate.wait(timeout=60)
        return self.engine.transcribe(audio, rate)


def _phrases_with_pauses(voice: TextToSpeech, phrases: list[str]) -> tuple[np.ndarray, int]:
    parts = [voice.synthesize(p, voice="en-us", rate_wpm=160) for p in phrases]
    rate = parts[0][1]
    pause = np.zeros(int(0.3 * rate), np.float32)  # longer than the guess delay, shorter than the end
    trim = lambda a: a[: np.flatnonzero(np.abs(a) > 0.01)[-1] + 1]  # noqa: E731
    pieces = [np.zeros(rate // 4, np.float32)]
    for audio, _ in parts:
        pieces += [trim(audio), pause]
    return np.concatenate(pieces + [np.zeros(rate, np.float32)]), rate


def _stream_until_answer(rec, stream, rate):
    """Feed ``stream`` in 20 ms chunks until the recogniser hands back its answer's future."""
    chunk = rate // 50
    for start in range(0, stream.size, chunk):
        future = rec.submit(stream[start:start + chunk])
        if future is not None:
            return future
    return None


def test_a_stale_guess_that_has_not_started_is_never_run(whisper, voice: TextToSpeech) -> None:
    from language.stt import StreamingRecognizer

    stream, rate = _phrases_with_pauses(voice, ["take me", "to the", "refrigerator"])
    engine = _Gated(whisper, hold=1)  # the first guess runs until the test lets it go
    rec = StreamingRecognizer(engine, Endpointer(rate, min_silence_ms=400.0), speculate_after_ms=150.0, workers=1)
    future = _stream_until_answer(rec, stream, rate)
    assert future is not None and rec.speculations == 3 and rec.dropped == 2
    assert rec.cancelled == 1  # the second guess waited behind the first and was dropped before it ran
    engine.gate.set()
    heard = future.result(timeout=60)
    rec.close()
    assert engine.calls == 2  # the first (dropped while running) and the last
    assert "refrigerator" in heard.text.lower()


def test_with_two_workers_the_answer_does_not_wait_for_a_dropped_guess(whisper, voice: TextToSpeech) -> None:
    from language.stt import StreamingRecognizer

    stream, rate = _phrases_with_pauses(voice, ["take me to the", "refrigerator"])
    engine = _Gated(whisper, hold=1)
    rec = StreamingRecognizer(engine, Endpointer(rate, min_silence_ms=400.0), speculate_after_ms=150.0, workers=2)
    future = _stream_until_answer(rec, stream, rate)
    assert future is not None and rec.dropped == 1 and rec.cancelled == 0
    heard = future.result(timeout=60)  # while the dropped first guess is still held at the gate
    assert not engine.gate.is_set() and "refrigerator" in heard.text.lower()
    engine.gate.set()
    rec.close()
    with pytest.raises(ConfigError, match="workers must be between 1 and 8"):
        StreamingRecognizer(whisper, Endpointer(rate), workers=0)


def test_a_quiet_pause_starts_the_guess_early_a_noisy_one_does_not(whisper, voice: TextToSpeech) -> None:
    from language.stt import StreamingRecognizer

    speech, rate = voice.synthesize("take me to the refrigerator", voice="en-us", rate_wpm=160)
    speech = speech[: np.flatnonzero(np.abs(speech) > 0.01)[-1] + 1]
    rng = np.random.default_rng(0)
    room = 0.002  # RMS of the room's noise before the speech (about -54 dBFS)
    started = {}
    for after in (room, 5 * room):  # as quiet as the room after the speech, and five times louder
        stream = np.concatenate([room * rng.standard_normal(rate // 2), speech,
                                 after * rng.standard_normal(2 * rate)]).astype(np.float32)
        ep = Endpointer(rate)
        rec = StreamingRecognizer(whisper, ep, quiet_after_ms=32.0)
        chunk, silence_at_start = rate // 50, None
        for start in range(0, stream.size, chunk):
            before = rec.speculations
            future = rec.submit(stream[start:start + chunk])
            if rec.speculations > before:
                silence_at_start = ep.silence_ms
            if future is not None:
                break
        assert future is not None and "refrigerator" in future.result(timeout=60).text.lower()
        rec.close()
        assert ep.noise_rms == pytest.approx(room, rel=0.3)  # resampled to 16 kHz: a little lower
        started[after] = (silence_at_start, rec.quiet_starts)
    assert started[room][0] == pytest.approx(32.0) and started[room][1] >= 1  # the last guess started early
    assert started[5 * room][0] == pytest.approx(64.0)  # noise after the speech: the last one after the usual 64 ms
    with pytest.raises(ConfigError, match="quiet_after_ms .* must be above 0 and at most speculate_after_ms"):
        StreamingRecognizer(whisper, Endpointer(rate), quiet_after_ms=80.0)
    with pytest.raises(ConfigError, match="quiet_ratio must be at least 1"):
        StreamingRecognizer(whisper, Endpointer(rate), quiet_after_ms=32.0, quiet_ratio=0.5)
