"""Acoustic rescoring of the object slot: ask whisper which known object the speaker said.

Whisper's beam search keeps its most likely transcript, and for a badly heard object word
that is often a word that names nothing ("drop the maze" for "drop the vase") or another
object ("work" for "book"). Rescoring keeps the words around the object and asks the same
model, reading the same encoded audio, how likely the transcript is with each of a few of
the robot's own object phrases in the object's place (forced decoding,
:meth:`language.stt.Acoustics.token_logprobs`). When the best of those is nearly as likely
as what the beam heard, the transcript with it is classified instead.

The steps (:meth:`SlotRescorer.rescore`):

1. classify the recogniser's reading(s) as usual; a confident label whose phrase is in the
   transcript is kept as it is (no rescoring, no cost);
2. find the *slots* of the best transcript: runs of one to three words that are not
   command words (:func:`command_words`, made from the training templates only);
3. candidates for each slot: the object phrases nearest to it in espeak-ng phonemes
   (:class:`Phonemizer`) and, for each of the classifier's top labels, that label's phrase
   nearest to it;
4. score the heard transcript and every candidate transcript with the decoder; the best
   candidate replaces the heard one when its log-probability is at most ``margin`` below
   it; the new transcript is classified by the normal classifier, and its label is taken
   when it names an object.

A command that names nothing stays "not understood" unless a known object phrase fits its
audio nearly as well as what was heard; ``margin`` was chosen on spoken *training*
commands with that false-label rate in view (docs/language.md).
"""

from __future__ import annotations

import logging
import re
import shutil
import subprocess
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING, Any

from language.vocabulary import OBJECT_WORDS
from semnav.errors import ConfigError, InputError, MissingDependencyError

if TYPE_CHECKING:
    from language.intent import IntentClassifier, IntentResult
    from language.stt import Transcript

__all__ = [
    "Slot",
    "Rescored",
    "SlotRescorer",
    "Phonemizer",
    "command_words",
    "object_openers",
    "find_slots",
    "phoneme_distance",
    "SCOPES",
]

log = logging.getLogger(__name__)

SCOPES = ("whole", "slot")
"""What a candidate's score sums: the log-probabilities of all its tokens, or of the tokens
that differ from the heard transcript only."""

_WORD = re.compile(r"[A-Za-z0-9']+")


@lru_cache(maxsize=1)
def command_words() -> frozenset[str]:
    """The words of the training templates and their dressing (greetings, politeness, fillers,
    determiners), lower case: the words around an object, never the object.

    Made from :data:`language.datagen.TRAIN_TEMPLATES` and the generator's dressing words
    only (no evaluation template, no negative command, no object, thing or room word), so
    that what it leaves as slots was never tuned on the evaluation sets.
    """
    from language import datagen

    texts = [*datagen.TRAIN_TEMPLATES, *datagen._GREETINGS, *datagen._POLITE_PREFIX, *datagen._POLITE_SUFFIX,
             *datagen._FILLERS, *datagen._DETERMINERS]
    words = {w.lower() for t in texts for w in _WORD.findall(re.sub(r"\{[a-z0-9]+\}", " ", t))}
    return frozenset(words | {"robot"})


@lru_cache(maxsize=1)
def object_openers() -> frozenset[str]:
    """Words the training templates put right before the object: their determiners and
    ``the``/``my``/``a``/... (lower case). Templates where the object opens the command
    or follows "robot," add none."""
    from language import datagen

    words: set[str] = set()
    for template in datagen.TRAIN_TEMPLATES:
        before = template.split("{obj}", 1)[0].split()
        if not before or before[-1].strip(",").lower() == "robot":
            continue
        if before[-1] == "{det}":
            words.update(d.lower() for d in datagen._DETERMINERS)
        else:
            words.add(before[-1].lower())
    return frozenset(words)


@dataclass(frozen=True)
class Slot:
    """Words of a transcript that may be the object: ``text[start:end]``."""

    start: int
    end: int
    words: tuple[str, ...]
    opened: bool = False
    """The word before it is one the templates put before an object (:func:`object_openers`),
    or the slot is the whole transcript."""

    @property
    def phrase(self) -> str:
        return " ".join(self.words)


