from setuptools import find_packages, setup

PACKAGE = "colpitts_recorder"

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
    description="Recorder node writing MCAP bags in the rosbag2 layout, and recovery of damaged bags.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["recorder = colpitts_recorder.cli:main"]},
)
