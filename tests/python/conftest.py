"""Shared fixtures of the python tier (docs/testing.md): the repository, the program, a small wet
configuration and one settled bed per test process."""

import os
import subprocess
from pathlib import Path

import pytest

import granudrum as gd

REPO = Path(os.environ.get("GRANUDRUM_SOURCE_DIR", Path(__file__).resolve().parents[2]))
PROGRAM = Path(os.environ["GRANUDRUM_EXECUTABLE"]) if "GRANUDRUM_EXECUTABLE" in os.environ \
    else gd._locate.executable()

# examples/quick-wet.toml cut down to 200 particles (20 in the seed granule, 50 wet) and a few
# hundred steps: about a second per run on one core. The picture is off (tests/python/
# test_render.py makes them); VTK is on so that every output file is written.
SMALL_WET = ["particles.count=200", "granulation.n_granule=20", "granulation.n_wet=50",
             "run.rotations=0.004", "run.sample_every_steps=50",
             "run.snapshot_every_rotations=0.002", "run.checkpoint_every_rotations=0.0015",
             "output.picture=false", "run.threads=1"]


def small_wet(*extra):
    """The small wet configuration's --set overrides, then `extra`."""
    return SMALL_WET + list(extra)


@pytest.fixture(scope="session")
def repo():
    return REPO


@pytest.fixture(scope="session")
def program():
    return PROGRAM


@pytest.fixture(scope="session")
def wet_config_path():
    return REPO / "examples" / "quick-wet.toml"


@pytest.fixture(scope="session")
def bed_path(tmp_path_factory, wet_config_path):
    """The small wet configuration's bed, filled once by the program."""
    bed = tmp_path_factory.mktemp("bed") / "bed.txt"
    args = [str(PROGRAM), "fill", str(wet_config_path), "-o", str(bed), "-q"]
    for o in SMALL_WET:
        args += ["--set", o]
    subprocess.run(args, check=True, env=dict(os.environ, OMP_NUM_THREADS="1"))
    return bed


def run_program(*args, check=True):
    """The program with `args`; returns the CompletedProcess (text)."""
    return subprocess.run([str(PROGRAM), *map(str, args)], capture_output=True, text=True,
                          check=check, env=dict(os.environ, OMP_NUM_THREADS="1"))


def set_args(overrides):
    out = []
    for o in overrides:
        out += ["--set", o]
    return out
