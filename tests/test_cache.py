"""Built FMUs and the built firmware go to a per-user cache keyed by their sources' hash, never to the
folder a user runs from; the shipped firmware and references are found in a checkout."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mamr_cosim import shipped
from mamr_cosim.cache import cache_dir
from mamr_cosim.errors import ConfigError
from mamr_cosim.fmu.build import (
    FMUS,
    default_fmu_dir,
    ensure_fmus,
    fmu_paths,
    fmus_stale,
    model_hash,
    packer_digest,
)
from mamr_cosim.hil.pil import build_dir, firmware_dir, sources_hash
from mamr_cosim.verify import verify_scenarios

ROOT = Path(__file__).resolve().parent.parent


def test_the_cache_is_the_override_else_xdg_else_home(monkeypatch, tmp_path):
    monkeypatch.setenv("MAMR_COSIM_CACHE", str(tmp_path / "mine"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "mine"
    monkeypatch.delenv("MAMR_COSIM_CACHE")
    assert cache_dir() == tmp_path / "xdg" / "mamr-cosim"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/cache")      # not absolute: ignored, as XDG says
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == tmp_path / "home" / ".cache" / "mamr-cosim"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache_dir() == tmp_path / "home" / ".cache" / "mamr-cosim"


def test_the_default_fmu_folder_is_in_the_cache_named_by_the_model_hash(monkeypatch, tmp_path):
    monkeypatch.setenv("MAMR_COSIM_CACHE", str(tmp_path))
    py = f"py{sys.version_info.major}{sys.version_info.minor}"
    key = f"{model_hash()}-{packer_digest()}-{py}"
    assert default_fmu_dir() == tmp_path / "fmus" / key
    assert fmu_paths() == {name: tmp_path / "fmus" / key / f"{name}.fmu" for name in FMUS}


def test_the_cache_key_changes_with_the_build_script_or_the_shim(monkeypatch, tmp_path):
    """The model hash leaves them out, so the key names them separately: an edited shim
    must never be served an FMU packed with the old one."""
    import mamr_cosim.fmu.build as build

    shim = tmp_path / "fmi2_error_shim.c"
    shim.write_text("int x;\n")
    monkeypatch.setattr(build, "source_files", lambda model_root=None: build.hashed_files() + [shim])
    before = packer_digest()
    shim.write_text("int y;\n")
    assert packer_digest() != before


def test_ensure_fmus_builds_into_the_cache_and_nothing_into_the_current_folder(monkeypatch, tmp_path,
                                                                               fmu_dir):
    monkeypatch.setenv("MAMR_COSIM_CACHE", str(tmp_path / "cache"))
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert fmus_stale()
    paths = ensure_fmus()
    assert set(paths) == set(FMUS)
    assert all(p.parent == default_fmu_dir() and p.is_file() for p in paths.values())
    assert list(work.iterdir()) == []
    # every FMU replaced its file in one rename: no partial file is left beside them
    assert sorted(p.name for p in default_fmu_dir().iterdir()) == sorted(f"{n}.fmu" for n in FMUS)
    # the folder is named after every source: a reinstall, which renews the sources' times, rebuilds nothing
    os.utime(paths["MamrPlant"], (0, 0))
    assert not fmus_stale() and not fmus_stale(default_fmu_dir())
    # a folder given is still checked against the sources' times
    given = tmp_path / "given"
    shutil.copytree(fmu_dir, given)
    assert not fmus_stale(given)
    os.utime(given / "MamrPlant.fmu", (0, 0))
    assert fmus_stale(given)


def test_a_checkout_finds_its_own_firmware_and_references():
    assert firmware_dir() == ROOT / "firmware" == shipped.firmware_source()
    assert shipped.reference_dir() == ROOT / "tests" / "reference"
    assert not shipped.is_packaged(shipped.reference_dir())


def test_with_neither_copy_the_firmware_is_a_one_line_error(monkeypatch, tmp_path):
    monkeypatch.setattr(shipped, "PACKAGED", tmp_path / "none")
    monkeypatch.setattr(shipped, "CHECKOUT", tmp_path)
    with pytest.raises(ConfigError, match="no firmware sources: neither .* holds a Makefile"):
        shipped.firmware_source()
    assert shipped.reference_dir() == tmp_path / "tests" / "reference"


def test_the_wheels_copy_comes_first_and_verify_update_refuses_to_rewrite_it(monkeypatch, tmp_path):
    packaged = tmp_path / "_shipped"
    (packaged / "reference").mkdir(parents=True)
    (packaged / "reference" / "manifest.json").write_text("{}")
    monkeypatch.setattr(shipped, "PACKAGED", packaged)
    assert shipped.reference_dir() == packaged / "reference" and shipped.is_packaged(packaged / "reference")
    assert shipped.firmware_source() == ROOT / "firmware"           # no firmware in that copy: the checkout's
    with pytest.raises(ConfigError, match="installed package's: --update does not rewrite them"):
        verify_scenarios(update=True)
    assert (packaged / "reference" / "manifest.json").read_text() == "{}"


def test_the_firmware_builds_into_the_cache_named_by_its_sources(monkeypatch, tmp_path):
    monkeypatch.setenv("MAMR_COSIM_CACHE", str(tmp_path / "cache"))
    assert build_dir() == tmp_path / "cache" / "firmware" / sources_hash()
    copy = tmp_path / "fw"
    shutil.copytree(firmware_dir(), copy)
    (copy / "build").mkdir(exist_ok=True)
    (copy / "build" / "junk.o").write_text("built files do not count")
    assert sources_hash(copy) == sources_hash()
    (copy / "mamr_hil" / "mamr_hil.ino").write_text((copy / "mamr_hil" / "mamr_hil.ino").read_text() + "\n")
    assert sources_hash(copy) != sources_hash() and build_dir(copy) != build_dir()


def test_the_console_entry_point_ends_with_os_exit_after_flushing(tmp_path):
    """One code path for ``mamr-cosim`` and ``python -m mamr_cosim.cli``: the status is main's, the
    output is all there, and nothing runs at interpreter exit (an atexit handler is skipped)."""
    script = ("import atexit, sys; atexit.register(lambda: print('atexit ran', flush=True)); "
              "sys.argv = ['mamr-cosim'] + sys.argv[1:]; "
              "from mamr_cosim.cli import console_main; console_main()")
    env = dict(os.environ, PYTHONPATH=str(ROOT))

    def run(*argv):
        return subprocess.run([sys.executable, *argv], capture_output=True, text=True, env=env, cwd=tmp_path,
                              timeout=120)

    ok = run("-c", script, "scenarios")
    assert ok.returncode == 0 and "exp1" in ok.stdout and "atexit ran" not in ok.stdout
    bad = run("-c", script, "run", "--t-stop", "x")
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "atexit ran" not in bad.stdout
    module = run("-m", "mamr_cosim.cli", "scenarios")
    assert module.returncode == 0 and module.stdout == ok.stdout
    assert list(tmp_path.iterdir()) == []
