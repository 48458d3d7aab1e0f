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
