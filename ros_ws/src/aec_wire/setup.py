"""ament_python package ``aec_wire`` (messages, QoS, parameters, spinning, topic names).

Its python package is a symlink to the repository's ``aec_wire/``; it has no executables.
"""

from setuptools import setup

PKG = "aec_wire"
setup(
    name=PKG, version="0.1.0", packages=[PKG], zip_safe=False, install_requires=["setuptools"],
    data_files=[("share/ament_index/resource_index/packages", [f"resource/{PKG}"]),
                (f"share/{PKG}", ["package.xml"])],
    maintainer="aec-head maintainers", maintainer_email="aec-head@example.org",
    description="The ROS wire layer shared by sim_head and aec_nodes", license="Apache-2.0",
)
