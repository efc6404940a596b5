# The paper's values exactly: on this plant the run stops on an honest barrier fault.
title: The paper's values exactly (planar 2-DoF)
experiment: ../paper_planar2dof.yaml
quick: [simulation.duration=8]
