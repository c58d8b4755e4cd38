"""Every script in examples/ runs, and says what the API says."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mamr_cosim as mc
from mamr_cosim.cache import cache_dir
from mamr_cosim.fmu.build import default_fmu_dir

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCRIPTS = sorted(p.name for p in EXAMPLES.glob("*.py"))
NUMBER = r"[-+]?\d+\.\d+"


@pytest.fixture(scope="module")
def cache(tmp_path_factory, fmu_dir):
    """A per-user cache (``MAMR_COSIM_CACHE``) that holds the session's FMUs where the examples look."""
    root = tmp_path_factory.mktemp("cache")
    shutil.copytree(fmu_dir, root / default_fmu_dir().relative_to(cache_dir()))
    return root


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """An empty working folder, as a user's."""
    return tmp_path_factory.mktemp("examples")


@pytest.fixture(scope="module")
def ran(workdir, cache):
    """Run each example once, on demand; keep its completed process."""
    done = {}

    def run(name):
        if name not in done:
            env = dict(os.environ, MPLBACKEND="Agg", MAMR_COSIM_CACHE=str(cache))
            done[name] = subprocess.run([sys.executable, str(EXAMPLES / name)], cwd=workdir, env=env,
                                        capture_output=True, text=True, timeout=300)
        return done[name]

    return run


@pytest.fixture(scope="module")
def exp1(fmu_dir):
    [sim] = mc.simulate("exp1", mc.default_system(fmu_dir, build=False))
    return sim.summary


def test_the_examples_are_the_documented_four():
    assert SCRIPTS == ["custom_master.py", "custom_plant_fmu.py", "exp1.py", "gain_study.py"]


@pytest.mark.parametrize("name", SCRIPTS)
def test_example_runs(ran, workdir, name):
    proc = ran(name)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout.strip()
    assert not (workdir / "build").exists()      # the FMUs come from the per-user cache


def test_exp1(ran, workdir, exp1):
    out = ran("exp1.py").stdout
    m = re.search(rf"parked after ({NUMBER}) s: position error ({NUMBER}) mm, "
                  rf"heading error ({NUMBER}) deg", out)
    assert m, out
    assert float(m[1]) == pytest.approx(exp1["time_to_park"], abs=0.005)
    assert float(m[2]) == pytest.approx(1000 * exp1["position_error"], abs=0.05)
    run_dir = workdir / "runs" / "examples" / "exp1"
    rows = mc.read_trajectory(run_dir / "trajectory.csv")
    assert f"{len(rows['time'])} samples" in out
    assert all((run_dir / f).stat().st_size > 10_000 for f in ("path.png", "pose.png", "effort.png"))


def test_custom_master_reproduces_the_package_master(ran, exp1):
    out = ran("custom_master.py").stdout
    m = re.search(rf"parked after ({NUMBER}) s \((\d+) steps\) at x=({NUMBER}) m y=({NUMBER}) m "
                  rf"theta=({NUMBER}) deg", out)
    assert m, out
    assert float(m[1]) == pytest.approx(exp1["time_to_park"], abs=1e-9)
    x, y, deg = exp1["final_pose"]
    assert (float(m[3]), float(m[4]), float(m[5])) == pytest.approx((x, y, deg), abs=1e-4)
    assert int(m[2]) == round(exp1["time_to_park"] / 0.01)


def test_gain_study(ran, workdir, exp1):
    out = ran("gain_study.py").stdout
    table = {float(m[1]): float(m[2]) for m in re.finditer(rf"^\s+({NUMBER})\s+({NUMBER})\s", out, re.M)}
    assert sorted(table) == [10.0, 16.0, 24.0], out
    assert table[16.0] == pytest.approx(exp1["time_to_park"], abs=0.005)      # 16 is the default Kp
    assert table[10.0] > table[16.0] > table[24.0]      # a stiffer heading loop parks sooner
    assert (workdir / "runs" / "examples" / "gain_study" / "gain_study.png").stat().st_size > 20_000


def test_user_plant_fmu(ran, workdir, fmu_dir, exp1):
    out = ran("custom_plant_fmu.py").stdout
    pattern = rf"(standard MamrPlant|user SlipperyPlant.fmu): parked after ({NUMBER}) s"
    lines = {m[1]: m for m in re.finditer(pattern, out)}
    assert set(lines) == {"standard MamrPlant", "user SlipperyPlant.fmu"}, out
    assert float(lines["standard MamrPlant"][2]) == pytest.approx(exp1["time_to_park"], abs=0.005)
    user_fmu = workdir / "runs" / "examples" / "custom_plant" / "SlipperyPlant.fmu"
    system = mc.default_system(fmu_dir, build=False)
    # the user's FMU is the same model with other friction: given the standard friction, it is MamrPlant
    [user_std] = mc.simulate("exp1", mc.with_changes(system, plant=user_fmu,
                                                      plant_parameters={"mu_k": 0.7, "mu_s": 0.9}))
    [standard] = mc.simulate("exp1", system)
    assert np.array_equal(user_std.column("plant.x"), standard.column("plant.x"))
    [user] = mc.simulate("exp1", mc.with_changes(system, plant=user_fmu))
    [slippery] = mc.simulate("exp1", mc.with_changes(system, plant_parameters={"mu_k": 0.35, "mu_s": 0.45}))
    assert np.array_equal(user.column("plant.theta"), slippery.column("plant.theta"))
    assert float(lines["user SlipperyPlant.fmu"][2]) == pytest.approx(user.summary["time_to_park"], abs=0.005)
    assert user.summary["units"]["plant"]["model"] == "SlipperyPlant"
    assert not np.array_equal(user.column("plant.x")[:500], standard.column("plant.x")[:500])
