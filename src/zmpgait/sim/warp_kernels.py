"""The three small Warp kernels of a frame graph (:mod:`zmpgait.sim.warp_rollout`).

A module of its own, imported only by a Warp run: Warp reads the kernels'
annotations when it defines them, so they need ``warp`` imported at module level
(and no postponed annotations).
"""

import warp as wp


@wp.kernel
def set_ctrl(frame: wp.array(dtype=wp.int32), ctrl_all: wp.array3d(dtype=wp.float32),
             ctrl: wp.array2d(dtype=wp.float32)):
    """The current frame's servo targets, world ``w`` actuator ``i``."""
    w, i = wp.tid()
    ctrl[w, i] = ctrl_all[frame[0], w, i]


@wp.kernel
def record(frame: wp.array(dtype=wp.int32), step: int, block: int, n_sub: int,
           time: wp.array(dtype=wp.float32), qpos: wp.array2d(dtype=wp.float32),
           qvel: wp.array2d(dtype=wp.float32), sens: wp.array2d(dtype=wp.float32),
           out: wp.array3d(dtype=wp.float32)):
    """World ``w``'s time, positions, velocities and sensors after sub-step ``step``
    of the current frame, into its row of the block record."""
    w = wp.tid()
    row = (frame[0] % block) * n_sub + step
    out[row, w, 0] = time[w]
    k = 1
    for i in range(qpos.shape[1]):
        out[row, w, k + i] = qpos[w, i]
    k += qpos.shape[1]
    for i in range(qvel.shape[1]):
        out[row, w, k + i] = qvel[w, i]
    k += qvel.shape[1]
    for i in range(sens.shape[1]):
        out[row, w, k + i] = sens[w, i]


@wp.kernel
def advance(frame: wp.array(dtype=wp.int32)):
    """The next frame."""
    frame[0] = frame[0] + 1
