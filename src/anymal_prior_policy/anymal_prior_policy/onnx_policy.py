"""Exported networks run with onnxruntime: no torch, no pickle, one thread by default.

Used by the policy node and by training's evaluation, so a policy is evaluated the way it is run.
"""

from __future__ import annotations

import pathlib

import numpy as np

from .manifest import ManifestError


def session(path: str | pathlib.Path, threads: int = 1):
    """An onnxruntime CPU session; a file it cannot load is refused with the file named."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    try:
        return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    except Exception as e:  # noqa: BLE001 - onnxruntime raises several types for a bad file
        raise ManifestError(f"{path}: not a loadable ONNX model ({str(e).splitlines()[0][:200]})") from None


class OnnxPolicy:
    """A feed-forward policy: observation [N, D] float32 -> action [N, A]."""

    def __init__(self, path: str | pathlib.Path, threads: int = 1):
        self.session = session(path, threads)
        inp = self.session.get_inputs()
        if len(inp) != 1:
            raise ManifestError(f"{path}: expected one input, the model has {[i.name for i in inp]}")
        self.input_name = inp[0].name
        self.input_size = inp[0].shape[-1]
        self.output_name = self.session.get_outputs()[0].name

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float32)
        if x.ndim == 1:
            return self.session.run([self.output_name], {self.input_name: x[None]})[0][0]
        if x.shape[-1] != self.input_size:
            raise ValueError(f"observation of {x.shape[-1]} values, the policy takes {self.input_size}")
        # exported with a batch of 1: run rows one at a time when the graph's batch is fixed
        if self.session.get_inputs()[0].shape[0] == 1 and len(x) != 1:
            return np.concatenate([self.session.run([self.output_name], {self.input_name: r[None]})[0] for r in x])
        return self.session.run([self.output_name], {self.input_name: x})[0]
