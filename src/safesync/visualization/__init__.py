"""Seeing a run: the arm following the human and the delayed human, with the barrier's bounds.

* :mod:`safesync.visualization.replay` reads a run folder into the frames of an animation;
* :mod:`safesync.visualization.figure_animation` draws them with matplotlib (GIF, MP4; 2-D for a
  planar task, 3-D otherwise);
* :mod:`safesync.visualization.meshcat_replay` writes an offline HTML replay with Pinocchio's
  ``MeshcatVisualizer`` (the URDF's meshes where it has them).

``safesync animate RUN_DIR`` is the command-line entry.
"""
