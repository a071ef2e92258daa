from setuptools import find_packages, setup

package_name = "itasc_sim_bridge"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="iTASC ROS 2 maintainers",
    maintainer_email="itasc-ros2@users.noreply.github.com",
    description=(
        "Simulated robot cell (PyBullet): two 6-DOF arms, workpiece, people, F/T sensor, "
        "laser distance sensor, laser scanner and two cameras, as ROS 2 topics."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            # `ros2 run itasc_sim_bridge <name>` finds these in lib/itasc_sim_bridge/; the itasc- names: venv PATH
            "sim_bridge = itasc_sim_bridge.node:main",
            "itasc-sim-bridge = itasc_sim_bridge.node:main",
        ],
    },
)
