
"""Tests of the human trajectories: analytic (Lissajous, circle, ellipse, paper) and recorded."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.exceptions import InputError
from safesync.human import (
    DEFAULT_SMOOTHING_LAM,
    HumanSample,
    HumanTrajectory,
    LissajousTrajectory,
    RecordedTrajectory,
    circle,
    ellipse,
    paper_circle,
    smoothing_lam_for_cutoff,
)

HYP = settings(max_examples=60, deadline=None, derandomize=True)
EPS = np.finfo(float).eps

finite = st.floats(-2.0, 2.0, allow_nan=False)
amplitudes = st.floats(-1.0, 1.0, allow_nan=False)
rates = st.floats(-5.0, 5.0, allow_nan=False)
phases = st.floats(-math.pi, math.pi, allow_nan=False)
times = st.floats(-50.0, 50.0, allow_nan=False)


@st.composite
def lissajous(draw: st.DrawFn) -> LissajousTrajectory:
    n = draw(st.sampled_from([2, 3]))
    return LissajousTrajectory(
        [draw(finite) for _ in range(n)],
        [draw(amplitudes) for _ in range(n)],
        [draw(rates) for _ in range(n)],
        [draw(phases) for _ in range(n)],
    )


# --------------------------------------------------------------------------- analytic


@HYP
@given(lissajous(), times)
def test_lissajous_derivatives_match_central_differences(trajectory, t):
    """Central differences: error <= h^2/6 max|f'''| (truncation) + 2 eps |f|/h (rounding)."""
    step = 1e-4
    a = np.abs(trajectory.amplitude)
    w = np.abs(trajectory.angular_frequency)
    scale = np.abs(trajectory.center) + a + 1.0
    before, here, after = (trajectory.sample(t + d) for d in (-step, 0.0, step))
    velocity_fd = (after.position - before.position) / (2 * step)
    velocity_tol = step**2 / 6 * a * w**3 + 4 * EPS * scale / step
    np.testing.assert_array_less(np.abs(velocity_fd - here.velocity), velocity_tol + 1e-300)
    acceleration_fd = (after.velocity - before.velocity) / (2 * step)
    acceleration_tol = step**2 / 6 * a * w**4 + 4 * EPS * (a * w + 1.0) / step
    np.testing.assert_array_less(
        np.abs(acceleration_fd - here.acceleration), acceleration_tol + 1e-300
    )


@HYP
@given(lissajous(), times)
def test_lissajous_matches_its_formula(trajectory, t):
    sample = trajectory.sample(t)
    argument = trajectory.angular_frequency * t + trajectory.phase
    assert isinstance(sample, HumanSample)
    assert sample.time == t
    np.testing.assert_allclose(
        sample.position, trajectory.center + trajectory.amplitude * np.cos(argument), atol=1e-15
    )
    np.testing.assert_allclose(
        sample.acceleration,
        -(trajectory.amplitude * trajectory.angular_frequency**2) * np.cos(argument),
        atol=1e-14,
    )


@pytest.mark.parametrize("t", [0.0, 0.45, 1.0, math.pi, 7.3, 50.0, 1000.0])
def test_paper_circle_values(t):
    trajectory = paper_circle()
    sample = trajectory.sample(t)
    expected_position = [0.55 + 0.2 * math.cos(0.5 * t), 0.25 + 0.2 * math.sin(0.5 * t)]
    expected_velocity = [-0.1 * math.sin(0.5 * t), 0.1 * math.cos(0.5 * t)]
    expected_acceleration = [-0.05 * math.cos(0.5 * t), -0.05 * math.sin(0.5 * t)]
    # sin x is evaluated as cos(x - pi/2): one extra rounding of the argument x = 0.5 t.
    tol = 4 * EPS * max(1.0, 0.5 * t)
    np.testing.assert_allclose(sample.position, expected_position, rtol=0, atol=tol)
    np.testing.assert_allclose(sample.velocity, expected_velocity, rtol=0, atol=tol)
    np.testing.assert_allclose(sample.acceleration, expected_acceleration, rtol=0, atol=tol)
    assert trajectory.dimension == 2
    assert isinstance(trajectory, HumanTrajectory)
    assert sample.position[0] == 0.55 + 0.2 * math.cos(0.5 * t)  # the cosine axis is exact


def test_circle_in_a_plane_of_a_3d_space():
    trajectory = circle([1.0, 2.0, 3.0], 0.5, 2.0, phase=0.25, plane=(2, 0))
    for t in np.linspace(0.0, 5.0, 11):
        sample = trajectory.sample(float(t))
        assert sample.position[1] == 2.0
        assert sample.velocity[1] == 0.0 and sample.acceleration[1] == 0.0
        assert sample.position[2] == 3.0 + 0.5 * math.cos(2.0 * t + 0.25)
        assert sample.position[0] == pytest.approx(1.0 + 0.5 * math.sin(2.0 * t + 0.25), abs=1e-15)
        radius = math.hypot(sample.position[0] - 1.0, sample.position[2] - 3.0)
        assert radius == pytest.approx(0.5, abs=1e-15)
    # Counter-clockwise from the first plane axis towards the second: at t = 0, phase 0 the
    # velocity points along +second axis.
    start = circle([0.0, 0.0], 1.0, 1.0).sample(0.0)
    np.testing.assert_allclose(start.velocity, [0.0, 1.0], atol=1e-16)


def test_ellipse_semi_axes():
    trajectory = ellipse([0.0, 0.0], (0.3, 0.1), 1.0)
    positions = np.array([trajectory.sample(float(t)).position for t in np.linspace(0, 7, 200)])
    np.testing.assert_allclose((positions[:, 0] / 0.3) ** 2 + (positions[:, 1] / 0.1) ** 2, 1.0)
    assert positions[:, 0].max() == pytest.approx(0.3, abs=1e-3)
    assert positions[:, 1].max() == pytest.approx(0.1, abs=1e-3)


def test_lissajous_parameters_are_read_only_and_scalars_broadcast():
    trajectory = LissajousTrajectory([0.0, 1.0, 2.0], 0.5, 1.0)
    np.testing.assert_array_equal(trajectory.amplitude, [0.5, 0.5, 0.5])
    np.testing.assert_array_equal(trajectory.phase, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="read-only"):
        trajectory.center[0] = 5.0


@pytest.mark.parametrize(
    ("build", "fragment"),
    [
        (lambda: LissajousTrajectory([0.0], 1.0, 1.0), "2 or 3"),
        (lambda: LissajousTrajectory([0.0, 0.0, 0.0, 0.0], 1.0, 1.0), "2 or 3"),
        (lambda: LissajousTrajectory([0.0, math.nan], 1.0, 1.0), "center[1]"),
        (lambda: LissajousTrajectory([0.0, 0.0], [1.0, 2.0, 3.0], 1.0), "amplitude"),
        (lambda: LissajousTrajectory([0.0, 0.0], 1.0, math.inf), "angular_frequency"),
        (lambda: LissajousTrajectory([0.0, 0.0], 1.0, 1.0, "a"), "phase"),
        (lambda: circle([0.0, 0.0], 0.0, 1.0), "radius"),
        (lambda: circle([0.0, 0.0], -1.0, 1.0), "radius"),
        (lambda: circle([0.0, 0.0], 1.0, 1.0, plane=(0, 2)), "plane"),
        (lambda: circle([0.0, 0.0], 1.0, 1.0, plane=(1, 1)), "plane"),
        (lambda: circle([0.0, 0.0], 1.0, 1.0, plane=(0,)), "plane"),
        (lambda: ellipse([0.0, 0.0], (1.0,), 1.0), "semi_axes"),
        (lambda: ellipse([0.0, 0.0], (1.0, math.nan), 1.0), "semi_axes[1]"),
        (lambda: paper_circle().sample(math.nan), "t must be"),
        (lambda: paper_circle().sample("1"), "t must be"),
    ],
)
def test_analytic_input_errors(build, fragment):
    with pytest.raises(InputError, match=fragment.replace("[", r"\[").replace("]", r"\]")):
        build()


# --------------------------------------------------------------------------- recorded

PERIOD = 0.01
TIMES = np.arange(0, 2001) * PERIOD  # 20 s at 100 Hz
CIRCLE = paper_circle()


def circle_table(times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    samples = [CIRCLE.sample(float(t)) for t in times]
    return (
        np.array([s.position for s in samples]),
        np.array([s.velocity for s in samples]),
        np.array([s.acceleration for s in samples]),
    )


def write_csv(path: Path, header: list[str], columns: list[np.ndarray]) -> Path:
    table = np.column_stack(columns)
    lines = [",".join(header)] + [",".join(repr(float(v)) for v in row) for row in table]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_recorded_csv_roundtrip_positions_only(tmp_path):
    positions, velocities, accelerations = circle_table(TIMES)
    path = write_csv(tmp_path / "circle.csv", ["t", "x", "y"], [TIMES, positions])
    recorded = RecordedTrajectory.from_csv(path)
    assert recorded.dimension == 2
    assert recorded.smoothing_lam == DEFAULT_SMOOTHING_LAM
    assert recorded.source == str(path)
    # Positions at the stamps: the recorded values, bit for bit.
    for index in (0, 1, 17, 1000, 1999, 2000):
        sample = recorded.sample(float(TIMES[index]))
        assert sample.time == TIMES[index]
        np.testing.assert_array_equal(sample.position, positions[index])
    # Spline derivatives, away from the natural-end boundary layer: the end error of the
    # acceleration (|f''(0)| = 0.05 m/s^2) decays like exp(-x / (sqrt(2) l)),
    # l = (lam h)^(1/4) = 0.032 s, so below 1e-11 after 1 s. Tolerances: for the (nearly
    # interpolating) cubic spline on a uniform grid, |s' - f'| <= h^3/24 max|f''''| and
    # |s'' - f''| <= h^2/12 max|f''''| (measured: 6e-10 and 1.04e-7, as predicted), with
    # max|f''''| = r w^4 = 0.0125 m/s^4, plus the smoothing bias lam h w^4 (relative,
    # 6e-8 here) times |f'| = 0.1 m/s, |f''| = 0.05 m/s^2; a factor 2 of margin.
    fourth = 0.2 * 0.5**4
    bias = DEFAULT_SMOOTHING_LAM * PERIOD * 0.5**4
    velocity_tol = 2 * (PERIOD**3 / 24 * fourth + bias * 0.1)
    acceleration_tol = 2 * (PERIOD**2 / 12 * fourth + bias * 0.05)
    interior = np.abs(TIMES - 10.0) < 9.0  # 1 s away from both ends
    assert np.abs(recorded.velocities - velocities)[interior].max() < velocity_tol
    assert np.abs(recorded.accelerations - accelerations)[interior].max() < acceleration_tol
    # Near the ends the natural end condition biases the acceleration towards 0 (documented).
    assert abs(recorded.accelerations[0]).max() < 1e-9


