"""Corrupt, truncated, foreign and mismatched model artifacts are refused at load, naming the file and
the problem; nothing is unpickled (a pickle that would run code is refused without running it)."""

from __future__ import annotations

import json
import os
import pathlib
import shutil

import pytest
import torch

from anymal_prior_policy.manifest import ManifestError
from anymal_prior_policy.runtime import LowLevel, Student
from anymal_prior_training.checkpoints import CheckpointError, load_checkpoint
from anymal_prior_training.fld.train import load_model


class _RunsCode:
    """Unpickling this calls os.system: what loading a hostile checkpoint through pickle would do."""

    def __init__(self, marker: pathlib.Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _copy(src: pathlib.Path, dst: pathlib.Path) -> pathlib.Path:
    shutil.copytree(src, dst)
    return dst


def test_fld_artifacts_refused_by_name(tiny_exports, tmp_path):
    fld = _copy(tiny_exports["fld"], tmp_path / "fld") / "fld.pt"
    good = fld.read_bytes()
    fld.write_bytes(good[: len(good) // 3])
    with pytest.raises(CheckpointError, match=r"fld\.pt: not a loadable weights-only checkpoint"):
        load_model(fld)
    fld.write_bytes(b"")
    with pytest.raises(CheckpointError, match=r"fld\.pt"):
        load_model(fld)
    marker = tmp_path / "pwned"
    torch.save({"format": "anymal_prior.fld/1", "state_dict": _RunsCode(marker)}, fld)
    with pytest.raises(CheckpointError, match=r"fld\.pt: not a loadable weights-only checkpoint"):
        load_model(fld)
    assert not marker.exists()  # refused before any of it ran
    ck = load_checkpoint(tiny_exports["fld"] / "fld.pt")
    torch.save(dict(ck, format="someone_else/3"), fld)
    with pytest.raises(ValueError, match=r"fld\.pt: not an FLD checkpoint"):
        load_model(fld)
    torch.save(dict(ck, config=dict(ck["config"], latent_channels=ck["config"]["latent_channels"] + 2)), fld)
    with pytest.raises(CheckpointError, match=r"fld\.pt: weights do not fit"):
        load_model(fld)
    torch.save({k: v for k, v in ck.items() if k != "channels"}, fld)
    with pytest.raises(CheckpointError, match=r"fld\.pt: checkpoint lacks \['channels'\]"):
        load_model(fld)
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        load_model(tmp_path / "nope.pt")


def test_policy_checkpoints_refused_by_name(tiny_exports, tmp_path):
    ck = tmp_path / "model.pt"
    marker = tmp_path / "pwned"
    torch.save({"actor_state_dict": _RunsCode(marker)}, ck)
    with pytest.raises(CheckpointError, match=r"model\.pt: not a loadable weights-only checkpoint"):
        load_checkpoint(ck, ("actor_state_dict",))
    assert not marker.exists()
    torch.save({"iter": 3}, ck)
    with pytest.raises(CheckpointError, match=r"lacks \['actor_state_dict', 'critic_state_dict'\]"):
        load_checkpoint(ck, ("actor_state_dict", "critic_state_dict"))
    ck.write_bytes(b"PK\x03\x04 truncated zip")
    with pytest.raises(CheckpointError, match=r"model\.pt"):
        load_checkpoint(ck)


def test_exports_refused_by_name(tiny_exports, tmp_path):
    low = _copy(tiny_exports["lowlevel"], tmp_path / "lowlevel")
    _copy(tiny_exports["fld"], tmp_path / "fld")  # the export names its FLD relative to itself
    (low / "policy.onnx").write_bytes((low / "policy.onnx").read_bytes()[:100])  # truncated
    with pytest.raises(ManifestError, match=r"policy\.onnx does not match its sha256"):
        LowLevel(low)
    m = json.loads((low / "manifest.json").read_text())
    from anymal_prior_policy.manifest import sha256
    m["files"]["policy"]["sha256"] = sha256(low / "policy.onnx")  # a manifest rewritten to match the damage
    (low / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(ManifestError, match=r"policy\.onnx: not a loadable ONNX model"):
        LowLevel(low)
    with pytest.raises(ManifestError, match="manifest format"):
        LowLevel(tiny_exports["student"])  # a student export where the prior is expected
    good_low = LowLevel(tiny_exports["lowlevel"])
    with pytest.raises(ManifestError, match="manifest format"):
        Student(tiny_exports["lowlevel"], good_low, 208, 288)  # and the other way round
    (low / "manifest.json").write_text(json.dumps({"format": m["format"]})[:-3])
    with pytest.raises(ManifestError, match=r"manifest\.json: not a readable JSON manifest"):
        LowLevel(low)
    with pytest.raises(ManifestError, match="no manifest"):
        LowLevel(tmp_path / "empty_dir")
