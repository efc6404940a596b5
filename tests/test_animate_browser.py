"""The HTML replay (``safesync animate RUN --format html``) opened in a real headless Chromium.

The page is a web page, so it is checked as one (issue 16, item 3): it loads with no script
error in the console and no network request (only the file itself and its embedded ``data:``
URIs), the arm, the human path and the bounds are drawn (hiding each one changes the
screenshot), the picture is not blank and changes between two frame times, scrubbing with the
viewer's time slider puts the arm where the run had it at that time (the closed-form planar arm),
and playing advances the animation.

The browser is driven over the Chrome DevTools protocol (tests/headless_chromium.py, standard
library only). It is Debian's ``chromium``; ``tools/ensure_browser.sh`` (called by the README's
test command and CI) installs it when missing. Only where no browser can be had is the test
skipped, saying so. :func:`test_the_checks_fail_on_a_blank_or_broken_page` shows that the
checks are not vacuous: a page whose scene is empty, and one whose script throws, fail them.
"""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np
import pytest

from headless_chromium import BrowserError, HeadlessChromium, find_browser
from safesync.experiment.runner import run_experiment
from safesync.settings import load_experiment
from safesync.visualization.replay import RunReplay, load_replay

ROOT = Path(__file__).resolve().parents[1]
L1, L2 = 0.85, 1.3  # robots/planar_2dof.urdf
FPS = 10.0
LOCAL_SCHEMES = ("file:", "data:", "blob:", "about:")
"""Request URLs a self-contained page may load: itself and what it embeds."""
DRAWN = {  # element: (scene path, least number of pixels it must cover)
    "arm": (["meshcat", "robot"], 1500),
    "human path": (["meshcat", "safesync", "human_path"], 60),  # a 1-px line: ~130 px here
    "bounds": (["meshcat", "safesync", "bounds"], 1500),
}
PIXEL_CHANGE = 8
"""A pixel has changed when a channel differs by more than this (of 255)."""

BROWSER = find_browser()
pytestmark = pytest.mark.skipif(
    BROWSER is None,
    reason="no Chromium on PATH (chromium, chromium-browser, google-chrome): install Debian's "
    "`chromium` (tools/ensure_browser.sh does, as root); the page is also checked without a "
    "browser by tests/test_animate.py::test_html_replay_embeds_robot_and_animation",
)


def cli(argv: list[str]) -> int:
    return importlib.import_module("safesync.cli.app").main(argv)


@pytest.fixture(scope="module")
def planar_page(tmp_path_factory) -> tuple[Path, RunReplay]:
    pytest.importorskip("meshcat", reason="the HTML replay needs meshcat (safesync[animate])")
    config = load_experiment(ROOT / "configs" / "paper_planar2dof_tuned.yaml",
                             ["simulation.duration=6.0"])  # fmt: skip
    folder = tmp_path_factory.mktemp("browser") / "planar"
    run_experiment(config, folder, plots=False)
    page = folder / "replay.html"
    assert cli(["animate", str(folder), "--format", "html", "--fps", str(FPS),
                "--out", str(page), "-q"]) == 0  # fmt: skip
    return page, load_replay(folder, frame_rate=FPS)


@pytest.fixture(scope="module")
def browser():
    assert BROWSER is not None
    with HeadlessChromium(BROWSER) as session:
        yield session


def changed_pixels(a: np.ndarray, b: np.ndarray) -> int:
    return int(np.count_nonzero(np.any(np.abs(a.astype(int) - b.astype(int)) > PIXEL_CHANGE, -1)))


def js_path(path: list[str]) -> str:
    return "[" + ", ".join(f'"{part}"' for part in path) + "]"


def shot_at(browser: HeadlessChromium, time_s: float) -> np.ndarray:
    """The page at animation time ``time_s``, paused there."""
    browser.evaluate(
        f"viewer.animator.pause(); viewer.animator.seek({time_s}); viewer.set_dirty(); null"
    )
    browser.next_frames(3)
    return browser.screenshot()


def set_visible(browser: HeadlessChromium, path: list[str], visible: bool) -> None:
    browser.evaluate(
        f"viewer.set_property({js_path(path)}, 'visible', {str(visible).lower()}); "
        "viewer.set_dirty(); null"
    )  # fmt: skip


def link_centre(browser: HeadlessChromium) -> np.ndarray:
    """Where the page has the centre of link 2's cylinder now (its scene position) [m]."""
    value = browser.evaluate(
        "(() => { const p = viewer.scene_tree.find(['meshcat', 'robot', 'visuals', "
        "'link_joint2_0']).object.position; return [p.x, p.y, p.z]; })()"
    )
    return np.array(value, dtype=float)


def expected_link_centre(replay: RunReplay, k: int) -> np.ndarray:
    """Link 2's cylinder centre at frame k, closed form: half-way from the elbow to the tip."""
    q1, q2 = replay.q[k]
    return np.array([L1 * np.cos(q1) + L2 / 2 * np.cos(q1 + q2),
                     L1 * np.sin(q1) + L2 / 2 * np.sin(q1 + q2), 0.0])  # fmt: skip


