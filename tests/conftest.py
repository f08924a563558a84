"""Shared fixtures: the repository's paths and the real ``hsmc-mj`` command line."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
MODEL = ROOT / "models" / "cart_double_pendulum.xml"
DATA = Path(__file__).resolve().parent / "data"


def hsmc_mj_command() -> list[str]:
    """The installed console script (what users run), next to this interpreter."""
    script = Path(sys.executable).with_name("hsmc-mj")
    if script.exists():
        return [str(script)]
    found = shutil.which("hsmc-mj")
    if found is None:
        pytest.fail("the hsmc-mj console script is not installed (pip install -e '.[test]')")
    return [found]


def run_cli(*args: str, cwd: Path = ROOT, timeout: float = 300) -> subprocess.CompletedProcess:
    # Rerun sends no usage analytics when CI is set (rerun-sdk 0.41 reads no other switch)
    env = dict(os.environ, COLUMNS="200", NO_COLOR="1", CI="1")
    return subprocess.run(
        [*hsmc_mj_command(), *map(str, args)], cwd=cwd, env=env, capture_output=True, text=True,
        timeout=timeout,
    )


@pytest.fixture
def cli():
    return run_cli
