# The UR5 from example-robot-data with its three wrist joints locked, leaving a
# fully actuated 3-DoF arm (shoulder_pan, shoulder_lift, elbow) for a 3-D task.
# `lock` maps joint name -> locked value in rad; `null` locks the joint at the
# model's neutral value (pin.neutral, i.e. 0 rad for these revolute joints).
example_robot_data: ur5
gravity: [0.0, 0.0, -9.81]
task: {frame: tool0, offset: [0.0, 0.0, 0.0], axes: xyz}
lock: {wrist_1_joint: null, wrist_2_joint: null, wrist_3_joint: null}   # null = the model's neutral value
