"""Tacview replays: a flown scenario as an ACMI 2.2 text file, and a reader of what it writes.

The format is Tacview's public one (https://www.tacview.net/documentation/acmi/): a header,
global properties on object 0, then time frames (``#t_s``) of object lines ``id,key=value,...``.
Each controller flown on a scenario is one aircraft object; its transform ``T`` is
``lon|lat|alt|roll|pitch|yaw`` (degrees, metres above sea level) relative to the file's
``ReferenceLongitude``/``ReferenceLatitude``. Compared controllers start from the same point,
so each further one is moved ``side_m`` to the east of the one before (written in its
``SideOffsetEast`` property): they fly side by side instead of inside one another.
Airspeed, angle of attack and sideslip are Tacview's own ``TAS``, ``AOA`` and ``AOS``; the
setpoints and actions are custom properties (Tacview lists them in its raw telemetry).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from fwexp.sim.properties import POSE_NAMES

HEADER = "FileType=text/acmi/tacview\nFileVersion=2.2\n"
REFERENCE_TIME = "2026-01-01T12:00:00Z"  # Tacview needs one; the flights have no date of their own
FIRST_ID = 0x101  # object ids are hexadecimal; 0 is the global object
COLORS = ("Blue", "Red", "Green", "Orange", "Violet", "Cyan")
SIDE_M = 20.0
M_PER_DEG_LAT = 111_320.0  # one degree of latitude (and of longitude at the equator), m: for the side offset
# decimals written: 1e-7 deg is 1 cm on the ground
DECIMALS = {"time": 2, "lonlat": 7, "alt": 2, "angle": 2, "speed": 2, "action": 4}
SETPOINT_FIELDS = ("RollSetpoint", "PitchSetpoint", "AirspeedSetpoint")  # deg, deg, m/s (the flight's setpoint order)


def write(series: Sequence[tuple[str, object]], path: Path, title: str = "", aircraft: str = "",
          side_m: float = SIDE_M) -> Path:
    """One scenario flown by one or more controllers, as an ACMI file at ``path``.

    :param series: ``(label, flight)`` pairs; a flight is an :class:`fwexp.eval.rollout.EpisodeResult`
        recorded with poses (``fly(..., poses=True)``).
    :param title: the recording's title (:func:`fwexp.eval.plots.flight_title`).
    :param aircraft: the aircraft's name, each object's ``Name``.
    """
    for label, flight in series:
        if getattr(flight, "poses", None) is None:
            raise ValueError(f"{label}: flight {flight.name} was flown without poses (fly(..., poses=True))")
    first = series[0][1]
    lon0, lat0 = (math.floor(v) for v in first.poses[0, :2])
    lines = [HEADER.rstrip("\n"), f"0,ReferenceTime={REFERENCE_TIME}", f"0,ReferenceLongitude={lon0}",
             f"0,ReferenceLatitude={lat0}", "0,DataSource=fwexp", f"0,Title={_text(title.splitlines()[0] if title else first.name)}"]
    if title:
        lines.append(f"0,Comments={_text(title)}")
    columns = [_columns(flight, lon0, lat0, k * side_m) for k, (_, flight) in enumerate(series)]
    for k, (label, flight) in enumerate(series):
        lines.append(f"{FIRST_ID + k:x},Name={_text(aircraft or 'aircraft')},Type=Air+FixedWing,Pilot={_text(label)},"
                     f"CallSign={_text(label)},Color={COLORS[k % len(COLORS)]},SideOffsetEast={k * side_m:g}")
    longest = max(len(cols) for cols in columns)
    times = max((f.t_s for _, f in series), key=len)
    for i in range(longest):
        lines.append(f"#{times[i]:.{DECIMALS['time']}f}")
        lines += [f"{FIRST_ID + k:x},{cols[i]}" for k, cols in enumerate(columns) if i < len(cols)]
        lines += [f"-{FIRST_ID + k:x}" for k, cols in enumerate(columns) if i == len(cols)]  # an early end: it leaves
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
    return Path(path)


def finite_samples(flight) -> int:
    """How many samples from the start are finite (states, setpoints, poses where recorded): a
    flight that ended on a non-finite state (``non_finite``) is replayed up to the sample before."""
    rows = [flight.states, flight.setpoints] + ([flight.poses] if getattr(flight, "poses", None) is not None else [])
    ok = np.all(np.hstack([np.isfinite(r) for r in rows]), axis=1)
    return int(len(ok) if ok.all() else np.argmin(ok))


def _columns(flight, lon0: float, lat0: float, east_m: float) -> list[str]:
    """The property text of each finite sample of one flight."""
    d = DECIMALS
    names = list(flight.state_names)
    col = {n: names.index(n) for n in ("roll_deg", "pitch_deg", "airspeed_mps", "alpha_deg", "beta_deg")}
    pose = {n: i for i, n in enumerate(POSE_NAMES)}
    lat = flight.poses[:, pose["lat_deg"]]
    lon = flight.poses[:, pose["lon_deg"]] + east_m / (M_PER_DEG_LAT * np.cos(np.radians(lat)))
    out = []
    for i in range(finite_samples(flight)):
        s, p = flight.states[i], flight.poses[i]
        t = (f"T={lon[i] - lon0:.{d['lonlat']}f}|{lat[i] - lat0:.{d['lonlat']}f}|{p[pose['alt_msl_m']]:.{d['alt']}f}|"
             f"{s[col['roll_deg']]:.{d['angle']}f}|{s[col['pitch_deg']]:.{d['angle']}f}|{p[pose['heading_deg']]:.{d['angle']}f}")
        fields = [t, f"TAS={s[col['airspeed_mps']]:.{d['speed']}f}", f"AOA={s[col['alpha_deg']]:.{d['angle']}f}",
                  f"AOS={s[col['beta_deg']]:.{d['angle']}f}"]
        fields += [f"{k}={v:.{d['angle']}f}" for k, v in zip(SETPOINT_FIELDS, flight.setpoints[i])]
        if i >= 1:  # action k is applied over step k -> k+1: sample i shows the one that led to it
            fields += [f"Action_{c}={v:.{d['action']}f}" for c, v in zip(flight.action_names, flight.actions[i - 1])]
        out.append(",".join(fields))
    return out


def _text(value: str) -> str:
    """A text property: commas and line ends escaped as the format asks."""
    return str(value).replace("\\", "\\\\").replace(",", "\\,").replace("\n", "\\\n")


# --------------------------------------------------------------------------- reading


def read(path: Path) -> dict:
    """An ACMI 2.x text file as ``{"global": {key: text}, "objects": {id: obj}}``; each obj has
    ``props`` (its last text properties), ``t_s`` (the frames it appears in) and ``T``
    (``(n, 6)`` absolute lon, lat, alt, roll, pitch, yaw) plus ``fields`` (``{key: [float]}``
    of its numeric properties, one per frame where written). Only what :func:`write` uses:
    full transforms, no delta-coded omissions beyond repeating the last value."""
    text = Path(path).read_text(encoding="utf-8")
    lines = _logical_lines(text)
    if lines[:2] != ["FileType=text/acmi/tacview", lines[1]] or not lines[1].startswith("FileVersion=2."):
        raise ValueError(f"{path}: not an ACMI 2.x text file (header {lines[:2]})")
    out: dict = {"global": {}, "objects": {}}
    t_s = 0.0
    for line in lines[2:]:
        if not line or line.startswith("//"):
            continue
        if line.startswith("#"):
            t_s = float(line[1:])
            continue
        if line.startswith("-"):
            out["objects"][line[1:]]["removed_s"] = t_s
            continue
        oid, props = _split(line)
        if oid == "0":
            out["global"].update(props)
            continue
        obj = out["objects"].setdefault(oid, {"props": {}, "t_s": [], "T": [], "fields": {}})
        if "T" in props:
            obj["t_s"].append(t_s)
            obj["T"].append([float(v) if v else math.nan for v in props.pop("T").split("|")])
        for key, value in props.items():
            try:
                obj["fields"].setdefault(key, []).append(float(value))
            except ValueError:
                obj["props"][key] = value
    lon0, lat0 = (float(out["global"].get(k, 0)) for k in ("ReferenceLongitude", "ReferenceLatitude"))
    for obj in out["objects"].values():
        obj["t_s"] = np.array(obj["t_s"])
        obj["T"] = np.array(obj["T"]).reshape(-1, 6) + [lon0, lat0, 0, 0, 0, 0]
        obj["fields"] = {k: np.array(v) for k, v in obj["fields"].items()}
    return out


def _logical_lines(text: str) -> list[str]:
    """Lines, with an escaped line end (``\\`` before it) joining a line to the next."""
    out, buf = [], ""
    for raw in text.split("\n"):
        if raw.endswith("\\") and not raw.endswith("\\\\"):
            buf += raw[:-1] + "\n"
            continue
        out.append(buf + raw)
        buf = ""
    return [ln.rstrip("\r") for ln in out]


def _split(line: str) -> tuple[str, dict]:
    """``id,key=value,...`` with ``\\,`` an escaped comma inside a value."""
    parts, buf, escaped = [], "", False
    for ch in line:
        if escaped:
            buf += ch
            escaped = False
        elif ch == "\\":
            escaped = True
        elif ch == ",":
            parts.append(buf)
            buf = ""
        else:
            buf += ch
    parts.append(buf)
    return parts[0], dict(p.split("=", 1) for p in parts[1:] if "=" in p)


def replay_names(results: Sequence, count: int) -> list[str]:
    """``<index>_<scenario>`` of the first ``count`` flights: the stem of each replay's files, as the plots'."""
    return [f"{r.index:03d}_{r.name}" for r in list(results)[:count]]
