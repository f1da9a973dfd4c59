"""Experiments built on the learning stack (and the simulator): sim-to-real arms, ghosts on stress
sweeps, odometry, and the end-to-end demo."""
