"""The intent classifier's encoder + TextCNN head as one ONNX graph, run by onnxruntime.

Same model, same weights, same numbers as the torch path of :class:`language.intent.IntentClassifier`
(probabilities agree to about 1e-6), but about twice as fast for one command on one thread:
transformers' BERT spends about half of its 16 ms per command in Python, onnxruntime runs the
whole graph in C++ (median 7-8 ms on one thread of the development machine, docs/language.md).

The graph is exported with ``torch.onnx.export`` the first time a given encoder + head pair is
loaded and cached in the user cache (``$SEMNAV_CACHE/intent-onnx`` or
``~/.cache/semnav/intent-onnx``) under a key made of the SHA-256 of every weight of the encoder and
the head, the token limit and the exporter's versions; a changed head or encoder gets its own file.
Every load checks the session against the torch model on a few commands, so a stale or corrupt
file is found, exported again, and never used silently.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from semnav.errors import MissingDependencyError, ModelError

if TYPE_CHECKING:
    from language.intent import Encoder
    from language.textcnn import TextCNN

__all__ = ["OnnxIntentGraph", "default_cache_dir", "graph_key", "EXPORT_FORMAT", "CHECK_COMMANDS"]

log = logging.getLogger(__name__)

EXPORT_FORMAT = "semnav-intent-onnx-1"
"""Changes whenever the exported graph would change for the same weights (part of the cache key)."""

OPSET = 17

KEEP_GRAPHS = 4
"""Graphs kept in the cache folder: after an export, the least recently used beyond these are removed
(each is about 95 MB; every newly trained head makes one)."""

CHECK_COMMANDS = ("hi", "take me to the fridge please", "could you find the teddy bear for me in the bedroom")
"""Commands every load classifies with both paths; different lengths, so padding is exercised."""

CHECK_TOLERANCE = {"fp32": 1e-4, "int8": 0.05}
"""Largest difference of a probability allowed between the torch model and the ONNX session, per
precision (int8 rounds every weight matrix, so its probabilities move a little; its accuracy is
measured in docs/language.md)."""

PRECISIONS = ("fp32", "int8")


def default_cache_dir() -> Path:
    """Where exported graphs are kept: ``$SEMNAV_CACHE/intent-onnx`` or ``~/.cache/semnav/intent-onnx``."""
    return Path(os.environ.get("SEMNAV_CACHE") or Path.home() / ".cache" / "semnav") / "intent-onnx"


def _import_onnxruntime() -> Any:
    try:
        import onnxruntime
    except ImportError:
        raise MissingDependencyError("onnxruntime", purpose="the fast path of the intent classifier") from None
    return onnxruntime


def graph_key(encoder: Encoder, head: TextCNN, precision: str = "fp32") -> str:
    """Hex key of the exported graph: SHA-256 of the weights of both models and the export settings."""
    import torch

    h = hashlib.sha256()
    h.update(f"{EXPORT_FORMAT} opset {OPSET} torch {torch.__version__} max_tokens {encoder.max_tokens}".encode())
    if precision != "fp32":
        h.update(f"precision {precision}".encode())
    for prefix, module in (("encoder", encoder.model), ("head", head)):
        for name, tensor in sorted(module.state_dict().items()):
            h.update(f"{prefix}.{name}:{tuple(tensor.shape)}:{tensor.dtype}".encode())
            h.update(tensor.detach().contiguous().cpu().numpy().tobytes())
    return h.hexdigest()[:32]


def _export_module(encoder: Encoder, head: TextCNN) -> Any:
    """encoder + head as one module of (input_ids, attention_mask) -> probabilities, fit for export.

    The head's arithmetic is the torch path's (:meth:`TextCNN.forward`), written with ``conv1d``
    instead of ``unfold`` (which the exporter cannot take with a variable token count); the
    inputs always hold at least as many tokens as the widest kernel (:meth:`OnnxIntentGraph.feeds`
    pads them), so the head's short-sequence branch is not needed.
    """
    import torch
    from torch import nn

    class Graph(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.encoder = encoder.model
            self.head = head

        def forward(self, input_ids: torch.Tensor, attention_mask: torch.Tensor) -> torch.Tensor:
            embeddings = self.encoder(input_ids=input_ids, attention_mask=attention_mask).last_hidden_state
            mask = attention_mask.to(embeddings.dtype)
            x = (embeddings * mask.unsqueeze(-1)).transpose(1, 2)  # (batch, dim, tokens)
            lengths = mask.sum(dim=1)
            pooled = []
            for conv, k in zip(self.head.convs, self.head.config.kernel_sizes, strict=True):
                y = torch.relu(nn.functional.conv1d(x, conv.weight, conv.bias))  # (batch, filters, windows)
                starts = torch.cumsum(torch.ones_like(y[0, 0]), dim=0) - 1  # 0, 1, ... windows - 1
                valid = (starts.unsqueeze(0) <= torch.clamp(lengths - k, min=0).unsqueeze(1)).unsqueeze(1)
                pooled.append(y.masked_fill(~valid, float("-inf")).max(dim=-1).values)
            g = torch.cat(pooled, dim=1)
            return torch.softmax(self.head.fc2(torch.relu(self.head.fc1(g))), dim=-1)

    return Graph().eval()


def export_graph(encoder: Encoder, head: TextCNN, path: Path, precision: str = "fp32") -> None:
    """Write encoder + head as an ONNX graph to ``path`` (atomically: a temporary file, then renamed).

    ``precision="int8"``: the weights of every matrix product (BERT's and the head's linear
    layers) are quantized to int8 per output channel, activations dynamically per call
    (``onnxruntime.quantization.quantize_dynamic``); embeddings, convolutions and layer norms
    stay float32.
    """
    import torch

    batch = encoder.tokenizer(["take me to the fridge please", "hi"], padding=True, return_tensors="pt")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.stem, suffix=".onnx.part", dir=path.parent)
    os.close(fd)
    try:
        with warnings.catch_warnings(), torch.inference_mode():
            warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation and tracer notes
            torch.onnx.export(
                _export_module(encoder, head),
                (batch["input_ids"], batch["attention_mask"]),
                tmp,
                input_names=["input_ids", "attention_mask"],
                output_names=["probabilities"],
                dynamic_axes={"input_ids": {0: "batch", 1: "tokens"}, "attention_mask": {0: "batch", 1: "tokens"},
                              "probabilities": {0: "batch"}},
                opset_version=OPSET,
                dynamo=False,
            )
        if precision == "int8":
            from onnxruntime.quantization import QuantType, quantize_dynamic

            quantize_dynamic(tmp, tmp, weight_type=QuantType.QInt8, per_channel=True, op_types_to_quantize=["MatMul"])
        os.chmod(tmp, 0o644)  # mkstemp makes it private; the cache may be shared
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


class OnnxIntentGraph:
    """An onnxruntime session of encoder + head: token ids and mask in, probabilities out.

    Build with :meth:`load`. ``threads`` is the session's own intra-op thread count (spinning
    off, so an idle session never holds a core); it does not touch torch's setting.
    """

    def __init__(self, session: Any, path: Path, min_tokens: int, precision: str = "fp32") -> None:
        self.session = session
        self.path = path
        self.min_tokens = min_tokens
        self.precision = precision

    @classmethod
    def load(cls, encoder: Encoder, head: TextCNN, *, threads: int | None = 1,
             cache_dir: Path | None = None, precision: str = "fp32") -> OnnxIntentGraph:
        """The cached graph of ``encoder`` + ``head`` (exported on first use), checked against torch.

        A cached file that onnxruntime cannot open, or whose answers differ from the torch
        model's on :data:`CHECK_COMMANDS`, is exported again once.

        Raises:
            MissingDependencyError: onnxruntime is not installed.
            ModelError: the graph cannot be exported or written (the message names the
                folder; ``SEMNAV_CACHE`` chooses another), or it still disagrees with torch.
        """
        if precision not in PRECISIONS:
            raise ModelError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
        ort = _import_onnxruntime()
        folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        suffix = "" if precision == "fp32" else f"-{precision}"
        path = folder / f"intent-{graph_key(encoder, head, precision)}{suffix}.onnx"
        tolerance = CHECK_TOLERANCE[precision]
        min_tokens = max(head.config.kernel_sizes)
        for attempt in ("cached", "exported"):
            if attempt == "exported" or not path.is_file():
                log.info("exporting the intent classifier to ONNX: %s", path)
                try:
                    export_graph(encoder, head, path, precision)
                except Exception as exc:  # noqa: BLE001 - any exporter or file failure means: no ONNX graph
                    raise ModelError(
                        f"cannot export the intent classifier to ONNX in {folder}: {exc}; make that folder "
                        f"writable or point SEMNAV_CACHE at another one (or load with backend='torch')"
                    ) from exc
                _write_note(path, encoder)
                _prune(folder, keep=KEEP_GRAPHS)
            try:
                graph = cls(_session(ort, path, threads), path, min_tokens, precision)
            except Exception as exc:  # noqa: BLE001 - onnxruntime raises its own types for a bad file
                if attempt == "exported":
                    raise ModelError(f"onnxruntime cannot open the freshly exported {path}: {exc}") from exc
                log.warning("the cached ONNX graph %s cannot be opened (%s); exporting it again", path, exc)
                continue
            worst = graph.disagreement(encoder, head)
            if worst <= tolerance:
                try:
                    os.utime(path)  # most recently used: the last one pruned
                except OSError:
                    pass
                return graph
            if attempt == "exported":
                raise ModelError(
                    f"the ONNX graph {path} disagrees with the torch model by {worst:.2g} (allowed "
                    f"{tolerance:g}); load the classifier with backend='torch'"
                )
            log.warning("the cached ONNX graph %s disagrees with the torch model by %.2g; exporting it again",
                        path, worst)
        raise AssertionError("unreachable")  # pragma: no cover

    def feeds(self, tokenizer: Any, texts: list[str], max_tokens: int) -> dict[str, np.ndarray]:
        """The session's inputs for ``texts``: int64 token ids and mask, padded to the longest text
        and to at least the widest kernel (the padding is masked, so it changes nothing)."""
        batch = tokenizer(texts, padding=True, truncation=True, max_length=max_tokens, return_tensors="np")
        ids = np.asarray(batch["input_ids"], dtype=np.int64)
        mask = np.asarray(batch["attention_mask"], dtype=np.int64)
        short = self.min_tokens - ids.shape[1]
        if short > 0:
            pad_id = int(tokenizer.pad_token_id or 0)
            ids = np.pad(ids, ((0, 0), (0, short)), constant_values=pad_id)
            mask = np.pad(mask, ((0, 0), (0, short)))
        return {"input_ids": ids, "attention_mask": mask}

    def probabilities(self, tokenizer: Any, texts: list[str], max_tokens: int) -> np.ndarray:
        """Softmax over the classes for each text, (len(texts), classes) float32."""
        return self.session.run(None, self.feeds(tokenizer, texts, max_tokens))[0]

    def disagreement(self, encoder: Encoder, head: TextCNN) -> float:
        """Largest difference of a probability between this session and torch on :data:`CHECK_COMMANDS`."""
        import torch

        texts = list(CHECK_COMMANDS)
        with torch.inference_mode():
            embeddings, mask = encoder.encode(texts)
            expected = head.probabilities(embeddings, mask).numpy()
        got = self.probabilities(encoder.tokenizer, texts, encoder.max_tokens)
        if got.shape != expected.shape:
            return float("inf")
        return float(np.abs(got - expected).max())


def _session(ort: Any, path: Path, threads: int | None) -> Any:
    options = ort.SessionOptions()
    if threads is not None:
        options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


def _prune(folder: Path, keep: int) -> None:
    """Remove the least recently used graphs (and their notes) beyond the ``keep`` newest."""
    graphs = sorted(folder.glob("intent-*.onnx"), key=lambda p: p.stat().st_mtime, reverse=True)
    for old in graphs[keep:]:
        try:
            old.unlink()
            old.with_suffix(".json").unlink(missing_ok=True)
            log.info("removed the least recently used ONNX graph %s", old)
        except OSError as exc:
            log.debug("cannot remove %s: %s", old, exc)


def _write_note(path: Path, encoder: Encoder) -> None:
    """A JSON note beside the graph saying what it was made from (for people; not read back)."""
    note = {"format": EXPORT_FORMAT, "encoder": str(encoder.path), "max_tokens": encoder.max_tokens}
    try:
        path.with_suffix(".json").write_text(json.dumps(note, indent=1) + "\n")
    except OSError as exc:
        log.debug("cannot write %s: %s", path.with_suffix(".json"), exc)
