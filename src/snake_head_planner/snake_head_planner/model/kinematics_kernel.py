"""Forward kinematics of the chain, compiled: the twin of
:func:`~snake_head_planner.model.kinematics.link_frames`'s numpy steps.

The same arithmetic in the same order: each joint's Rodrigues rotation entry by entry as
``(c I + s [u]x) + (1 - c) u u^T``, the rotation chain ``R_{i+1} = R_i Rot_i`` summed over the
inner index in order, and the origins as the base plus the running sum of the links' steps
``l_i x_i``. A batch of states runs as one loop, without the numpy path's temporaries.
"""

from __future__ import annotations

import math

import numpy as np

from snake_head_planner.model.compiled import kernel


@kernel
def chain_frames(q, base, axes, lengths, out):  # pragma: no cover - compiled
    """Link frames into ``out`` (N, J + 1, 4, 4) of joint angles ``q`` (N, J) rad, with link 1's
    world pose ``base`` (B, 4, 4), B = 1 (every state) or N, joint ``axes`` (J, 3) (unit, in
    the link frames) and link ``lengths`` (J + 1,) m."""
    n, joints = q.shape[0], q.shape[1]
    rot = np.empty((3, 3))
    for s in range(n):
        b = 0 if base.shape[0] == 1 else s
        f = out[s]
        f[:, :, :] = 0.0
        for a in range(3):
            for c in range(3):
                f[0, a, c] = base[b, a, c]
            f[0, a, 3] = base[b, a, 3]
        f[0, 3, 3] = 1.0
        sx = sy = sz = 0.0  # the running sum of the steps l_i x_i
        for i in range(joints):
            ux, uy, uz = axes[i, 0], axes[i, 1], axes[i, 2]
            co, si = math.cos(q[s, i]), math.sin(q[s, i])
            v = 1.0 - co
            rot[0, 0], rot[0, 1], rot[0, 2] = co + v * (ux * ux), si * -uz + v * (ux * uy), si * uy + v * (ux * uz)
            rot[1, 0], rot[1, 1], rot[1, 2] = si * uz + v * (uy * ux), co + v * (uy * uy), si * -ux + v * (uy * uz)
            rot[2, 0], rot[2, 1], rot[2, 2] = si * -uy + v * (uz * ux), si * ux + v * (uz * uy), co + v * (uz * uz)
            for a in range(3):
                r0, r1, r2 = f[i, a, 0], f[i, a, 1], f[i, a, 2]
                for c in range(3):
                    f[i + 1, a, c] = r0 * rot[0, c] + r1 * rot[1, c] + r2 * rot[2, c]
            sx += f[i, 0, 0] * lengths[i]
            sy += f[i, 1, 0] * lengths[i]
            sz += f[i, 2, 0] * lengths[i]
            f[i + 1, 0, 3] = f[0, 0, 3] + sx
            f[i + 1, 1, 3] = f[0, 1, 3] + sy
            f[i + 1, 2, 3] = f[0, 2, 3] + sz
            f[i + 1, 3, 3] = 1.0
