"""Sources of the two FMUs: plain-Python physics and control (``pneumatic_impedance``)
and one thin pythonfmu slave script per FMU."""
