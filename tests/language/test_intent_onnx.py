"""The onnxruntime graph of the intent classifier answers as the torch path does, and its cache
is keyed by the weights, repaired when broken and explained when it cannot be written."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from language.datagen import heldout_set
from language.intent import IntentClassifier
from language.intent_onnx import OnnxIntentGraph, graph_key
from semnav.errors import ConfigError, ModelError

from .test_intent import COMMANDS, NOT_UNDERSTOOD


def _fixed_set() -> list[str]:
    generated = [e.text for e in heldout_set(np.random.default_rng(7), per_class=1, negative_count=10)]
    return [t for t, _ in COMMANDS] + NOT_UNDERSTOOD + ["hi", "tv"] + generated[:60]


def test_same_labels_and_probabilities_as_torch(classifier: IntentClassifier, torch_classifier) -> None:
    texts = _fixed_set()
    assert classifier.backend == "onnx" and torch_classifier.backend == "torch"
    onnx_single = [classifier.classify(t) for t in texts]
    torch_single = [torch_classifier.classify(t) for t in texts]
    onnx_batch = classifier.classify_batch(texts)  # padded to the longest: the padding must not matter
    for a, b, c in zip(onnx_single, torch_single, onnx_batch, strict=True):
        assert a.label == b.label == c.label, (a, b)
        assert a.probability == pytest.approx(b.probability, abs=1e-4)
        assert c.probability == pytest.approx(b.probability, abs=1e-4)
    every = classifier.probabilities(texts).numpy()  # all 80 probabilities, batched
    assert every.shape == (len(texts), 80)
    assert np.abs(every - torch_classifier.probabilities(texts).numpy()).max() < 1e-4
    one = np.concatenate([classifier.probabilities([t]).numpy() for t in texts[:10]])
    assert np.abs(one - every[:10]).max() < 1e-4


def test_alternatives_through_the_graph_run_each_distinct_reading_once(classifier: IntentClassifier) -> None:
    real = classifier.graph.session
    batches: list[int] = []

    class Recording:  # the real session, counting the rows of each call
        def run(self, names, feeds):
            batches.append(int(feeds["input_ids"].shape[0]))
            return real.run(names, feeds)

    classifier.graph.session = Recording()
    try:
        best = classifier.classify_alternatives(["take me to the fridge", "take me to the bridge",
                                                 "Take me to the fridge", "take me to the fridge"])
    finally:
        classifier.graph.session = real
    assert batches == [2] and best.label == "refrigerator"  # "Take" and "take": the same tokens (uncased)
    assert best.text == "take me to the fridge"
    assert best.probability == pytest.approx(classifier.classify("Take me to the fridge").probability, abs=1e-6)


def test_cached_graph_is_reused_and_keyed_by_the_weights(classifier: IntentClassifier, onnx_cache: Path) -> None:
    path = classifier.graph.path
    assert path.parent == onnx_cache and path.is_file()
    assert path.name == f"intent-{graph_key(classifier.encoder, classifier.head)}.onnx"
    assert path.stat().st_mode & 0o777 == 0o644  # readable by whoever shares the cache
    inode = path.stat().st_ino
    again = OnnxIntentGraph.load(classifier.encoder, classifier.head, cache_dir=onnx_cache)
    assert again.path == path and path.stat().st_ino == inode  # read, not exported again (that renames a new file)
    import copy

    import torch

    other = copy.deepcopy(classifier.head)
    with torch.no_grad():
        other.fc2.bias[0] += 1.0
    assert graph_key(classifier.encoder, other) != graph_key(classifier.encoder, classifier.head)


def test_broken_or_stale_cache_is_exported_again(classifier: IntentClassifier, tmp_path: Path,
                                                 caplog: pytest.LogCaptureFixture) -> None:
    key_path = tmp_path / f"intent-{graph_key(classifier.encoder, classifier.head)}.onnx"
    key_path.write_bytes(b"not an onnx graph")
    with caplog.at_level(logging.WARNING, logger="language.intent_onnx"):
        graph = OnnxIntentGraph.load(classifier.encoder, classifier.head, cache_dir=tmp_path)
    assert "cannot be opened" in caplog.text and "exporting it again" in caplog.text
    assert graph.disagreement(classifier.encoder, classifier.head) < 1e-4

    # A graph of other weights under a head's key (a stale or tampered file) is caught by the check:
    # here the shipped head's graph, filed under the key of a head with another bias.
    import copy

    import torch

    other = copy.deepcopy(classifier.head)
    with torch.no_grad():
        other.fc2.bias[3] += 5.0
    stale = tmp_path / "other" / f"intent-{graph_key(classifier.encoder, other)}.onnx"
    stale.parent.mkdir()
    stale.write_bytes(classifier.graph.path.read_bytes())
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="language.intent_onnx"):
        graph = OnnxIntentGraph.load(classifier.encoder, other, cache_dir=stale.parent)
    assert "disagrees with the torch model" in caplog.text
    assert graph.path == stale and graph.disagreement(classifier.encoder, other) < 1e-4


def test_unwritable_cache_says_what_to_do_or_falls_back_to_torch(tmp_path: Path,
                                                                 caplog: pytest.LogCaptureFixture) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    with pytest.raises(ModelError, match="cannot export the intent classifier to ONNX.*SEMNAV_CACHE"):
        IntentClassifier.load(backend="onnx", cache_dir=blocker / "cache")
    with caplog.at_level(logging.WARNING, logger="language.intent"):
        clf = IntentClassifier.load(backend="auto", cache_dir=blocker / "cache")
    assert clf.backend == "torch" and "classifying with torch" in caplog.text
    assert clf.classify("take me to the fridge").label == "refrigerator"
    with pytest.raises(ConfigError, match="backend must be one of 'auto', 'onnx', 'onnx-int8', 'torch'"):
        IntentClassifier.load(backend="tensorflow")


def test_int8_graph_is_close_to_torch(torch_classifier, onnx_cache: Path) -> None:
    clf = IntentClassifier.load(backend="onnx-int8", cache_dir=onnx_cache)
    assert clf.backend == "onnx-int8" and clf.graph.path.name.endswith("-int8.onnx")
    texts = [t for t, _ in COMMANDS] + NOT_UNDERSTOOD
    for a, b in zip(clf.classify_batch(texts), torch_classifier.classify_batch(texts), strict=True):
        assert a.label == b.label, (a, b)
        assert a.probability == pytest.approx(b.probability, abs=0.1)  # int8: 0.08 seen
    with pytest.raises(ModelError, match="precision must be one of fp32, int8"):
        OnnxIntentGraph.load(clf.encoder, clf.head, precision="int4", cache_dir=onnx_cache)


def test_cache_keeps_the_most_recently_used_graphs(tmp_path: Path) -> None:
    import os

    from language.intent_onnx import _prune

    for age in range(6):  # intent-0 is the newest
        f = tmp_path / f"intent-{age}.onnx"
        f.write_bytes(b"graph")
        (tmp_path / f"intent-{age}.json").write_text("{}")
        os.utime(f, (1_000_000 - age, 1_000_000 - age))
    _prune(tmp_path, keep=4)
    assert sorted(p.name for p in tmp_path.glob("*.onnx")) == [f"intent-{i}.onnx" for i in range(4)]
    assert not (tmp_path / "intent-5.json").exists()
