# The Franka Panda from example-robot-data with its 7 arm joints active for a 3-D position task
# (a 4-dimensional null space); the two prismatic finger joints are locked (the structural
# regressors are revolute).
example_robot_data: panda
gravity: [0.0, 0.0, -9.81]
task: {frame: panda_hand_tcp, offset: [0.0, 0.0, 0.0], axes: xyz}
lock: {panda_finger_joint1: null, panda_finger_joint2: null}
