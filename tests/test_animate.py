"""``safesync animate``: frames of a run, the GIF/MP4 drawing, the offline meshcat replay.

Checked against independent references: the planar arm's joint positions against the closed
form (l1 = 0.85 m, l2 = 1.3 m from the URDF), the replayed task point against the recorded p(t),
the meshcat scene decoded back from the HTML page, the reduced visual geometry against the full
URDF model at the locked configuration, the replay's kinematics against the run's robot, and
the blitted frames against a full redraw of the same figure. Refused input is in
tests/test_animate_refusals.py, the GIF stream in tests/test_animate_gif.py, the HTML replay in
a real browser in tests/test_animate_browser.py.
"""

from __future__ import annotations

import base64
import importlib
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from safesync.experiment.runner import run_experiment
from safesync.model.robot_model import load_robot
from safesync.settings import load_experiment
from safesync.visualization.replay import RunFolderError, frame_indices, load_replay

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
L1, L2 = 0.85, 1.3  # robots/planar_2dof.urdf
ARM_RGB = np.array([0xE0, 0x7B, 0x00])


def cli(argv: list[str]) -> int:
    return importlib.import_module("safesync.cli.app").main(argv)


@pytest.fixture(scope="module")
def planar_run(tmp_path_factory) -> Path:
    config = load_experiment(CONFIGS / "paper_planar2dof_tuned.yaml", ["simulation.duration=1.0"])
    folder = tmp_path_factory.mktemp("animate") / "planar"
    run_experiment(config, folder, plots=False)
    return folder


@pytest.fixture(scope="module")
def spatial_run(tmp_path_factory) -> Path:
    config = load_experiment(CONFIGS / "ur5_3dof.yaml", ["simulation.duration=0.5"])
    folder = tmp_path_factory.mktemp("animate") / "ur5"
    run_experiment(config, folder, plots=False)
    return folder


def orange_pixels(image: np.ndarray, tolerance: int = 40) -> int:
    """Pixels within ``tolerance`` (per channel) of the arm's orange."""
    rgb = image[..., :3].astype(int)
    return int(np.count_nonzero(np.all(np.abs(rgb - ARM_RGB) <= tolerance, axis=-1)))


# --------------------------------------------------------------------------- frames


@settings(max_examples=60, deadline=None)
@given(
    samples=st.integers(1, 400),
    rate=st.sampled_from([50.0, 100.0, 1000.0]),
    fps=st.floats(1.0, 60.0),
    speed=st.floats(0.1, 10.0),
)
def test_frame_indices_follow_playback_time(samples, rate, fps, speed):
    t = np.arange(samples) / rate
    idx = frame_indices(t, fps, speed)
    assert idx[0] == 0 and idx[-1] == samples - 1
    assert np.all(np.diff(idx) > 0)
    # every frame but the forced last one shows the newest sample at or before t0 + k s / fps
    targets = np.arange(0.0, t[-1] + 1e-12, speed / fps)
    expected = np.unique(np.floor(targets * rate + 1e-6).astype(int).clip(0, samples - 1))
    assert set(expected) <= set(idx.tolist())
    assert len(idx) <= len(expected) + 1


def test_replay_frames_match_recorded_series(planar_run):
    replay = load_replay(planar_run, frame_rate=100.0, speed=1.0)  # every control tick
    with np.load(planar_run / "timeseries.npz") as s:
        np.testing.assert_array_equal(replay.time_s, s["t"])
        np.testing.assert_allclose(replay.bound_ratio(), np.abs(s["e_pT"]) / [0.4, 1.4],
                                   rtol=0, atol=1e-12)
    assert replay.frames == 101 and replay.task_axes == "xy"


