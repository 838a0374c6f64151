"""The paper's videos (outputs.video): chosen cases only, their own snapshots, a playable MP4.

A real smoke run (``python -m workflow run --preset smoke``, then ``python -m
report``) of a tiny sweep, C_E = 0.05, C_I in {0, 0.7}, seeds 1 and 2,
whose scene asks for a video of (0.05, 0.7) only (so of seed 1 only): that case,
and no other, has ``video.lammpstrj`` and ``video.mp4``; ffprobe reads the
frames and the duration the scene asked for; the frames with a particle in an
interacting contact (the per-atom flag of the pair style) show red, the others
none; the flag marks overlapping pairs only, not every overlap (pass-through
pairs overlap too); and Figure 3's ``dump.lammpstrj`` is byte for byte the one
of the same case run without a video. Then the paper's scene with the ``exact``
preset over 5 time units: its two video cases get frames on their own steps
(0.1 at C_I = 0, 0.01 otherwise). And the one-line refusals of bad video
settings that depend on the case's timestep.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from workflow.lammpstrj import read_dump

REPO = Path(__file__).resolve().parent.parent
PAPER = REPO / "scenes" / "paper.toml"
FFPROBE = Path("/usr/bin/ffprobe")
CHOSEN = "CE0.05_CI0.7_seed1"
OTHERS = ("CE0.05_CI0_seed1", "CE0.05_CI0_seed2", "CE0.05_CI0.7_seed2")
FPS = 5
# delta_max / r = 0.3: softer springs (t_c = 0.067) than the paper's, so that contacts
# last several frames of 0.05 and the smoke run's 0.5 time units show many of them
TINY = """
name = "tiny_video"
[effects.collisions]
delta_max_over_r = 0.3
[outputs.dumps]
window = [0.5, 1.0]
interval = 1.0
[outputs.video]
cases = [[0.05, 0.7]]
fps = 5
[sweep]
C_E = [0.05]
C_I = [0.0, 0.7]
seed = [1, 2]
"""


def _run(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


def _ffprobe(path: Path) -> dict:
    """Frames counted by decoding, duration, size and pixel format of the video stream."""
    if not FFPROBE.is_file():
        pytest.fail(f"{FFPROBE} is missing: install Debian's ffmpeg (make test does, from "
                    "system-packages.txt)")
    proc = subprocess.run([str(FFPROBE), "-v", "error", "-select_streams", "v:0",
                           "-count_frames", "-show_entries",
                           "stream=nb_read_frames,duration,width,height,pix_fmt,codec_name",
                           "-of", "json", str(path)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)["streams"][0]


def _snapshots(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, positions (F, N, 2) and flags (F, N) of the dump (read_dump, its written times)."""
    dump = read_dump(path)
    assert dump.has_written_time
    xy = np.stack([dump.column("x"), dump.column("y")], axis=2)
    return dump.times, xy, dump.column("v_contacts")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("video")
    scene = base / "tiny.toml"
    scene.write_text(TINY)
    out = base / "OUT"
    run = _run("workflow", "run", scene, "--preset", "smoke", "--out", out, "--no-bars")
    assert run.returncode == 0, run.stderr
    report = _run("report", out, "--quiet", "--null-draws", "20")
    assert report.returncode == 0, report.stderr
    # the chosen case again, without its video
    plain = base / "PLAIN"
    again = _run("workflow", "run", scene, "--preset", "smoke", "--set", "C_I=0.7",
                 "--set", "seed=1", "--set", "outputs.video=false", "--out", plain,
                 "--no-bars")
    assert again.returncode == 0, again.stderr
    return out, plain


@pytest.mark.lammps
def test_only_the_chosen_case_has_a_video(tiny_run):
    out, _ = tiny_run
    assert (out / CHOSEN / "video.lammpstrj").is_file()
    assert (out / CHOSEN / "video.mp4").is_file()
    for name in OTHERS:
        assert (out / name / "summary.json").is_file()  # the case ran
        assert not (out / name / "video.lammpstrj").exists(), name
        assert not (out / name / "video.mp4").exists(), name
        assert json.loads((out / name / "summary.json").read_text())["video"] is None
    # the report's list of videos finds it
    md = (out / "report.md").read_text()
    assert f"{CHOSEN}/video.mp4" in md
    assert not any(f"{name}/video.mp4" in md for name in OTHERS)


@pytest.mark.lammps
@pytest.mark.system
def test_mp4_has_the_frames_and_duration_the_scene_asked(tiny_run):
    out, _ = tiny_run
    summary = json.loads((out / CHOSEN / "summary.json").read_text())
    # smoke: 0.5 time units, a frame every 0.05 (the preset's outputs.video.interval)
    assert summary["video"] == {"interval": 0.05, "fps": FPS, "frames": 11}
    times, _, _ = _snapshots(out / CHOSEN / "video.lammpstrj")
    np.testing.assert_allclose(times, np.arange(11) * 0.05, atol=1e-9)
    probe = _ffprobe(out / CHOSEN / "video.mp4")
    assert int(probe["nb_read_frames"]) == len(times) == summary["video"]["frames"]
    assert float(probe["duration"]) == pytest.approx(len(times) / FPS, abs=0.5 / FPS)
    assert (probe["codec_name"], probe["pix_fmt"]) == ("h264", "yuv420p")
    assert (int(probe["width"]), int(probe["height"])) == (1280, 720)


