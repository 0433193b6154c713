"""The catalogue of JSBSim properties fwexp reads and writes, each with its unit.

JSBSim works in feet, seconds and radians or degrees as each property's name says;
:data:`STATE` lists the aircraft state the env reads every step with the factor that turns
it into fwexp's units (deg, deg/s, m/s, m). Properties only one module touches (the wind's
``atmosphere/...``, the X8's own ``fcs/...``) stay in that module, next to their meaning.
"""
from __future__ import annotations

from dataclasses import dataclass

from fwexp.sim.units import DEG_PER_RAD, M_PER_FT


@dataclass(frozen=True)
class Property:
    """One JSBSim property read as ``name`` in fwexp's units: value = ``jsbsim * scale``."""

    name: str      # fwexp's name, unit in it (roll_deg)
    path: str      # the JSBSim property (attitude/phi-deg)
    scale: float   # JSBSim unit -> fwexp unit


ROLL = Property("roll_deg", "attitude/phi-deg", 1.0)
PITCH = Property("pitch_deg", "attitude/theta-deg", 1.0)
AIRSPEED = Property("airspeed_mps", "velocities/vt-fps", M_PER_FT)
P = Property("p_dps", "velocities/p-rad_sec", DEG_PER_RAD)
Q = Property("q_dps", "velocities/q-rad_sec", DEG_PER_RAD)
R = Property("r_dps", "velocities/r-rad_sec", DEG_PER_RAD)
ALPHA = Property("alpha_deg", "aero/alpha-deg", 1.0)
BETA = Property("beta_deg", "aero/beta-deg", 1.0)
ALTITUDE = Property("altitude_m", "position/h-agl-ft", M_PER_FT)

# What the env reads each step, in this order (its info["state"] and observation rows).
STATE = (ROLL, PITCH, AIRSPEED, P, Q, R, ALPHA, BETA, ALTITUDE)
STATE_NAMES = tuple(p.name for p in STATE)
STATE_INDEX = {p.name: i for i, p in enumerate(STATE)}  # a state row's column of each name

# Where the aircraft is and where it points: read only for replays (fwexp.eval.acmi), not each step.
LONGITUDE = Property("lon_deg", "position/long-gc-deg", 1.0)
LATITUDE = Property("lat_deg", "position/lat-geod-deg", 1.0)
ALTITUDE_MSL = Property("alt_msl_m", "position/h-sl-ft", M_PER_FT)
HEADING = Property("heading_deg", "attitude/psi-deg", 1.0)
POSE = (LONGITUDE, LATITUDE, ALTITUDE_MSL, HEADING)
POSE_NAMES = tuple(p.name for p in POSE)

PDOT = "accelerations/pdot-rad_sec2"      # rad/s^2, the roll trim drives it to zero
SIM_TIME = "simulation/sim-time-sec"      # s
TRIM = "simulation/do_simple_trim"        # write 0: longitudinal trim
WINGSPAN = "metrics/bw-ft"                # ft
ENGINES_RUNNING = "propulsion/set-running"  # -1: start every engine
