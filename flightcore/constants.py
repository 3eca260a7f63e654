"""Physical and geodetic constants, SI units with the unit in each name.

Exact by definition where the source defines them: standard gravity (3rd CGPM, 1901; also what
makes JSBSim's pound-force), the WGS-84 ellipsoid's defining semi-major axis and flattening
(NIMA TR8350.2), the ISA sea-level density (ISO 2533).
"""

from __future__ import annotations

STANDARD_GRAVITY_MPS2 = 9.80665
WGS84_SEMI_MAJOR_AXIS_M = 6378137.0
WGS84_FLATTENING = 1.0 / 298.257223563
ISA_SEA_LEVEL_DENSITY_KGPM3 = 1.225
