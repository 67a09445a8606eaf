"""Package discovery for setuptools (the rest of the metadata is in pyproject.toml).

Every subpackage of ``drake_dmp`` is found by ``find_packages``, so a new one cannot be left
out of the wheel; the top-level ``models/`` folder (the ROS package ``drake_dmp`` that
``package://drake_dmp/...`` names) is installed as the package data ``drake_dmp.models``.
pyproject.toml alone cannot both discover packages and map one from another folder.
"""

from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["drake_dmp", "drake_dmp.*"]) + ["drake_dmp.models"],
    package_dir={"drake_dmp.models": "models"},
)
