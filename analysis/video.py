"""MP4 of the particles in the box, coloured by whether they are in contact (the paper's videos).

The encoder is the ffmpeg binary that the ``imageio-ffmpeg`` wheel ships
(``imageio_ffmpeg.get_ffmpeg_exe()``), driven by matplotlib's FFMpegWriter,
so no system package is needed.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402

from .io import CaseDump  # noqa: E402

IN_CONTACT = "tab:red"
FREE = "tab:blue"


def make_video(case_folder: Path, summary: dict, path: Path | None = None, fps: int = 15,
               max_frames: int = 600) -> Path:
    """Render ``dump.lammpstrj`` of a case into ``video.mp4`` (beside it unless ``path``).

    Parameters
    ----------
    case_folder : Path
        The case folder with ``dump.lammpstrj``.
    summary : dict
        Its summary (``L``, ``r``, ``dt``, ``C_E``, ``C_I``).
    fps : int
        Frames per second of the video.
    max_frames : int
        At most this many snapshots, evenly spaced, go into the video.

    Returns
    -------
    Path
        The MP4 file.
    """
    import imageio_ffmpeg  # noqa: PLC0415
    from matplotlib.animation import FFMpegWriter  # noqa: PLC0415

    matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    path = Path(path) if path is not None else Path(case_folder) / "video.mp4"
    L, r = float(summary["L"]), float(summary["r"])
    with CaseDump(Path(case_folder) / "dump.lammpstrj", float(summary["dt"])) as dump:
        u = dump.universe
        n = u.trajectory.n_frames
        frames = np.unique(np.linspace(0, n - 1, min(n, max_frames)).round().astype(int))
        fig, ax = plt.subplots(figsize=(5, 5.4))
        ax.set_xlim(0, L)
        ax.set_ylim(0, L)
        ax.set_aspect("equal")
        ax.set_xlabel("x (gravity along +x, wall A at x = 0, B at x = L)")
        ax.set_ylabel("y")
        u.trajectory[0]
        xy = u.atoms.positions[:, :2].astype(float)
        disks = EllipseCollection(np.full(len(xy), 2 * r), np.full(len(xy), 2 * r),
                                  np.zeros(len(xy)), units="xy", offsets=xy,
                                  offset_transform=ax.transData, facecolors=FREE)
        ax.add_collection(disks)
        title = ax.set_title("")
        writer = FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
        with writer.saving(fig, str(path), dpi=100):
            for k in frames:
                ts = u.trajectory[int(k)]
                disks.set_offsets(u.atoms.positions[:, :2].astype(float))
                contacts = np.asarray(ts.data.get("v_contacts", np.zeros(len(xy))))
                disks.set_facecolors(np.where(contacts > 0, IN_CONTACT, FREE))
                title.set_text(f"(C_E, C_I) = ({summary['C_E']:g}, {summary['C_I']:g})  "
                               f"t = {dump.times[k]:.4g}   red: in contact")
                writer.grab_frame()
        plt.close(fig)
    return path
