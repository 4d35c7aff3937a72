"""Shared fixtures of the bslc Python package tests (run by .ci/run with pytest).

The CLI binary compared against is $BSLC_BIN, else target/release/bslc or target/debug/bslc of
the workspace (whichever is newer)."""

import os
import shutil
import subprocess

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
SDG = os.path.join(ROOT, "scenes", "sdg-mirror-caustic", "scene.xml")


def _cli():
    env = os.environ.get("BSLC_BIN")
    if env:
        return env
    found = [os.path.join(ROOT, "target", p, "bslc") for p in ("release", "debug")]
    found = [p for p in found if os.path.isfile(p)]
    if not found:
        return shutil.which("bslc")
    return max(found, key=os.path.getmtime)


@pytest.fixture(scope="session")
def cli():
    path = _cli()
    if path is None:
        pytest.fail("no bslc binary: build it (cargo build -p bslc) or set BSLC_BIN")
    return path


@pytest.fixture(scope="session")
def sdg():
    return SDG


def run_cli(cli, *args, check=True):
    r = subprocess.run([cli, *args], capture_output=True, text=True)
    if check and r.returncode != 0:
        raise AssertionError(f"bslc {' '.join(args)} failed ({r.returncode}):\n{r.stderr}")
    return r
