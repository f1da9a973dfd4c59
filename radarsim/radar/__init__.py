"""The radar: its profile (TI ``.cfg``), antenna array, FMCW synthesis of the ADC cube, DCA1000
captures, the RadarHD DSP chain and multipath labels."""
