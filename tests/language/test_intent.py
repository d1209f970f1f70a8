"""The shipped intent classifier understands everyday commands and says when it does not."""

from __future__ import annotations

from pathlib import Path

import pytest

from language.intent import IntentClassifier, default_weights_path
from semnav.errors import ConfigError, InputError, ModelError

COMMANDS = [
    ("Hi robot, can you help me find my cellphone?", "cell phone"),
    ("take me to the fridge", "refrigerator"),
    ("where is the sofa", "couch"),
    ("turn on the telly please", "tv"),
    ("bring me my notebook", "laptop"),
    ("I'm looking for a mug", "cup"),
    ("go to the toilet", "toilet"),
    ("could you find the teddy bear for me", "teddy bear"),
    ("can you take me to the dining table", "dining table"),
    ("where did I leave my backpack", "backpack"),
    ("bring the book on the table in the kitchen", "book"),
    ("hey robot, guide me to the microwave", "microwave"),
    ("I need the scissors", "scissors"),
    ("show me where the potted plant is", "potted plant"),
]

NOT_UNDERSTOOD = ["what's the weather?", "tell me a joke", "go to the kitchen", "", "thank you"]


def test_shipped_weights_exist_and_are_small() -> None:
    path = default_weights_path()
    assert path.is_file()
    assert path.stat().st_size < 4_000_000


@pytest.mark.parametrize(("text", "label"), COMMANDS)
def test_fixed_commands(classifier: IntentClassifier, text: str, label: str) -> None:
    result = classifier.classify(text)
    assert result.label == label, result
    assert result.probability >= classifier.threshold
    assert result.top3[0] == (label, pytest.approx(result.probability))


@pytest.mark.parametrize("text", NOT_UNDERSTOOD)
def test_not_understood(classifier: IntentClassifier, text: str) -> None:
    result = classifier.classify(text)
    assert result.label is None, result
    assert result.probability < classifier.threshold


def test_result_shape(classifier: IntentClassifier) -> None:
    result = classifier.classify("take me to the fridge")
    assert len(result.top3) == 3
    probs = [p for _, p in result.top3]
    assert probs == sorted(probs, reverse=True)
    assert 0.0 <= probs[-1] <= probs[0] <= 1.0
    d = result.as_dict()
    assert set(d) == {"text", "label", "probability", "top3"} and d["label"] == "refrigerator"


def test_batch_equals_single(classifier: IntentClassifier) -> None:
    texts = [t for t, _ in COMMANDS[:5]] + ["what's the weather?"]
    batch = classifier.classify_batch(texts)
    for text, b in zip(texts, batch, strict=True):
        single = classifier.classify(text)
        assert b.label == single.label
        assert b.probability == pytest.approx(single.probability, abs=1e-4)


def test_bad_input(classifier: IntentClassifier) -> None:
    with pytest.raises(InputError, match="at most 1000 characters"):
        classifier.classify("fridge " * 200)
    with pytest.raises(InputError, match="must be text"):
        classifier.classify(42)  # type: ignore[arg-type]


def test_bad_weights(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="do not exist; train them"):
        IntentClassifier.load(tmp_path / "missing.safetensors")
    broken = tmp_path / "broken.safetensors"
    broken.write_bytes(b"not a safetensors file")
    with pytest.raises(ModelError, match="cannot read intent head weights"):
        IntentClassifier.load(broken)
    with pytest.raises(ModelError, match="not a Hugging Face model folder"):
        IntentClassifier.load(encoder=tmp_path)


def test_alternatives_keep_the_most_confident_reading(classifier: IntentClassifier) -> None:
    heard = ["take me to the rich", "take me to the fridge", "take me to the bridge"]
    best = classifier.classify_alternatives(heard)
    singles = classifier.classify_batch(heard)
    assert best.probability == pytest.approx(max(r.probability for r in singles))
    assert best.text in heard and best.label == "refrigerator"
    assert classifier.classify_alternatives(["what's the weather?"]).label is None
    with pytest.raises(InputError, match="at least one transcript"):
        classifier.classify_alternatives([])


def test_alternatives_encode_each_distinct_reading_once(torch_classifier: IntentClassifier) -> None:
    batches: list[int] = []
    hook = torch_classifier.encoder.model.register_forward_hook(lambda m, args, kwargs, out: batches.append(
        int(kwargs["input_ids"].shape[0])), with_kwargs=True)
    try:
        best = torch_classifier.classify_alternatives(["take me to the fridge", "take me to the bridge",
                                                       "take me to the fridge", "take me to the bridge"])
    finally:
        hook.remove()
    assert batches == [2]
    assert best.text == "take me to the fridge" and best.label == "refrigerator"
    with pytest.raises(InputError, match="must be text"):
        torch_classifier.classify_alternatives(["take me to the fridge", ["not", "text"]])  # type: ignore[list-item]


def test_classification_runs_on_its_own_thread_count_and_puts_torch_back(classifier: IntentClassifier) -> None:
    import torch

    seen: list[int] = []
    hook = classifier.encoder.model.register_forward_hook(lambda *_: seen.append(torch.get_num_threads()))
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        two = IntentClassifier(classifier.encoder, classifier.head, classifier.threshold, threads=2)
        assert two.classify("take me to the fridge").label == "refrigerator"
        assert torch.get_num_threads() == 1  # put back after the call
        untouched = IntentClassifier(classifier.encoder, classifier.head, classifier.threshold, threads=None)
        untouched.classify("take me to the fridge")
    finally:
        hook.remove()
        torch.set_num_threads(before)
    assert seen == [2, 1]
    with pytest.raises(ConfigError, match="threads must be a positive whole number"):
        IntentClassifier(classifier.encoder, classifier.head, classifier.threshold, threads=0)
