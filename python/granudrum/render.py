"""The 3-D picture of a drum (tools/render_drum_3d.py) from a run folder or a live granudrum.Run."""

import importlib.util
from pathlib import Path

import numpy as np

from . import _granudrum, _locate


def _tool():
    tools = _locate.tools_dir()
    if tools is None or not (tools / "render_drum_3d.py").is_file():
        raise FileNotFoundError("tools/render_drum_3d.py not found; set GRANUDRUM_TOOLS to the "
                                "repository's tools folder")
    spec = importlib.util.spec_from_file_location("render_drum_3d", tools / "render_drum_3d.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def render_drum_3d(source, png=None, color="auto", snapshot=None, max_particles=200000):
    """Writes the 3-D picture of a frame and returns its path. `source` is a run folder (its latest
    frame, or `snapshot`, a frame's CSV; default png OUTDIR/drum_3d.png) or a granudrum.Run (its
    state now, labels from the last sample; png required). color: auto, all, speed, wet,
    granule."""
    tool = _tool()
    if isinstance(source, _granudrum.Run):
        if png is None:
            raise ValueError("give png= for the picture of a Run")
        a = source.arrays()
        particles = {"position": np.array(a["position"]), "radius": np.array(a["radius"]),
                     "speed": np.linalg.norm(a["velocity"], axis=1), "wet": np.array(a["wet"]),
                     "label": source.granule_labels()}
        drum = dict(source.drum, angle_rad=source.drum_angle_rad)
        title = f"{len(particles['radius'])} particles, N_r = {source.rotations:.3f}"
    else:
        outdir = Path(source)
        snapshot = snapshot or tool.latest_snapshot(str(outdir))
        particles = tool.read_frame_csv(snapshot)
        drum = tool.read_drum(str(outdir), snapshot)
        png = png or outdir / "drum_3d.png"
        title = f"{Path(snapshot).stem}: {len(particles['radius'])} particles"
    return Path(tool.render(particles, drum, str(png), color, title=title,
                            max_particles=max_particles))
