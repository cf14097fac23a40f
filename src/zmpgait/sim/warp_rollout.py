"""Trials as one MuJoCo Warp batch: every world of a round stepped together.

:class:`WarpSimulator` is a :class:`~zmpgait.sim.trial.Simulator` whose rollout
runs in MuJoCo Warp (``pip install 'zmpgait[warp]'``) instead of MuJoCo's C
rollout: the planning, the trace and the metrics are the base class's, so a
trial's outputs have the same meaning and layout. All trials of a call to
:meth:`~zmpgait.sim.trial.Simulator.run` are one batch of worlds (a GA round,
or every trial of an experiment given at once), on the GPU when Warp finds one
and on Warp's CPU device otherwise.

How a batch runs:

- the trial models' differing fields (a randomised robot per trial) become
  per-world fields of one Warp model, where MuJoCo Warp allows it (masses,
  frictions, servo gains and limits: every field :mod:`zmpgait.sim.randomize`
  changes); models that differ elsewhere run as separate batches;
- one motion frame (the servo target held for ``n_sub`` physics steps, then
  each step's state and sensors recorded on the device) is captured once as a
  graph and launched frame after frame; the targets of every frame are on the
  device beforehand, and the record comes back to the host once per block of
  frames;
- MuJoCo Warp computes in single precision: a trial agrees with the C
  backend's within the trial-to-trial noise (speed within 1 %, σ within 5 %,
  the same falls; tests/sim/test_warp.py), not bit for bit;
- a world whose state becomes non-finite or huge is treated as C's MuJoCo
  treats a diverged simulation (its time restarts at 0), so the trace reports
  it as diverged at that instant.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import importlib.util
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from zmpgait.errors import ParameterError
from zmpgait.sim.trial import Simulator

NJMAX = 256
"""Constraint rows per world: the C model uses up to 92 walking (8 contacts of
10 pyramidal rows and 12 joint friction-loss rows); Warp's default (64 here)
overflows and then gives wrong results."""

NCONMAX = 32
"""Contacts per world (the robot makes 2-8 on flat carpet)."""

CHUNK = 1024
"""Most worlds in one batch (the host keeps each trial's every step: 6 MB a
10-s trial); a run() of more trials goes in batches of this many."""

BLOCK_FRAMES = 125
"""Motion frames (1 s) recorded on the device between copies to the host."""

SLEEP_ONLY = ("dof_length",)
"""Model fields that only sleeping bodies use (MuJoCo Warp keeps them shared by
all worlds): a randomised mass changes them, which matters only where bodies sleep."""

DIVERGED = 1e10
"""A state component beyond this [SI] counts as diverged (C MuJoCo's mjMAXVAL)."""


def require_warp(what: str) -> None:
    """Refuse ``what`` on one line when MuJoCo Warp is not installed."""
    if importlib.util.find_spec("mujoco_warp") is None:
        raise ParameterError(f"{what} needs MuJoCo Warp, which is not installed: "
                             "pip install 'zmpgait[warp]'")


@dataclasses.dataclass
class _Batch:
    """A captured frame graph for ``nworld`` worlds of one (batched) model."""

    model: Any
    data: Any
    graph: Any
    frame: Any
    ctrl_all: Any
    out: Any
    nworld: int
    nframe: int


class WarpSimulator(Simulator):
    """A :class:`~zmpgait.sim.trial.Simulator` whose trials run as one MuJoCo Warp batch.

    Args:
        device: Warp device ("cuda:0", "cpu"); default: Warp's preferred one
            (a GPU when there is one).
        *args, **kwargs: as for :class:`~zmpgait.sim.trial.Simulator`; ``nthread``
            only sizes the (unused) C pool.
    """

    def __init__(self, *args: Any, device: str | None = None, **kwargs: Any) -> None:
        require_warp("the warp evaluator")
        kwargs.setdefault("chunk", CHUNK)
        kwargs.setdefault("nthread", 0)
        super().__init__(*args, **kwargs)
        wp = _warp()
        self.device = str(wp.get_device(device) if device else wp.get_preferred_device())
        full = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
        layout = [int(b) for b in mujoco.mjtState.__members__.values()
                  if int(b) & full and (int(b) & (int(b) - 1)) == 0]  # its one-bit parts
        offsets, at = {}, 0
        for bit in sorted(layout):
            offsets[bit] = at
            at += mujoco.mj_stateSize(self.model, bit)
        s = mujoco.mjtState
        self._at_time = offsets[int(s.mjSTATE_TIME)]
        self._at_qpos = offsets[int(s.mjSTATE_QPOS)]
        self._at_qvel = offsets[int(s.mjSTATE_QVEL)]
        if self.model.na:
            raise ParameterError("the warp evaluator runs models without actuator states "
                                 f"(this one has {self.model.na})")
        self._graphs: dict[tuple, _Batch] = {}

    # -- the batch -------------------------------------------------------------
    def _buffers_for(self, slot: int, nbatch: int,
                     nstep: int) -> tuple[NDArray, NDArray, NDArray]:
        """Fresh arrays of the batch's own size (the base class keeps a chunk's)."""
        self._buffers[slot] = None
        return (np.empty((nbatch, nstep, self.model.nu)), np.empty((nbatch, nstep, self.nstate)),
                np.empty((nbatch, nstep, self.model.nsensordata)))

    def _rollout(self, models: mujoco.MjModel | list[mujoco.MjModel], x0: NDArray,
                 ctrl: NDArray, state: NDArray, sensordata: NDArray) -> None:
        each = models if isinstance(models, list) else [models] * len(x0)
        groups = self._groups(each)
        if len(groups) == 1:  # the usual case: straight into the caller's arrays
            self._run_batch(groups[0][1], x0, ctrl, state, sensordata)
            return
        for rows, batch_models in groups:
            sub = np.asarray(rows)
            st, sd = state[sub], sensordata[sub]
            self._run_batch(batch_models, x0[sub], ctrl[sub], st, sd)
            state[sub], sensordata[sub] = st, sd

    def _groups(self, models: list[mujoco.MjModel]) -> list[tuple[list[int], list]]:
        """Trials that can share one Warp model: all of them when their models
        differ only in fields MuJoCo Warp lets vary per world, else one batch
        per distinct model."""
        distinct: dict[int, mujoco.MjModel] = {}
        for m in models:
            distinct.setdefault(id(m), m)
        if all(f in _per_world_fields() for f in _differing(list(distinct.values()))):
            return [(list(range(len(models))), models)]
        groups: dict[int, list[int]] = {}
        for i, m in enumerate(models):
            groups.setdefault(id(m), []).append(i)
        return [(rows, [models[r] for r in rows]) for rows in groups.values()]

    def _warp_model(self, models: list[mujoco.MjModel]) -> Any:
        """One Warp model for ``models``: the fields in which they differ per world."""
        import mujoco_warp as mjw

        differ = _differing(models)
        # The midphase switch is a C performance option that MuJoCo Warp does not
        # take (its collision pipeline is its own): on for Warp, same physics.
        host = copy.copy(models[0])
        host.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_MIDPHASE)
        wm = mjw.put_model(host, batch_sizes={f: len(models) for f in differ})
        for f in differ:
            target = getattr(wm, f)
            here = target.numpy()
            values = np.stack([getattr(m, f) for m in models])
            target.assign(values.reshape(here.shape).astype(here.dtype))
        return wm

    def _batch(self, models: list[mujoco.MjModel], nframe: int) -> _Batch:
        import mujoco_warp as mjw
        import warp as wp

        from zmpgait.sim import warp_kernels as k
        n = len(models)
        key = (tuple(id(m) for m in models), nframe) if any(
            m is not models[0] for m in models) else (id(models[0]), n, nframe)
        b = self._graphs.get(key)
        if b is not None:
            return b
        self._graphs.clear()  # one batch kept: a GA round's size repeats
        with wp.ScopedDevice(self.device):
            wm = self._warp_model(models)
            wd = mjw.make_data(models[0], nworld=n, nconmax=NCONMAX, njmax=NJMAX)
            frame = wp.zeros(1, dtype=wp.int32)
            ctrl_all = wp.zeros((nframe, n, self.model.nu), dtype=wp.float32)
            block = min(BLOCK_FRAMES, nframe)
            width = 1 + self.model.nq + self.model.nv + self.model.nsensordata
            out = wp.zeros((block * self.n_sub, n, width), dtype=wp.float32)
            mjw.step(wm, wd)  # compiles (or loads) every kernel before the capture
            with wp.ScopedCapture() as cap:
                wp.launch(k.set_ctrl, dim=(n, self.model.nu), inputs=[frame, ctrl_all],
                          outputs=[wd.ctrl])
                for j in range(self.n_sub):
                    mjw.step(wm, wd)
                    wp.launch(k.record, dim=n,
                              inputs=[frame, j, block, self.n_sub, wd.time, wd.qpos, wd.qvel,
                                      wd.sensordata], outputs=[out])
                wp.launch(k.advance, dim=1, inputs=[frame])
        b = _Batch(wm, wd, cap.graph, frame, ctrl_all, out, n, nframe)
        self._graphs[key] = b
        return b

    def _run_batch(self, models: list[mujoco.MjModel], x0: NDArray, ctrl: NDArray,
                   state: NDArray, sensordata: NDArray) -> None:
        import mujoco_warp as mjw
        import warp as wp

        nstep = ctrl.shape[1]
        n_sub = self.n_sub
        if nstep % n_sub:
            raise ValueError(f"{nstep} steps are not whole motion frames of {n_sub}")
        nframe = nstep // n_sub
        frames = ctrl[:, ::n_sub]  # the simulator holds each frame's target for n_sub steps
        b = self._batch(models, nframe)
        nq, nv, m = self.model.nq, self.model.nv, self.model
        with wp.ScopedDevice(self.device):
            mjw.reset_data(b.model, b.data)
            q0 = x0[:, self._at_qpos:self._at_qpos + nq]
            v0 = x0[:, self._at_qvel:self._at_qvel + nv]
            t0 = x0[:, self._at_time]
            b.data.qpos.assign(q0.astype(np.float32))
            b.data.qvel.assign(v0.astype(np.float32))
            b.data.time.assign(t0.astype(np.float32))
            b.data.ctrl.assign(frames[:, 0].astype(np.float32))
            b.ctrl_all.assign(np.ascontiguousarray(frames.transpose(1, 0, 2), dtype=np.float32))
            b.frame.zero_()
            block = b.out.shape[0] // n_sub
            for start in range(0, nframe, block):
                count = min(block, nframe - start)
                for _ in range(count):
                    wp.capture_launch(b.graph)
                rec = b.out.numpy()[: count * n_sub]  # (steps, world, width)
                steps = slice(start * n_sub, (start + count) * n_sub)
                state[:, steps, self._at_qpos:self._at_qpos + nq] = \
                    rec[:, :, 1:1 + nq].transpose(1, 0, 2)
                state[:, steps, self._at_qvel:self._at_qvel + nv] = \
                    rec[:, :, 1 + nq:1 + nq + nv].transpose(1, 0, 2)
                sensordata[:, steps] = rec[:, :, 1 + nq + nv:].transpose(1, 0, 2)
        # Time in double precision (Warp's single-precision clock drifts by 1e-5 s
        # a second); every other state component as at the start (no actuator states).
        dt = m.opt.timestep
        rest = np.ones(state.shape[2], dtype=bool)
        rest[[self._at_time, *range(self._at_qpos, self._at_qpos + nq),
              *range(self._at_qvel, self._at_qvel + nv)]] = False
        state[:, :, rest] = x0[:, None, rest]
        state[:, :, self._at_time] = x0[:, None, self._at_time] + dt * np.arange(1, nstep + 1)
        self._mark_diverged(state, sensordata, nq, nv)

    def _mark_diverged(self, state: NDArray, sensordata: NDArray, nq: int, nv: int) -> None:
        """Worlds that blew up: from the first bad step on, as C's reset leaves
        them (time from 0, the model's reference pose, no motion, no readings)."""
        qv = state[:, :, self._at_qpos:self._at_qvel + nv]
        bad = ~np.isfinite(qv).all(axis=2) | (np.abs(np.nan_to_num(qv)) > DIVERGED).any(axis=2)
        for w in np.flatnonzero(bad.any(axis=1)):
            s0 = int(np.argmax(bad[w]))
            dt = self.model.opt.timestep
            state[w, s0:, self._at_time] = dt * np.arange(state.shape[1] - s0)
            state[w, s0:, self._at_qpos:self._at_qpos + nq] = self.model.qpos0
            state[w, s0:, self._at_qvel:self._at_qvel + nv] = 0.0
            sensordata[w, s0:] = 0.0

    def close(self) -> None:
        self._graphs.clear()
        super().close()


