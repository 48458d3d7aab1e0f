"""Physical constants and unit factors, in one place (SI inside resim).

Imports nothing; every layer may use it.
"""

SECONDS_PER_DAY = 86400.0
"""[s/day]"""

PASCAL_PER_BAR = 1e5
"""[Pa/bar]"""

STANDARD_ATMOSPHERE = 101325.0
"""[Pa] the default lower BHP limit of a rate producer (as in Eclipse's WCONPROD)."""

STANDARD_GRAVITY = 9.80665
"""[m/s^2]"""

SATURATION_TABLE_POINTS = 4097
"""Points of the uniform saturation tables on [S_wc, 1 - S_or] (fractional flow of the
implicit transport, capillary diffusion, the largest mobility slope)."""

BARREL = 42 * 3.785411784e-3
"""[m^3] the oilfield barrel (bbl = STB), 42 US gallons of 231 in^3."""

FOOT = 0.3048
"""[m]"""

PSI = 0.45359237 * STANDARD_GRAVITY / 0.0254 ** 2
"""[Pa] pound-force per square inch."""

MILLIDARCY = 9.869232667160128e-16
"""[m^2] (1 D = 1 cP cm^2 / (s atm), pint's value)."""
