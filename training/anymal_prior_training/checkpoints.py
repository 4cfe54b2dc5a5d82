"""Loading training checkpoints without unpickling arbitrary objects.

``torch.load(weights_only=True)`` accepts tensors, containers, strings and numbers only (plus the
numpy array reconstruction our FLD checkpoints use for their normalisation), so a corrupt or
foreign file fails here with its name and the problem, before any of it is used.
"""

from __future__ import annotations

import pathlib
import pickle
import zipfile

import numpy as np
import torch

NUMPY_ARRAYS = [np._core.multiarray._reconstruct, np.ndarray, np.dtype,
                type(np.dtype("float64")), type(np.dtype("float32")), type(np.dtype("int64"))]


class CheckpointError(ValueError):
    pass


def load_checkpoint(path: str | pathlib.Path, required: tuple[str, ...] = ()) -> dict:
    path = pathlib.Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:
        with torch.serialization.safe_globals(NUMPY_ARRAYS):
            ck = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, zipfile.BadZipFile, ValueError, OSError) as e:
        first = str(e).strip().splitlines()[0][:200] if str(e).strip() else type(e).__name__
        raise CheckpointError(f"{path}: not a loadable weights-only checkpoint ({first})") from None
    if not isinstance(ck, dict):
        raise CheckpointError(f"{path}: expected a dict checkpoint, got {type(ck).__name__}")
    missing = [k for k in required if k not in ck]
    if missing:
        raise CheckpointError(f"{path}: checkpoint lacks {missing} (has {sorted(ck)})")
    return ck


def weights_only(ck: dict) -> dict:
    """The checkpoint without its optimizer state (a third of the size): what ships, and what
    ``lowlevel train --resume`` treats as a weights-only resume."""
    return {k: v for k, v in ck.items() if "optimizer" not in k}
