from setuptools import find_packages, setup

PACKAGE = "colpitts_core"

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
    description="ROS-free numerical core of the Colpitts synchronisation (model, law, simulator, cost, optimisers).",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
