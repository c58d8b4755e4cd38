"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""

import pytest

from mamr_cosim.fmu.build import build_all


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    return out


@pytest.fixture(scope="session")
def fmus(fmu_dir):
    return {"plant": fmu_dir / "MamrPlant.fmu", "controller": fmu_dir / "SmcController.fmu"}
