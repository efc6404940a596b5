"""The experiments and robots shipped inside the package (``configs/`` and ``robots/``).

The top-level ``configs`` and ``robots`` folders of a source checkout are symlinks to
``src/safesync/shipped/configs`` and ``src/safesync/shipped/robots``, so a relative path between
the two (``robot.file: ../robots/planar_2dof.yaml`` in a config) resolves the same way in a
checkout, through the symlinks, and in an installed wheel.
"""
