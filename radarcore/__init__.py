"""What the simulator and the learning stack share: the RadarHD dataset layout and image
geometry, poses (TUM), PNG and tar I/O, CFAR on radar images, the published metric and the error
types every layer raises. Imports NumPy, SciPy and Pillow only."""
