"""Package discovery: every package under src/, plus the generated modules installed as stridemap._generated.

Everything else about the build is in pyproject.toml.
"""
from setuptools import find_packages, setup

setup(packages=[*find_packages("src"), "stridemap._generated", "stridemap._generated.equations"])
