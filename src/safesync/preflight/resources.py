"""The memory a run will need, estimated from its config and robot before anything is built.

The rates, durations and sizes of a run have documented upper bounds (checked by the schema,
:mod:`safesync.settings.setting_rules`); within them a run can still need more memory than
the machine has. :func:`estimate_experiment_memory` adds up, with the robot's real sizes, every
buffer whose size the config sets (B = bytes; n joints, m task axes, p_j and p_y base parameters):

* the recorded series: (control steps + 1) x (values per step) x 8 B, preallocated. At the end
  of the simulation the result takes a copy (x2); while the series are written, the Arrow table
  of the Parquet and CSV files is another copy (x2.5 with the writers' batches); while the
  figures are drawn, matplotlib holds about three copies of the largest figure's curves (x4).
  The phase factor is the largest of these that the run goes through;
* the controller: the ICL window ((window steps + 1) x m x (p_j + 1) x 8 B) and the history
  stack (N x (p_j^2 + p_j) x 8 B);
* the ideal loop's human reference, evaluated for a block of B = 1024 ticks at a time
  (``simulation.closed_loop.REFERENCE_BLOCK_TICKS``): the delayed samples, the trajectory's
  samples at up to four bracketing ticks per tick and the true human's block, 6 B x (1 + 3 m)
  x 8 B, whatever T and the sample rate;
* the supervised loop: the gate's delay line (capacity max(2 s, 2 T + 1 s) at the sensor rate,
  twice for growth), the messages in flight in the channel (Little's law: sensor rate x mean
  extra delay beyond the smallest, x (1 + duplicate probability), about 330 B + 3 x (112 + 8 m)
  B each) and the supervisor's fault records (one per possible stop: ``safety.rearm_at`` + 1);
* a recorded human: the rows the loader keeps (:mod:`safesync.human.recorded_window`: the
  run's window -T .. duration, its margins and the two ends), estimated before the file is
  parsed from its line count and its first and last stamps (:func:`recording_extent`,
  :func:`kept_recording_rows`; uniform sampling assumed), as the repaired trajectory
  (kept x (1 + 3 m) x 8 B) and, with ``channel.source: recorded``, the raw stream (its rows up
  to the window's end, x (1 + 3 m) x 8 B + 9 B); before the run, the loader: the kept rows
  (fields x 8 B + 8 B each, + one column while they are joined), one block
  (:data:`LOADER_BLOCK_BYTES`), with ``human.repair.sort`` :data:`SORT_ROW_BYTES` per row of the
  file, and the trajectory's build (:data:`TRAJECTORY_BUILD_ROW_BYTES` per kept row and axis:
  copies and the smoothing spline's banded systems). A window that does not fit is refused
  with the rows of the file, the rows kept and the bytes per row;
* before the run, the nominal reference motions of the assembly (the stop law's at 5 Hz, the
  gain design's at up to 50 Hz): about 24 n + 200 B per sample;
* a PNG figure's raster: the largest figure's width x height x dpi^2 pixels x 7 B (Agg's
  RGBA buffer and the PNG encoder; figures are drawn one at a time and collected after saving.
  Measured as peak RSS: 4 B per pixel for one figure, 6.3 B for the run's figures at 1200 dpi,
  0.46 GB for a 2-DoF arm; ``output.dpi: 2400`` needs about 2 GB).

The constants were measured with ``tracemalloc`` (and pyarrow's pool) on this machine;
``tests/test_memory_estimate.py`` checks the estimate against what real runs allocate.
:func:`check_run_memory` refuses a run whose estimate exceeds the memory available
(``MemAvailable`` of ``/proc/meminfo``), naming the estimate, its largest part and the key to
change; ``safesync check`` reports the same estimate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from safesync.exceptions import InputError
from safesync.human.recorded_bag import BagTopic, bag_topic

if TYPE_CHECKING:  # pragma: no cover
    from safesync.model.robot_model import RobotModel
    from safesync.settings import ExperimentConfig

SIMULATION_FACTOR = 2.0
"""Peak of the series at the end of the simulation: the recorder and the result's copy."""
WRITE_FACTOR = 2.5
"""Peak of the series while they are written: the result and the Arrow table, with batches."""
FIGURE_FACTOR = 4.0
"""Peak of the series while the figures are drawn: the result and matplotlib's copies."""
MESSAGE_BYTES = 330
"""A message in flight without its arrays (heap entry, HumanMessage, stamps) [B]."""
ARRAY_BYTES = 112
"""A small numpy array without its data [B]."""
FAULT_RECORD_BYTES = 2048
"""One fault record of the supervisor with its message [B] (generous)."""
LOADER_BLOCK_BYTES = 32 * 2**20
"""The recording loader's working set for one block of the file (4 MiB of text, its table,
masks and pyarrow's buffers; measured with tracemalloc: 28 MiB) [B]."""
SORT_ROW_BYTES = 24
"""Per row of the file with ``human.repair.sort``: every good stamp, its line and the order
(measured: 20 B) [B]."""
TRAJECTORY_BUILD_ROW_BYTES = 200
"""Per kept row and task axis, building the recorded trajectory: the copies of its arrays and
the smoothing spline's systems [B]. An allowance, checked as a whole: loading a 2-axis
recording that fits in one block (reading, repair and build together) peaks at 228 B per row
and axis under tracemalloc, at 2e4 and at 8e4 rows alike; the reading's share is in
:data:`LOADER_BLOCK_BYTES`."""
MOTION_SAMPLE_BYTES = 200
"""A sample of a nominal reference motion besides its q, qdot, qddot [B]."""
RASTER_PIXEL_BYTES = 7
"""Peak memory per pixel of a PNG figure (Agg buffers and encoder; measured as peak RSS) [B]."""


