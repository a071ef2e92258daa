from setuptools import find_packages, setup

package_name = "itasc_contour_vision"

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
        "Vision contour estimator: cue integration, flood fill with an automatic threshold, natural cubic "
        "spline, knot tracking with an ISEF edge detector; tangent and curvature at the contact point."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            # `ros2 run itasc_contour_vision <name>` finds these in lib/itasc_contour_vision/;
            # the itasc- names are for the venv PATH
            "contour_estimator = itasc_contour_vision.node:main",
            "itasc-contour-estimator = itasc_contour_vision.node:main",
        ],
    },
)
