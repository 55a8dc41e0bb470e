"""Unit conversions used across clot_ros (one place; names say what they convert)."""

import math

NS_PER_S = 1_000_000_000
SECONDS_PER_MINUTE = 60.0
SECONDS_PER_HOUR = 3600.0
MM3_PER_M3 = 1e9
M3_PER_ML = 1e-6
TWO_PI = 2.0 * math.pi
