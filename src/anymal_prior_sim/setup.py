from glob import glob

from setuptools import find_packages, setup

package_name = "anymal_prior_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/config", glob("config/*.yaml") + glob("config/*.xml")),
        (f"share/{package_name}/launch", glob("launch/*.launch.py")),
        (f"share/{package_name}/foxglove", glob("foxglove/*.json")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="anymal_prior developers",
    maintainer_email="dev@anymal-prior.invalid",
    description="MuJoCo simulation bridge for ANYmal-D",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "bridge = anymal_prior_sim.bridge_node:main",
            "render = anymal_prior_sim.render_cli:main",
            "record_bag = anymal_prior_sim.bag_record:main",
            "play_bag = anymal_prior_sim.bag_play:main",
            "reindex_bag = anymal_prior_sim.bag_reindex:main",
            "urdf = anymal_prior_sim.urdf:main",
            "fault_relay = anymal_prior_sim.fault_relay:main",
        ],
    },
)
