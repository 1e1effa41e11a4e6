from setuptools import find_packages, setup

PACKAGE = "sso_tuner"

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
    description="Shark smell optimisation (and a PSO baseline) of the backstepping gains; command line and tuner node.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["tuner = sso_tuner.tuner_node:main", "sso_tuner = sso_tuner.cli:main"]},
)