def load_problems(browser: HeadlessChromium, page: Path) -> list[str]:
    browser.open(page)
    browser.next_frames(3)
    events = browser.events
    problems = [f"script exception: {e[:300]}" for e in events.exceptions]
    problems += [f"console error: {e[:300]}" for e in events.console_errors]
    problems += [f"network request: {url[:120]}" for url in events.requests
                 if not url.startswith(LOCAL_SCHEMES)]  # fmt: skip
    return problems


def drawing_problems(browser: HeadlessChromium, replay: RunReplay) -> list[str]:
    """What the page fails to draw: blank, frozen, or an element that covers no pixels."""
    duration = browser.evaluate("viewer.animator.duration")
    if not isinstance(duration, (int, float)) or duration <= 0:
        return [f"no animation in the page (duration {duration})"]
    start, middle = shot_at(browser, 0.0), shot_at(browser, duration / 2)
    problems = []
    colours = len(np.unique(start.reshape(-1, 3), axis=0))
    if colours < 50:
        problems.append(f"the screenshot is blank ({colours} colours)")
    if changed_pixels(start, middle) < 500:
        problems.append("the picture does not change between t = 0 and half the duration")
    # Each element is looked at with what is drawn over it hidden: the task point's path lies
    # on the human path, and the arm on both (in the plane of a planar task).
    overlays = [["meshcat", "safesync", "robot_path"]]
    for name, (path, least) in DRAWN.items():
        for overlay in overlays:
            set_visible(browser, overlay, False)
        base = shot_at(browser, 0.0)
        set_visible(browser, path, False)
        covered = changed_pixels(base, shot_at(browser, 0.0))
        overlays.append(path)
        if covered < least:
            problems.append(f"the {name} is not drawn ({covered} pixels, expected >= {least})")
    for overlay in overlays:
        set_visible(browser, overlay, True)
    return problems


def replay_page_problems(browser: HeadlessChromium, page: Path, replay: RunReplay) -> list[str]:
    """Everything wrong with a replay page, as sentences (empty when it is right)."""
    problems = load_problems(browser, page)
    try:
        problems += drawing_problems(browser, replay)
    except BrowserError as error:
        problems.append(f"the page has no working replay: {str(error)[:300]}")
    return problems


def test_the_replay_page_loads_offline_and_draws_the_run(browser, planar_page):
    page, replay = planar_page
    assert replay_page_problems(browser, page, replay) == []
    assert browser.events.requests[0] == page.resolve().as_uri()


def test_scrubbing_puts_the_arm_where_the_run_had_it(browser, planar_page):
    """The viewer's time slider (dat.GUI's controller, as a drag sets it) seeks the animation:
    after each setting, link 2 is at its closed-form place at that frame."""
    page, replay = planar_page
    browser.open(page)
    browser.evaluate("viewer.animator.pause(); null")
    for k in (0, replay.frames // 3, replay.frames - 1):
        browser.evaluate(f"viewer.animator.time_scrubber.setValue({k / FPS}); null")
        browser.next_frames(2)
        np.testing.assert_allclose(link_centre(browser), expected_link_centre(replay, k),
                                   atol=1e-4, err_msg=f"frame {k}")  # fmt: skip
        assert browser.evaluate("viewer.animator.time") == pytest.approx(k / FPS)
    assert not browser.events.exceptions


def test_playing_advances_the_frame(browser, planar_page):
    page, replay = planar_page
    browser.open(page)
    browser.evaluate("viewer.animator.pause(); viewer.animator.reset(); null")
    browser.next_frames(2)
    before = link_centre(browser)
    np.testing.assert_allclose(before, expected_link_centre(replay, 0), atol=1e-4)
    browser.evaluate("viewer.animator.play(); null")
    browser.next_frames(30)  # half a second at 60 frames per second
    played = browser.evaluate("viewer.animator.time")
    assert 0 < played < replay.frames / FPS
    assert np.linalg.norm(link_centre(browser) - before) > 1e-4
    assert not browser.events.exceptions


def test_the_checks_fail_on_a_blank_or_broken_page(browser, planar_page, tmp_path):
    """The same page with its scene left out (the viewer alone: background and grid), and with
    a script that throws, must fail the checks the real page passes."""
    page, replay = planar_page
    html = page.read_text(encoding="utf-8")
    viewer_line = 'var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));'
    head, scene = html.split(viewer_line, 1)
    blank = tmp_path / "blank.html"
    blank.write_text(head + viewer_line + "\n</script>" + scene.split("</script>", 1)[1])
    problems = replay_page_problems(browser, blank, replay)
    assert any("no animation" in p or "not drawn" in p or "no working replay" in p
               for p in problems), problems  # fmt: skip
    broken = tmp_path / "broken.html"
    broken.write_text(html.replace(viewer_line, viewer_line + "\nnull.crash();", 1))
    problems = replay_page_problems(browser, broken, replay)
    assert any(p.startswith("script exception") for p in problems), problems
    fetching = tmp_path / "fetching.html"
    fetching.write_text(html.replace("<body>", '<body><img src="http://127.0.0.1:9/x.png">', 1))
    problems = replay_page_problems(browser, fetching, replay)
    assert any(p.startswith("network request: http://127.0.0.1:9/") for p in problems), problems
