"""Attitude and airspeed tracking in JSBSim: the Gymnasium environment of the paper."""
from __future__ import annotations

from dataclasses import replace
from typing import Any, Mapping, Sequence

import gymnasium as gym
import numpy as np

from fwexp.envs import checks, setpoints
from fwexp.envs.channels import SETPOINT_KEYS, tracking_errors
from fwexp.envs.commands import Commands
from fwexp.envs.factory import build_aircraft, build_wind
from fwexp.envs.render import Renderer
from fwexp.envs.observation import Feature, Observation, feature_catalogue, envelope_position  # noqa: F401 (imported from here)
from fwexp.envs.rewards import COMPONENTS, load_reward
from fwexp.envs.task import Limits, Task, task_arguments
from fwexp.sim import properties
from fwexp.sim.aircraft import AircraftSpec
from fwexp.sim.envelope import envelope
from fwexp.sim.perturb import Perturbation, perturb_rng
from fwexp.sim.properties import STATE_NAMES
from fwexp.sim.simulation import Simulation, TrimError, quiet_stdout, trim_table

_STATE_SCALE = tuple(p.scale for p in properties.STATE)  # JSBSim units -> fwexp's (deg, deg/s, m/s, m)


def _keyed(keys: Sequence[str]):
    """``values -> {keys[i]: values[i]}`` as a dict display with constant keys: half the cost of
    ``dict(zip(keys, values))`` on a few keys, and the info dict builds four of them each step."""
    return eval("lambda v: {" + ", ".join(f"{k!r}: v[{i}]" for i, k in enumerate(keys)) + "}")


_BY_SETPOINT_KEY, _BY_COMPONENT, _BY_STATE_NAME = _keyed(SETPOINT_KEYS), _keyed(COMPONENTS), _keyed(STATE_NAMES)

