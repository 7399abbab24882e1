"""The README's install command: `cmake --install build --component python --prefix ~/.local`
gives a package that a fresh shell (no PYTHONPATH, no build tree on any path) imports, runs a
drum with and draws with, using the installed program and tools."""

import os
import subprocess
import sys

import pytest

SCRIPT = """
import sys
from pathlib import Path
import granudrum as gd
prefix = Path(sys.argv[1])
assert Path(gd.__file__).is_relative_to(prefix), gd.__file__
assert gd._locate.executable() == prefix / "bin" / "granudrum", gd._locate.executable()
assert gd._locate.tools_dir() == prefix / "share" / "granudrum" / "tools"
config = gd.load_config(sys.argv[2], set=["particles.count=60", "granulation.n_granule=6",
    "granulation.n_wet=15", "granulation.disappear_threshold=2", "run.rotations=0.002",
    "output.picture=false", "run.threads=1"])
result = gd.run(config, "out", log=False)
assert result.completed
print(len(gd.read_timeseries("out")), gd.render_drum_3d("out"))
"""


def test_the_documented_install_gives_a_package_a_fresh_shell_imports(tmp_path, repo):
    build, cmake = os.environ.get("GRANUDRUM_BINARY_DIR"), os.environ.get("GRANUDRUM_CMAKE")
    if not build or not cmake:
        pytest.skip("run by CTest, which names the build folder and cmake")
    home = tmp_path / "home"
    prefix = home / ".local"
    subprocess.run([cmake, "--install", build, "--component", "python", "--prefix", str(prefix)],
                   check=True, capture_output=True)
    # A fresh shell: only HOME and a plain PATH, so that the package is found in the user site.
    env = {"HOME": str(home), "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "-c", SCRIPT, str(prefix),
                           str(repo / "examples" / "quick-wet.toml")],
                          env=env, cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    rows, png = done.stdout.split()
    assert int(rows) > 1 and (tmp_path / png).stat().st_size > 10000