def find_slots(text: str, max_words: int = 3, commands: frozenset[str] | None = None) -> list[Slot]:
    """The runs of 1 to ``max_words`` consecutive words of ``text`` that are not command words.

    Longer runs are not slots (a garbled sentence, not a misheard object). ``opened`` says
    whether a determiner-like word (:func:`object_openers`) comes right before. Words are
    compared in lower case; the spans index ``text`` itself, so a replacement keeps the
    rest of it (case, punctuation) as it was.
    """
    if not isinstance(text, str):
        raise InputError(f"a transcript must be text (str), got {type(text).__name__}")
    if max_words < 1:
        raise ConfigError(f"max_words must be at least 1, got {max_words}")
    known = command_words() if commands is None else commands
    openers = object_openers()
    matches = list(_WORD.finditer(text))
    slots: list[Slot] = []
    run: list[int] = []
    for k, m in enumerate([*matches, None]):
        if m is not None and m.group().lower() not in known:
            run.append(k)
            continue
        if run and len(run) <= max_words:
            first = run[0]
            opened = (first > 0 and matches[first - 1].group().lower() in openers) or len(run) == len(matches)
            slots.append(Slot(matches[first].start(), matches[run[-1]].end(),
                              tuple(matches[j].group().lower() for j in run), opened))
        run = []
    return slots


def phoneme_distance(a: str, b: str) -> float:
    """Edit distance between two phoneme strings over the longer one's length (0 same, 1 unlike)."""
    if not a and not b:
        return 0.0
    row = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        prev, row[0] = row[0], i
        for j, cb in enumerate(b, 1):
            prev, row[j] = row[j], min(row[j] + 1, row[j - 1] + 1, prev + (ca != cb))
    return row[len(b)] / max(len(a), len(b))


class Phonemizer:
    """Phonemes of English phrases from espeak-ng (``espeak-ng -q -x``), cached.

    Stress and syllable marks are dropped, so "vase" is ``veIs`` and "maze" ``meIz``.

    Args:
        voice: the espeak-ng voice whose pronunciation is used.
        executable: the espeak-ng program; None: found on the PATH.

    Raises:
        MissingDependencyError: espeak-ng is not installed.
    """

    def __init__(self, voice: str = "en-us", executable: str | None = None) -> None:
        exe = executable or shutil.which("espeak-ng")
        if exe is None:
            raise MissingDependencyError("espeak-ng", purpose="phonemes for rescoring the object slot "
                                         "(Debian: apt install espeak-ng)")
        self.executable = exe
        self.voice = voice
        self._cache: dict[str, str] = {}

    def __call__(self, phrases: Sequence[str]) -> list[str]:
        """The phonemes of each phrase (one espeak-ng run for those not seen before)."""
        todo = list(dict.fromkeys(p for p in phrases if p not in self._cache))
        if todo:
            lines = [re.sub(r"[^a-z0-9' ]+", " ", p.lower()).strip() or "_" for p in todo]
            try:
                out = subprocess.run([self.executable, "-q", "-x", "-v", self.voice], input="\n".join(lines) + "\n",
                                     capture_output=True, text=True, timeout=10.0, check=True).stdout
            except (OSError, subprocess.SubprocessError) as exc:
                raise MissingDependencyError("espeak-ng", purpose=f"phonemes for rescoring ({exc})") from None
            got = [ln.strip() for ln in out.splitlines() if ln.strip()]
            if len(got) != len(todo):  # espeak-ng joined or split lines: ask for each phrase alone
                got = [self._one(line) for line in lines]
            for phrase, ph in zip(todo, got, strict=True):
                self._cache[phrase] = re.sub(r"[',_%=\s-]", "", ph)
        return [self._cache[p] for p in phrases]

    def _one(self, line: str) -> str:
        return subprocess.run([self.executable, "-q", "-x", "-v", self.voice, line], capture_output=True,
                              text=True, timeout=10.0, check=True).stdout.strip()


def _names(text: str, label: str) -> bool:
    """``text`` holds one of ``label``'s phrases as whole words."""
    padded = " " + " ".join(w.lower() for w in _WORD.findall(text)) + " "
    return any(" " + p + " " in padded for p in OBJECT_WORDS[label])


@dataclass(frozen=True)
class Rescored:
    """What rescoring made of one utterance.

    Attributes:
        result: the intent to act on (the classifier's, on the rescored transcript when it
            was changed).
        base: the classifier's answer before rescoring (the readings' most confident).
        text: the transcript that was classified last (the rescored one when changed).
        changed: the object slot was replaced and the new transcript's label taken.
        reason: why: ``confident`` (kept, no rescoring), ``no slot``, ``heard best`` (no
            candidate within the margin), ``replaced``, ``replacement names nothing``,
            ``no acoustics`` (the engine keeps none: nothing to rescore with).
        slot: the words replaced (or that would have been), None when none was tried.
        replacement: the object phrase put in their place.
        deficit: log-probability of the heard transcript minus that of the best candidate.
        candidates: transcripts scored (the heard one included).
        cost_s: seconds spent rescoring (classification of the readings not counted).
    """

    result: IntentResult
    text: str
    changed: bool
    reason: str
    base: IntentResult | None = None
    slot: str | None = None
    replacement: str | None = None
    deficit: float | None = None
    candidates: int = 0
    cost_s: float = 0.0

    def label_at(self, margin: float, confident: float) -> str | None:
        """The label a rescorer with this ``margin`` and ``confident`` would have given.

        Exact for a result made with a larger margin and a ``confident`` of 1 (so that every
        slot was tried): the sweep of ``semnav eval rescore``.
        """
        base = self.base or self.result
        if base.label is not None and base.probability >= confident and _names(base.text, base.label):
            return base.label
        if self.changed and self.deficit is not None and self.deficit <= margin:
            return self.result.label
        return base.label

    def as_dict(self) -> dict[str, Any]:
        return {"label": self.result.label, "probability": round(self.result.probability, 4), "text": self.text,
                "changed": self.changed, "reason": self.reason, "slot": self.slot, "replacement": self.replacement,
                "deficit": None if self.deficit is None else round(self.deficit, 3), "candidates": self.candidates,
                "cost_ms": round(1000 * self.cost_s, 1)}


