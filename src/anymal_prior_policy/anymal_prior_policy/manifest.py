"""Exported-policy manifests: what an export must say about itself, and the one check of it.

The policy node, the training evaluation and the tests load every exported policy through
``load_manifest`` + ``check_manifest`` before anything runs. A mismatch is refused with the manifest
file and the field named (``actuation.kp: the policy has 40.0, this runtime 80.0``): a policy
trained under other gains, scales, rates, observation layout, joint order or FLD would run and
silently do something else. Nothing here is read through pickle.
"""

from __future__ import annotations

import hashlib
import json
import math
import pathlib
from typing import Any

LOWLEVEL_FORMAT = "anymal_prior.lowlevel_policy/2"


class ManifestError(ValueError):
    """An export that must not be run here; the message names the file and the field."""


def sha256(path: str | pathlib.Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def load_manifest(folder: str | pathlib.Path, expected_format: str = LOWLEVEL_FORMAT) -> dict:
    """Read ``folder/manifest.json`` and check its format and that the files it names are there and
    unchanged (sha256)."""
    path = pathlib.Path(folder) / "manifest.json"
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise ManifestError(f"{path}: no manifest (an export is a folder with manifest.json and its files)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ManifestError(f"{path}: not a readable JSON manifest ({e})") from None
    if not isinstance(manifest, dict):
        raise ManifestError(f"{path}: expected a JSON object")
    if manifest.get("format") != expected_format:
        raise ManifestError(f"{path}: manifest format {manifest.get('format')!r}, expected {expected_format!r}")
    for key, entry in (manifest.get("files") or {}).items():
        f = (path.parent / entry["path"]).resolve()
        if pathlib.PurePath(entry["path"]).is_absolute():
            raise ManifestError(f"{path}: files.{key}: absolute path {entry['path']!r}; exports name files relative to themselves")
        if not f.is_file():
            raise ManifestError(f"{path}: files.{key}: {entry['path']} is missing")
        if sha256(f) != entry["sha256"]:
            raise ManifestError(f"{path}: files.{key}: {entry['path']} does not match its sha256 (changed or corrupt)")
    manifest["_path"] = str(path)
    return manifest


def check_manifest(manifest: dict, expected: dict[str, Any], rtol: float = 1e-6) -> None:
    """Every key of ``expected`` (nested dicts and lists compared leaf by leaf) must equal the
    manifest's; the first difference is raised, named by its dotted path."""
    where = manifest.get("_path", "manifest")
    for key, want in expected.items():
        if key not in manifest:
            raise ManifestError(f"{where}: field '{key}' is missing")
        problem = _differs(manifest[key], want, key, rtol)
        if problem:
            raise ManifestError(f"{where}: {problem}")


def _differs(have: Any, want: Any, name: str, rtol: float) -> str:
    if isinstance(want, dict):
        if not isinstance(have, dict):
            return f"{name}: expected a mapping, the policy has {have!r}"
        for k, w in want.items():
            if k not in have:
                return f"{name}.{k}: missing in the policy's manifest"
            p = _differs(have[k], w, f"{name}.{k}", rtol)
            if p:
                return p
        return ""
    if isinstance(want, (list, tuple)):
        if not isinstance(have, (list, tuple)) or len(have) != len(want):
            return f"{name}: the policy has {_short(have)}, this runtime {_short(want)}"
        for i, (h, w) in enumerate(zip(have, want)):
            p = _differs(h, w, f"{name}[{i}]", rtol)
            if p:
                return f"{name}: the policy has {_short(have)}, this runtime {_short(want)} ({p})" if not isinstance(w, (dict, list)) else p
        return ""
    if isinstance(want, float) or isinstance(have, float):
        try:
            ok = math.isclose(float(have), float(want), rel_tol=rtol, abs_tol=1e-9)
        except (TypeError, ValueError):
            ok = False
        return "" if ok else f"{name}: the policy has {have!r}, this runtime {want!r}"
    return "" if have == want else f"{name}: the policy has {have!r}, this runtime {want!r}"


def _short(v: Any) -> str:
    s = repr(v)
    return s if len(s) <= 80 else s[:77] + "..."
