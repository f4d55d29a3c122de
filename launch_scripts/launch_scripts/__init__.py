"""Launcher of the CAEPSO swarm: the caepso CLI, engines and the monitor node."""
