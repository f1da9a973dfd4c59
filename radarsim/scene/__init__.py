"""What the radar looks at: 77 GHz materials, meshes and Mitsuba / Sionna XML scenes, procedural
offices and the trajectories walked through them."""
