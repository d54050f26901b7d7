"""The distribution a user installs: a wheel with every package and the MJCF assets, whose console
scripts work from any directory without the checkout."""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("ttsnet", "controllers", "or_env", "ornurse")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-index",
                    "--no-build-isolation", "-w", str(out), str(ROOT)], check=True,
                   capture_output=True)
    (path,) = out.glob("ornurse-*.whl")
    return path


def test_the_wheel_holds_every_package_of_the_checkout_and_the_scene_files(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    in_wheel = {n.rsplit("/", 1)[0] for n in names if n.endswith("/__init__.py")}
    in_checkout = {str(p.parent.relative_to(ROOT)) for pkg in PACKAGES
                   for p in (ROOT / pkg).rglob("__init__.py") if "__pycache__" not in p.parts}
    assert in_checkout - in_wheel == set()
    assert {"or_env/assets/operating_room.xml", "or_env/assets/ur5e.xml",
            "or_env/assets/instruments.xml"} <= set(names)
    metadata = next(n for n in names if n.endswith(".dist-info/METADATA"))
    text = zipfile.ZipFile(wheel).read(metadata).decode()
    assert "License-Expression: MIT" in text


@pytest.mark.slow
def test_the_installed_wheel_runs_its_console_scripts_from_another_directory(wheel, tmp_path):
    # A fresh venv with the wheel installed (no editable finder, no checkout on the path); its
    # dependencies come from this environment's site-packages through a .pth line, which adds the
    # directory without running that directory's own .pth files (so the editable install stays off).
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                          check=True, capture_output=True, text=True).stdout.strip()
    Path(site, "deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet",
                    "--no-deps", "--no-index", str(wheel)], check=True, capture_output=True)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}

    def run(*argv: str) -> str:
        done = subprocess.run([str(venv / "bin" / argv[0]), *argv[1:]], cwd=work, env=env,
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        return done.stdout

    where = run("python", "-c", "import ornurse, ttsnet.baselines, or_env.scene as s; "
                                "print(ornurse.__file__); print(s.asset_path('operating_room.xml'))")
    assert all(Path(line).is_relative_to(venv) for line in where.split())
    assert "corpus" in run("ornurse", "--help") and "objects" in run("ttsnet", "--help")
    assert "wrote tiny" in run("ornurse", "corpus", "make", "tiny", "--subjects", "2", "--trials", "1")
    assert "2 subjects" in run("ttsnet", "corpus", "check", "tiny")
