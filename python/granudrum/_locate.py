"""Where the package finds the granudrum program (each run of a sweep is one of its processes) and
the tools (tools/plot_drum.py draws a run's pictures): the environment's GRANUDRUM_EXECUTABLE and
GRANUDRUM_TOOLS first, then the build tree's or the installed ones (_paths.py, written by CMake)."""

import os
import shutil
from pathlib import Path

from . import _paths


def executable():
    """The granudrum program: $GRANUDRUM_EXECUTABLE, the one built or installed with this
    package, or the first on the PATH."""
    env = os.environ.get("GRANUDRUM_EXECUTABLE")
    if env:
        return Path(env)
    if Path(_paths.EXECUTABLE).is_file():
        return Path(_paths.EXECUTABLE)
    found = shutil.which("granudrum")
    if found:
        return Path(found)
    raise FileNotFoundError(
        f"no granudrum program at {_paths.EXECUTABLE} nor on the PATH; build it (cmake --build "
        "build --target granudrum), install the package again, or set GRANUDRUM_EXECUTABLE")


def tools_dir():
    """The folder of plot_drum.py and render_drum_3d.py ($GRANUDRUM_TOOLS, as for the program),
    or None: a run then makes no pictures."""
    for candidate in (os.environ.get("GRANUDRUM_TOOLS"), _paths.TOOLS):
        if candidate and (Path(candidate) / "plot_drum.py").is_file():
            return Path(candidate)
    return None
