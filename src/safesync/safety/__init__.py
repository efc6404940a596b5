"""The safety layer around the laws: the sample gate (which human samples reach the
controller), the torque and velocity guards, the joint-limit and barrier-margin predictions,
the stop law, and the safety supervisor that ties them into one lifecycle."""
