"""ament_python package ``aec_wire``; the python package is a symlink to the repository's
top-level ``aec_wire/`` so colcon builds the same code the venv runs (nothing is copied in git)."""

from setuptools import find_packages, setup

package_name = "aec_wire"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=[package_name, f"{package_name}.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="aec-head maintainers",
    maintainer_email="aec-head@example.org",
    description="The ROS wire layer shared by sim_head and aec_nodes",
    license="Apache-2.0",
)
