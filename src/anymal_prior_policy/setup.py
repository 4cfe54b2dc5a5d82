from glob import glob

from setuptools import find_packages, setup

package_name = "anymal_prior_policy"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/config", glob("config/*.yaml")),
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
