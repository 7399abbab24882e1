"""The 3-D picture (tools/render_drum_3d.py): from a run folder by the tool and by the package,
and from a live Run, each colouring a PNG that is not empty."""

import struct
import subprocess
import sys

import pytest

import granudrum as gd
from conftest import small_wet


def png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    width, height = struct.unpack(">II", data[16:24])
    return width, height, len(data)


@pytest.fixture(scope="module")
def wet_out(tmp_path_factory, wet_config_path, bed_path):
    out = tmp_path_factory.mktemp("render") / "out"
    gd.run(gd.load_config(wet_config_path, set=small_wet()), out, gd.read_bed(bed_path), log=False)
    return out


def test_the_tool_renders_a_run_folder(wet_out, repo):
    done = subprocess.run([sys.executable, str(repo / "tools" / "render_drum_3d.py"),
                           str(wet_out)], capture_output=True, text=True, check=True)
    png = wet_out / "drum_3d.png"
    assert done.stdout.strip() == str(png)
    width, height, size = png_size(png)
    # A wet frame: the three panels side by side.
    assert width > 2 * height and size > 20000
    bad = subprocess.run([sys.executable, str(repo / "tools" / "render_drum_3d.py"),
                          str(wet_out / "nothing")], capture_output=True, text=True)
    assert bad.returncode != 0 and "render_drum_3d.py: error:" in bad.stderr


@pytest.mark.parametrize("color", ["speed", "wet", "granule"])
def test_the_package_renders_each_colouring(wet_out, tmp_path, color):
    png = gd.render_drum_3d(wet_out, tmp_path / f"{color}.png", color=color)
    width, height, size = png_size(png)
    assert width < 2 * height and size > 10000


def test_a_live_run_renders_its_state(tmp_path, wet_config_path, bed_path):
    run = gd.Run(gd.load_config(wet_config_path, set=small_wet()), tmp_path / "out",
                 gd.read_bed(bed_path), log=False)
    run.step(100)
    png = gd.render_drum_3d(run, tmp_path / "live.png", color="all", max_particles=120)
    assert png_size(png)[2] > 20000
    with pytest.raises(ValueError, match="png="):
        gd.render_drum_3d(run)
    with pytest.raises(ValueError, match="--color"):
        gd.render_drum_3d(run, tmp_path / "x.png", color="rainbow")
