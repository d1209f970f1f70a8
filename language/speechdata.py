"""Training commands as the speech recogniser hears them (``semnav train speech-data``).

The intent head is trained on text, but on the robot it reads what Whisper heard: "drop
the mace" for "drop the vase", "the daily" for "the telly". This module speaks commands of
the *training* templates (:data:`language.datagen.TRAIN_TEMPLATES`, never the held-out
ones) with espeak-ng in several voices, rates and pitches drawn from a seeded generator,
runs them through the speech-to-text engine and keeps the transcripts with the label of
the command that was spoken. ``semnav train intent`` adds them to the generated text.

The transcripts are stored as JSON lines (:data:`DEFAULT_SPOKEN_PATH`, committed), because
making them takes minutes of recognition; the file records the voices, the engine's
settings and the seed that made it, and :func:`make_spoken_set` remakes it.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from language.datagen import TRAIN_NEGATIVES, TRAIN_TEMPLATES, Example, generate
from semnav.errors import InputError

if TYPE_CHECKING:
    from language.stt import SpeechToText
    from language.tts import TextToSpeech

__all__ = [
    "TRAINING_VOICES",
    "DEFAULT_SPOKEN_PATH",
    "default_spoken_files",
    "spoken_path",
    "SpokenCommand",
    "make_spoken_set",
    "write_spoken",
    "read_spoken",
    "spoken_examples",
]

log = logging.getLogger(__name__)

TRAINING_VOICES: tuple[str, ...] = (
    "en-us", "en-gb", "en-us+f3", "en-gb-x-rp", "en-029", "en-us+m3", "en-gb+f2",
    "en-us+f2", "en-gb+m3", "en-gb-scotland", "en-us+m1",
)
"""espeak-ng voices the training commands are spoken in: the evaluation's seven and four more."""

DEFAULT_SPOKEN_PATH = Path(__file__).resolve().parent / "data" / "spoken_commands.jsonl"
"""Where ``semnav train speech-data`` writes by default (the first committed set, seed 0)."""


def spoken_path(seed: int) -> Path:
    """The committed file for the spoken set of ``seed``: ``spoken_commands.jsonl`` for seed 0,
    ``spoken_commands_seed{seed}.jsonl`` otherwise."""
    name = "spoken_commands.jsonl" if seed == 0 else f"spoken_commands_seed{seed}.jsonl"
    return DEFAULT_SPOKEN_PATH.parent / name


def default_spoken_files() -> list[Path]:
    """The committed transcript files ``semnav train intent`` reads by default.

    Every ``spoken_commands*.jsonl`` in ``language/data/`` (one per ``speech-data`` seed),
    in name order.
    """
    return sorted(DEFAULT_SPOKEN_PATH.parent.glob("spoken_commands*.jsonl"))


_SEED_OFFSET = 104_729  # keeps these draws apart from the text training set of the same seed
_MAX_LINES = 100_000


@dataclass(frozen=True)
class SpokenCommand:
    """A training command, how it was spoken, and what the recogniser made of it."""

    text: str
    label: str | None
    template: str
    voice: str
    rate_wpm: int
    pitch: int
    transcript: str

    def as_dict(self) -> dict[str, Any]:
        return {"text": self.text, "label": self.label, "template": self.template, "voice": self.voice,
                "rate_wpm": self.rate_wpm, "pitch": self.pitch, "transcript": self.transcript}


def make_spoken_set(
    stt: SpeechToText,
    tts: TextToSpeech,
    seed: int = 0,
    per_class: int = 25,
    negatives: int = 250,
    *,
    voices: Sequence[str] = TRAINING_VOICES,
    rates_wpm: tuple[int, int] = (120, 200),
    pitches: tuple[int, int] = (30, 70),
    limit: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[SpokenCommand]:
    """Speak ``per_class`` training commands per COCO class and ``negatives`` without an object.

    The commands have no simulated typos (the recogniser makes the real errors). Voice,
    rate and pitch of every command are drawn before any audio is made, so the same seed
    gives the same list whatever the engine; ``limit`` speaks only the first commands of it.
    """
    rng = np.random.default_rng(seed + _SEED_OFFSET)
    examples = generate(TRAIN_TEMPLATES, TRAIN_NEGATIVES, per_class, negatives, rng, speech_noise=0.0)
    plan = [(voices[int(rng.integers(len(voices)))], int(rng.integers(rates_wpm[0], rates_wpm[1] + 1)),
             int(rng.integers(pitches[0], pitches[1] + 1))) for _ in examples]
    if limit is not None:
        examples, plan = examples[:limit], plan[:limit]
    out = []
    for i, (ex, (voice, rate, pitch)) in enumerate(zip(examples, plan, strict=True)):
        audio, sr = tts.synthesize(ex.text, voice=voice, rate_wpm=rate, pitch=pitch)
        heard = stt.transcribe(audio, sr)
        out.append(SpokenCommand(ex.text, ex.label, ex.template, voice, rate, pitch, heard.text))
        if progress:
            progress(i + 1, len(examples))
    return out


def write_spoken(path: Path, commands: Sequence[SpokenCommand], header: dict[str, Any]) -> None:
    """Write ``commands`` as JSON lines after one header line (how they were made)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", encoding="utf-8") as f:
        f.write(json.dumps({"header": header}) + "\n")
        for c in commands:
            f.write(json.dumps(c.as_dict()) + "\n")


def read_spoken(path: Path) -> tuple[dict[str, Any], list[SpokenCommand]]:
    """(header, commands) of a file written by :func:`write_spoken`.

    Raises:
        InputError: the file is missing or a line is not a spoken command (the message
            names the line).
    """
    if not path.is_file():
        raise InputError(f"the spoken training commands {path} do not exist; make them with: "
                         "semnav train speech-data")
    header: dict[str, Any] = {}
    commands = []
    with path.open(encoding="utf-8") as f:
        for n, line in enumerate(f, 1):
            if n > _MAX_LINES:
                raise InputError(f"{path} has more than {_MAX_LINES} lines")
            try:
                row = json.loads(line)
                if n == 1 and "header" in row:
                    header = dict(row["header"])
                    continue
                commands.append(SpokenCommand(str(row["text"]), row["label"], str(row["template"]),
                                              str(row["voice"]), int(row["rate_wpm"]), int(row["pitch"]),
                                              str(row["transcript"])))
            except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
                raise InputError(f"{path}, line {n}: not a spoken command ({type(exc).__name__}: {exc})") from None
    return header, commands


def spoken_examples(commands: Sequence[SpokenCommand]) -> list[Example]:
    """The transcripts as training examples, labelled with what was spoken (empty ones dropped)."""
    return [Example(c.transcript, c.label, "spoken:" + c.template) for c in commands if c.transcript.strip()]
