import json
import os
from glob import glob

from setuptools import find_packages, setup

package_name = "anymal_prior_policy"
HERE = os.path.dirname(os.path.abspath(__file__))
ARTIFACTS = os.path.join("..", "..", "training", "artifacts")  # relative to this file, as data_files need
SHIPPED_EXPORTS = ("lowlevel", "student_wip")  # the policy node's default prior (and the trained student)


def export_files(names=SHIPPED_EXPORTS):
    """data_files for share/<pkg>/artifacts: each export's manifest and the files it names (the FLD
    lives beside the prior: ../fld_*/), at the same relative places, so the manifest's paths and
    sha256 checks hold in the install space. Missing exports (a tree without training/) are left out."""
    out = {}
    for name in names:
        manifest = os.path.join(ARTIFACTS, name, "manifest.json")
        if not os.path.isfile(os.path.join(HERE, manifest)):
            continue
        files = [manifest] + [os.path.normpath(os.path.join(ARTIFACTS, name, e["path"]))
                              for e in json.load(open(os.path.join(HERE, manifest)))["files"].values()]
        for f in files:
            if f.endswith(".onnx") and os.path.isfile(os.path.join(HERE, f + ".data")):
                files.append(f + ".data")  # ONNX external weights, loaded beside the model
        for f in files:
            dest = os.path.join(f"share/{package_name}/artifacts", os.path.dirname(os.path.relpath(f, ARTIFACTS)))
            out.setdefault(dest, []).append(f)
    return sorted(out.items())


setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/config", glob("config/*.yaml")),
        (f"share/{package_name}/launch", glob("launch/*.launch.py")),
        *export_files(),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="anymal_prior developers",
    maintainer_email="dev@anymal-prior.invalid",
    description="Perception and policy nodes of the ANYmal-D motion-prior stack",
    license="BSD-3-Clause",
    entry_points={"console_scripts": [
        "perception = anymal_prior_policy.perception_node:main",
        "policy = anymal_prior_policy.policy_node:main",
        "send_goal = anymal_prior_policy.send_goal:main",
        "replay_policy = anymal_prior_policy.replay:main",
    ]},
)