@dataclass
class SlotRescorer:
    """Rescore the object slot of whisper's transcript among the robot's object phrases.

    Args:
        classifier: the intent classifier (it reads every transcript).
        margin: the most a candidate's log-probability (natural log, summed as ``scope``
            says) may be below the heard transcript's and still replace it. 2 nats: on 900
            new spoken training commands (``semnav eval rescore``) margins 2, 4 and 5 scored
            alike and 2 broke least (docs/language.md).
        confident: a label at least this probable whose phrase is in the transcript is kept
            without rescoring (0.99 scored best on those commands).
        per_slot: object phrases nearest in phonemes tried in each slot.
        top_labels: the classifier's best labels (over the readings) whose nearest phrase is
            tried in each slot as well.
        max_slots: slots tried, nearest to an object phrase first.
        max_texts: transcripts scored at most (the heard one included).
        scope: ``whole`` (all tokens of the text) or ``slot`` (only those that differ).
        full_window: score against whisper's whole 30 s window, not the speech alone
            (:meth:`language.stt.Acoustics.token_logprobs`).
        opened_only: try only slots right after a determiner-like word (``Slot.opened``):
            "Herobot" at the start of "Herobot, drive to ..." is a misheard greeting.
        keep_known: never replace a slot that is (or holds) an object phrase already (off:
            on the development commands it lost the few beam errors among known phrases).
        keep_things: never replace a slot that holds a word of a thing or room the robot knows
            is no COCO object (:data:`language.vocabulary.OTHER_THINGS`, ``PLACES``): "towel"
            was heard, not a misheard "table".
        phonemizer: phonemes of phrases (default :class:`Phonemizer`).
        timer: monotonic seconds for ``cost_s``.
    """

    classifier: IntentClassifier
    margin: float = 2.0
    confident: float = 0.99
    per_slot: int = 4
    top_labels: int = 3
    max_slots: int = 3
    max_texts: int = 16
    scope: str = "whole"
    full_window: bool = False
    opened_only: bool = True
    keep_known: bool = False
    keep_things: bool = True
    phonemizer: Callable[[Sequence[str]], list[str]] | None = None
    timer: Callable[[], float] = time.perf_counter
    _phrases: list[tuple[str, str]] = field(init=False, repr=False)
    _phrase_phonemes: list[str] = field(init=False, repr=False)
    _matcher: Any = field(init=False, repr=False)
    _things: frozenset[str] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.scope not in SCOPES:
            raise ConfigError(f"unknown rescoring scope '{self.scope}' (known: {', '.join(SCOPES)})")
        if not self.margin >= 0.0:
            raise ConfigError(f"margin must be at least 0, got {self.margin}")
        if not 0.0 <= self.confident <= 1.0:
            raise ConfigError(f"confident must be between 0 and 1, got {self.confident}")
        if min(self.per_slot, self.max_slots) < 1 or self.top_labels < 0 or self.max_texts < 2:
            raise ConfigError("per_slot and max_slots must be at least 1, top_labels at least 0, max_texts at least 2")
        if self.phonemizer is None:
            self.phonemizer = Phonemizer()
        from language.vocabulary import OTHER_THINGS, PLACES, KeywordMatcher

        self._matcher = KeywordMatcher()
        self._things = frozenset(w for p in (*OTHER_THINGS, *PLACES) for w in _WORD.findall(p.lower()))
        self._phrases = [(p, label) for label, phrases in OBJECT_WORDS.items() for p in phrases]
        self._phrase_phonemes = self.phonemizer([p for p, _ in self._phrases])

    def nearest(self, phrase: str, k: int, label: str | None = None) -> list[tuple[str, str, float]]:
        """The ``k`` object phrases (of ``label`` only, when given) nearest to ``phrase`` in
        phonemes: [(phrase, label, distance)], nearest first."""
        assert self.phonemizer is not None
        target = self.phonemizer([phrase])[0]
        scored = [(p, lab, phoneme_distance(target, ph))
                  for (p, lab), ph in zip(self._phrases, self._phrase_phonemes, strict=True)
                  if label is None or lab == label]
        return sorted(scored, key=lambda s: (s[2], s[0]))[:k]

    def rescore(self, transcript: Transcript, use_alternatives: bool = True) -> Rescored:
        """The intent of ``transcript``, with its object slot rescored when that is called for.

        ``use_alternatives``: the readings classified first are the transcript's n-best (as
        :meth:`IntentClassifier.classify_alternatives`), else its best transcript only.
        """
        readings = [t for t, _ in transcript.alternatives] if use_alternatives and transcript.alternatives else []
        readings = readings or [transcript.text]
        if not transcript.text.strip():
            empty = self.classifier.classify(transcript.text)
            return Rescored(empty, transcript.text, False, "no slot", empty)
        base_all = self.classifier.classify_batch(list(dict.fromkeys(readings)))
        base = max(base_all, key=lambda r: r.probability)
        if base.label is not None and base.probability >= self.confident and _names(base.text, base.label):
            return Rescored(base, base.text, False, "confident", base)
        if transcript.acoustics is None:
            return Rescored(base, base.text, False, "no acoustics", base)
        t0 = self.timer()
        heard = transcript.text
        labels: list[str] = []
        for r in sorted(base_all, key=lambda r: -r.probability):
            labels.extend(lab for lab, _ in r.top3 if lab not in labels)
        labels = labels[:self.top_labels]
        slots = [s for s in find_slots(heard) if (s.opened or not self.opened_only)
                 and not (self.keep_known and self._matcher.match(s.phrase) is not None)
                 and not (self.keep_things and any(w in self._things for w in s.words))]
        if not slots:
            return Rescored(base, base.text, False, "no slot", base, cost_s=self.timer() - t0)
        per_slot = []
        for slot in slots:
            near = self.nearest(slot.phrase, self.per_slot)
            for lab in labels:
                near.extend(self.nearest(slot.phrase, 1, lab))
            per_slot.append((min(d for _, _, d in near), slot, near))
        per_slot.sort(key=lambda s: s[0])
        texts = [heard]
        origin: list[tuple[Slot, str] | None] = [None]
        for _, slot, near in per_slot[:self.max_slots]:
            for phrase, _, _ in sorted(near, key=lambda s: s[2]):
                if phrase == slot.phrase:
                    continue
                text = heard[:slot.start] + phrase + heard[slot.end:]
                if text not in texts and len(texts) < self.max_texts:
                    texts.append(text)
                    origin.append((slot, phrase))
        if len(texts) == 1:
            return Rescored(base, base.text, False, "no slot", base, cost_s=self.timer() - t0)
        deficits = self._deficits(transcript, texts)
        best = 1 + min(range(len(deficits)), key=lambda i: deficits[i])
        slot, phrase = origin[best]  # type: ignore[misc]
        deficit = deficits[best - 1]
        if deficit > self.margin:
            return Rescored(base, base.text, False, "heard best", base, slot.phrase, phrase, deficit, len(texts),
                            self.timer() - t0)
        new = self.classifier.classify(texts[best])
        cost = self.timer() - t0
        if new.label is None:
            return Rescored(base, base.text, False, "replacement names nothing", base, slot.phrase, phrase,
                            deficit, len(texts), cost)
        log.info("rescored '%s' -> '%s' (%s, deficit %.2f)", heard, texts[best], new.label, deficit)
        return Rescored(new, texts[best], True, "replaced", base, slot.phrase, phrase, deficit, len(texts), cost)

    def _deficits(self, transcript: Transcript, texts: list[str]) -> list[float]:
        """For each candidate ``texts[1:]``: the heard ``texts[0]``'s log-probability minus its own
        (``whole``: over all tokens; ``slot``: over the tokens where the two differ)."""
        acoustics = transcript.acoustics
        assert acoustics is not None
        logprobs = acoustics.token_logprobs(texts, self.full_window)
        if self.scope == "whole":
            return [float(logprobs[0].sum() - lp.sum()) for lp in logprobs[1:]]
        ref = acoustics.tokens(texts[0])
        out = []
        for text, lp in zip(texts[1:], logprobs[1:], strict=True):
            toks = acoustics.tokens(text)
            pre = 0
            while pre < min(len(toks), len(ref)) and toks[pre] == ref[pre]:
                pre += 1
            post = 0
            while post < min(len(toks), len(ref)) - pre and toks[-1 - post] == ref[-1 - post]:
                post += 1
            out.append(float(logprobs[0][pre:len(ref) - post].sum() - lp[pre:len(toks) - post].sum()))
        return out

