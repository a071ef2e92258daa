import os
from glob import glob

from setuptools import find_packages, setup

package_name = "itasc_core"
# The project's config/ (cell, task, experiments, people scenarios), installed to share/itasc_core/config
# so an installed solver finds it without the source tree (itasc_core.description.cell.find_config_dir).
_here = os.path.dirname(os.path.abspath(__file__))
_config = os.path.join(_here, "..", "..", "config")
config_files = {}
for f in sorted(glob(os.path.join(_config, "**", "*.yaml"), recursive=True)):
    sub = os.path.relpath(os.path.dirname(f), _config)
    dest = os.path.normpath(os.path.join("share", package_name, "config", sub))
    config_files.setdefault(dest, []).append(os.path.relpath(f, _here))

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={"itasc_core.description": ["urdf/*.urdf"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        *config_files.items(),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="iTASC ROS 2 maintainers",
    maintainer_email="itasc-ros2@users.noreply.github.com",
    description=(
        "iTASC core: task model (virtual kinematic chains, loops, constraints), automatic derivation of "
        "A and B, prioritised solver, EKF on uncertainty coordinates; the solver node, the experiment "
        "launcher and the MCAP bag tools."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            # `ros2 run itasc_core <name>` finds these in lib/itasc_core/; the itasc- names: venv PATH
            "solver = itasc_core.nodes.solver_node:main",
            "experiment = itasc_core.nodes.experiment:main",
            "task_info = itasc_core.nodes.task_info:main",
            "record = itasc_core.bag.record:main",
            "play = itasc_core.bag.play:main",
            "bag_info = itasc_core.bag.info:main",
            "itasc-solver = itasc_core.nodes.solver_node:main",
            "itasc-experiment = itasc_core.nodes.experiment:main",
            "itasc-task-info = itasc_core.nodes.task_info:main",
            "itasc-record = itasc_core.bag.record:main",
            "itasc-play = itasc_core.bag.play:main",
            "itasc-bag-info = itasc_core.bag.info:main",
        ],
    },
)
