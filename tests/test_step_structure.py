"""The control step's structure record is joined by field name, not by position (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from safesync.control.step_kernel import StepStructure
from safesync.model import load_robot
from safesync.model.dynamic_regressor import DynamicKernelArrays
from safesync.model.kinematic_regressor import KinematicKernelArrays


def test_the_step_structure_is_the_two_kernel_records_joined_by_name():
    assert set(StepStructure._fields) == set(KinematicKernelArrays._fields) | set(
        DynamicKernelArrays._fields
    )
    assert not set(KinematicKernelArrays._fields) & set(DynamicKernelArrays._fields)
    robot = load_robot("planar_2dof")
    structure = StepStructure.from_regressors(robot.kinematic, robot.dynamic)
    for record in (robot.kinematic.kernel_arrays, robot.dynamic.kernel_arrays):
        for name, value in record._asdict().items():
            assert getattr(structure, name) is value, name
    assert structure.task_rows is robot.kinematic.kernel_arrays.task_rows
    np.testing.assert_array_equal(structure.gravity, robot.dynamic.gravity)


def test_a_record_with_a_field_the_structure_lacks_is_refused_by_name():
    class Renamed:
        """A kinematic regressor whose record names a field differently."""

        def __init__(self, record: KinematicKernelArrays) -> None:
            fields = record._asdict()
            fields["rows"] = fields.pop("task_rows")
            self.kernel_arrays = type("R", (), {"_asdict": lambda _self: fields})()

    robot = load_robot("planar_2dof")
    with pytest.raises(TypeError, match="rows"):
        StepStructure.from_regressors(Renamed(robot.kinematic.kernel_arrays), robot.dynamic)
