"""Training envs in shares over worker processes, each share flying whole rollouts on its own core.

One process stepping 4 envs leaves the second core idle, and handing single env steps to another
process costs as much as the step (docs/BENCHMARKS.md: the round trip is ~150 µs against ~110 µs
of an env step). Here each worker flies its share of a whole rollout (act through a numpy copy of
the policy, step, record) and sends the rows back in chunks, which the learner hands to the
callbacks and the buffer while the workers fly the next chunk.

Each worker runs the one rollout engine (:func:`fwexp.rl.rollout_engine.fly`) with the noise the
learner drew, so a seed fixes the run; the actions differ from one process's only in float32
rounding (a matrix product over 2 rows rounds unlike one over 4).
"""
from __future__ import annotations

import signal
from copy import deepcopy
from typing import Any, Callable, Iterator, Mapping, Sequence

import cloudpickle
import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import (CloudpickleWrapper, VecEnvIndices, VecEnvObs,
                                                           VecEnvStepReturn)

from fwexp.eval import rollout
from fwexp.rl.rollout_engine import Rollout, fly
from fwexp.rl.vecenv import InfoSharingDummyVecEnv

CHUNK_STEPS = 256  # steps of a rollout a worker sends at once: the learner takes them while the workers fly on


class ShardedVecEnv(VecEnv):
    """``env_fns`` in ``n_procs`` shares, each in a worker process. :meth:`rollout` flies them
    all at once; the VecEnv API (step, reset, env_method, ...) goes to every share, and
    answers in env order, as a ``DummyVecEnv`` over the same envs would.

    The envs are made and seeded as a ``DummyVecEnv`` over ``env_fns`` makes and seeds them,
    so stepping is the same bit for bit (tests/test_sharded.py).
    """

    def __init__(self, env_fns: list[Callable[[], gym.Env]], n_procs: int = 2, chunk_steps: int = CHUNK_STEPS):
        n_procs = max(1, min(int(n_procs), len(env_fns)))
        bounds = np.linspace(0, len(env_fns), n_procs + 1).round().astype(int)
        self.slices = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        self.chunk_steps = int(chunk_steps)
        ctx = rollout.worker_context()  # the evaluation's: a forkserver with fwexp and SB3 imported once
        self.remotes, self.processes = [], []
        for part in self.slices:
            remote, child = ctx.Pipe()
            proc = ctx.Process(target=_worker, args=(child, remote, CloudpickleWrapper(env_fns[part])), daemon=True)
            proc.start()
            child.close()
            self.remotes.append(remote)
            self.processes.append(proc)
        self.closed = False
        self._send("spaces", lambda part: ())
        obs_space, act_space = self._answers()[0]
        super().__init__(len(env_fns), obs_space, act_space)
        self.next_seeds: list = [None] * self.num_envs  # what the next reset hands each env (VecEnv.seed's rule)
        self.next_options: list = [{} for _ in range(self.num_envs)]

    def rollout(self, nets, obs: np.ndarray, noise: np.ndarray, gamma: float, low, high) -> Iterator[Rollout]:
        """Every share flies ``len(noise)`` steps from ``obs`` at once (:func:`fly`); the
        rollout's rows, chunk by chunk, as they come. Close the iterator to stop early."""
        self._send("rollout", lambda part: (nets, obs[part], noise[:, part], gamma, low, high, self.chunk_steps))
        chunks, taken = n_chunks(len(noise), self.chunk_steps), 0
        try:
            while taken < chunks:
                taken += 1
                yield Rollout.joined(self._answers())
        finally:  # a stop or an error mid-rollout: each worker sends every chunk still, so take them
            for _ in range(taken, chunks):
                for remote in self.remotes:
                    remote.recv()

    def fly_many(self, env_kwargs: Mapping, make_controller: Callable, scenarios: Sequence, *, seed: int = 0,
                 progress: bool = False, label: str = "", workers: int | None = None) -> list:
        """:func:`fwexp.eval.rollout.fly_many` with the flights shared over the workers, each in
        an env of its own (the training envs are not touched): the same results, in order.
        ``make_controller`` must pickle; ``progress`` and ``workers`` are for the signature."""
        indices = list(range(len(scenarios)))
        parts = [indices[i::len(self.slices)] for i in range(len(self.slices))]
        shares = [i for i, part in enumerate(parts) if part]
        for i in shares:
            args = (dict(env_kwargs), make_controller, [scenarios[j] for j in parts[i]], seed, parts[i])
            self.remotes[i].send_bytes(cloudpickle.dumps(("fly_many", args)))
        results = [r for answer in self._answers(shares) for r in answer]
        return sorted(results, key=lambda r: r.index)

    def _send(self, name: str, args_of: Callable[[slice], tuple], shares: list[int] | None = None) -> None:
        for i in range(len(self.slices)) if shares is None else shares:
            self.remotes[i].send_bytes(cloudpickle.dumps((name, args_of(self.slices[i]))))

    def _answers(self, shares: list[int] | None = None) -> list:
        """The answers of every share (or of ``shares``), raising the first error among them."""
        out = [self.remotes[i].recv() for i in (range(len(self.slices)) if shares is None else shares)]
        for answer in out:
            if isinstance(answer, BaseException):
                raise answer
        return out

    def step_async(self, actions: np.ndarray) -> None:
        self._send("step", lambda part: (actions[part],))

    def step_wait(self) -> VecEnvStepReturn:
        obs, rews, dones, infos = zip(*self._answers())
        return np.concatenate(obs), np.concatenate(rews), np.concatenate(dones), [i for p in infos for i in p]

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """VecEnv's seeds (``seed + i`` for env i), kept for the next reset."""
        self.next_seeds = list(super().seed(seed))
        return self.next_seeds

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Options for the next reset: one dict for every env, or one each."""
        options = {} if options is None else options
        self.next_options = deepcopy([options] * self.num_envs if isinstance(options, dict) else list(options))

    def reset(self) -> VecEnvObs:
        self._send("reset", lambda part: (self.next_seeds[part], self.next_options[part]))
        obs, reset_infos = zip(*self._answers())
        self.reset_infos = [i for p in reset_infos for i in p]
        self.next_seeds = [None] * self.num_envs  # seeds and options are used once, as VecEnv's
        self.next_options = [{} for _ in range(self.num_envs)]
        return np.concatenate(obs)

    def _call(self, name: str, indices: VecEnvIndices, *args) -> list:
        """``name`` (a ``DummyVecEnv`` method taking ``indices``) on the shares holding one of
        ``indices``; the results in env order."""
        wanted = set(range(self.num_envs) if indices is None else [indices] if isinstance(indices, int) else indices)
        local = [[i - p.start for i in range(p.start, p.stop) if i in wanted] for p in self.slices]
        shares = [i for i, idx in enumerate(local) if idx]
        for i in shares:
            self.remotes[i].send_bytes(cloudpickle.dumps((name, (*args, local[i]))))
        return [x for answer in self._answers(shares) for x in answer]

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list:
        return self._call("env_method", indices, method_name, method_args, method_kwargs)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list:
        return self._call("get_attr", indices, attr_name)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._call("set_attr", indices, attr_name, value)

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return self._call("env_is_wrapped", indices, wrapper_class)

    def close(self) -> None:
        if self.closed:
            return
        for remote in self.remotes:
            try:
                remote.send_bytes(cloudpickle.dumps(("close", ())))
            except (BrokenPipeError, EOFError, OSError):
                pass  # the worker is gone already
        for proc in self.processes:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
        self.closed = True


def _reset(venv: DummyVecEnv, seeds: list, options: list) -> tuple:
    """A share's reset with its envs' seeds (``first + i``, VecEnv.seed's, or all None) and options."""
    if seeds[0] is not None:
        venv.seed(int(seeds[0]))
    venv.set_options(list(options))
    return venv.reset(), list(venv.reset_infos)


def _call(venv: DummyVecEnv, name: str, *args) -> list:
    """A share's ``env_method`` / ``get_attr`` / ``set_attr`` / ``env_is_wrapped``; ``args``
    end with the share's own indices."""
    *head, indices = args
    if name == "env_method":
        method, m_args, m_kwargs = head
        return venv.env_method(method, *m_args, indices=indices, **m_kwargs)
    out = getattr(venv, name)(*head, indices=indices)
    return [None] * len(indices) if out is None else out


def _worker(remote, parent_remote, env_fns: CloudpickleWrapper) -> None:
    """Serves one share until ``close`` or the learner's end; an error goes back as the answer."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole process group: the learner's to handle
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    parent_remote.close()
    venv = InfoSharingDummyVecEnv(env_fns.var)
    while True:
        try:
            name, args = cloudpickle.loads(remote.recv_bytes())
        except (EOFError, OSError):
            break
        if name == "close":
            venv.close()
            remote.close()
            break
        try:
            if name == "rollout":
                _send_rollout(remote, venv, *args)
                continue
            if name == "fly_many":
                env_kwargs, make_controller, scenarios, seed, indices = args
                answer = rollout.fly_many(env_kwargs, make_controller, scenarios, seed=seed, indices=indices)
            elif name == "spaces":
                answer = (venv.observation_space, venv.action_space)
            elif name == "step":
                answer = venv.step(*args)
            elif name == "reset":
                answer = _reset(venv, *args)
            else:
                answer = _call(venv, name, *args)
        except Exception as exc:  # noqa: BLE001 - the learner raises it
            answer = exc
        remote.send(answer)


def n_chunks(n_steps: int, chunk_steps: int) -> int:
    return -(-n_steps // chunk_steps)


def _send_rollout(remote, venv: VecEnv, nets, obs, noise, gamma, low, high, chunk_steps: int) -> None:
    """Every chunk of the rollout, or the error in their place: the learner counts on all of them."""
    sent = 0
    try:
        for chunk in fly(venv, nets, obs, noise, gamma, low, high, chunk_steps):
            remote.send(chunk)
            sent += 1
    except Exception as exc:  # noqa: BLE001 - the learner raises it
        for _ in range(sent, n_chunks(len(noise), chunk_steps)):
            remote.send(exc)
