"""Fixtures of the language tests: the models are loaded once per session."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")


@pytest.fixture(scope="session")
def onnx_cache(tmp_path_factory):
    """A fresh ONNX graph cache for the session (the first load exports, as on a new machine)."""
    return tmp_path_factory.mktemp("intent-onnx")


@pytest.fixture(scope="session")
def classifier(onnx_cache):
    """The shipped intent classifier (MiniLM-L6 encoder + trained TextCNN head), as the runtime
    loads it: the onnxruntime graph, exported into the session's cache."""
    from language.intent import IntentClassifier

    clf = IntentClassifier.load(backend="onnx", cache_dir=onnx_cache)
    assert clf.backend == "onnx"
    return clf


@pytest.fixture(scope="session")
def torch_classifier(classifier):
    """The same encoder and head classifying through torch (the peer of the ONNX graph)."""
    from language.intent import IntentClassifier

    return IntentClassifier(classifier.encoder, classifier.head, classifier.threshold, classifier.metadata)


@pytest.fixture(scope="session")
def whisper():
    """The default offline speech-to-text engine (Whisper tiny.en, int8)."""
    from language.stt import create_stt

    return create_stt("whisper")


@pytest.fixture(scope="session")
def voice():
    """espeak-ng rendering only (no sound device needed)."""
    from language.tts import TextToSpeech

    return TextToSpeech(speak_aloud=False)
