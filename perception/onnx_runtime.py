"""ONNX export of our detector and onnxruntime inference, also for a user's own YOLO-seg model.

An Ultralytics YOLO-seg model exported with ``yolo export model=yolov8n-seg.pt format=onnx``
has one input ``images`` [1, 3, S, S] (RGB in [0, 1], letterboxed) and two outputs:
``output0`` [1, 4 + nc + 32, N] and ``output1`` [1, 32, S/4, S/4]. Our own export has the
same outputs (and a plain resize instead of the letterbox, marked in the model's metadata
``semnav_letterbox = 0``), so :class:`OnnxDetector` runs both through one decoder.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from perception.detector import TorchDetector, decode, preprocess
from perception.types import Detection
from semnav.coco import COCO_CLASSES
from semnav.errors import MissingDependencyError, ModelError

__all__ = ["export_onnx", "OnnxDetector", "load_detector", "detector_kind", "open_session"]

log = logging.getLogger(__name__)


def export_onnx(detector: TorchDetector, path: str | Path) -> Path:
    """Write ``detector`` as an ONNX file in the Ultralytics output layout."""
    import onnx
    import torch

    p = Path(path)
    cfg = detector.cfg
    x = torch.zeros(1, 3, cfg.height, cfg.width)
    model = detector.model.eval()
    torch.onnx.export(
        model, (x,), str(p), input_names=["images"], output_names=["output0", "output1"], opset_version=17, dynamo=False
    )
    m = onnx.load(str(p))
    for k, v in {
        "semnav_letterbox": "0",
        "names": json.dumps(dict(enumerate(COCO_CLASSES))),
        "semnav_config": json.dumps(cfg.to_dict()),
    }.items():
        e = m.metadata_props.add()
        e.key, e.value = k, v
    onnx.save(m, str(p))
    return p


def open_session(path: Path, threads: int) -> Any:
    """An onnxruntime CPU session of a detector file, ``threads`` intra-op threads.

    Raises:
        ModelError: the file is missing or not a model onnxruntime can load.
        MissingDependencyError: onnxruntime is not installed.
    """
    try:
        import onnxruntime as ort
    except ImportError as e:
        raise MissingDependencyError("onnxruntime", purpose="running ONNX detectors") from e
    if not path.is_file():
        raise ModelError(f"detector model {path} does not exist")
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.log_severity_level = 3
    try:
        return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
    except Exception as e:  # onnxruntime raises its own Fail/InvalidProtobuf types
        raise ModelError(f"{path} is not an ONNX model onnxruntime can load ({type(e).__name__}: {e})") from e


def _names_from_metadata(meta: dict[str, str]) -> tuple[str, ...] | None:
    raw = meta.get("names")
    if not raw:
        return None
    try:  # ours: JSON; Ultralytics: a Python dict literal {0: 'person', ...}
        d = json.loads(raw)
    except json.JSONDecodeError:
        import ast

        try:
            d = ast.literal_eval(raw)
        except (ValueError, SyntaxError):
            return None
    if not isinstance(d, dict):
        return None
    return tuple(str(d[k]) for k in sorted(d, key=lambda k: int(k)))


class OnnxDetector:
    """A YOLO-seg ONNX model (ours or Ultralytics') run with onnxruntime on the CPU.

    Args:
        path: the ``.onnx`` file.
        conf_thr: minimum class score; ``iou_thr``: NMS overlap.
        threads: onnxruntime intra-op threads.
        class_names: class names by index; default: from the model's metadata, else COCO.

    Raises:
        ModelError: the file is missing, not ONNX, or its inputs/outputs are not a YOLO-seg model's.
        MissingDependencyError: onnxruntime is not installed.
    """

    def __init__(
        self,
        path: str | Path,
        conf_thr: float = 0.3,
        iou_thr: float = 0.5,
        threads: int = 1,
        class_names: tuple[str, ...] | None = None,
    ) -> None:
        p = Path(path)
        self.session = open_session(p, threads)
        inputs = self.session.get_inputs()
        outputs = self.session.get_outputs()
        if len(inputs) != 1 or len(inputs[0].shape) != 4 or len(outputs) < 2:
            raise ModelError(
                f"{p} is not a YOLO-seg model: expected one image input [1, 3, H, W] and two outputs "
                f"(detections, prototypes), got inputs {[i.shape for i in inputs]} and "
                f"{len(outputs)} outputs"
            )
        shape = inputs[0].shape
        h, w = shape[2], shape[3]
        if not isinstance(h, int) or not isinstance(w, int):
            h, w = 640, 640  # dynamic export: Ultralytics' default size
        self.input_name = inputs[0].name
        self.height, self.width = int(h), int(w)
        meta: dict[str, Any] = self.session.get_modelmeta().custom_metadata_map
        self.letterbox = meta.get("semnav_letterbox", "1") != "0"
        self.class_names = class_names or _names_from_metadata(meta) or COCO_CLASSES
        o0, o1 = outputs[0].shape, outputs[1].shape
        if len(o0) != 3 or len(o1) != 4:
            raise ModelError(f"{p} outputs have shapes {o0} and {o1}: expected [1, 4+nc+32, N] and [1, 32, H/4, W/4]")
        self.path = p
        self.conf_thr = conf_thr
        self.iou_thr = iou_thr

    def raw(self, color: NDArray[np.uint8]) -> tuple[NDArray[np.float32], NDArray[np.float32], Any]:
        x, params = preprocess(color, self.width, self.height, self.letterbox)
        o0, o1 = self.session.run(None, {self.input_name: x})[:2]
        return o0, o1, params

    def detect(self, color: NDArray[np.uint8]) -> list[Detection]:
        """Detections in an (H, W, 3) uint8 RGB image, masks at (H, W)."""
        o0, o1, params = self.raw(color)
        if o1.ndim != 4 or o0.shape[1] - 4 - o1.shape[1] > len(self.class_names):
            raise ModelError(
                f"{self.path}: output shapes {o0.shape}, {o1.shape} do not fit {len(self.class_names)} classes"
            )
        return decode(
            o0,
            o1,
            (self.height, self.width),
            color.shape[:2],
            params,
            self.class_names,
            conf_thr=self.conf_thr,
            iou_thr=self.iou_thr,
        )


def detector_kind(path: str | Path) -> str:
    """``"yoloseg"`` (ours or Ultralytics'), ``"centernet"`` or ``"nanodet"``, from an ``.onnx`` file's metadata."""
    import onnx

    p = Path(path)
    if not p.is_file():
        raise ModelError(f"detector model {p} does not exist")
    try:
        m = onnx.load(str(p), load_external_data=False)
    except Exception as e:  # onnx raises DecodeError and others for a corrupt file
        raise ModelError(f"{p} is not an ONNX model ({type(e).__name__}: {e})") from e
    meta = {e.key: e.value for e in m.metadata_props}
    return meta.get("semnav_kind", "yoloseg")


def load_detector(path: str | Path, conf_thr: float = 0.3, threads: int = 1) -> Any:
    """The detector an ``.onnx`` file holds: :class:`OnnxDetector` (YOLO-seg) or
    :class:`perception.pretrained.BoxDetector` (converted CenterNet / NanoDet)."""
    if detector_kind(path) == "yoloseg":
        return OnnxDetector(path, conf_thr=conf_thr, threads=threads)
    from perception.pretrained import BoxDetector

    return BoxDetector(path, conf_thr=conf_thr, threads=threads)
