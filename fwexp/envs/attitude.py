"""Attitude and airspeed tracking in JSBSim: the Gymnasium environment of the paper."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Mapping, Sequence

import gymnasium as gym
import numpy as np

from fwexp.envs import setpoints
from fwexp.envs.rewards import COMPONENTS, load_reward
from fwexp.envs.factory import build_aircraft, build_wind
from fwexp.sim.aircraft import AircraftSpec
from fwexp.envs.task import TABLE1_INITIAL, Limits, Task, check_airspeed
from fwexp.sim.simulation import Simulation, TrimError, quiet_stdout, trim_table
from fwexp.sim import properties
from fwexp.sim.perturb import Perturbation, perturb_rng

# Raw state read each step (fwexp.sim.properties.STATE); angles deg, rates deg/s, speeds m/s.
STATE_NAMES = tuple(p.name for p in properties.STATE)
_STATE_PROPS = tuple(p.path for p in properties.STATE)
_STATE_SCALE = tuple(p.scale for p in properties.STATE)

DEFAULT_FEATURES = ("roll_deg", "pitch_deg", "airspeed_mps", "p_dps", "q_dps", "r_dps", "alpha_deg",
                    "beta_deg", "roll_err_deg", "pitch_err_deg", "airspeed_err_mps", "action")
RESET_OPTIONS = ("initial", "setpoints", "sines")
INITIAL_LIMITS_DEG = {"roll_deg": 180.0, "pitch_deg": 90.0}  # |angle| of a start JSBSim's Euler angles can hold
NOT_RESET = "call reset() before step()"


@dataclass(frozen=True)
class Feature:
    """Clip to [lo, hi] (Table I constraints), then (x - center) / scale."""

    lo: float
    hi: float
    center: float = 0.0
    scale: float = 1.0


def feature_catalogue(aircraft: AircraftSpec) -> dict[str, Feature]:
    v_lo, v_hi = aircraft.airspeed_mps
    v_mid, v_half = (v_lo + v_hi) / 2, max((v_hi - v_lo) / 2, 1.0)
    cat = {
        "roll_deg": Feature(-180, 180, 0, 180), "pitch_deg": Feature(-85, 85, 0, 85),
        "airspeed_mps": Feature(max(v_mid - 4 * v_half, 0), v_mid + 4 * v_half, v_mid, v_half),
        "p_dps": Feature(-720, 720, 0, 180), "q_dps": Feature(-720, 720, 0, 180), "r_dps": Feature(-720, 720, 0, 180),
        "alpha_deg": Feature(-45, 45, 0, 15), "beta_deg": Feature(-45, 45, 0, 15),
        "roll_err_deg": Feature(-180, 180, 0, 60), "pitch_err_deg": Feature(-120, 120, 0, 60),
        "airspeed_err_mps": Feature(-4 * v_half, 4 * v_half, 0, v_half),
    }
    cat.update({f"action_{c}": Feature(-1, 1) for c in aircraft.channel_names})
    return cat


def _row_names(aircraft: AircraftSpec) -> tuple[str, ...]:
    """Names of the raw row the env computes each step (features select from it)."""
    return STATE_NAMES[:8] + ("roll_err_deg", "pitch_err_deg", "airspeed_err_mps") + tuple(
        f"action_{c}" for c in aircraft.channel_names)


class AttitudeEnv(gym.Env):
    """Track roll, pitch and airspeed commands by driving the control surfaces directly.

    The aircraft flies in JSBSim at ``sim_hz``; the agent acts at ``control_hz`` (100 Hz).

    **Action** ``Box(-1, 1, (n_channels,))``: per channel of the aircraft (aileron, elevator,
    throttle, and rudder where present), mapped linearly onto the channel's command range.
    Values outside are clipped; NaN or inf, or another shape, raises ``ValueError``.

    **Observation** ``Box`` of shape ``(history, N)`` (or ``(history * N,)`` with ``flatten``):
    the last ``history`` rows of N features, oldest first. Each feature is clipped to its
    Table I range and scaled:

    ================  ======  ==============  ==========
    feature           unit    clip            scale
    ================  ======  ==============  ==========
    roll_deg          deg     ±180            180
    pitch_deg         deg     ±85             85
    airspeed_mps      m/s     mid ± 4 half    half-range
    p/q/r_dps         deg/s   ±720            180
    alpha/beta_deg    deg     ±45             15
    roll_err_deg      deg     ±180            60
    pitch_err_deg     deg     ±120            60
    airspeed_err_mps  m/s     ± 4 half        half-range
    action_<channel>  —       ±1              1
    ================  ======  ==============  ==========

    Errors are setpoint minus state (roll wrapped to ±180°). ``"action"`` in ``features``
    expands to the previous action of every channel.

    **Reward** eq. (9) of Zhen et al. 2020: ``-Σ clip(|e_i| / μ_i, 0, λ_i)``, plus Bøhn et al.'s
    action-change penalty when ``reward.smoothness.lam`` > 0 (:mod:`fwexp.envs.rewards`); change μ, λ
    at run time with :meth:`set_reward_params`.

    **Episode** ends (``terminated``) at |pitch| > ``max_pitch_deg``, a body rate above
    ``max_rate_dps``, altitude below ``altitude_floor_m`` or a non-finite state, with the reason
    in ``info["termination"]``. ``termination`` says what such an early end does: ``end`` only
    ends it; ``penalty`` also charges the ending step the worst that each step left could have
    earned (steps left × min(``reward.worst`` + ``reward.alive``, 0)), so that ending early never
    pays, whatever the reward;
    ``none`` is the paper's setup: only the ground (altitude 0) or a non-finite state end the
    flight, with that penalty. The time limit (``truncated``) is set at registration.
    ``step`` before ``reset``, or after an episode has terminated, raises ``RuntimeError``
    (under ``gym.make``, the order-enforcing wrapper raises ``ResetNeeded`` before a first
    reset); stepping past the time limit of the raw env holds the last setpoint.

    **Setpoint draw**: ``setpoint`` holds uniform ranges of roll, pitch and airspeed, plus
    ``envelope`` (``ignore``: independent draws; ``resample``: draw again until the pitch and
    airspeed lie inside the aircraft's steady-flight envelope by ``margin_deg``; ``clamp``: move
    the airspeed to the nearest holdable one for the drawn pitch). The envelope holds at every
    roll of the range (:func:`fwexp.sim.envelope.envelope_for_roll`); reset options are flown as
    given. ``changes: [min, max]`` draws that many further setpoints per episode, at random
    times, each setpoint held ``min_hold_s`` at least.

    **Reset options**: ``initial`` (any of roll_deg (±180), pitch_deg (±90), airspeed_mps
    (within the aircraft's airspeed range), p_dps, q_dps, r_dps; the rest trimmed level
    flight), and either ``setpoints`` (a list of ``{t_s, roll_deg, pitch_deg, airspeed_mps}``
    steps, 0 <= t_s <= episode_s; a channel left out keeps its previous value) or ``sines``
    (per channel ``{amplitude, period_s > 0, offset, phase_deg}``). Without ``initial``,
    ``setpoints`` or ``sines`` start from trimmed level flight at mid airspeed, as scenario
    files do, and the channels they leave out hold that flight; with no options at all, the
    start and the setpoints are drawn from ``initial`` and ``setpoint``.

    **Model perturbation**: the aircraft's ``perturb`` (:mod:`fwexp.sim.perturb`) changes mass,
    inertia, control power, thrust or CG; with ``random_pct`` each reset draws a new aircraft from
    the reset seed, without moving the other draws. ``perturbation`` is the aircraft flown.

    Bad arguments or options raise ``ValueError`` with a message that starts with the
    argument, e.g. ``options.setpoints[0].t_s must be >= 0 (got -5)``.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        aircraft: str | Mapping | AircraftSpec = "x8",
        wind: Any = "calm",
        reward: Any = None,
        control_hz: int = 100,
        sim_hz: int = 500,
        episode_s: float = 20.0,
        history: int = 5,
        features: Sequence[str] = DEFAULT_FEATURES,
        flatten: bool = False,
        altitude_m: float = 1000.0,
        altitude_floor_m: float = 100.0,
        max_pitch_deg: float = 85.0,
        max_rate_dps: float = 720.0,
        initial: Mapping | None = None,
        setpoint: Mapping | None = None,
        termination: str = "end",
        render_mode: str | None = None,
    ):
        control_hz, sim_hz = _positive_int(control_hz, "control_hz"), _positive_int(sim_hz, "sim_hz")
        if sim_hz % control_hz:
            raise ValueError(f"sim_hz ({sim_hz}) must be a multiple of control_hz ({control_hz})")
        episode_s = _positive(episode_s, "episode_s")
        if round(episode_s * control_hz) < 1:
            raise ValueError(f"episode_s must hold one control step at least (got {episode_s:g} s at {control_hz} Hz)")
        altitude_m, altitude_floor_m = _positive(altitude_m, "altitude_m"), setpoints.finite(altitude_floor_m, "altitude_floor_m")
        max_pitch_deg, max_rate_dps = _positive(max_pitch_deg, "max_pitch_deg"), _positive(max_rate_dps, "max_rate_dps")
        if not isinstance(flatten, (bool, np.bool_)):
            raise ValueError(f"flatten must be True or False (got {flatten!r})")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: unsupported {render_mode!r} (this env does not render; allowed: None)")
        self.aircraft = build_aircraft(aircraft)
        self.wind = build_wind(wind)
        self.reward = load_reward(reward)
        self.control_hz, self.sim_hz = int(control_hz), int(sim_hz)
        self.dt_s = 1.0 / self.control_hz
        self.episode_steps = int(round(episode_s * control_hz))
        self.altitude_m = float(altitude_m)
        self.task = Task(self.aircraft, self.episode_steps * self.dt_s, initial, setpoint, termination,
                         Limits(float(max_pitch_deg), float(max_rate_dps), float(altitude_floor_m)))
        self.render_mode = render_mode

        self.sim = Simulation(self.aircraft, self.sim_hz)
        self.perturbation: Perturbation = self.sim.perturbation  # the aircraft flown: a new draw each reset if random
        self._perturb_rng: np.random.Generator | None = None
        self._substeps = self.sim_hz // self.control_hz
        try:
            self._trim = trim_table(self.aircraft, self.sim_hz, self.altitude_m)
        except TrimError as exc:  # the aircraft trims at any sane height; name the argument that moved it
            raise ValueError(f"altitude_m: no trimmed flight at {self.altitude_m:g} m ({exc})") from None
        self.task.attach_envelope(self.altitude_m, self.sim_hz)  # after the trim: a height nothing trims at is named first
        self._cmd_lo = np.array([c.min for c in self.aircraft.channels])
        self._cmd_span = np.array([c.max - c.min for c in self.aircraft.channels])
        self._cmd_lo_list, self._cmd_half_list = self._cmd_lo.tolist(), (0.5 * self._cmd_span).tolist()
        self._build_spaces(features, _positive_int(history, "history"), bool(flatten))

        self.state = np.zeros(len(STATE_NAMES))
        self.setpoint = [0.0, 0.0, 0.0]
        self.action = np.zeros(len(self.aircraft.channels))
        self._step = 0
        self._halt = NOT_RESET  # why step() may not run now; None while an episode flies

    # --- spaces -----------------------------------------------------------------------
    def _build_spaces(self, features: Sequence[str], history: int, flatten: bool) -> None:
        if isinstance(features, (str, bytes)) or not isinstance(features, (Sequence, np.ndarray)) or not len(features):
            raise ValueError(f"features must be a non-empty list of feature names (got {features!r})")
        catalogue = feature_catalogue(self.aircraft)
        names = []
        for f in features:
            names += [n for n in catalogue if n.startswith("action_")] if f == "action" else [f]
        unknown = [n for n in names if n not in catalogue]
        if unknown:
            raise ValueError(f"features: unknown {unknown} (allowed: {', '.join(list(catalogue)[:11])}, action)")
        row = _row_names(self.aircraft)
        self.feature_names = tuple(names)
        self._cols = [row.index(n) for n in names]
        spec = [catalogue[n] for n in names]
        self._lo, self._hi = np.array([s.lo for s in spec]), np.array([s.hi for s in spec])
        self._center, self._inv_scale = np.array([s.center for s in spec]), 1.0 / np.array([s.scale for s in spec])
        self._feature_bounds = [x.tolist() for x in (self._lo, self._hi, self._center, self._inv_scale)]
        low = ((self._lo - self._center) * self._inv_scale).astype(np.float32)
        high = ((self._hi - self._center) * self._inv_scale).astype(np.float32)
        self._shape = (history * len(names),) if flatten else (history, len(names))
        self._history = np.zeros((history, len(names)), dtype=np.float32)
        self.observation_space = gym.spaces.Box(np.tile(low, (history, 1)).reshape(self._shape),
                                                np.tile(high, (history, 1)).reshape(self._shape), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (len(self.aircraft.channels),), dtype=np.float32)

    def _check_options(self, options: Mapping | None) -> dict:
        """The reset options, checked before anything changes; a scheduled flight without
        ``initial`` gets ``initial = {}`` (trimmed level flight)."""
        options = setpoints.mapping({} if options is None else options, "options", RESET_OPTIONS)
        if "setpoints" in options and "sines" in options:
            raise ValueError("options: give 'setpoints' or 'sines', not both")
        if "setpoints" in options:
            options["setpoints"] = setpoints.check_points(options["setpoints"], self.episode_steps / self.control_hz,
                                                          "options.setpoints")
        if "sines" in options:
            options["sines"] = setpoints.check_sines(options["sines"], "options.sines")
        given = options.get("initial")
        if given is None and ("setpoints" in options or "sines" in options):
            given = {}  # as a scenario file's flight: the command starts from trimmed level flight
        options["initial"] = None if given is None else self._check_initial(given)
        return options

    def _check_initial(self, given: Any) -> dict:
        given = setpoints.mapping(given, "options.initial", tuple(TABLE1_INITIAL))
        given = {k: setpoints.finite(v, f"options.initial.{k}") for k, v in given.items()}
        for k, limit in INITIAL_LIMITS_DEG.items():
            if abs(given.get(k, 0.0)) > limit:
                raise ValueError(f"options.initial.{k} must lie in [-{limit:g}, {limit:g}] (got {given[k]:g})")
        if "airspeed_mps" in given:
            check_airspeed(self.aircraft, (given["airspeed_mps"],), "options.initial.airspeed_mps")
        return given

    # --- gymnasium API ----------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: Mapping | None = None):
        self._halt = NOT_RESET  # until this reset has succeeded
        options = self._check_options(options)
        super().reset(seed=seed)
        given = options["initial"]
        init = self.task.initial_state(self.np_random, given, self.altitude_m)
        trim = self._draw_aircraft(seed, init.airspeed_mps)
        if given is not None and "pitch_deg" not in given:
            init = replace(init, pitch_deg=trim.alpha_deg)  # level flight: flight-path angle 0
        self.sim.reload()
        self.wind.reset(self.sim.fdm, self.np_random)  # first: the initial airspeed is relative to the mean wind
        self.sim.start(replace(init, alpha_deg=trim.alpha_deg), trim.commands, warmup_s=self.wind.warmup_s)
        self._read = [self.sim.getter(p) for p in _STATE_PROPS]
        self._cmd_set = [self.sim.setter(c.property) for c in self.aircraft.channels]
        self._schedule = self.task.schedule(self.np_random, options, init, self.episode_steps + 1, self.dt_s)
        self._setpoints, self._last_step = self._schedule.values.tolist(), len(self._schedule.values) - 1
        self.segment_starts = self._schedule.segment_starts  # step indices where a step command begins
        self.action = self._normalise(trim.commands)
        self._step = 0
        state = self._read_state()
        self.setpoint = self._setpoints[0]
        errors = self._errors(state)
        self._history[:] = self._row(state, errors)
        self._halt = None
        return self._obs(), self._info(state, errors, None, [0.0] * len(COMPONENTS))

    def step(self, action):
        if self._halt is not None:
            raise RuntimeError(self._halt)
        try:
            values = np.asarray(action, dtype=np.float64).reshape(-1).tolist()  # 3-4 floats: plain Python is faster
        except (TypeError, ValueError):
            raise ValueError(f"action must be numbers, one per channel ({', '.join(self.aircraft.channel_names)}); "
                             f"got {action!r}") from None
        if len(values) != len(self._cmd_set):  # one length check on the list built anyway
            raise ValueError(f"action has shape {np.shape(action)}, expected ({len(self._cmd_set)},) "
                             f"({', '.join(self.aircraft.channel_names)})")
        if not math.isfinite(sum(values)):  # one cheap check on the hot path; finite values can overflow it
            bad = next((i for i, v in enumerate(values) if not math.isfinite(v)), None)
            if bad is not None:
                raise ValueError(f"action for channel '{self.aircraft.channel_names[bad]}' is {values[bad]} (must be finite)")
        clipped = [-1.0 if v < -1.0 else 1.0 if v > 1.0 else v for v in values]
        action_change = sum(abs(a - b) for a, b in zip(clipped, self.action.tolist()))  # smoothness term
        self.action = np.array(clipped)
        for set_cmd, lo, half, v in zip(self._cmd_set, self._cmd_lo_list, self._cmd_half_list, clipped):
            set_cmd(lo + half * (v + 1.0))
        self.wind.step(self.sim.fdm, self._step * self.dt_s)
        ran = self._run_physics()
        self._step += 1
        state = self._read_state()
        self.setpoint = self._setpoints[min(self._step, self._last_step)]
        errors = self._errors(state)
        reason = self.task.end_reason(ran, state)
        if reason is not None:
            self._halt = f"the episode has terminated ({reason}); call reset() before step()"
        if reason == "non_finite":
            reward, parts = self.reward.worst, self.reward.worst_parts()
        else:
            reward, parts = self.reward(errors, action_change)
            if reason is not None:
                reward -= self.reward.alive  # the step that ends the flight earns no bonus
        if reason is not None:
            reward += self.task.early_end_cost(self.episode_steps - self._step, self.reward.worst, self.reward.alive)
        self._history[:-1] = self._history[1:]
        self._history[-1] = self._row(state, errors)
        return self._obs(), reward, reason is not None, False, self._info(state, errors, reason, parts)

    def set_task_level(self, level: float) -> None:
        """Draw starts and setpoints from ``level`` (0..1] of each range's width about its midpoint
        (the task curriculum calls this through ``VecEnv.env_method``); 1: the full ranges."""
        self.task.set_level(level)

    def set_reward_params(self, mu: Mapping | None = None, lam: Mapping | None = None) -> dict:
        """Change μ/λ (the curriculum calls this through ``VecEnv.env_method``); returns the new values."""
        self.reward.set(mu=mu, lam=lam)
        return self.reward.params()

    # --- internals --------------------------------------------------------------------
    def _draw_aircraft(self, seed: int | None, airspeed_mps: float):
        """The trim of this episode's aircraft at ``airspeed_mps``; with ``perturb.random_pct`` (or
        ``random_cg_m``) a new aircraft first, drawn from its own stream of the reset seed
        (:func:`fwexp.sim.perturb.perturb_rng`) and trimmed on its own. An aircraft that does
        not trim there starts from the trim of the undrawn one."""
        if not self.aircraft.perturb.is_random:
            return self._trim.at(airspeed_mps)
        if seed is not None or self._perturb_rng is None:
            self._perturb_rng = perturb_rng(seed) if seed is not None else np.random.default_rng()
        self.perturbation = self.sim.perturbation = self.aircraft.perturb.draw(self._perturb_rng)
        self.sim.reload()
        try:
            with quiet_stdout():
                return self.sim.trim(airspeed_mps, self.altitude_m)
        except TrimError:
            return self._trim.at(airspeed_mps)

    def _run_physics(self) -> bool:
        try:
            return self.sim.run(self._substeps)
        except Exception:  # JSBSim raises on some numerical failures; never crash training
            return False

    def _read_state(self) -> list:
        """The raw state as Python floats: on 9 values they beat numpy on the hot path."""
        state = [read() * k for read, k in zip(self._read, _STATE_SCALE)]
        self.state = np.array(state)
        return state

    def _errors(self, state: list) -> list:
        sp = self.setpoint
        return [(sp[0] - state[0] + 180.0) % 360.0 - 180.0, sp[1] - state[1], sp[2] - state[2]]

    def _row(self, state: list, errors: list) -> list:
        """One observation row: clip, then scale; NaN becomes 0 (the episode is ending anyway)."""
        raw = state[:8] + errors + self.action.tolist()
        return [((hi if v > hi else lo if v < lo else v if v == v else 0.0) - center) * inv
                for v, lo, hi, center, inv in zip([raw[c] for c in self._cols], *self._feature_bounds)]

    def _obs(self) -> np.ndarray:
        return self._history.reshape(self._shape).copy()

    def _info(self, state: list, errors: list, reason: str | None, parts: list) -> dict:
        return {
            "t_s": self._step * self.dt_s,
            "errors": dict(zip(setpoints.SETPOINT_KEYS, errors)),  # setpoint minus state, same units
            "reward_components": dict(zip(COMPONENTS, parts)),
            "setpoint": dict(zip(setpoints.SETPOINT_KEYS, self.setpoint)),
            "state": dict(zip(STATE_NAMES, state)),
            "termination": reason,
        }

    def _normalise(self, commands: Mapping[str, float]) -> np.ndarray:
        values = np.array([commands[c] for c in self.aircraft.channel_names])
        return np.clip(2.0 * (values - self._cmd_lo) / self._cmd_span - 1.0, -1.0, 1.0)


def _positive_int(value: Any, key: str) -> int:
    """A count or rate: an integer > 0 (an integral float such as 100.0 is taken)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not float(value).is_integer() or value <= 0:
        raise ValueError(f"{key} must be a positive integer (got {value!r})")
    return int(value)


def _positive(value: Any, key: str) -> float:
    value = setpoints.finite(value, key)
    if value <= 0:
        raise ValueError(f"{key} must be > 0 (got {value:g})")
    return value
