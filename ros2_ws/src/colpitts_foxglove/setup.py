from setuptools import find_packages, setup

PACKAGE = "colpitts_foxglove"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    description="Live view: the graph's topics, raw and decimated, on a Foxglove WebSocket server (foxglove-sdk).",
    license="Apache-2.0",
    entry_points={"console_scripts": ["bridge = colpitts_foxglove.bridge_node:main"]},
)
