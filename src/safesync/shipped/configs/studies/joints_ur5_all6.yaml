# The UR5 with all six joints active (configs/ur5_6dof.yaml as shipped): 6 joints for a 3-D
# position task, the self-motion returning to the start posture. Read with joints_ur5_locked3.
title: UR5, all six joints active (configs/ur5_6dof.yaml)
experiment: ../ur5_6dof.yaml
quick: [simulation.duration=0.5]
