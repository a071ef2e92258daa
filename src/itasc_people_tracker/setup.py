from setuptools import find_packages, setup

package_name = "itasc_people_tracker"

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
        "People tracker on a 2D laser scanner: probabilistic background subtraction, variational "
        "Bayesian clustering, JPDAF and sample-based JPDAF, discrete person-count estimator."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            # `ros2 run itasc_people_tracker <name>` finds these in lib/itasc_people_tracker/
            "people_tracker = itasc_people_tracker.node:main",
            "itasc-people-tracker = itasc_people_tracker.node:main",
        ],
    },
)
