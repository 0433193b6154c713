"""FlightGear live: a flight streamed to FlightGear through JSBSim's own FlightGear output.

JSBSim sends FlightGear's ``FGNetFDM`` packets itself (an ``<output type="FLIGHTGEAR">``
directive, UDP); FlightGear, started with ``--fdm=null --native-fdm=socket,in,...``, draws the
aircraft where they put it (docs/VISUALISE.md has the command line). The flights are flown in
this process, paced to wall-clock time by :class:`Paced` (``speed`` 1: real time; 0: as fast
as they fly). :func:`decode` reads a packet's position and attitude back (the tests do).
"""
from __future__ import annotations

import math
import socket
import struct
import time
from pathlib import Path
from typing import Callable, Mapping, Sequence

from fwexp.envs import make_env
from fwexp.eval import rollout
from fwexp.eval.scenarios import Scenario
from fwexp.sim.units import MPS_PER_KT

RATE_HZ = 50  # packets per second of simulated time (FlightGear interpolates between them)
FDM_VERSION = 24  # FGNetFDM's version in JSBSim 1.3
KEY = "eval.flightgear"
# FGNetFDM's head, network byte order: version, padding; lon, lat (rad), alt (m); agl (m),
# phi, theta, psi, alpha, beta (rad); phidot, thetadot, psidot (rad/s); vcas (kt), climb rate (ft/s)
_HEAD = struct.Struct("!II3d15f")


def parse_address(text: str, key: str = KEY) -> tuple[str, int]:
    """``HOST:PORT`` -> (host, port), the host resolved once to be sure it exists; ``ValueError``
    naming ``key`` for a missing part, a port outside 1-65535 or a host that does not resolve."""
    host, sep, port_text = str(text).strip().rpartition(":")
    if not sep or not host:
        raise ValueError(f"{key} must be HOST:PORT, e.g. localhost:5550 (got {text!r})")
    try:
        port = int(port_text)
    except ValueError:
        port = -1
    if not 1 <= port <= 65535:
        raise ValueError(f"{key}: port must be an integer in 1-65535 (got {port_text!r})")
    try:
        socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise ValueError(f"{key}: unknown host {host!r} ({exc})") from None
    return host, port


def check_speed(speed: float, key: str = "eval.flightgear_speed") -> float:
    if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed >= 0):
        raise ValueError(f"{key} must be >= 0 (1: real time, 0: as fast as it flies; got {speed!r})")
    return float(speed)


def output_directive(host: str, port: int, path: Path, rate_hz: int = RATE_HZ) -> Path:
    """The JSBSim output directive file that streams to ``host:port``, written at ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f'<?xml version="1.0"?>\n<!-- fwexp: the flight streamed to FlightGear (docs/VISUALISE.md) -->\n'
                    f'<output name="{host}" type="FLIGHTGEAR" protocol="UDP" port="{port}" rate="{rate_hz}"/>\n')
    return path


class Paced:
    """A controller that waits, before each action, until wall-clock time has caught up with the
    flight's time divided by ``speed`` (0: never waits)."""

    def __init__(self, controller, speed: float):
        self.controller, self.speed, self._start = controller, float(speed), None

    def reset(self) -> None:
        self.controller.reset()
        self._start = time.monotonic()

    def act(self, observation, info):
        if self.speed > 0:
            wait = self._start + info["t_s"] / self.speed - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        return self.controller.act(observation, info)


def stream(env_kwargs: Mapping, make_controller: Callable, flights: Sequence[Scenario], results: Sequence,
           address: str, speed: float, directive_path: Path) -> int:
    """Fly ``flights`` again, one after another, as ``results`` flew them (their wind seeds),
    streaming each to FlightGear at ``address``; returns the number flown."""
    host, port = parse_address(address)
    directive = output_directive(host, port, directive_path)
    env = make_env(env_kwargs, episode_s=max(s.duration_s for s in flights), jsbsim_outputs=[str(directive)])
    try:
        controller = Paced(make_controller(env), speed)
        for scenario, result in zip(flights, results):
            rollout.fly(env, controller, scenario, result.wind_seed, result.index)
    finally:
        env.close()
    return len(flights)


def decode(packet: bytes) -> dict:
    """The position and attitude of one FGNetFDM packet, in fwexp's units (deg, m, m/s)."""
    if len(packet) < _HEAD.size:
        raise ValueError(f"not an FGNetFDM packet: {len(packet)} bytes")
    v = _HEAD.unpack_from(packet)
    if v[0] != FDM_VERSION:
        raise ValueError(f"FGNetFDM version {v[0]}, expected {FDM_VERSION}")
    deg = math.degrees
    return {"lon_deg": deg(v[2]), "lat_deg": deg(v[3]), "alt_m": v[4], "agl_m": v[5],
            "roll_deg": deg(v[6]), "pitch_deg": deg(v[7]), "heading_deg": deg(v[8]),
            "alpha_deg": deg(v[9]), "beta_deg": deg(v[10]), "vcas_mps": v[14] * MPS_PER_KT}
