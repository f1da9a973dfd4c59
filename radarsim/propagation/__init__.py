"""Propagation: the Dr.Jit ray tracer that turns a scene and a radar pose into ``Paths`` (the
record kept beside it, as Sionna RT keeps its ``Paths``), and the lidar scan of the same scene."""