class MemoryEstimate(NamedTuple):
    """What a run needs [B], by part.

    Attributes:
        control_steps: Control periods of the run (+1 sample at t = 0).
        values_per_step: Floats recorded per control period.
        series_bytes: The preallocated recorder.
        phase_factor: Peak of the series in multiples of the recorder (the module docstring).
        controller_bytes: ICL window and history stack.
        delay_line_bytes: The ideal loop's delayed (and true) human reference, one block.
        gate_bytes: The supervised loop's sample gate.
        channel_bytes: The messages in flight in the channel.
        supervisor_bytes: The supervisor's fault records.
        recording_bytes: A recorded human's arrays kept during the run.
        figure_bytes: The raster of the largest PNG figure (0 without PNG figures).
        assembly_bytes: Transient, before the run: reading a recording, reference motions.
        peak_bytes: The largest of the assembly phase and the run's
            series x phase_factor + every other part.
        recording_rows: A recorded human's data lines in the file (0: none).
        kept_recording_rows: The rows of it the loader keeps (the run's window).
    """

    control_steps: int
    values_per_step: int
    series_bytes: int
    phase_factor: float
    controller_bytes: int
    delay_line_bytes: int
    gate_bytes: int
    channel_bytes: int
    supervisor_bytes: int
    recording_bytes: int
    figure_bytes: int
    assembly_bytes: int
    peak_bytes: int
    recording_rows: int = 0
    kept_recording_rows: int = 0

    def parts(self) -> dict[str, int]:
        """The parts of the run's peak by name (series at their phase factor) [B]."""
        return {
            "series": int(self.series_bytes * self.phase_factor),
            "controller": self.controller_bytes,
            "delay_line": self.delay_line_bytes,
            "gate": self.gate_bytes,
            "channel": self.channel_bytes,
            "supervisor": self.supervisor_bytes,
            "recording": self.recording_bytes,
            "figures": self.figure_bytes,
            "assembly": self.assembly_bytes,
        }


