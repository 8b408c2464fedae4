"""ament_python package `disco_ros`: the DISCO grasping cell (nodes, runtime, sim bridge), its laboratory (disco_lab) and the `disco` command line (disco_cli)."""
import os
from glob import glob

from setuptools import find_namespace_packages, setup

PACKAGE = "disco_ros"

# One console entry point per node so `ros2 run disco_ros <node>` works on a Jazzy machine; the
# names match the `executable` fields of config/cells/*.yaml.
NODES = {
    "capture": "disco_ros.nodes.capture:main",
    "keyframe_reasoner": "disco_ros.nodes.keyframe_reasoner:main",
    "grasp_sampler": "disco_ros.nodes.grasp_sampler:main",
    "executor": "disco_ros.nodes.executor:main",
    "orchestrator": "disco_ros.nodes.orchestrator:main",
    "console": "disco_ros.nodes.console:main",
    "sim_bridge": "sim_bridge.node:main",
}


def share(pattern: str) -> list[str]:
    return sorted(p for p in glob(pattern, recursive=True) if not p.endswith("/"))


def share_tree(root: str) -> list[tuple[str, list[str]]]:
    """data_files entries installing every file under root into share/disco_ros/<its own dir>."""
    files = [p for p in glob(f"{root}/**/*", recursive=True) if os.path.isfile(p)]
    dirs = sorted({os.path.dirname(f) for f in files})
    return [(f"share/{PACKAGE}/{d}", sorted(f for f in files if os.path.dirname(f) == d)) for d in dirs]


setup(
    name=PACKAGE,
    version="0.1.0",
    # namespace discovery: data-only folders (launch files, assets) are package folders
    # too, so setuptools ships their package_data without "absent from packages" warnings
    packages=find_namespace_packages(include=["disco_core*", "disco_ros*", "sim_bridge*", "disco_lab*", "disco_cli*"],
                                     exclude=["*.__pycache__"]),
    include_package_data=True,
    package_data={"sim_bridge": ["assets/**/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", share("disco_ros/launch/*.launch.py")),
        (f"share/{PACKAGE}/config", share("config/*.yaml") + share("config/*.xml")),
        (f"share/{PACKAGE}/config/cells", share("config/cells/*.yaml")),
        (f"share/{PACKAGE}/config/calibration", share("config/calibration/*.yaml")),
        (f"share/{PACKAGE}/config/foxglove", share("config/foxglove/*.json")),
        *share_tree("models"),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="DISCO ROS maintainers",
    maintainer_email="disco-ros@example.org",
    description="DISCO language-conditioned grasping cell for the Franka Panda",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [f"{name} = {target}" for name, target in NODES.items()]
        + ["disco = disco_cli:main"],
    },
)
