# The UR5 from example-robot-data with every joint active: 6 joints for a 3-D position task
# (a redundant arm: the null space of J-hat is 3-dimensional, controller.null_space).
example_robot_data: ur5
gravity: [0.0, 0.0, -9.81]
task: {frame: tool0, offset: [0.0, 0.0, 0.0], axes: xyz}
