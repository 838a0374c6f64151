"""MP4 of the particles in the box, coloured by whether they are in an interacting contact
(the paper's videos).

The frames are the snapshots of ``video.lammpstrj`` (``outputs.video`` of the
scene: t = 0 to the end of the run, id type x y v_contacts), or, for a case
without one (``python -m report OUT --videos``), those of
``dump.lammpstrj``. ``v_contacts`` is the per-atom vector of the pair style,
the number of spheres the atom overlaps in an encounter drawn to interact
(doc/pair_harmonic_stochastic.md, "Output info"): red where it is > 0.

Each frame (1280 x 720 pixels) shows the box with its walls A-D, gravity's
direction, the time, the case and a legend. The static parts are drawn once;
each frame redraws only the disks and the texts over that background (blitting)
and sends the pixels to the ffmpeg binary of the ``imageio-ffmpeg`` wheel
(libx264 preset superfast, yuv420p), so no system package is needed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from workflow.lammpstrj import OutputFormatError, read_dump  # noqa: E402

IN_CONTACT = "tab:red"
FREE = "tab:blue"
#: frame size in pixels (even, a multiple of 16 for libx264's macro blocks): 720p
WIDTH, HEIGHT = 1280, 720
DPI = 100
#: frames per second when the summary does not say (a case without outputs.video)
DEFAULT_FPS = 16
#: the ring drawn around a particle in contact, in radii: a single pair is seen at once
HALO_RADII = 4.0
VIDEO_DUMP = "video.lammpstrj"
HISTOGRAM_DUMP = "dump.lammpstrj"


@dataclass(frozen=True)
class Frames:
    """The snapshots of a dump, atoms sorted by id.

    Attributes
    ----------
    times : ndarray, shape (F,)
        Simulated time of each frame (time).
    xy : ndarray, shape (F, N, 2)
        Positions x, y (length).
    contacts : ndarray, shape (F, N)
        v_contacts: the number of interacting contacts of each atom.
    """

    times: np.ndarray
    xy: np.ndarray
    contacts: np.ndarray


def video_source(case_folder: Path) -> Path | None:
    """The dump a case's video is drawn from: ``video.lammpstrj``, else ``dump.lammpstrj``,
    else None."""
    for name in (VIDEO_DUMP, HISTOGRAM_DUMP):
        path = Path(case_folder) / name
        if path.is_file():
            return path
    return None


def read_frames(path: Path, dt: float) -> Frames:
    """The snapshots of a LAMMPS text dump with columns id, x, y and v_contacts
    (:func:`workflow.lammpstrj.read_dump`).

    Parameters
    ----------
    path : Path
        ``video.lammpstrj`` or ``dump.lammpstrj``.
    dt : float
        The case's timestep (time), for snapshots without ``ITEM: TIME``.

    Raises
    ------
    OutputFormatError
        Not a whole dump (:func:`~workflow.lammpstrj.read_dump`), or one without those columns.
    """
    dump = read_dump(path, dt)
    missing = [c for c in ("x", "y", "v_contacts") if c not in dump.columns]
    if missing:
        raise OutputFormatError(f"{path}: no column(s) {', '.join(missing)} in ITEM: ATOMS "
                                f"(columns: {' '.join(dump.columns)})")
    xy = np.stack([dump.column("x"), dump.column("y")], axis=2)
    return Frames(dump.times, xy, dump.column("v_contacts"))


def _draw_walls(ax, L: float) -> None:
    """The four walls as thick lines, labelled A (x = 0), B (x = L), C (y = 0), D (y = L)."""
    style = dict(color="0.25", lw=4, solid_capstyle="projecting")
    ax.plot([0, 0], [0, L], **style)
    ax.plot([L, L], [0, L], **style)
    ax.plot([0, L], [0, 0], **style)
    ax.plot([0, L], [L, L], **style)
    font = dict(fontsize=15, fontweight="bold", color="0.15")
    off = 0.035 * L
    ax.text(-off, L / 2, "A", ha="right", va="center", **font)
    ax.text(L + off, L / 2, "B", ha="left", va="center", **font)
    ax.text(L / 2, -off, "C", ha="center", va="top", **font)
    ax.text(L / 2, L + off, "D", ha="center", va="bottom", **font)


def _draw_panel(ax, summary: dict) -> tuple:
    """The side panel: case, gravity arrow, legend; returns the time and count texts."""
    ax.set_axis_off()
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    C_E, C_I = float(summary["C_E"]), float(summary["C_I"])
    ax.text(0.0, 0.97, f"(C_E, C_I) = ({C_E:g}, {C_I:g})", fontsize=20, va="top")
    ax.text(0.0, 0.89, f"seed {summary.get('seed', '?')},  N = {summary.get('N', '?')},  "
            f"L = {float(summary['L']):g},  r = {float(summary['r']):g}", fontsize=13, va="top")
    time_text = _Stamp(ax, (0.0, 0.80), 18, "DejaVu Sans Mono")
    count_text = _Stamp(ax, (0.0, 0.71), 13, "DejaVu Sans")
    if C_E > 0:
        ax.annotate("", xy=(0.55, 0.53), xytext=(0.05, 0.53),
                    arrowprops=dict(arrowstyle="-|>", lw=3, color="0.2", mutation_scale=30))
        ax.text(0.62, 0.53, f"gravity along +x\n(A to B), g = {float(summary['g']):.3g}",
                fontsize=13, va="center")
    else:
        ax.text(0.0, 0.53, "no gravity (C_E = 0)", fontsize=13, va="center")
    handles = [Line2D([], [], ls="", marker="o", markersize=14, markerfacecolor=c,
                      markeredgecolor=c, label=lab) for c, lab in
               ((IN_CONTACT, "in an interacting contact (overlapping,\nencounter drawn to "
                 "interact; ringed)"), (FREE, "not in an interacting contact"))]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.0, 0.40), fontsize=13,
              frameon=False, handletextpad=0.6, labelspacing=1.0)
    ax.text(0.0, 0.06, "walls A (x = 0), B (x = L), C (y = 0), D (y = L); "
            f"{summary.get('case_id', '')}", fontsize=10, color="0.35")
    return time_text, count_text


class _Stamp:
    """A text that changes every frame, drawn by Pillow straight into the frame's pixels.

    Matplotlib's text layout costs more than the 400 disks of a frame; a Pillow
    stamp on a white box (the panel's background) costs a few microseconds.

    Parameters
    ----------
    ax : matplotlib Axes
        The panel (white, without axes).
    at : (float, float)
        Top-left corner of the text in the panel's axes coordinates.
    size : float
        Font size (points, as matplotlib's).
    family : str
        A font family matplotlib finds (its own DejaVu fonts).
    """

    def __init__(self, ax, at: tuple[float, float], size: float, family: str):
        from matplotlib import font_manager  # noqa: PLC0415
        from PIL import ImageFont  # noqa: PLC0415

        self.ax, self.at = ax, at
        px = round(size * DPI / 72)
        self.font = ImageFont.truetype(font_manager.findfont(family), px)
        self.height = round(1.4 * px)

    def draw(self, frame: np.ndarray, text: str) -> None:
        """Write ``text`` into ``frame`` (HEIGHT x WIDTH x 4, top row first) over white."""
        from PIL import Image, ImageDraw  # noqa: PLC0415

        x, y = self.ax.transAxes.transform(self.at)
        left, top = int(round(x)), int(round(HEIGHT - y))
        width = WIDTH - left
        img = Image.new("RGBA", (width, self.height), (255, 255, 255, 255))
        ImageDraw.Draw(img).text((0, 0), text, font=self.font, fill=(0, 0, 0, 255))
        frame[top:top + self.height, left:] = np.asarray(img)


def _markers(ax, radius: float, **kw):
    """An empty marker artist whose disks have ``radius`` (length) in ``ax``'s data units.

    Markers are rasterized once and stamped at each position (Agg's draw_markers):
    much cheaper per frame than a collection of ellipses.
    """
    (box_px,) = np.diff(ax.transData.transform([(0, 0), (radius, 0)])[:, 0])
    (line,) = ax.plot([], [], ls="", marker="o", markersize=2 * box_px * 72 / DPI, **kw)
    line.set_animated(True)
    return line


def video_fps(summary: dict) -> int:
    """Frames per second the scene asked for (summary ``video.fps``), else :data:`DEFAULT_FPS`."""
    video = summary.get("video")
    return int(video.get("fps", DEFAULT_FPS)) if isinstance(video, dict) else DEFAULT_FPS


def make_video(case_folder: Path, summary: dict, path: Path | None = None,
               fps: int | None = None) -> Path:
    """Render a case's snapshots (:func:`video_source`) into ``video.mp4`` beside them.

    Parameters
    ----------
    case_folder : Path
        The case folder.
    summary : dict
        Its summary (``L``, ``r``, ``dt``, ``g``, ``C_E``, ``C_I``, ``seed``,
        ``duration``, and ``video.fps`` if the scene asked for a video).
    path : Path, optional
        The MP4 file; default ``case_folder / "video.mp4"``.
    fps : int, optional
        Frames per second; default :func:`video_fps` of the summary.

    Returns
    -------
    Path
        The MP4 file: one frame per snapshot, lasting frames / fps seconds.

    Raises
    ------
    OutputFormatError
        The case has no dump to draw from, or a malformed one.
    """
    case_folder = Path(case_folder)
    source = video_source(case_folder)
    if source is None:
        raise OutputFormatError(f"{case_folder}: no {VIDEO_DUMP} or {HISTOGRAM_DUMP} to draw "
                                "a video from")
    frames = read_frames(source, float(summary["dt"]))
    path = Path(path) if path is not None else case_folder / "video.mp4"
    fps = video_fps(summary) if fps is None else int(fps)
    scene = _Scene(summary)
    try:
        _encode(scene, frames, float(summary.get("duration", frames.times[-1])), path, fps)
    finally:
        plt.close(scene.fig)
    return path


class _Scene:
    """The figure of a frame: the box and the panel drawn once (the background), and the
    artists that change (free and touching disks, rings, time and count stamps)."""

    def __init__(self, summary: dict):
        L, r = float(summary["L"]), float(summary["r"])
        self.fig = plt.figure(figsize=(WIDTH / DPI, HEIGHT / DPI), dpi=DPI)
        side = 0.84  # the box's height in figure fractions; its width in pixels is the same
        ax = self.fig.add_axes((0.05, 0.08, side * HEIGHT / WIDTH, side))
        ax.set_xlim(0, L)
        ax.set_ylim(0, L)
        ax.set_aspect("equal")
        ax.set_xticks(np.linspace(0, L, 5))
        ax.set_yticks(np.linspace(0, L, 5))
        ax.tick_params(labelsize=10, color="0.5", labelcolor="0.4")
        for spine in ax.spines.values():
            spine.set_visible(False)
        _draw_walls(ax, L)
        panel = self.fig.add_axes((0.62, 0.08, 0.36, 0.84))
        self.time_text, self.count_text = _draw_panel(panel, summary)
        self.ax = ax
        self.free = _markers(ax, r, color=FREE, markeredgewidth=0)
        self.touching = _markers(ax, r, color=IN_CONTACT, markeredgewidth=0)
        self.halo = _markers(ax, HALO_RADII * r, markerfacecolor="none",
                             markeredgecolor=IN_CONTACT, markeredgewidth=1.5)
        self.fig.canvas.draw()
        self.background = self.fig.canvas.copy_from_bbox(self.fig.bbox)

    def frame(self, xy: np.ndarray, contacts: np.ndarray, time_label: str) -> np.ndarray:
        """The pixels (HEIGHT x WIDTH x 4) of one snapshot: the background, then the disks
        (red where ``contacts > 0``), their rings and the two stamps."""
        hit = contacts > 0
        self.fig.canvas.restore_region(self.background)
        self.free.set_data(xy[~hit, 0], xy[~hit, 1])
        self.touching.set_data(xy[hit, 0], xy[hit, 1])
        self.halo.set_data(xy[hit, 0], xy[hit, 1])
        for artist in (self.free, self.touching, self.halo):
            self.ax.draw_artist(artist)
        pixels = np.asarray(self.fig.canvas.buffer_rgba())
        self.time_text.draw(pixels, time_label)
        self.count_text.draw(pixels, f"{int(hit.sum())} particles in an interacting contact")
        return pixels


def _encode(scene: _Scene, frames: Frames, duration: float, path: Path, fps: int) -> None:
    """Draw every snapshot and pipe it to ffmpeg (libx264 superfast, yuv420p) into ``path``."""
    import imageio_ffmpeg  # noqa: PLC0415

    spacing = float(np.min(np.diff(frames.times))) if len(frames.times) > 1 else 1.0
    decimals = max(1, -int(np.floor(np.log10(spacing)))) if spacing > 0 else 1
    writer = imageio_ffmpeg.write_frames(str(path), (WIDTH, HEIGHT), pix_fmt_in="rgba",
                                         pix_fmt_out="yuv420p", fps=fps, codec="libx264",
                                         macro_block_size=16,
                                         output_params=["-preset", "superfast"])
    writer.send(None)
    try:
        for t, xy, contacts in zip(frames.times, frames.xy, frames.contacts):
            writer.send(scene.frame(xy, contacts, f"t = {t:.{decimals}f} of {duration:g}"))
    finally:
        writer.close()
