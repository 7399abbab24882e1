"""The plotting tools' shared start: numpy and matplotlib (Agg) from Debian's python3.

A python3 first on PATH (pyenv, a venv) may lack Debian's packages; then the calling script is
run again under /usr/bin/python3, once, or stops with the apt-get line that installs them.
"""
import os
import sys

_DEBIAN_PYTHON = "/usr/bin/python3"
_REEXEC_FLAG = "GRANUDRUM_PLOT_REEXEC"


def require_matplotlib(script_name):
    """Import numpy and matplotlib with the Agg backend, or re-exec under Debian's python3."""
    try:
        import numpy  # noqa: F401
        import matplotlib

        matplotlib.use("Agg")
    except ImportError as missing:
        if (
            os.environ.get(_REEXEC_FLAG) is None
            and os.path.realpath(sys.executable) != os.path.realpath(_DEBIAN_PYTHON)
            and os.access(_DEBIAN_PYTHON, os.X_OK)
        ):
            os.environ[_REEXEC_FLAG] = "1"
            os.execv(_DEBIAN_PYTHON, [_DEBIAN_PYTHON] + sys.argv)
        sys.exit(
            f"{script_name}: error: {missing}; install matplotlib and numpy "
            "(Debian: apt-get install python3-matplotlib python3-numpy)"
        )
