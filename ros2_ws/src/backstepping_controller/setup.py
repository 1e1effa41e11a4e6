from setuptools import find_packages, setup

PACKAGE = "backstepping_controller"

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
    description=(
        "Backstepping synchronisation controller node: U from master and slave states, enable service, live gains."
    ),
    license="Apache-2.0",
    entry_points={"console_scripts": ["controller = backstepping_controller.controller_node:main"]},
)