def test_recorded_csv_with_derivative_columns_is_exact_at_stamps_and_hermite_between(tmp_path):
    times = TIMES[:401]
    positions, velocities, accelerations = circle_table(times)
    header = ["t", "p0", "p1", "v0", "v1", "a0", "a1"]
    path = write_csv(tmp_path / "full.csv", header, [times, positions, velocities, accelerations])
    recorded = RecordedTrajectory.from_csv(path)
    for index in (0, 5, 200, 400):
        sample = recorded.sample(float(times[index]))
        np.testing.assert_array_equal(sample.position, positions[index])
        np.testing.assert_array_equal(sample.velocity, velocities[index])
        np.testing.assert_array_equal(sample.acceleration, accelerations[index])
    # Between stamps: Hermite position error <= h^4/384 r w^4; linear velocity <= h^2/8 r w^3.
    for t in np.linspace(0.003, 3.99, 57):
        sample, truth = recorded.sample(float(t)), CIRCLE.sample(float(t))
        position_bound = PERIOD**4 / 384 * 0.2 * 0.5**4 + 4 * EPS
        assert np.abs(sample.position - truth.position).max() <= position_bound
        assert np.abs(sample.velocity - truth.velocity).max() <= PERIOD**2 / 8 * 0.2 * 0.5**3
        assert np.abs(sample.acceleration - truth.acceleration).max() <= (
            PERIOD**2 / 8 * 0.2 * 0.5**4 + 4 * EPS
        )


