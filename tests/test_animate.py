"""``safesync animate``: frames of a run, the GIF/MP4 drawing, the offline meshcat replay.

Checked against independent references: the planar arm's joint positions against the closed
form (l1 = 0.85 m, l2 = 1.3 m from the URDF), the replayed task point against the recorded p(t),
the meshcat scene decoded back from the HTML page, the reduced visual geometry against the full
URDF model at the locked configuration, and (slow) a real headless Chromium screenshot.
"""

from __future__ import annotations

import base64
import importlib
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from safesync.exceptions import InputError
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
    assert "frame rate must be a finite number > 0" in capsys.readouterr().err


def test_frame_counts_that_would_hang_or_exhaust_memory_are_refused_at_once(
    planar_run, tmp_path, capsys, monkeypatch
):
    """Before: --fps 1e9 hung, --speed 1e-12 died with a 146 TiB MemoryError traceback."""
    import time

    import safesync.preflight.resources as resources
    from safesync.visualization.figure_animation import gif_memory_bytes, write_video

    start = time.perf_counter()
    for flag, value in (("--fps", "1e9"), ("--speed", "1e-12")):
        assert cli(["animate", str(planar_run), flag, value, "--out", str(tmp_path / "a.gif")]) == 2
        err = capsys.readouterr().err
        assert "frames, more than 100000" in err and len(err.strip().splitlines()) == 1, err
    assert time.perf_counter() - start < 10.0
    assert not (tmp_path / "a.gif").exists()
    # A GIF keeps every frame (6.4 x 6 in at 100 dpi, 4 B per pixel) until it is written.
    replay = load_replay(planar_run)
    assert gif_memory_bytes(replay.frames) == replay.frames * 640 * 600 * 4
    monkeypatch.setattr(resources, "available_memory_bytes", lambda: 10 * 640 * 600 * 4)
    with pytest.raises(InputError, match="a GIF keeps every frame in memory"):
        write_video(replay, tmp_path / "b.gif")
    assert not (tmp_path / "b.gif").exists()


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


# --------------------------------------------------------------------------- real browser


def browser() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def screenshot(page: Path, image: Path, exe: str) -> np.ndarray:
    subprocess.run(
        [exe, "--headless=new", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
         "--use-angle=swiftshader", "--hide-scrollbars", "--window-size=900,700",
         "--virtual-time-budget=3000", f"--screenshot={image}", page.resolve().as_uri()],
        check=True, capture_output=True, timeout=120,
    )
    with Image.open(image) as shot:
        return np.asarray(shot.convert("RGB"))


@pytest.mark.slow
@pytest.mark.parametrize("run", ["planar_run", "spatial_run"])
def test_html_replay_shows_the_arm_in_headless_chromium(run, request, tmp_path):
    exe = browser()
    if exe is None:
        pytest.skip("no Chromium on PATH (Debian: apt-get install chromium); the HTML replay "
                    "is checked without a browser by test_html_replay_embeds_robot_and_animation")
    pytest.importorskip("meshcat")
    from safesync.visualization.meshcat_replay import ROBOT_NODE, build_scene

    replay = load_replay(request.getfixturevalue(run), frame_rate=10.0)
    window, counts = build_scene(replay)
    with_arm = tmp_path / "with_arm.html"
    with_arm.write_text(window.static_html())
    window.tree["meshcat"].pop(ROBOT_NODE)  # the same page without the robot
    without_arm = tmp_path / "without_arm.html"
    without_arm.write_text(window.static_html())
    shot = screenshot(with_arm, tmp_path / "with_arm.png", exe)
    bare = screenshot(without_arm, tmp_path / "without_arm.png", exe)
    changed = np.count_nonzero(np.any(np.abs(shot.astype(int) - bare) > 30, axis=-1))
    assert changed > 2000, f"the arm covers only {changed} pixels of the screenshot"
    if counts["meshes"] == 0:  # the stick model is drawn in the arm's orange
        assert orange_pixels(shot) > 1000
