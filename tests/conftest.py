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


_EXIT = {}


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session, exitstatus):
    _EXIT["status"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """End the test process with pytest's status once everything is reported and written.

    This process loads the FMUs in-process (fmpy): pythonfmu's library is C++ with
    STB_GNU_UNIQUE symbols, so glibc never unloads it, and its static destructors run at exit
    after the interpreter finalized, now and then corrupting the heap there ("corrupted
    double-linked list", abort) after every test has passed. Results are unaffected; the
    exit is skipped, not the checks.
    """
    import os
    import sys

    if "status" in _EXIT:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT["status"])
