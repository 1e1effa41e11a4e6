from setuptools import find_packages, setup

PACKAGE = "colpitts_graph"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["fastdds_profiles.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    description="Shared ROS-side pieces of the graph: names, QoS, spin loop, node container, node support, heartbeats, "
    "publish logs, signals, parameter services and their client API.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["container = colpitts_graph.container:main"]},
)
