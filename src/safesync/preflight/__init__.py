"""Before a run: the preflight (`safesync check`: bounds, reachability, predicted
divergence), the resource estimates, and the generator of a first experiment for any arm
(`safesync init`)."""
