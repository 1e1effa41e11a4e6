from setuptools import find_packages, setup

PACKAGE = "colpitts_slave"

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
    description="Slave Colpitts oscillator node: advances eq. (2) with the control input held over the step.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["slave = colpitts_slave.slave_node:main"]},
)
