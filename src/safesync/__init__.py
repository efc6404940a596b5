"""safesync: safe task-space synchronization of robots with time-delayed human motion.

Implements Bhattacharya, Guthikonda and Dani, "Safe Task Space Synchronization with
Time-Delayed Information": a Barrier Lyapunov Function keeps each Cartesian error inside its
bound, an integral concurrent learning (ICL) law learns the kinematic parameters and a gradient
law learns the dynamic ones, for any fully actuated arm described by a URDF.
"""

__version__ = "0.1.0"
