"""From settings to objects: build the robot, the human, the controller, the safety layer and
the simulator that one experiment describes (initial estimates and variants included)."""
