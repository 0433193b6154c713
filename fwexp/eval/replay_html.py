"""A flight replay any browser opens: one self-contained HTML page per replayed scenario.

The page (``replay_page.html`` beside this module, filled in here) carries the flight as JSON
and draws it with its own canvas JavaScript: an attitude indicator per controller with the
setpoint, strip charts of roll, pitch, airspeed and the actions with a cursor, a time slider
and play/pause. It loads nothing from anywhere: open the file, no server needed.
"""
from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Sequence

import numpy as np

from fwexp.eval.acmi import finite_samples

TEMPLATE = Path(__file__).with_name("replay_page.html")
CHANNELS = ("roll_deg", "pitch_deg", "airspeed_mps")  # the setpoints' order
DECIMALS = {"t_s": 3, "state": 2, "action": 4}


def page_data(series: Sequence[tuple[str, object]], title: str) -> dict:
    """What the page draws: per controller its times, tracked channels, setpoints and actions."""
    flights = []
    for label, f in series:
        names, n = list(f.state_names), finite_samples(f)  # a flight ended on a non-finite state stops before it
        flights.append({
            "label": label, "termination": f.termination,
            "t_s": _rounded(f.t_s[:n], DECIMALS["t_s"]),
            **{c: _rounded(f.states[:n, names.index(c)], DECIMALS["state"]) for c in CHANNELS},
            "setpoints": {c: _rounded(f.setpoints[:n, j], DECIMALS["state"]) for j, c in enumerate(CHANNELS)},
            "actions": {a: _rounded(f.actions[:n - 1, j], DECIMALS["action"]) for j, a in enumerate(f.action_names)},
        })
    return {"title": title.splitlines() or [""], "action_names": list(series[0][1].action_names), "flights": flights}


def _rounded(values, decimals: int) -> list:
    return np.round(np.asarray(values, dtype=float), decimals).tolist()


def write(series: Sequence[tuple[str, object]], path: Path, title: str = "") -> Path:
    """The page of one scenario flown by ``series`` (``(label, flight)`` pairs), at ``path``."""
    data = json.dumps(page_data(series, title), separators=(",", ":"), allow_nan=False)
    data = data.replace("</", "<\\/")  # a label can never close the script element that holds it
    head, tail = TEMPLATE.read_text(encoding="utf-8").split("__DATA__")  # once: a label may read __DATA__
    head = head.replace("__TITLE__", html.escape(title.splitlines()[0] if title else "flight replay"))
    text = head + data + tail
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(text, encoding="utf-8")
    return Path(path)
