# A generic fully actuated RRR arm (base yaw, shoulder pitch, elbow pitch) with
# full inertia tensors and off-axis COMs; 3-D task on the tool point, gravity along -z.
urdf: spatial_3dof.urdf         # relative to this file
gravity: [0.0, 0.0, -9.81]
task:
  frame: tool
  offset: [0.0, 0.0, 0.0]
  axes: xyz
lock: {}
