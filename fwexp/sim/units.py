"""Unit conversions, in one place."""
import math

M_PER_FT = 0.3048
FT_PER_M = 1.0 / M_PER_FT
DEG_PER_RAD = 180.0 / math.pi
MPS_PER_KT = 1852.0 / 3600.0  # the knot is exactly 1852 m per hour
