"""Camera geometry: calibration, rectification, stereo rigs."""