def _warp() -> Any:
    """Warp, initialised without its banner, its per-module load lines or its
    "no CUDA driver" warning (a CPU machine is a supported place to run)."""
    import warp as wp

    wp.config.log_level = wp.LOG_ERROR
    if not _STATE.get("init"):
        # the native library prints the missing driver to fd 2: keep all but that line
        import os
        import sys
        import tempfile

        sys.stderr.flush()
        with tempfile.TemporaryFile(mode="w+b") as err:
            saved = os.dup(2)
            os.dup2(err.fileno(), 2)
            try:
                wp.init()
            finally:
                os.dup2(saved, 2)
                os.close(saved)
            err.seek(0)
            rest = [line for line in err.read().decode(errors="replace").splitlines()
                    if "NVIDIA CUDA driver" not in line]
        if rest:
            print("\n".join(rest), file=sys.stderr)
        _STATE["init"] = True
    return wp


_STATE: dict[str, bool] = {}


@functools.cache
def _per_world_fields() -> frozenset[str]:
    """MuJoCo Warp's model fields that may differ per world (their array spec's
    leading dimension is ``*``, as :func:`mujoco_warp.put_model`'s ``batch_sizes``
    requires)."""
    import mujoco_warp as mjw

    out = set()
    for f in dataclasses.fields(mjw.Model):
        shape = getattr(f.type, "shape", None)
        if isinstance(shape, tuple) and shape and shape[0] == "*":
            out.add(f.name)
    return frozenset(out)


@functools.cache
def _model_arrays() -> tuple[str, ...]:
    """The names of ``mujoco.MjModel``'s array fields."""
    m = mujoco.MjModel.from_xml_string("<mujoco/>")
    return tuple(n for n in dir(m) if not n.startswith("_")
                 and isinstance(getattr(m, n, None), np.ndarray))


def _differing(models: list[mujoco.MjModel]) -> list[str]:
    """The array fields in which ``models`` differ (fields only sleeping bodies
    use are left out where nothing sleeps)."""
    ref = models[0]
    if all(m is ref for m in models):
        return []
    sleeps = bool(ref.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP)
    return [f for f in _model_arrays() if (sleeps or f not in SLEEP_ONLY)
            and any(not np.array_equal(getattr(m, f), getattr(ref, f)) for m in models[1:])]


def warp_device_name(device: str | None = None) -> str:
    """The device a :class:`WarpSimulator` would run on, in words."""
    require_warp("the warp evaluator")
    wp = _warp()
    d = wp.get_device(device) if device else wp.get_preferred_device()
    return f"{d} ({d.name})" if getattr(d, "name", "") else str(d)