@pytest.mark.lammps
def test_red_frames_are_the_snapshots_with_interacting_contacts(tiny_run):
    import imageio_ffmpeg

    out, _ = tiny_run
    summary = json.loads((out / CHOSEN / "summary.json").read_text())
    assert summary["interacting_encounters"] > 0  # the pair style drew interactions
    _, _, flags = _snapshots(out / CHOSEN / "video.lammpstrj")
    touching = (flags > 0).any(axis=1)
    assert touching.any() and not touching.all(), touching  # both kinds of frame
    reader = imageio_ffmpeg.read_frames(str(out / CHOSEN / "video.mp4"))
    meta = next(reader)
    width, height = meta["size"]
    red = []
    for frame in reader:
        img = np.frombuffer(frame, np.uint8).reshape(height, width, 3).astype(int)
        box = img[:, : int(0.6 * width)]  # the box; the legend's red disk is to its right
        # tab:red is (214, 39, 40); yuv420p moves it by a few levels
        red.append(int(((box[..., 0] > 170) & (box[..., 1] < 90) & (box[..., 2] < 90)).sum()))
    red = np.array(red)
    assert len(red) == len(touching)
    assert (red[touching] > 50).all(), red
    assert (red[~touching] == 0).all(), red


@pytest.mark.lammps
def test_flag_marks_interacting_overlaps_only(tiny_run):
    """A flagged sphere overlaps as many spheres as its flag; pass-through pairs overlap
    unflagged (C_I = 0.7: an encounter interacts with probability 0.49)."""
    out, _ = tiny_run
    s = json.loads((out / CHOSEN / "summary.json").read_text())
    _, xy, flags = _snapshots(out / CHOSEN / "video.lammpstrj")
    contact = 2 * s["r"] + 1e-3  # positions are written to 6 digits
    flagged_overlaps = passing_overlaps = 0
    for pos, flag in zip(xy, flags):
        dist = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
        np.fill_diagonal(dist, np.inf)
        overlaps = (dist < contact).sum(axis=1)
        assert (overlaps >= flag).all()  # a flag counts overlapping partners
        flagged_overlaps += int((flag > 0).sum())
        i, j = np.nonzero(np.triu(dist < 2 * s["r"] - 1e-3))
        passing_overlaps += int(((flag[i] == 0) & (flag[j] == 0)).sum())
    assert flagged_overlaps > 0 and passing_overlaps > 0, (flagged_overlaps, passing_overlaps)


@pytest.mark.lammps
def test_histogram_dump_and_walls_are_those_without_a_video(tiny_run):
    out, plain = tiny_run
    for name in ("dump.lammpstrj", "walls_raw.csv"):
        assert (out / CHOSEN / name).read_bytes() == (plain / CHOSEN / name).read_bytes(), name
    assert not (plain / CHOSEN / "video.lammpstrj").exists()


@pytest.mark.lammps
def test_paper_scene_exact_preset_videos_on_each_case_step(tmp_path):
    """scenes/paper.toml with the exact preset (5 time units): the paper's two videos, a
    frame every 0.5 on the case's own step (0.1 at C_I = 0 in free flight, else 0.05)."""
    out = tmp_path / "OUT"
    run = _run("workflow", "run", PAPER, "--preset", "exact", "--set", "duration=5",
               "--set", "C_E=0.03,0.05", "--set", "C_I=0,0.5", "--out", out, "--no-bars")
    assert run.returncode == 0, run.stderr
    with_video = {"CE0.03_CI0_seed1": 5, "CE0.05_CI0.5_seed1": 10}
    for case in ("CE0.03_CI0_seed1", "CE0.03_CI0.5_seed1", "CE0.05_CI0_seed1",
                 "CE0.05_CI0.5_seed1"):
        folder = out / case
        s = json.loads((folder / "summary.json").read_text())
        assert s["status"] == "completed"
        if case not in with_video:
            assert s["video"] is None and not (folder / "video.lammpstrj").exists()
            continue
        every = with_video[case]
        assert f"dump            video all custom {every} video.lammpstrj" in \
            (folder / "in.lammps").read_text()
        assert s["dt"] * every == pytest.approx(0.5)
        times, _, flags = _snapshots(folder / "video.lammpstrj")
        np.testing.assert_allclose(times, np.arange(11) * 0.5, atol=1e-9)
        assert s["video"]["frames"] == len(times) == 11
        if s["C_I"] == 0:
            assert not flags.any()  # no pair style, no contact


def _refused(result, *pieces):
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.startswith("error: ") and result.stderr.count("\n") == 1, \
        result.stderr
    for piece in pieces:
        assert piece in result.stderr, (piece, result.stderr)


def test_interval_off_the_free_flight_step_is_refused(tmp_path):
    """At C_I = 0 the exact preset steps 0.1 (run.free_flight_dt): 0.05 is refused there."""
    out = tmp_path / "OUT"
    result = _run("workflow", "run", PAPER, "--preset", "exact", "--set",
                  "outputs.video.interval=0.05", "--out", out, "--no-bars", timeout=120)
    _refused(result, "outputs.video.interval = 0.05 must be a whole number of the case's "
             "timestep 0.1 (run.free_flight_dt at C_I = 0)", "CE0.03_CI0_seed1")
    assert not out.exists()


def test_interval_choice_only_binds_the_chosen_cases(tmp_path):
    """The same interval is fine when the C_I = 0 case is not chosen (dt = 0.01 divides it)."""
    from workflow.schema import load_scene, parse_sets

    cases = load_scene(PAPER, "exact", parse_sets(
        ["outputs.video.interval=0.05", "outputs.video.cases=[[0.05, 0.5]]"])).cases()
    chosen = [c.case_id for c in cases if c.scene.outputs.video is not None]
    assert chosen == ["CE0.05_CI0.5_seed1"]
