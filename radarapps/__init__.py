"""The applications on top of radarsim and radarhd: the two command-line programs, the demo,
twins, sim-to-real, realism and stress analyses, ghosts and odometry."""