def estimate_run_memory(
    control_steps: int,
    widths: Mapping[str, int | None],
    *,
    phase_factor: float = WRITE_FACTOR,
    controller_bytes: int = 0,
    delay_line_bytes: int = 0,
    gate_bytes: int = 0,
    channel_bytes: int = 0,
    supervisor_bytes: int = 0,
    recording_bytes: int = 0,
    figure_bytes: int = 0,
    assembly_bytes: int = 0,
) -> MemoryEstimate:
    """Adds up the parts of a run's memory.

    Args:
        control_steps: Control periods (``SimulationConfig.control_steps``).
        widths: Recorded series and their widths (None: a scalar).
        phase_factor: Peak of the series in multiples of the recorder.
        controller_bytes, delay_line_bytes, gate_bytes, channel_bytes, supervisor_bytes,
            recording_bytes, figure_bytes: Buffers alive during the run (the raster only while
            the figures are drawn) [B].
        assembly_bytes: Transient buffers before the run [B].
    """
    values = sum(1 if width is None else int(width) for width in widths.values())
    series = (control_steps + 1) * values * 8
    during = (
        controller_bytes
        + delay_line_bytes
        + gate_bytes
        + channel_bytes
        + supervisor_bytes
        + recording_bytes
        + figure_bytes
    )
    peak = max(int(series * phase_factor) + during, assembly_bytes + controller_bytes)
    return MemoryEstimate(
        control_steps,
        values,
        series,
        phase_factor,
        controller_bytes,
        delay_line_bytes,
        gate_bytes,
        channel_bytes,
        supervisor_bytes,
        recording_bytes,
        figure_bytes,
        assembly_bytes,
        peak,
    )


# --------------------------------------------------------------------------- the parts


def sample_buffer_bytes(history_s: float, rate_hz: float, task_dimension: int) -> int:
    """A delay line holding ``history_s`` of samples at ``rate_hz``, with its geometric growth
    (up to twice the slots it needs): 2 x (history x rate + 1) x (1 + 3 m) x 8 B."""
    slots = int(history_s * rate_hz + 1)
    return 2 * slots * (1 + 3 * task_dimension) * 8


def reference_block_bytes(task_dimension: int) -> int:
    """The ideal loop's open-loop human reference for one block of ticks (module docstring):
    6 x ``REFERENCE_BLOCK_TICKS`` x (1 + 3 m) x 8 B."""
    from safesync.simulation.closed_loop import REFERENCE_BLOCK_TICKS

    return 6 * REFERENCE_BLOCK_TICKS * (1 + 3 * task_dimension) * 8


def controller_memory_bytes(
    window_steps: int, stack_size: int, task_dimension: int, kinematic_size: int
) -> int:
    """The ICL window ring buffer and the history stack of the controller's state [B]."""
    p = kinematic_size
    window = (window_steps + 1) * task_dimension * (p + 1) * 8
    return window + stack_size * (p * p + p) * 8


def message_bytes(task_dimension: int, arrays: int) -> int:
    """One message in flight with ``arrays`` arrays of m floats [B]."""
    return MESSAGE_BYTES + arrays * (ARRAY_BYTES + 8 * task_dimension)


def mean_extra_delay_s(config: ExperimentConfig) -> float:
    """The channel's mean delay beyond its smallest (jitter above its minimum plus the reorder
    hold) [s]: by Little's law, in-flight messages = sensor rate x this."""
    c = config.channel
    if c is None:
        return 0.0
    if c.jitter == "uniform":
        jitter = 0.5 * (c.jitter_high_s - c.jitter_low_s)
    elif c.jitter == "gamma":
        jitter = c.jitter_shape * c.jitter_scale_s
    else:
        jitter = 0.0
    return jitter + c.reorder_probability * c.reorder_extra_delay_s


