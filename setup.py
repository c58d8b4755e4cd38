"""Packages of the wheel, with the firmware sources and the paper runs' references as package data.

Every package under ``mamr_cosim/`` is found (none is listed by hand), and ``fmu_src`` (the FMU
wrappers and the shim's C source, which the FMU builder reads from the installed package).  The
top-level ``firmware/`` and ``tests/reference/`` folders stay where they are in the checkout and go
into the wheel as ``mamr_cosim/_shipped/firmware`` and ``mamr_cosim/_shipped/reference``
(:mod:`mamr_cosim.shipped` finds either copy); ``firmware/build`` is left out.  Everything else
about the package is in pyproject.toml.
"""

from setuptools import find_packages, setup

#: package of shipped data -> its folder in the checkout, and the files it takes from there
SHIPPED = {
    "mamr_cosim._shipped.firmware": ("firmware", ["Makefile", "README.md", "mamr_hil/*.ino", "mamr_hil/*.c",
                                                   "mamr_hil/*.h", "pil/*.c", "test/*.c", "test/*.txt"]),
    "mamr_cosim._shipped.reference": ("tests/reference", ["*.csv", "manifest.json"]),
}

setup(
    packages=find_packages(include=["mamr_cosim*", "fmu_src"]) + sorted(SHIPPED),
    package_dir={name: folder for name, (folder, _) in SHIPPED.items()},
    # the model's .pxd files: the types ``mamr-cosim compile`` gives Cython (mamr_cosim.compiled)
    package_data={"fmu_src": ["*.c"], "mamr_cosim.model": ["*.pxd"]}
    | {name: files for name, (_, files) in SHIPPED.items()},
)
