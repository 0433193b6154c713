"""Unit conversions, in one place."""
import math

M_PER_FT = 0.3048
FT_PER_M = 1.0 / M_PER_FT
DEG_PER_RAD = 180.0 / math.pi
RAD_PER_DEG = math.pi / 180.0
MPS_PER_KT = 0.514444
