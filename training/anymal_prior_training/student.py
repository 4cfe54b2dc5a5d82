"""The student's export: ONNX graph (GRU belief encoder + high-level head) and its manifest.

  python -m anymal_prior_training.student export-random --lowlevel training/artifacts/lowlevel --out runs/student_random

Until distillation ("Task training, part 2") ships a trained student, ``export-random`` writes a
randomly initialised one with a complete, checked manifest: labelled untrained in the manifest, it
exists so that the policy node's goal control, its checks and its tests run end to end.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import torch

from anymal_prior_policy.foot_scan import RingPattern
from anymal_prior_policy.manifest import load_manifest, sha256
from anymal_prior_policy.observations import student_policy
from anymal_prior_policy.runtime import STUDENT_FORMAT, student_expectations
from anymal_prior_policy.sparse_lidar import SparseCone

from .models.student import StudentPolicy, export_onnx


def export(model: StudentPolicy, lowlevel: pathlib.Path, out: pathlib.Path, trained: str) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    export_onnx(model, str(out / "student.onnx"))
    ll = load_manifest(lowlevel)
    scan_points, cone = 4 * RingPattern().points_per_foot, SparseCone()
    manifest = {
        "format": STUDENT_FORMAT,
        "files": {"policy": {"path": "student.onnx", "sha256": sha256(out / "student.onnx")}},
        **student_expectations(scan_points, cone.size),
        "gru": {"hidden": model.hidden, "layers": model.layers, "inputs": ["obs", "h_in"], "outputs": ["action", "h_out"]},
        "lowlevel": {"policy_sha256": ll["files"]["policy"]["sha256"], "fld_sha256": ll["files"]["fld"]["sha256"]},
        "perception": {"ring_radii": list(RingPattern().radii), "ring_counts": list(RingPattern().counts),
                       "sparse": {"num_azimuth": cone.num_azimuth, "num_elevation": cone.num_elevation,
                                  "elevation_deg": [cone.elevation_min_deg, cone.elevation_max_deg],
                                  "max_range": cone.max_range}},
        "trained": trained,
    }
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1))
    return manifest


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("export-random", help="a randomly initialised student (for tests and the node's plumbing)")
    r.add_argument("--lowlevel", required=True, help="the low-level export it is paired with")
    r.add_argument("--out", required=True)
    r.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    torch.manual_seed(args.seed)
    model = StudentPolicy(student_policy().size)
    m = export(model, pathlib.Path(args.lowlevel), pathlib.Path(args.out), trained="no: random initialisation")
    print(f"wrote an UNTRAINED student ({m['observation_size']} inputs) to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
