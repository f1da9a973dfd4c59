"""Physical constants used across the simulator."""

SPEED_OF_LIGHT_M_PER_S = 299_792_458.0  #: c [m/s]
BOLTZMANN_J_PER_K = 1.380649e-23  #: k [J/K]
REFERENCE_TEMPERATURE_K = 290.0  #: T0 for noise figures [K]
