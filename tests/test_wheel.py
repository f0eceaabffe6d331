"""The installed distribution works from any directory (not only from the checkout): the
profiles ship inside the wheel and the Gymnasium id resolves."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """Build the wheel (no network: the venv's setuptools) and install it, without
    dependencies, into a target directory that shadows the editable install."""
    tmp = tmp_path_factory.mktemp("wheel")
    wheels, target = tmp / "wheels", tmp / "site"
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "--no-build-isolation", "-q", "-w", str(wheels)],
        capture_output=True, text=True,
    )
    assert build.returncode == 0, build.stderr[-2000:]
    (wheel,) = wheels.glob("drowsy-*.whl")
    inst = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
        capture_output=True, text=True,
    )
    assert inst.returncode == 0, inst.stderr[-2000:]
    env = {**os.environ, "PYTHONPATH": str(target)}
    elsewhere = tmp / "elsewhere"
    elsewhere.mkdir()
    return wheel, target, env, elsewhere


def test_wheel_ships_every_profile_from_configs(installed):
    wheel, *_ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {n.rsplit("/", 1)[-1] for n in names if n.startswith("pipelines/profiles/")}
    assert shipped == {p.name for p in (ROOT / "configs").glob("*.yaml")}
    for p in (ROOT / "configs").glob("*.yaml"):  # the same bytes: no second hand-kept copy
        assert zipfile.ZipFile(wheel).read(f"pipelines/profiles/{p.name}") == p.read_bytes()


def run(installed, *args):
    _, target, env, elsewhere = installed
    return subprocess.run([sys.executable, "-c", "from drowsycli.main import run; run()", *args],
                          cwd=elsewhere, env=env, capture_output=True, text=True, timeout=300)


def test_installed_drowsy_runs_from_another_directory(installed):
    _, target, env, elsewhere = installed
    where = subprocess.run([sys.executable, "-c", "import pipelines; print(pipelines.__file__)"],
                           cwd=elsewhere, env=env, capture_output=True, text=True)
    assert where.stdout.startswith(str(target)), where.stdout  # the wheel, not the checkout
    res = run(installed, "--help")
    assert res.returncode == 0 and "sweep-configs" in res.stdout
    res = run(installed, "--config", "quick", "sweep-configs", "--list", "--all")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "configuration(s)" in res.stdout
    res = run(installed, "--config", "quick", "--artifacts", str(elsewhere / "art"), "simulate",
              "--policy", "idm", "--scenarios", "2")
    assert res.returncode == 0, res.stdout + res.stderr
    res = run(installed, "config", "show", "--profile", "paper")
    assert res.returncode == 0 and "smoke: false" in res.stdout
    res = run(installed, "--config", "nosuch", "config", "show")
    assert res.returncode == 2 and "no shipped profile" in res.stdout + res.stderr


def test_gymnasium_id_resolves_after_import_from_any_directory(installed):
    _, target, env, elsewhere = installed
    code = ("import gymnasium, pipelines.sim; e = gymnasium.make('drowsy/LongitudinalBraking-v0'); "
            "o, _ = e.reset(seed=0); print(o.shape)")
    res = subprocess.run([sys.executable, "-c", code], cwd=elsewhere, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
