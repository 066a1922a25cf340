"""The segmenter's encoder and decoder quantised to int8 by ONNX Runtime: speed and accuracy.

What it measures
    The trunk (encoder + decoder up to the classifier) exported to ONNX as the 'onnx'
    backend does, then statically quantised (``onnxruntime.quantization.quantize_static``,
    MinMax calibration on 200 training frames) in three forms: QDQ and QOperator with int8
    per-channel weights, and QOperator uint8 per-tensor. For each, one deterministic pass
    per held-out frame (no dropout, no augmentation: eval-seg's protocol) gives the micro
    IoU, the handle IoU and the mean of the per-class IoUs; and the trunk's time on the
    uncertainty path's batch of two inputs, the variants called in turn (medians of 60).
    A measurement, not a product path: nothing in the package runs int8.
How to run
    csac-arm perception make-data --out /tmp/segdata --train 400 --val 600
    .venv/bin/python benchmarks/segmenter_int8.py --data /tmp/segdata [--weights segmenter.pt] [--threads 1] [--json out.json]
"""

from __future__ import annotations

import argparse
import io
import platform
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import torch


def main() -> int:
    import onnxruntime as ort
    from onnxruntime.quantization import CalibrationDataReader, CalibrationMethod, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    from csac_arm.perception.data import load_shards
    from csac_arm.perception.loading import load_segmenter
    from csac_arm.perception.segmenter import frames_to_input
    from csac_arm.perception.train_seg import confusion, metrics_from_confusion
    from csac_arm.perception.uncertainty import _Trunk

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True, help="a make-data folder (train/ for calibration, val/ held out)")
    ap.add_argument("--weights", default="segmenter.pt")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    model = load_segmenter(args.weights).eval()
    train, val = load_shards(Path(args.data) / "train"), load_shards(Path(args.data) / "val")

    def inputs(d, s, e):
        return frames_to_input(torch.from_numpy(d["rgb"][s:e]), torch.from_numpy(d["depth"][s:e].astype(np.float32)),
                               model.cfg.in_channels)

    tmp = Path(tempfile.mkdtemp())
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(_Trunk(model).eval(), (inputs(train, 0, 2),), buf, opset_version=17, dynamo=False,
                          input_names=["xs"], output_names=["trunk"], dynamic_axes={"xs": {0: "n"}, "trunk": {0: "n"}})
    (tmp / "fp32.onnx").write_bytes(buf.getvalue())
    quant_pre_process(str(tmp / "fp32.onnx"), str(tmp / "pre.onnx"))

    class Calibration(CalibrationDataReader):
        def __init__(self):
            self.it = iter([{"xs": inputs(train, s, s + 2).numpy()} for s in range(0, min(200, len(train["rgb"])), 2)])

        def get_next(self):
            return next(self.it, None)

    paths = {"fp32": tmp / "fp32.onnx"}
    u8, s8 = QuantType.QUInt8, QuantType.QInt8
    for name, fmt, act, wt, per_channel in (("qdq-u8s8-per-channel", QuantFormat.QDQ, u8, s8, True),
                                            ("qop-u8s8-per-channel", QuantFormat.QOperator, u8, s8, True),
                                            ("qop-u8u8", QuantFormat.QOperator, u8, u8, False)):
        paths[name] = tmp / f"{name}.onnx"
        quantize_static(str(tmp / "pre.onnx"), str(paths[name]), Calibration(), quant_format=fmt, activation_type=act,
                        weight_type=wt, per_channel=per_channel, calibrate_method=CalibrationMethod.MinMax)

    def session(path):
        o = ort.SessionOptions()
        o.intra_op_num_threads, o.inter_op_num_threads = args.threads, 1
        o.add_session_config_entry("session.intra_op.allow_spinning", "0")
        return ort.InferenceSession(str(path), o, providers=["CPUExecutionProvider"])

    sessions = {k: session(p) for k, p in paths.items()}
    c, res = model.cfg.num_classes, {}
    for k, s in sessions.items():
        cm = np.zeros((c, c), np.int64)
        for a in range(0, len(val["rgb"]), 20):
            x = inputs(val, a, a + 20)
            with torch.inference_mode():
                logits = model.upsample_logits(model.head(torch.from_numpy(s.run(None, {"xs": x.numpy()})[0])))
                logits = torch.nn.functional.interpolate(logits, size=x.shape[-2:], mode="bilinear", align_corners=False)
            cm += confusion(logits.argmax(1).numpy(), val["seg"][a:a + 20], c)
        m = metrics_from_confusion(cm)
        res[k] = dict(micro_iou=m["micro_iou"], handle_iou=m["per_class"]["handle"]["iou"], mean_iou=m["mean_iou"])
    x2 = inputs(val, 0, 2).numpy()
    times = {k: [] for k in sessions}
    for s in sessions.values():
        for _ in range(5):
            s.run(None, {"xs": x2})
    for _ in range(60):
        for k, s in sessions.items():
            t0 = time.perf_counter()
            s.run(None, {"xs": x2})
            times[k].append(1000 * (time.perf_counter() - t0))
    print(f"| trunk variant | ms (2 inputs, {args.threads} thread(s)) | micro IoU | handle IoU | mean IoU |")
    print("|---|---|---|---|---|")
    for k in sessions:
        res[k]["trunk_ms"] = float(np.median(times[k]))
        r = res[k]
        print(f"| {k} | {r['trunk_ms']:.2f} | {r['micro_iou']:.3f} | {r['handle_iou']:.3f} | {r['mean_iou']:.3f} |")
    if args.json:
        from csac_arm.common.io import atomic_write_json

        atomic_write_json(args.json, dict(machine=platform.processor() or platform.machine(), threads=args.threads,
                                          weights=args.weights, frames=len(val["rgb"]), variants=res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
