"""ament_python package refmrac_ros (also installable with pip)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "refmrac_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={package_name: ["py.typed", "orchestration/fastdds_profile.xml", "orchestration/fastdds_link_profile.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", sorted(glob("config/*.yaml"))),
    ],
    python_requires=">=3.10",
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="refmrac_ros developers",
    maintainer_email="refmrac@example.com",
    description="Adaptive leader-follower tracking (MRAC with an unknown reference system) in ROS 2",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "refmrac-sim = refmrac_ros.cli.sim:entry",
            "refmrac-sweep = refmrac_ros.cli.sweep:entry",
            "refmrac-run = refmrac_ros.cli.run:entry",
            "refmrac-params = refmrac_ros.cli.params:entry",
            "refmrac-report = refmrac_ros.cli.report:entry",
            "refmrac-compare = refmrac_ros.cli.compare:entry",
            "refmrac-replay = refmrac_ros.cli.replay:entry",
            "refmrac-start = refmrac_ros.cli.start:entry",
            "refmrac-recover = refmrac_ros.cli.recover:entry",
            "refmrac-leader = refmrac_ros.nodes.leader:entry",
            "refmrac-follower = refmrac_ros.nodes.follower:entry",
            "refmrac-controller = refmrac_ros.nodes.controller:entry",
            "refmrac-recorder = refmrac_ros.nodes.recorder:entry",
            "refmrac-container = refmrac_ros.nodes.container:entry",
        ],
    },
)
