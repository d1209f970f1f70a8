"""Skills that talk with the commander: listen, classify the intent, announce, ask again.

They hold no algorithm: ``listen`` feeds microphone audio to the ``stt`` service,
``classify_intent`` hands the transcript to the ``intent`` service, ``announce`` and
``ask_again`` speak through the robot's speaker. What was heard and said is published
on ``/speech/heard`` and ``/speech/said``.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Literal

import numpy as np
from py_trees.common import Status
from pydantic import BaseModel, Field

from language.stt import SAMPLE_RATE_HZ, Endpointer, StreamingRecognizer
from orchestrator.skill import Skill, SkillParams
from semnav.clock import NS_PER_S

__all__ = ["Heard", "Said", "Listen", "ClassifyIntent", "Announce", "AskAgain", "format_sentence"]

logger = logging.getLogger(__name__)


class Heard(BaseModel):
    """``/speech/heard``: a transcript and what the robot made of it."""

    text: str
    confidence: float | None = None
    speech_end_ns: int | None = None
    label: str | None = None
    probability: float | None = None
    rescored_from: str | None = None


class Said(BaseModel):
    """``/speech/said``: a sentence the robot spoke."""

    text: str


def format_sentence(template: str, values: dict[str, Any]) -> str:
    """``template`` with ``{label}``, ``{heard}``, ... filled in; unknown fields stay as written."""

    class _Keep(dict):  # type: ignore[type-arg]
        def __missing__(self, key: str) -> str:
            return "{" + key + "}"

    return template.format_map(_Keep({k: ("" if v is None else v) for k, v in values.items()}))


def _say(skill: Skill, text: str) -> None:
    services = skill.require_services()
    services.robot.speaker.say(text)
    services.telemetry.publish("/speech/said", Said(text=text), services.clock.now_ns())
    logger.info("said: %s", text)


class Listen(Skill):
    """Stream the microphone through end-of-speech detection into the speech recogniser.

    SUCCESS with ``heard`` (the text) and ``speech_end_ns`` (when the speech ended, run
    clock); FAILURE when nothing was said within ``timeout_s`` or only noise was heard.
    In simulation the recogniser runs inline (lockstep); on a real robot it runs in a
    worker thread and the skill polls it, and recognition starts speculatively after
    ``speculate_after_ms`` of silence (:class:`language.stt.StreamingRecognizer`), so most
    of it is done by the time the endpointer is sure the request has ended.
    """

    type_name = "listen"

    class Params(SkillParams):
        timeout_s: float = Field(20.0, gt=0.0, le=600.0, description="give up when nothing was understood by then")
        vad: Literal["silero", "energy"] = Field("silero", description="end-of-speech detector")
        min_silence_ms: float = Field(300.0, ge=50.0, le=5000.0, description="silence that ends the request")
        speculate_after_ms: float = Field(
            64.0, ge=0.0, le=5000.0,
            description="real time only: start recognising after this much silence, before the end is certain "
                        "(0: wait for the end)")
        alternatives: int = Field(
            1, ge=1, le=10,
            description="also write the recogniser's best N transcripts to heard_alternatives (for "
                        "classify_intent's alternatives: true; the stt engine must be built with alternatives=N)")
        rescore: bool = Field(
            False,
            description="rescore the object slot against the robot's object phrases with the recogniser's own "
                        "acoustic scores (language.rescore.SlotRescorer, needs the intent service); a rescored "
                        "transcript replaces heard and heard_alternatives")
        rescore_margin: float | None = Field(
            None, ge=0.0, le=50.0,
            description="the rescorer's margin in nats (None: SlotRescorer's default, chosen on spoken training "
                        "commands)")

    params: Params
    WRITES = {"heard": str, "speech_end_ns": int}

    @classmethod
    def writes_for(cls, params: SkillParams) -> Mapping[str, Any]:
        keys = dict(cls.WRITES)
        if getattr(params, "alternatives", 1) > 1:
            keys["heard_alternatives"] = list
        return keys

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.last_heard: tuple[int, str] | None = None  # (run clock, transcript) of the last recognition
        if self.services is not None:
            self.stt = self.services.get("stt")
            self.sample_rate_hz = int(self.services.robot.microphone.sample_rate_hz)
            self.endpointer = Endpointer(self.sample_rate_hz, vad=self.params.vad,
                                         min_silence_ms=self.params.min_silence_ms)
            self._pool: ThreadPoolExecutor | None = None
            self.streaming: StreamingRecognizer | None = None
            self.rescorer: Any = None
            if self.params.rescore:
                from language.rescore import SlotRescorer

                margin = {} if self.params.rescore_margin is None else {"margin": self.params.rescore_margin}
                self.rescorer = SlotRescorer(self.services.get("intent"), **margin)
            speculate = self.params.speculate_after_ms
            if not self.services.clock.is_simulated and 0.0 < speculate < self.params.min_silence_ms:
                self.streaming = StreamingRecognizer(self.stt, self.endpointer, speculate_after_ms=speculate)

    def initialise(self) -> None:
        services = self.require_services()
        self.deadline_ns = services.clock.now_ns() + round(self.params.timeout_s * NS_PER_S)
        if self.streaming is not None:
            self.streaming.reset()
        else:
            self.endpointer.reset()
        services.robot.microphone.read()  # what was said before we listened is not the request
        self.pending: Future[Any] | None = None
        self.rescoring: Future[Any] | None = None
        self.speech_end_ns = 0
        self.feedback_message = "listening"

    def _run(self, fn: Any, *args: Any) -> Future[Any]:
        """``fn(*args)`` now (simulated, lockstep clock) or in the worker thread (real time)."""
        services = self.require_services()
        if services.clock.is_simulated:
            done: Future[Any] = Future()
            done.set_result(fn(*args))
            return done
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="stt")
        return self._pool.submit(fn, *args)

    def _recognise(self, audio: np.ndarray) -> None:
        self.pending = self._run(self.stt.transcribe, audio, SAMPLE_RATE_HZ)

    def update(self) -> Status:
        services = self.require_services()
        now = services.clock.now_ns()
        if self.pending is None:
            chunk = services.robot.microphone.read()
            if chunk.size and self.streaming is not None:
                self.pending = self.streaming.submit(np.asarray(chunk, dtype=np.float32))
            if self.pending is not None:  # ended; recognition began during the final pause
                self.speech_end_ns = now - round(self.params.min_silence_ms * 1e6)
                self.feedback_message = "recognising"
            elif chunk.size and self.streaming is None and self.endpointer.feed(np.asarray(chunk, dtype=np.float32)):
                self.speech_end_ns = now - round(self.params.min_silence_ms * 1e6)
                self._recognise(self.endpointer.utterance())
                self.feedback_message = "recognising"
            elif now >= self.deadline_ns:
                self.feedback_message = f"heard nothing within {self.params.timeout_s:.0f} s"
                return Status.FAILURE
            else:
                self.feedback_message = "listening (speech)" if self.endpointer.speech_started else "listening"
                return Status.RUNNING
        if self.rescoring is None:
            if self.pending is None or not self.pending.done():
                return Status.RUNNING
            result = self.pending.result()
            if self.rescorer is not None and result.text.strip():
                self.rescoring = self._run(self.rescorer.rescore, result, self.params.alternatives > 1)
                self.feedback_message = "rescoring the object"
        if self.rescoring is not None and not self.rescoring.done():
            return Status.RUNNING
        result = self.pending.result()
        rescored = self.rescoring.result() if self.rescoring is not None else None
        self.pending = self.rescoring = None
        text = result.text.strip()
        heard_from = None
        if rescored is not None and rescored.changed:
            heard_from, text = text, rescored.text.strip()
        self.last_heard = (now, text)  # what evaluation records (ask_again clears "heard")
        services.telemetry.publish("/speech/heard", Heard(text=text, confidence=result.confidence,
                                                          speech_end_ns=self.speech_end_ns,
                                                          rescored_from=heard_from), now)
        if not text:
            self.feedback_message = "heard only noise"
            return Status.FAILURE
        self.write("heard", text)
        self.write("speech_end_ns", int(self.speech_end_ns))
        if self.params.alternatives > 1:
            readings = [t.strip() for t, _ in result.alternatives[: self.params.alternatives] if t.strip()]
            # a rescored transcript is the reading: the n-best it was chosen over would outvote it
            self.write("heard_alternatives", [text] if heard_from is not None else readings or [text])
        self.feedback_message = f"heard '{text}'" + (f" (rescored from '{heard_from}')" if heard_from else "")
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        for name in ("pending", "rescoring"):
            future = getattr(self, name, None)
            if future is not None and new_status == Status.INVALID:
                future.cancel()
            setattr(self, name, None)


class ClassifyIntent(Skill):
    """Which of the 80 COCO classes the transcript asks for (paper Alg. 3).

    SUCCESS with ``target_label``; FAILURE ("not understood") when the classifier
    rejects the text, so the tree can ask again.
    """

    type_name = "classify_intent"

    class Params(SkillParams):
        alternatives: bool = Field(
            False, description="classify every transcript in heard_alternatives (the recogniser's n best, "
                               "from listen's alternatives: N) and keep the most confident reading")

    params: Params
    READS = {"heard": str}
    WRITES = {"target_label": str, "intent_probability": float}

    @classmethod
    def reads_for(cls, params: SkillParams) -> Mapping[str, Any]:
        keys = dict(cls.READS)
        if getattr(params, "alternatives", False):
            keys["heard_alternatives"] = list
        return keys

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        if self.services is not None:
            self.intent = self.services.get("intent")

    def update(self) -> Status:
        text = self.read("heard")
        if not text:
            self.feedback_message = "nothing heard to classify"
            return Status.FAILURE
        readings = self.read("heard_alternatives") if self.params.alternatives else None
        if readings:
            result = self.intent.classify_alternatives([str(t) for t in readings])
            text = result.text
        else:
            result = self.intent.classify(text)
        self.write("intent_probability", float(result.probability))
        if result.label is None:
            self.write("target_label", None)
            best = f" (best '{result.top3[0][0]}' p={result.top3[0][1]:.2f})" if result.top3 else ""
            self.feedback_message = f"not understood: '{text}'{best}"
            return Status.FAILURE
        self.write("target_label", result.label)
        reading = f", reading '{text}'" if readings and text != self.read("heard") else ""
        self.feedback_message = f"wants '{result.label}' (p={result.probability:.2f}{reading})"
        return Status.SUCCESS


class Announce(Skill):
    """Say a sentence; ``{label}`` and ``{heard}`` are filled from the blackboard.

    With ``wait`` it stays RUNNING until the speaker is done, else SUCCESS at once.
    """

    type_name = "announce"

    class Params(SkillParams):
        text: str = Field(..., min_length=1, max_length=500, description="sentence; {label} and {heard} are filled in")
        wait: bool = Field(False, description="stay RUNNING until the sentence is spoken")

    params: Params
    READS = {"target_label": str, "heard": str}

    def initialise(self) -> None:
        self.sentence = format_sentence(self.params.text, {"label": self.read("target_label"),
                                                          "heard": self.read("heard")})
        _say(self, self.sentence)
        self.feedback_message = f"saying '{self.sentence}'"

    def update(self) -> Status:
        if self.params.wait and self.require_services().robot.speaker.busy():
            return Status.RUNNING
        self.feedback_message = f"said '{self.sentence}'"
        return Status.SUCCESS


class AskAgain(Skill):
    """Tell the commander the request was not understood and forget it, ready to listen again."""

    type_name = "ask_again"

    class Params(SkillParams):
        text: str = Field("Sorry, I did not understand. Which object should I take you to?", min_length=1,
                          max_length=500, description="what to say; {heard} is filled in")
        wait: bool = Field(True, description="stay RUNNING until the sentence is spoken")

    params: Params
    READS = {"heard": str}
    WRITES = {"heard": str, "target_label": str}

    def initialise(self) -> None:
        self.sentence = format_sentence(self.params.text, {"heard": self.read("heard")})
        _say(self, self.sentence)
        self.write("heard", None)
        self.write("target_label", None)
        self.feedback_message = f"asking again: '{self.sentence}'"

    def update(self) -> Status:
        if self.params.wait and self.require_services().robot.speaker.busy():
            return Status.RUNNING
        return Status.SUCCESS
