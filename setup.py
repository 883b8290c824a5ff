"""fcp_walker: an ament_python package (also installable with plain pip)."""
import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "fcp_walker"


def _tree(src):
    """data_files entries that copy the folder `src` below share/<package>/."""
    out = {}
    for path in glob(os.path.join(src, "**", "*"), recursive=True):
        if os.path.isfile(path):
            dest = os.path.join("share", PACKAGE, os.path.dirname(path))
            out.setdefault(dest, []).append(path)
    return sorted(out.items())


# Each node has a `fcp-*` console script and the short name `ros2 run fcp_walker NAME` uses.
ENTRY_POINTS = [
    "fcp-segment = fcp_segment.node:main",
    "segment = fcp_segment.node:main",
    "fcp-sim-bridge = fcp_sim_bridge.node:main",
    "sim_bridge = fcp_sim_bridge.node:main",
    "fcp-planner = fcp_planner.node:main",
    "planner = fcp_planner.node:main",
    "fcp-walk = fcp_bringup.launch.cli:main",
    "fcp-record = fcp_bringup.recording.recorder:main",
    "fcp-replay = fcp_bringup.recording.replay:main",
    "fcp-metrics = fcp_bringup.analysis.cli:main",
]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["fcp_common*", "fcp_segment*", "fcp_sim_bridge*", "fcp_planner*", "fcp_bringup*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ] + _tree("config"),
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="fcp_walker maintainers",
    maintainer_email="maintainers@users.noreply.fcpwalker.example",
    description="Decentralised FCP walking control for segmented multi-legged robots",
    license="Apache-2.0",
    python_requires=">=3.11",
    entry_points={"console_scripts": ENTRY_POINTS},
)
