"""Installed, not only cloned: the wheel ships the Hydra configs, and in a fresh venv its `ncsdf-train` trains
the tiny room from a directory outside the checkout, with the venv's own ncsdf (not the checkout's editable one).

The venv sees the system's site-packages (torch, Lightning, ... come from there) and the wheel goes in with
--no-deps, so nothing needs a network."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from conftest import TINY_OVERRIDES
from ncsdf import run_dir as rd

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "README.md", "LICENSE", "ncsdf")  # what the build reads
# A few steps, a coarse mesh and the evaluation without culling: the run's whole pipeline, in seconds.
SHORT = ["schedule.max_steps=4", "schedule.val_every=4", "schedule.checkpoint_every=4", "schedule.mesh_resolution=32",
         "eval=none", "eval.settings.points=surface", "eval.settings.num_surface_points=4000",
         "eval.write_pictures=false"]
PRINT_LOCATIONS = ("import ncsdf, ncsdf.config_dir as c, ncsdf.launch as l; "
                   "print(ncsdf.__file__, c.CONFIG_DIR, l.__file__)")
STEERING = ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "PYTHONSTARTUP")  # variables that would steer the venv


def isolated_env() -> dict[str, str]:
    """The environment without anything that would put the checkout on the venv's path."""
    return {k: v for k, v in os.environ.items() if k not in STEERING}


def call(cmd: list, cwd: Path, timeout: int = 120) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, env=isolated_env(), capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, f"{cmd[:4]} failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-5000:]}"
    return proc


def reach_this_environment(venv_site: Path) -> None:
    """Where the tests themselves run in a venv, --system-site-packages reaches only the base interpreter's
    packages: a .pth line puts this environment's (torch, Lightning, ...) after the new venv's own. A directory
    named in a .pth is not scanned for .pth files, so an editable ncsdf there stays out."""
    if sys.prefix != sys.base_prefix:
        (venv_site / "tests-environment.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")


def copy_sources(dest: Path) -> Path:
    """The files a build reads, copied: an in-tree build would leave build/ in the checkout, and a build/lib left
    from earlier builds puts deleted modules into the wheel."""
    dest.mkdir()
    skip = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in SOURCES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=skip)
        else:
            shutil.copy2(src, dest / name)
    return dest


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> dict[str, Path]:
    """Build the wheel from a copy of the sources, install it into a fresh --system-site-packages venv."""
    # asked in a child process: looking pip up here would make setuptools' distutils shim step aside for the rest of
    # this process, and torch.compile's later import of setuptools would then fail
    for prerequisite in ("pip", "setuptools", "venv"):
        if subprocess.run([sys.executable, "-c", f"import {prerequisite}"], capture_output=True).returncode != 0:
            pytest.skip(f"building and installing a wheel needs {prerequisite}")
    tmp = tmp_path_factory.mktemp("install")
    src = copy_sources(tmp / "src")
    call([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index", src,
          "-w", tmp / "wheel"], cwd=tmp)
    (wheel,) = (tmp / "wheel").glob("ncsdf-*.whl")
    venv = tmp / "venv"
    call([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", venv], cwd=tmp)
    python = venv / "bin" / "python"
    site = Path(call([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=tmp)
                .stdout.strip())
    reach_this_environment(site)
    # The system's pip, run by the venv's python, installs into the venv; --ignore-installed: the checkout's
    # editable ncsdf in the system site-packages does not count as installed.
    call([python, "-m", "pip", "install", "--no-deps", "--no-index", "--ignore-installed", wheel], cwd=tmp)
    elsewhere = tmp / "elsewhere"  # not the checkout: its cwd puts no ncsdf/ on the path
    elsewhere.mkdir()
    return {"src": src, "wheel": wheel, "venv": venv, "python": python, "site": site, "elsewhere": elsewhere}


def test_the_wheel_ships_every_config_and_the_train_command(installed):
    names = set(zipfile.ZipFile(installed["wheel"]).namelist())
    src = installed["src"]
    configs = {p.relative_to(src).as_posix() for p in (src / "ncsdf" / "conf").rglob("*.yaml")}
    assert {"ncsdf/conf/config.yaml", "ncsdf/conf/dataset/analytic/tiny.yaml"} <= configs
    assert configs - names == set(), "configs missing from the wheel"
    (entry_points,) = [n for n in names if n.endswith(".dist-info/entry_points.txt")]
    text = zipfile.ZipFile(installed["wheel"]).read(entry_points).decode()
    assert "ncsdf-train = ncsdf.launch:main" in text


def test_the_venv_imports_its_own_ncsdf_not_the_checkout(installed):
    out = call([installed["python"], "-c", PRINT_LOCATIONS], cwd=installed["elsewhere"]).stdout.split()
    package, conf, launch = (Path(p).resolve() for p in out)
    site = installed["site"].resolve()
    for path in (package, conf, launch):
        assert site in path.parents and ROOT not in path.parents, f"{path}: not the venv's install"
    assert (conf / "config.yaml").is_file()


def test_ncsdf_train_trains_from_any_directory(installed):
    out, elsewhere = installed["elsewhere"] / "outputs", installed["elsewhere"]
    overrides = TINY_OVERRIDES + SHORT + ["logger=csv", f"output_root={out}",
                                          f"+dataset.cache_dir={elsewhere / 'cache'}"]
    call([installed["venv"] / "bin" / "ncsdf-train", *overrides], cwd=elsewhere, timeout=300)
    (mesh,) = out.glob(f"*/*/{rd.MESH}")
    run = mesh.parent
    metrics = json.loads((run / rd.METRICS).read_text())
    assert "error" not in metrics and 0.0 <= metrics["fscore"] <= 1.0
    assert (run / rd.CONFIG).is_file() and (run / "csv").is_dir()
    # Hydra composed the venv's configs, not the checkout's.
    sources = OmegaConf.load(run / ".hydra" / "hydra.yaml").hydra.runtime.config_sources
    main = next(s.path for s in sources if s.provider == "main")
    assert Path(main).resolve() == (installed["site"] / "ncsdf" / "conf").resolve()
