"""Shared fixtures: the repository root and the gpcsim CLI binary to compare against."""

import os
import pathlib
import subprocess
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).parent))

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root():
    return ROOT


@pytest.fixture(scope="session")
def cli():
    """The gpcsim binary: $GPCSIM_BIN (set by .ci/run), else target/release/gpcsim, built with
    cargo when it is absent."""
    given = os.environ.get("GPCSIM_BIN")
    if given:
        path = pathlib.Path(given)
        if not path.is_absolute():
            path = ROOT / path
        assert path.exists(), f"GPCSIM_BIN={given} does not exist"
        return path
    path = ROOT / "target" / "release" / "gpcsim"
    if not path.exists():
        subprocess.run(
            ["cargo", "build", "--release", "--locked", "-p", "gpcsim-cli"],
            cwd=ROOT,
            check=True,
        )
    return path
