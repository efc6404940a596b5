# Test data: the planar 2-DoF arm's structure with different numbers (see the URDF).
urdf: planar_2dof_other_values.urdf
gravity: [0.0, -9.81, 0.0]
task:
  frame: tool
  offset: [0.0, 0.0, 0.0]
  axes: xy
lock: {}