class RecordingExtent(NamedTuple):
    """A recording's size, known without parsing it.

    Attributes:
        rows: Data lines (an upper bound: comment lines count as rows).
        fields: Fields of the header line.
        first_s: The first data line's stamp [s], or None where it is not a number.
        last_s: The last data line's stamp [s], or None where it is not a number.
    """

    rows: int
    fields: int
    first_s: float | None
    last_s: float | None

    @property
    def sample_period_s(self) -> float | None:
        """The mean stamp spacing [s], or None (unknown or not increasing)."""
        if self.first_s is None or self.last_s is None or self.rows < 2:
            return None
        period = (self.last_s - self.first_s) / (self.rows - 1)
        return period if period > 0.0 and math.isfinite(period) else None


def _stamp(line: bytes) -> float | None:
    try:
        value = float(line.split(b",", 1)[0])
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def recording_extent(path: Path, bag: BagTopic | None = None) -> RecordingExtent:
    """A CSV recording's lines, fields and first and last stamps: the lines counted, the first
    and last data lines parsed, nothing else. A ROS 2 bag's topic (``bag``): its message
    count from the bag's index, its first message decoded, its last stamp estimated from the
    receive times (:func:`~safesync.human.recorded_bag.bag_extent`).

    Raises:
        InputError: ``human.path: ...`` when the file is not a regular, readable file; a
            RosbagError for a bag that does not fit.
    """
    if bag is not None:
        from safesync.human.recorded_bag import bag_extent

        extent = bag_extent(path, bag)
        return RecordingExtent(max(extent.rows, 1), extent.fields, extent.first_s, extent.last_s)
    if not Path(path).is_file():
        raise InputError(f"human.path: {path} is not a regular file")
    lines, header, first = 0, b"", None
    try:
        with open(path, "rb") as stream:
            while (line := stream.readline(1 << 20)) and (
                not line.strip() or line.lstrip().startswith(b"#")
            ):
                pass
            header = line
            first = _stamp(stream.readline(1 << 20))
            stream.seek(0)
            while chunk := stream.read(1 << 20):
                lines += chunk.count(b"\n")
            size = stream.seek(0, 2)
            stream.seek(max(0, size - 4096))
            tail = [line for line in stream.read().splitlines() if line.strip()]
    except OSError as error:
        raise InputError(f"human.path: cannot read {path}: {error.strerror or error}") from error
    last = _stamp(tail[-1]) if tail else None
    return RecordingExtent(max(lines, 1), header.count(b",") + 1, first, last)


def kept_recording_rows(
    extent: RecordingExtent, start_s: float, end_s: float, lam: float | None
) -> int:
    """The rows the loader keeps for the window [start_s, end_s]: those within its margins,
    the margin rows and the two ends (uniform sampling at the file's mean spacing); every row
    where the spacing is unknown."""
    from safesync.human.recorded_window import WINDOW_MARGIN_ROWS, window_margin_s

    period = extent.sample_period_s
    if period is None or extent.first_s is None or extent.last_s is None:
        return extent.rows  # (a period is known only with both ends)
    margin = window_margin_s(lam, period)
    low, high = max(start_s - margin, extent.first_s), min(end_s + margin, extent.last_s)
    inside = 0 if high < low else math.floor((high - low) / period) + 1
    return min(extent.rows, inside + 2 * WINDOW_MARGIN_ROWS + 2)


class RecordingMemory(NamedTuple):
    """A recorded human's memory [B] (module docstring) and the rows it comes from."""

    rows: int
    kept_rows: int
    stream_rows: int
    run_bytes: int
    loader_bytes: int


