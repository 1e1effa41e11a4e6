from setuptools import find_packages, setup

PACKAGE = "colpitts_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", ["config/paper_gains.yaml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    description="Launcher (layouts, supervisor, run logs, status line) and parameter command of the Colpitts graph.",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