def test_recorded_velocity_columns_only_estimates_acceleration_from_them(tmp_path):
    times = TIMES[:801]
    positions, velocities, accelerations = circle_table(times)
    header = [" T ", "X", "Y", "VX", "VY"]  # names are stripped and case-insensitive
    path = write_csv(tmp_path / "v.csv", header, [times, positions, velocities])
    recorded = RecordedTrajectory.from_csv(path)
    np.testing.assert_array_equal(recorded.velocities, velocities)
    interior = np.abs(times - 4.0) < 3.0  # 1 s away from both ends
    # d/dt of a spline through the velocities: |s' - f'| <= h^3/24 max|f''''|, f = v.
    tol = 2 * (PERIOD**3 / 24 * 0.2 * 0.5**5 + DEFAULT_SMOOTHING_LAM * PERIOD * 0.5**4 * 0.05)
    assert np.abs(recorded.accelerations - accelerations)[interior].max() < tol


def test_recorded_outside_span_holds_with_zero_derivatives(tmp_path):
    times = TIMES[:101]
    positions, velocities, accelerations = circle_table(times)
    recorded = RecordedTrajectory(times, positions, velocities, accelerations)
    before, after = recorded.sample(-3.0), recorded.sample(10.0)
    assert before.time == -3.0 and after.time == 10.0
    np.testing.assert_array_equal(before.position, positions[0])
    np.testing.assert_array_equal(after.position, positions[-1])
    for sample in (before, after):
        np.testing.assert_array_equal(sample.velocity, [0.0, 0.0])
        np.testing.assert_array_equal(sample.acceleration, [0.0, 0.0])
    assert (recorded.start_time, recorded.end_time) == (0.0, 1.0)
    # Within the stamp tolerance of an end: the stored row, not the hold.
    np.testing.assert_array_equal(recorded.sample(1.0 + 1e-13).velocity, velocities[-1])