def recording_memory(config: ExperimentConfig, task_dimension: int) -> RecordingMemory:
    """The memory of a recorded human during the run and while it is loaded."""
    from safesync.human.recorded import DEFAULT_SMOOTHING_LAM
    from safesync.settings import HumanRecorded

    human, m = config.human, task_dimension
    if not isinstance(human, HumanRecorded):  # pragma: no cover - called for recordings only
        raise TypeError(f"recording_memory: human.source is {human.source!r}, not 'recorded'")
    extent = recording_extent(human.file_path, bag_topic(human))
    lam = DEFAULT_SMOOTHING_LAM if human.smoothing is None else human.smoothing
    T, duration = config.delay.T, config.simulation.duration
    kept = kept_recording_rows(extent, -T, duration, lam)
    stream = 0
    if _raw_source(config):  # from the file's first row to the window's end and margin
        start = -math.inf if extent.first_s is None else extent.first_s
        stream = kept_recording_rows(extent, start, duration, lam)
    sample_bytes = (1 + 3 * m) * 8
    run = kept * sample_bytes + stream * (sample_bytes + 9)
    loader = kept * (extent.fields * 8 + 16) + LOADER_BLOCK_BYTES
    if human.repair.sort:
        loader += extent.rows * SORT_ROW_BYTES
    build = kept * m * TRAJECTORY_BUILD_ROW_BYTES + kept * sample_bytes
    return RecordingMemory(extent.rows, kept, stream, run, loader + build)


# --------------------------------------------------------------------------- a run's estimate


def estimate_experiment_memory(
    config: ExperimentConfig, robot: RobotModel, plots: bool | None = None
) -> MemoryEstimate:
    """The memory a run of ``config`` on ``robot`` needs, from their sizes alone (nothing of the
    run is built: call it before :func:`~safesync.assembly.assembly.assemble`).

    Args:
        config: The validated experiment.
        robot: Its robot (``assembly.build_robot``; sizes only).
        plots: Whether figures are drawn (default: ``output.plots``).
    """
    from safesync.assembly import assembly
    from safesync.settings.setting_rules import check_window_steps

    sim = config.simulation
    control_steps = int(math.floor(sim.duration * sim.control_rate + 1e-9))
    m, n = robot.task_dimension, robot.plant.nq
    draw = config.output.plots if plots is None else plots
    window_steps = check_window_steps(config.icl.window, 1.0 / sim.control_rate, "icl.window")
    controller = controller_memory_bytes(
        window_steps, config.icl.stack_size, m, robot.kinematic.size
    )
    T = config.delay.T
    sample_rate = config.delay.sample_rate or sim.control_rate
    delay_line = gate = channel = supervisor = recording = transient = 0
    stream_rows, memory = None, None
    if config.human.source == "recorded":
        memory = recording_memory(config, m)
        recording, transient = memory.run_bytes, memory.loader_bytes
        stream_rows = memory.stream_rows if _raw_source(config) else None
    if config.supervised:
        c = config.channel
        rate = sample_rate if c is None or c.sensor_rate_hz is None else c.sensor_rate_hz
        gate = sample_buffer_bytes(assembly.gate_capacity_s(T), rate, m)
        if stream_rows is not None:
            gate = min(gate, 2 * stream_rows * (1 + 3 * m) * 8)
        arrays = 3 if c is None or c.include_derivatives else 1
        duplicates = 1.0 + (0.0 if c is None else c.duplicate_probability)
        in_flight = rate * duplicates * mean_extra_delay_s(config)
        if stream_rows is not None:
            in_flight = min(in_flight, stream_rows * duplicates)
        channel = int(in_flight * message_bytes(m, arrays))
        rearms = None if config.safety is None else config.safety.rearm_at
        stops = 1 + (0 if rearms is None else len(rearms))
        supervisor = stops * FAULT_RECORD_BYTES
        if config.safety is None or config.safety.stop_law == "critically_damped":
            samples = sim.duration * assembly.JOINT_SAFETY_SAMPLE_HZ + 2
            transient = max(transient, int(samples * (24 * n + MOTION_SAMPLE_BYTES)))
    else:
        delay_line = reference_block_bytes(m)
    if config.controller.auto_gains:
        samples = sim.duration / assembly.design_sample_dt(config) + 2
        transient = max(transient, int(samples * (24 * n + MOTION_SAMPLE_BYTES)))
    phases = [SIMULATION_FACTOR, WRITE_FACTOR] + ([FIGURE_FACTOR] if draw else [])
    figures = 0
    if draw and "png" in config.output.figure_format:
        from safesync.results.plots import largest_figure_inches

        width, height = largest_figure_inches(m, robot.plant.nv)
        figures = int(width * height * config.output.dpi**2 * RASTER_PIXEL_BYTES)
    estimate = estimate_run_memory(
        control_steps,
        assembly.recorded_series_widths(config, robot),
        phase_factor=max(phases),
        controller_bytes=controller,
        delay_line_bytes=delay_line,
        gate_bytes=gate,
        channel_bytes=channel,
        supervisor_bytes=supervisor,
        recording_bytes=recording,
        figure_bytes=figures,
        assembly_bytes=transient,
    )
    if memory is None:
        return estimate
    return estimate._replace(recording_rows=memory.rows, kept_recording_rows=memory.kept_rows)