def test_planar_chain_is_the_closed_form_arm(planar_run):
    replay = load_replay(planar_run, frame_rate=25.0)
    chain = replay.chain_points()
    q1, q2 = replay.q[:, 0], replay.q[:, 1]
    elbow = np.stack([L1 * np.cos(q1), L1 * np.sin(q1), 0 * q1], axis=1)
    tip = elbow + np.stack([L2 * np.cos(q1 + q2), L2 * np.sin(q1 + q2), 0 * q1], axis=1)
    np.testing.assert_allclose(chain[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(chain[:, 1], elbow, atol=1e-12)
    np.testing.assert_allclose(chain[:, 2], tip, atol=1e-12)
    np.testing.assert_allclose(chain[:, 2, :2], replay.robot_position, atol=1e-12)


def test_window_and_bad_input_are_refused_clearly(planar_run, tmp_path, capsys):
    with pytest.raises(RunFolderError, match="no recorded sample between 5.0 s and 6.0 s"):
        load_replay(planar_run, start_s=5.0, end_s=6.0)
    assert cli(["animate", str(tmp_path / "missing")]) == 2
    assert "not a run folder" in capsys.readouterr().err
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "config.resolved.yaml").write_text("name: x\n")
    assert cli(["animate", str(tmp_path / "half")]) == 2
    assert "no summary.json" in capsys.readouterr().err
    assert cli(["animate", str(planar_run), "--fps", "0"]) == 2
    assert "--fps must be a number of frames per second from 0.01 to 1000, got 0" in (
        capsys.readouterr().err
    )


def test_frame_counts_that_would_hang_are_refused_at_once(planar_run, tmp_path, capsys):
    """Before: --fps 1e9 hung, --speed 1e-12 died with a 146 TiB MemoryError traceback. Now
    --fps is refused by its range and a frame count above 10^5 before any frame exists."""
    cases = (
        (["--fps", "1e9"], "--fps must be a number of frames per second from 0.01 to 1000"),
        (["--speed", "1e-12"], "frames, more than 100000"),
        (["--fps", "1000", "--speed", "0.0001", "--format", "mp4"], "frames, more than 100000"),
    )
    for flags, message in cases:
        assert cli(["animate", str(planar_run), *flags, "--out", str(tmp_path / "a.gif")]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
    assert list(tmp_path.iterdir()) == []


def test_replay_kinematics_are_the_runs_robot(spatial_run):
    """The replay builds only the kinematics (no regressors); its chain must be the run's robot's
    (UR5 with three locked wrist joints, a task frame and offset) at every frame."""
    from safesync.assembly.assembly import build_robot

    replay = load_replay(spatial_run, frame_rate=10.0)
    robot = build_robot(load_experiment(spatial_run / "config.resolved.yaml").robot)
    model, data = robot.plant.model, robot.plant.model.createData()
    chain = replay.chain_points()
    assert replay.robot.model.nq == model.nq == 3
    for k, q in enumerate(replay.q):
        pin.forwardKinematics(model, data, q)
        tip = pin.updateFramePlacement(model, data, robot.loaded.task_frame_id).translation
        np.testing.assert_allclose(chain[k, -1], tip, atol=1e-12)
    np.testing.assert_allclose(chain[:, -1, :], replay.robot_position, atol=1e-9)


# --------------------------------------------------------------------------- frames drawn


def test_blitted_frames_do_not_depend_on_the_frames_before(planar_run):
    """Each frame restores the static background, so frame k drawn after frame k + 7 is the
    same image, pixel for pixel, as frame k drawn first by a new renderer."""
    from safesync.visualization.figure_animation import FrameRenderer

    replay = load_replay(planar_run, frame_rate=20.0)
    first, second = FrameRenderer(replay), FrameRenderer(replay)
    fresh = first.render(3).copy()
    second.render(10)
    after = second.render(3).copy()
    np.testing.assert_array_equal(after, fresh)
    moved = np.count_nonzero(np.any(first.render(15) != fresh, axis=-1))
    assert moved > 200  # the frames do differ (the arm moved, the numbers changed)


def test_blitted_frame_matches_a_full_redraw(planar_run):
    """Blitting draws the moving artists over the static ones; a full redraw of the same
    figure (nothing animated) interleaves them by z-order. They may differ only where a
    moving artist crosses the legend, the grid or the axes, a small part of the frame."""
    from safesync.visualization.figure_animation import FrameRenderer, build_figure

    replay = load_replay(planar_run, frame_rate=20.0)
    k = replay.frames // 2
    blitted = FrameRenderer(replay).render(k)[..., :3].astype(int)
    figure = build_figure(replay)
    figure.update(k)
    figure.figure.canvas.draw()
    full = np.asarray(figure.figure.canvas.buffer_rgba())[..., :3].astype(int)
    differ = np.count_nonzero(np.any(np.abs(blitted - full) > 40, axis=-1))
    assert differ < 0.01 * blitted.shape[0] * blitted.shape[1], differ
    assert orange_pixels(blitted) > 500 and orange_pixels(full) > 500


def test_caption_shows_the_recorded_time_and_bound_ratio(planar_run):
    from safesync.visualization.figure_animation import build_figure

    replay = load_replay(planar_run, frame_rate=10.0)
    caption = build_figure(replay).caption
    with np.load(planar_run / "timeseries.npz") as s:
        t, ratio = s["t"], np.max(np.abs(s["e_pT"]) / [0.4, 1.4], axis=1)
    for k in (0, 4, replay.frames - 1):
        i = int(np.flatnonzero(np.isclose(t, replay.time_s[k]))[0])
        text = caption.text_of(k)
        assert f"t = {t[i]:.2f} s" in text and f"k_m,i = {ratio[i]:.2f}" in text, text
    assert "fault" not in caption.text_of(replay.frames - 1)
    assert caption.text_of(0).startswith("paper_planar2dof_tuned   T = ")  # the default plant


# --------------------------------------------------------------------------- GIF / MP4


def test_gif_shows_every_frame_with_the_arm(planar_run, tmp_path):
    out = tmp_path / "planar.gif"
    assert cli(["animate", str(planar_run), "--out", str(out), "--fps", "10"]) == 0
    replay = load_replay(planar_run, frame_rate=10.0)
    with Image.open(out) as gif:
        assert gif.n_frames == replay.frames == 11
        counts = []
        for k in (0, gif.n_frames - 1):
            gif.seek(k)
            counts.append(orange_pixels(np.asarray(gif.convert("RGB"))))
    assert min(counts) > 500  # the arm's two links, 5 pt wide, about 2 m long on the canvas


def test_spatial_gif_and_mp4(spatial_run, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    gif, mp4 = tmp_path / "ur5.gif", tmp_path / "ur5.mp4"
    assert cli(["animate", str(spatial_run), "--out", str(gif), "--fps", "8"]) == 0
    assert cli(["animate", str(spatial_run), "--format", "mp4", "--out", str(mp4),
                "--fps", "8"]) == 0
    with Image.open(gif) as image:
        assert image.n_frames == load_replay(spatial_run, frame_rate=8.0).frames
        assert orange_pixels(np.asarray(image.convert("RGB"))) > 200
    assert mp4.read_bytes()[4:8] == b"ftyp"  # an ISO media file


# --------------------------------------------------------------------------- meshcat HTML


def decoded_commands(html: str) -> list[dict]:
    """The meshcat commands embedded in a page, decoded from base64 msgpack."""
    import umsgpack

    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_html_replay_embeds_robot_and_animation(planar_run, tmp_path):
    pytest.importorskip("meshcat")
    out = tmp_path / "replay.html"
    assert cli(["animate", str(planar_run), "--format", "html", "--out", str(out),
                "--fps", "10"]) == 0
    html = out.read_text()
    assert "MeshCat.Viewer" in html and "http://" not in html.split("<script>")[0]
    commands = decoded_commands(html)
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    assert {"/meshcat/robot/visuals/link_joint1_0", "/meshcat/robot/visuals/link_joint2_0",
            "/meshcat/safesync/human", "/meshcat/safesync/bounds"} <= objects
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in animation["animations"]}
    replay = load_replay(planar_run, frame_rate=10.0)
    human = clips["/meshcat/safesync/human"]
    (track,) = [t for t in human["tracks"] if t["name"] == ".position"]
    positions = np.array([key["value"] for key in track["keys"]])
    np.testing.assert_allclose(positions[:, :2], replay.human_position, atol=1e-12)
    # link 2's cylinder centre is half-way between the elbow and the tip (closed form)
    link = clips["/meshcat/robot/visuals/link_joint2_0"]
    (track,) = [t for t in link["tracks"] if t["name"] == ".position"]
    centre = np.array([key["value"] for key in track["keys"]])
    q1, q2 = replay.q[:, 0], replay.q[:, 1]
    expected = np.stack([L1 * np.cos(q1) + L2 / 2 * np.cos(q1 + q2),
                         L1 * np.sin(q1) + L2 / 2 * np.sin(q1 + q2)], axis=1)
    np.testing.assert_allclose(centre[:, :2], expected, atol=1e-9)


def test_ur5_visual_meshes_follow_the_locked_model():
    pytest.importorskip("meshcat")
    from safesync.visualization.meshcat_replay import visual_geometry

    robot = load_robot(ROOT / "robots" / "ur5_3dof.yaml")
    geometry = visual_geometry(robot)
    assert geometry.ngeoms == 7
    assert all(Path(g.meshPath).is_file() for g in geometry.geometryObjects)
    # the reduced geometry at q equals the full model's at (q, wrists at their locked zeros)
    full = pin.buildModelFromUrdf(robot.loaded.urdf_path)
    full_geometry = pin.buildGeomFromUrdf(
        full, robot.loaded.urdf_path, pin.GeometryType.VISUAL,
        package_dirs=[str(p) for p in Path(robot.loaded.urdf_path).resolve().parents])
    q = np.array([0.3, -1.1, 0.7])
    model = robot.plant.model
    data, gdata = model.createData(), geometry.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, geometry, gdata)
    fdata, fgdata = full.createData(), full_geometry.createData()
    pin.forwardKinematics(full, fdata, np.concatenate([q, np.zeros(full.nq - 3)]))
    pin.updateGeometryPlacements(full, fdata, full_geometry, fgdata)
    for g in geometry.geometryObjects:
        i, j = geometry.getGeometryId(g.name), full_geometry.getGeometryId(g.name)
        np.testing.assert_allclose(gdata.oMg[i].homogeneous, fgdata.oMg[j].homogeneous,
                                   atol=1e-12)