def test_recorded_minimum_rows_and_gcv(tmp_path):
    times = np.array([0.0, 0.1, 0.2, 0.3])
    positions = np.column_stack([times**3, 2 * times])
    recorded = RecordedTrajectory(times, positions)  # 4 rows: interpolating cubic
    np.testing.assert_allclose(recorded.velocities[:, 0], 3 * times**2, atol=1e-12)
    np.testing.assert_allclose(recorded.accelerations[:, 1], 0.0, atol=1e-10)
    positions, _, _ = circle_table(TIMES[:200])
    gcv = RecordedTrajectory(TIMES[:200], positions, lam=None)
    assert gcv.smoothing_lam is None
    np.testing.assert_array_equal(gcv.positions, positions)


def test_smoothing_lam_for_cutoff_inverts_the_filter_model():
    lam = smoothing_lam_for_cutoff(5.0, 0.01)
    assert lam * 0.01 * (2 * math.pi * 5.0) ** 4 == pytest.approx(1.0)
    with pytest.raises(InputError, match="cutoff_hz"):
        smoothing_lam_for_cutoff(0.0, 0.01)


def test_recorded_sample_reads_absolute_time_stamps():
    """Unix-like stamps work; the stamps themselves are quantized to ulp(1.7e9 s) = 2.4e-7 s.

    A stamp error dt <= 1.2e-7 s looks like a position error |v| dt, which the derivative
    turns into at most |v| dt / h = 0.1 * 1.2e-7 / 0.01 = 1.2e-6 m/s.
    """
    times = 1.7e9 + TIMES[:501]
    positions, velocities, _ = circle_table(TIMES[:501])
    recorded = RecordedTrajectory(times, positions)
    interior = slice(50, 450)
    assert np.abs(recorded.velocities - velocities)[interior].max() < 1.2e-6
    np.testing.assert_array_equal(recorded.sample(float(times[300])).position, positions[300])


