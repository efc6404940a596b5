# The paper's planar 2-DoF arm (Section IV): vertical x-y plane, gravity along -y.
urdf: planar_2dof.urdf          # relative to this file
gravity: [0.0, -9.81, 0.0]
task:
  frame: tool
  offset: [0.0, 0.0, 0.0]
  axes: xy
lock: {}
