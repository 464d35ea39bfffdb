"""ament_python package ``sim_head``; the python package is a symlink to the repository's
top-level ``sim_head/`` so colcon builds the same code the venv runs (nothing is copied in git).
The head URDF is installed to ``share/sim_head/urdf``."""

from glob import glob

from setuptools import find_packages, setup

package_name = "sim_head"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=[package_name, f"{package_name}.*"]),
    package_data={package_name: ["urdf/*.urdf", "py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        # the URDF where robot_state_publisher launch files look (sim_head.urdf_model.urdf_path)
        (f"share/{package_name}/urdf", glob(f"{package_name}/urdf/*.urdf")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="aec-head maintainers",
    maintainer_email="aec-head@example.org",
    description="Simulated iCub-like stereo head and its ROS 2 node",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_head_node = sim_head.head_node:main",
        ],
    },
)