NOT_RESET = "call reset() before step()"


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
    <ch>_err_avg_<u>  as its error's
    <ch>_err_int_…    u·s     ±scale·avg_s    its bound
    setpoint_in_env…  —       ±2              1
    action_<channel>  —       ±1              1
    ================  ======  ==============  ==========

    Errors are setpoint minus state (roll wrapped to ±180°); ``roll_err_avg_deg`` (and pitch's,
    airspeed's) is that error's exponential mean with time constant ``error_avg_s``, from the
    first error of the episode; ``roll_err_int_degs`` (``pitch_err_int_degs``, ``airspeed_err_int_m``)
    its integral from 0, held within ± its error's scale × ``error_avg_s``. ``setpoint_in_envelope`` is where the setpoint's pitch lies in
    the pitch range the wings-level envelope holds at its airspeed, from -1 (the glide at idle)
    to 1 (the climb at full throttle): :func:`fwexp.envs.observation.envelope_position`.
    ``"action"`` in ``features`` expands to the previous action of every channel.

    **Reward** eq. (9) of Zhen et al. 2020: ``-Σ clip(|e_i| / μ_i, 0, λ_i)``, plus Bøhn et al.'s
    action-change penalty when ``reward.smoothness.lam`` > 0 (:mod:`fwexp.envs.rewards`); change μ, λ
    at run time with :meth:`set_reward_params`.

    **Action delay** (``action_delay_s``): each action reaches the surfaces that much later, in control
    steps; a ``[min, max]`` range draws it per reset (:class:`fwexp.envs.commands.Commands`).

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

    **Rendering** (``render_mode``): ``"rgb_array"``: :meth:`render` returns a frame (an attitude
    indicator with the setpoint, and the last seconds of roll, pitch and airspeed against their
    setpoints: :mod:`fwexp.envs.render`), one per step, ``metadata["render_fps"]`` = ``control_hz``;
    ``"human"``: the same frame shown in a matplotlib window. With no render mode, nothing is
    recorded or drawn.

    **JSBSim outputs** (``jsbsim_outputs``): JSBSim output directive files (``<output>``) applied
    to every load of the flown model, e.g. the FlightGear stream of :mod:`fwexp.eval.flightgear`;
    the trims and envelopes the env computes on its own send nothing.

    **Arguments**: ``aircraft`` and ``wind`` (an option name of ``conf/``, its mapping, or the
    object), ``reward`` (a mapping of ``conf/reward/``'s keys; None: the paper's), and the task as
    keywords: the keys of ``conf/task/attitude.yaml`` (``control_hz``, ``sim_hz``, ``episode_s``,
    ``history``, ``features``, ``flatten``, ``error_avg_s``, ``action_delay_s``, ``altitude_m``, ``altitude_floor_m``,
    ``max_pitch_deg``, ``max_rate_dps``, ``termination``, ``initial``, ``setpoint``), each one not
    given taking that file's value (its comments say what each means).

    Bad arguments or options raise ``ValueError`` with a message that starts with the
    argument, e.g. ``options.setpoints[0].t_s must be >= 0 (got -5)``.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 100}  # render_fps: each env's control_hz

    def __init__(
        self,
        aircraft: str | Mapping | AircraftSpec = "x8",
        wind: Any = "calm",
        reward: Any = None,
        render_mode: str | None = None,
        jsbsim_outputs: Sequence[str] = (),
        **task: Any,
    ):
        t = task_arguments(task)
        self.control_hz, self.sim_hz, self.episode_steps = checks.episode_steps(t["control_hz"], t["sim_hz"],
                                                                                t["episode_s"])
        self.altitude_m = checks.positive(t["altitude_m"], "altitude_m")
        limits = Limits(altitude_floor_m=setpoints.finite(t["altitude_floor_m"], "altitude_floor_m"),
                        max_pitch_deg=checks.positive(t["max_pitch_deg"], "max_pitch_deg"),
                        max_rate_dps=checks.positive(t["max_rate_dps"], "max_rate_dps"))
        checks.check_flags(t["flatten"], render_mode, self.metadata["render_modes"])
        self.aircraft = build_aircraft(aircraft)
        self.wind = build_wind(wind)
        self.reward = load_reward(reward)
        self.dt_s = 1.0 / self.control_hz
        self.reward.set_step(self.dt_s)
        self.task = Task(self.aircraft, self.episode_steps * self.dt_s, t["initial"], t["setpoint"], t["termination"],
                         limits)
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": self.control_hz}
        self._renderer = None if render_mode is None else Renderer(self.dt_s, tuple(self.aircraft.airspeed_mps))

        self.sim = Simulation(self.aircraft, self.sim_hz, tuple(jsbsim_outputs))
        self.perturbation: Perturbation = self.sim.perturbation  # the aircraft flown: a new draw each reset if random
        self._perturb_rng: np.random.Generator | None = None
        self._substeps = self.sim_hz // self.control_hz
        try:
            self._trim = trim_table(self.aircraft, self.sim_hz, self.altitude_m)
        except TrimError as exc:  # the aircraft trims at any sane height; name the argument that moved it
            raise ValueError(f"altitude_m: no trimmed flight at {self.altitude_m:g} m ({exc})") from None
        self.task.attach_envelope(self.altitude_m, self.sim_hz)  # after the trim: a height nothing trims at is named first
        self.commands = Commands(self.aircraft, charge_sample=self.reward.smooth_charge == "sample",
                                 delay_range=checks.delay_steps(t["action_delay_s"], self.control_hz))
        self.commands.weigh_changes(self.reward.smooth_weights)
        self.observation = Observation(self.aircraft, t["features"], checks.positive_int(t["history"], "history"),
                                       bool(t["flatten"]), self.dt_s, setpoints.finite(t["error_avg_s"], "error_avg_s"))
        self.feature_names = self.observation.names
        self._in_envelope = None  # (setpoint, its setpoint_in_envelope): computed once per setpoint
        self._level_envelope = envelope(self.aircraft, self.altitude_m, self.sim_hz) if self.observation.wants_envelope else None
        self.observation_space, self.action_space = self.observation.space, self.commands.space

        self._read: list = []  # bound getters of the STATE properties, taken at each reset
        self._state = [0.0] * len(STATE_NAMES)
        self.setpoint = [0.0, 0.0, 0.0]
        self._step = 0
        self._halt = NOT_RESET  # why step() may not run now; None while an episode flies

    @property
    def state(self) -> np.ndarray:
        """The raw state (STATE_NAMES order): angles deg, rates deg/s, speeds m/s, altitude m."""
        return np.array(self._state)

    @property
    def pose(self) -> list:
        """Where the aircraft is and points (POSE_NAMES order: lon/lat deg, altitude above sea
        level m, heading deg): read on demand, for replays; the step never reads it."""
        return [self.sim[p.path] * p.scale for p in properties.POSE]

    @property
    def action(self) -> np.ndarray:
        """The action applied last (after its clip), or after a reset the trimmed command."""
        return np.array(self.commands.last)

    # --- gymnasium API ----------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: Mapping | None = None):
        self._halt = NOT_RESET  # until this reset has succeeded
        options = checks.reset_options(options, self.episode_steps / self.control_hz, self.aircraft)
        super().reset(seed=seed)
        given = options["initial"]
        init = self.task.initial_state(self.np_random, given, self.altitude_m)
        trim = self._draw_aircraft(seed, init.airspeed_mps)
        if given is not None and "pitch_deg" not in given:
            init = replace(init, pitch_deg=trim.alpha_deg)  # level flight: flight-path angle 0
        self.sim.reload()
        self.wind.reset(self.sim.fdm, self.np_random)  # first: the initial airspeed is relative to the mean wind
        self.sim.start(replace(init, alpha_deg=trim.alpha_deg), trim.commands, warmup_s=self.wind.warmup_s)
        self._read = [self.sim.getter(p.path) for p in properties.STATE]
        self.commands.bind(self.sim)
        schedule = self.task.schedule(self.np_random, options, init, self.episode_steps + 1, self.dt_s)
        self._setpoints, self._last_step = schedule.values.tolist(), len(schedule.values) - 1
        self.segment_starts = schedule.segment_starts  # step indices where a step command begins
        self.commands.draw_delay(seed)
        self.commands.hold(trim.commands)
        self._step = 0
        state = self._read_state()
        self.setpoint = self._setpoints[0]
        errors = tracking_errors(self.setpoint, state)
        self.reward.start(errors)
        obs = self.observation.reset(self._row(state, errors))
        self._halt = None
        if self._renderer is not None:
            self._renderer.clear()
            self._renderer.record(0.0, state, self.setpoint)
        return obs, self._info(state, errors, None, [0.0] * len(COMPONENTS))

    def step(self, action):
        if self._halt is not None:
            raise RuntimeError(self._halt)
        action_change = self.commands.apply(action)
        self.wind.step(self.sim.fdm, self._step * self.dt_s)
        try:
            ran = self.sim.run(self._substeps)
        except Exception:  # JSBSim raises on some numerical failures; never crash training
            ran = False
        self._step += 1
        state = self._read_state()
        self.setpoint = self._setpoints[self._step if self._step < self._last_step else self._last_step]
        errors = tracking_errors(self.setpoint, state)
        reason = self.task.end_reason(ran, state)
        if reason is None:
            reward, parts = self.reward(errors, action_change)
        else:
            reward, parts = self._last_reward(reason, errors, action_change)
        obs = self.observation.push(self._row(state, errors))
        if self._renderer is not None:
            self._renderer.record(self._step * self.dt_s, state, self.setpoint)
        return obs, reward, reason is not None, False, self._info(state, errors, reason, parts)

    def render(self):
        """``rgb_array``: the current frame, ``(360, 640, 3)`` uint8; ``human``: it, shown in a
        window (None); no render mode: None, nothing drawn (:mod:`fwexp.envs.render`)."""
        if self._renderer is None:
            return None
        return self._renderer.render(self.render_mode, f"{self.aircraft.name}  t = {self._step * self.dt_s:.2f} s")

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
        super().close()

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

    def _read_state(self) -> list:
        """The raw state as Python floats: on 9 values they beat numpy on the hot path."""
        self._state = [read() * k for read, k in zip(self._read, _STATE_SCALE)]
        return self._state

    def _row(self, state: list, errors: list) -> list:
        """The observation's raw row (fwexp.envs.observation.row_sources)."""
        row = state + errors + self.commands.last
        if self._level_envelope is not None:
            if self._in_envelope is None or self._in_envelope[0] != self.setpoint:
                self._in_envelope = (self.setpoint, envelope_position(self._level_envelope, self.setpoint[1], self.setpoint[2]))
            row.append(self._in_envelope[1])
        return row

    def _last_reward(self, reason: str, errors: list, action_change: float) -> tuple[float, list]:
        """The reward of the step that ends the flight early: no alive bonus, plus the task's cost."""
        self._halt = f"the episode has terminated ({reason}); call reset() before step()"
        if reason == "non_finite":
            reward, parts = self.reward.worst, self.reward.worst_parts()
        else:
            reward, parts = self.reward(errors, action_change)
            reward -= self.reward.alive
        return reward + self.task.early_end_cost(self.episode_steps - self._step, self.reward.worst,
                                                 self.reward.alive), parts

    def _info(self, state: list, errors: list, reason: str | None, parts: list) -> dict:
        return {
            "t_s": self._step * self.dt_s,
            "errors": _BY_SETPOINT_KEY(errors),  # setpoint minus state, same units
            "reward_components": _BY_COMPONENT(parts),
            "setpoint": _BY_SETPOINT_KEY(self.setpoint),
            "state": _BY_STATE_NAME(state),
            "termination": reason,
        }