def csv_lines(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    return path


GOOD_ROWS = "0,0,0\n0.1,1,1\n0.2,2,2\n0.3,3,3\n0.4,4,4\n"


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        ("x,y\n" + "0,0\n1,1\n2,2\n3,3\n", ["no 't' column"]),
        ("t,x,y\n0,0,0\n0.2,1,1\n0.1,2,2\n0.3,3,3\n0.4,4,4\n", ["line 4", "'t'", "0.1"]),
        ("t,x,y\n0,0,0\n0.1,1,1\n0.1,2,2\n0.3,3,3\n", ["line 4", "strictly increase"]),
        ("t,x,y\n0,0,0\n0.1,nan,1\n0.2,2,2\n0.3,3,3\n", ["line 3", "'x'", "nan"]),
        ("t,x,y\n0,0,0\n0.1,1,1\n0.2,2,inf\n0.3,3,3\n", ["line 4", "'y'"]),
        ("t,x,y\n0,0,0\n0.1,1,1\n0.2,2,2\n", ["3 data row(s)", "at least 4"]),
        ("t,x,y\n", ["0 data row(s)"]),
        ("t,x,y\n0,0,0\n0.1,abc,1\n0.2,2,2\n0.3,3,3\n", ["line 3", "'x'", "'abc'"]),
        ("t,x,y\n0,0,0\n0.1,1\n0.2,2,2\n0.3,3,3\n", ["line 3", "2 fields"]),
        ("t,x,y,w\n" + "0,0,0,0\n" * 4, ["unknown column", "'w'", "valid columns"]),
        ("t,x,y,vx\n" + "0,0,0,0\n" * 4, ["velocity columns", "incomplete"]),
        ("t,p0,p2\n" + GOOD_ROWS, ["incomplete"]),
        ("t,p0,y\n" + GOOD_ROWS, ["mix"]),
        ("t,x,x\n" + GOOD_ROWS, ["appears twice"]),
        ("t,v0,v1\n" + GOOD_ROWS, ["no position columns"]),
        ("", ["empty"]),
    ],
)
def test_recorded_csv_errors_name_file_and_location(tmp_path, text, fragments):
    path = csv_lines(tmp_path, text)
    with pytest.raises(InputError, match=re.escape(str(path))) as raised:
        RecordedTrajectory.from_csv(path)
    message = str(raised.value)
    assert str(path) in message
    for fragment in fragments:
        assert fragment in message, message


def test_recorded_missing_file(tmp_path):
    missing = tmp_path / "nowhere.csv"
    with pytest.raises(InputError, match="does not exist") as raised:
        RecordedTrajectory.from_csv(missing)
    assert str(missing) in str(raised.value)
    assert isinstance(raised.value, ValueError)


def test_recorded_comments_and_blank_lines_are_skipped(tmp_path):
    path = csv_lines(tmp_path, "# hand tracker export\nt,x,y\n\n" + GOOD_ROWS)
    recorded = RecordedTrajectory.from_csv(path)
    np.testing.assert_array_equal(recorded.times, [0.0, 0.1, 0.2, 0.3, 0.4])


@pytest.mark.parametrize(
    ("arguments", "fragment"),
    [
        (dict(times=[0, 1, 2, 3], positions=[[0, 0]] * 3), "3 rows"),
        (dict(times=[0, 1, 2, 3], positions=[[0, 0]] * 4, velocities=[[0]] * 4), "columns"),
        (dict(times=[0, 1, 1, 3], positions=[[0, 0]] * 4), "row 2"),
        (dict(times=[0, 1, 2, 3], positions=[[0, 0]] * 4, lam=-1.0), "lam"),
        (dict(times=[0, 1, 2, 3], positions=[[0, 0], [0, math.nan], [0, 0], [0, 0]]), "row 1"),
    ],
)
def test_recorded_array_errors(arguments, fragment):
    with pytest.raises(InputError, match=fragment):
        RecordedTrajectory(**arguments)