def _raw_source(config: ExperimentConfig) -> bool:
    return config.channel is not None and config.channel.source == "recorded"


# --------------------------------------------------------------------------- the check


def available_memory_bytes() -> int | None:
    """``MemAvailable`` of ``/proc/meminfo`` [B], or None where unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def format_bytes(nbytes: float) -> str:
    """``1.5 GiB``, ``12 MiB``, ``300 kiB`` (three significant digits)."""
    for unit, size in (("GiB", 2**30), ("MiB", 2**20), ("kiB", 2**10)):
        if nbytes >= size:
            return f"{nbytes / size:.3g} {unit}"
    return f"{int(nbytes)} B"


#: The key to change for the largest part of an estimate, and how.
_ADVICE = {
    "series": (
        "simulation.duration",
        "shorten simulation.duration or lower simulation.control_rate",
    ),
    "controller": ("icl.window", "shorten icl.window or lower icl.stack_size"),
    "delay_line": ("delay.T", "lower delay.T or delay.sample_rate"),
    "gate": ("delay.T", "lower delay.T or channel.sensor_rate_hz"),
    "channel": (
        "channel.sensor_rate_hz",
        "lower channel.sensor_rate_hz or the channel's jitter / reorder delay",
    ),
    "supervisor": ("safety.rearm_at", "schedule fewer safety.rearm_at"),
    "recording": (
        "simulation.duration",
        "shorten simulation.duration or delay.T (the recording's window that is kept)",
    ),
    "figures": ("output.dpi", "lower output.dpi, or write figure_format: [svg] or [pdf]"),
    "assembly": ("simulation.duration", "shorten simulation.duration"),
}


def memory_problem(estimate: MemoryEstimate, available: int | None) -> str | None:
    """Why a run does not fit in ``available`` bytes (None: it fits, or nothing is known):
    ``key: the run needs about ... (parts), but ... is available; what to change``."""
    if available is None or estimate.peak_bytes <= available:
        return None
    parts = estimate.parts()
    largest = max(parts, key=lambda name: parts[name])
    key, advice = _ADVICE[largest]
    listed = ", ".join(
        f"{name} {format_bytes(size)}" for name, size in parts.items() if size >= 2**20
    )
    steps = ""
    if largest == "series":
        fit = math.floor(estimate.control_steps * available / estimate.peak_bytes)
        steps = (
            f"; {estimate.control_steps} control steps x {estimate.values_per_step} recorded "
            f"values x 8 B x{estimate.phase_factor:g}, at most about {fit} control steps fit"
        )
    if estimate.recording_rows and largest in ("recording", "assembly"):
        steps += (
            f"; the recording's window (-delay.T .. simulation.duration and its margins) keeps "
            f"about {estimate.kept_recording_rows} of the file's {estimate.recording_rows} rows"
        )
    return (
        f"{key}: the run needs about {format_bytes(estimate.peak_bytes)} of memory ({listed}), "
        f"but {format_bytes(available)} is available; {advice}{steps}"
    )


def check_run_memory(estimate: MemoryEstimate, available: int | None) -> None:
    """Refuses a run that needs more memory than is available.

    Raises:
        InputError: :func:`memory_problem`'s message (the runner adds the file and line).
    """
    problem = memory_problem(estimate, available)
    if problem is not None:
        raise InputError(problem)
