"""Batched DH frames in reusable buffers, and the analytic position Jacobian of the DH parameters.

Joint i (Hayati's extension of standard DH by a rotation beta about the new y axis)::

    T_{i-1,i} = Rz(q_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i) Ry(beta_i)

With beta = 0 this is standard DH (:mod:`.dh_kinematics`). Frames are kept as
column arrays, ``axes[i, c]`` the axis c (x, y, z) of DH frame i as a (3, n)
array and ``origins[i]`` its origin, all in the frame of the base transform
given (the world, or the tracker frame when the base is ``T_world_to_camera
T_base_to_world``), so every product runs over contiguous memory and the
buffers are reused from one evaluation to the next.

Derivatives of a point P rigidly attached to frame 6 (the axis of joint i is
z_{i-1}; n_i is the common normal of joint i, the x axis after ``Tx(a_i)``,
``n_i = cos(beta_i) x_i + sin(beta_i) z_i``)::

    dP/dtheta_offset_i = z_{i-1} x (P - o_{i-1})     dP/dd_i    = z_{i-1}
    dP/da_i            = n_i                         dP/dalpha_i = n_i x (P - o_i)
    dP/dbeta_i         = y_i x (P - o_i)

(each a rotation about, or a translation along, an axis of the chain).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

DH_COLUMN_COUNT = 5
"""Columns of the position Jacobian per joint: theta_offset, d, a, alpha, beta."""


class DHFrames:
    """DH frames 0..dof of up to ``capacity`` configurations, computed in place.

    After :meth:`compute` with n configurations, ``axes[i, c, :, :n]`` is axis c
    of frame i and ``origins[i, :, :n]`` its origin; ``normals[i - 1]`` is n_i.

    Args:
        capacity: the most configurations one :meth:`compute` may hold.
        dof: number of joints.
    """

    def __init__(self, capacity: int, dof: int = 6) -> None:
        self.capacity = int(capacity)
        self.dof = int(dof)
        self.axes = np.empty((dof + 1, 3, 3, self.capacity))
        self.origins = np.empty((dof + 1, 3, self.capacity))
        self.normals = np.empty((dof, 3, self.capacity))
        self.count = 0
        self._work = np.empty((4, 3, self.capacity))

    def compute(self, theta: NDArray[np.float64], dh_table: ArrayLike, beta: ArrayLike | None,
                transform_base: NDArray[np.float64]) -> None:
        """Frames for joint angles ``theta = q + theta_offset`` (eq. 4.1, 4.2), into the buffers.

        Args:
            theta: (dof, n) joint angles plus offsets, rad; n at most ``capacity``.
            dh_table: (dof, 4) table; supplies d, a (m) and alpha (rad) (its theta_offset column is
                not used: it is already in ``theta``).
            beta: (dof,) Hayati betas, rad, or None for standard DH.
            transform_base: (4, 4) ``T_base_to_world`` (frame 0), m.

        Raises:
            ValueError: more configurations than ``capacity``.
        """
        table = np.asarray(dh_table, dtype=float)
        betas = np.zeros(self.dof) if beta is None else np.asarray(beta, dtype=float)
        n = theta.shape[1]
        if n > self.capacity:
            raise ValueError(f"{n} configurations exceed the frame buffer capacity {self.capacity}")
        self.count = n
        cos_theta, sin_theta = np.cos(theta), np.sin(theta)
        axes, origins = self.axes[..., :n], self.origins[..., :n]
        for c in range(3):
            axes[0, c] = transform_base[:3, c, None]
        origins[0] = transform_base[:3, 3, None]
        x1, w, tmp = self._work[0, :, :n], self._work[1, :, :n], self._work[2, :, :n]
        for i in range(self.dof):
            x, y, z, p = axes[i, 0], axes[i, 1], axes[i, 2], origins[i]
            c, s = cos_theta[i], sin_theta[i]
            d, a, alpha = table[i, 1], table[i, 2], table[i, 3]
            np.multiply(c, x, out=x1)
            np.multiply(s, y, out=tmp)
            x1 += tmp
            np.multiply(c, y, out=w)
            np.multiply(s, x, out=tmp)
            w -= tmp
            p_next = origins[i + 1]
            np.multiply(a, x1, out=p_next)
            p_next += p
            if d != 0.0:
                np.multiply(d, z, out=tmp)
                p_next += tmp
            ca, sa = np.cos(alpha), np.sin(alpha)
            x_next, y_next, z_next = axes[i + 1, 0], axes[i + 1, 1], axes[i + 1, 2]
            np.multiply(ca, w, out=y_next)
            np.multiply(sa, z, out=tmp)
            y_next += tmp
            np.multiply(ca, z, out=z_next)
            np.multiply(sa, w, out=tmp)
            z_next -= tmp
            self.normals[i, :, :n] = x1
            b = float(betas[i])
            if b == 0.0:
                x_next[...] = x1
            else:  # Ry(beta): x' = cb x1 - sb z1, z' = sb x1 + cb z1
                cb, sb = np.cos(b), np.sin(b)
                np.multiply(cb, x1, out=x_next)
                np.multiply(sb, z_next, out=tmp)
                x_next -= tmp
                np.multiply(sb, x1, out=tmp)
                z_next *= cb
                z_next += tmp

    def points(
        self, offsets: NDArray[np.float64], out: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """``P = o_dof + R_dof m``: points fixed in the last frame, in the world.

        Args:
            offsets: (3, n) points in the last frame, m.
            out: optional (3, n) buffer for the result.

        Returns:
            (3, n) world points, m (``out`` when given).
        """
        n = self.count
        last = self.axes[self.dof, :, :, :n]
        out = np.empty((3, n)) if out is None else out
        np.multiply(last[0], offsets[0], out=out)
        out += last[1] * offsets[1]
        out += last[2] * offsets[2]
        out += self.origins[self.dof, :, :n]
        return out


def cross_into(a: NDArray, b: NDArray, out: NDArray) -> NDArray:
    """Column-wise cross product of (3, n) arrays into ``out``.

    Args:
        a: (3, n) left factors.
        b: (3, n) right factors.
        out: (3, n) buffer (not ``a`` or ``b``).

    Returns:
        ``out``, holding ``a x b``.
    """
    np.multiply(a[1], b[2], out=out[0])
    out[0] -= a[2] * b[1]
    np.multiply(a[2], b[0], out=out[1])
    out[1] -= a[0] * b[2]
    np.multiply(a[0], b[1], out=out[2])
    out[2] -= a[1] * b[0]
    return out


def position_jacobian_into(
    frames: DHFrames,
    points: NDArray[np.float64],
    out: NDArray[np.float64],
    rows: NDArray[np.intp],
    theta_out: NDArray[np.float64] | None = None,
) -> None:
    """Write dP/d(theta_offset, d, a, alpha, beta) of every joint into ``out``, in the frames'
    coordinates (world).

    Columns: ``z_{i-1} x (P - o_{i-1})`` (theta_offset), ``z_{i-1}`` (d), ``n_i`` (a),
    ``n_i x (P - o_i)`` (alpha), ``y_i x (P - o_i)`` (beta); metres per radian or per metre.

    Args:
        frames: the frames after :meth:`DHFrames.compute`.
        points: (3, n) the points P, m.
        out: (R, 3, n) buffer for the derivatives.
        rows: (dof, 5) the row of ``out`` for each derivative, -1 to skip it.
        theta_out: optional (dof, 3, n) buffer that receives every theta_offset column (needed
            by the delay and compliance columns even where the offset itself is fixed).
    """
    n = frames.count
    relative = np.empty((3, n))
    column = np.empty((3, n))
    for i in range(frames.dof):
        want = rows[i]
        if want[0] >= 0 or theta_out is not None:
            np.subtract(points, frames.origins[i, :, :n], out=relative)
            target = theta_out[i] if theta_out is not None else column
            cross_into(frames.axes[i, 2, :, :n], relative, target)
            if want[0] >= 0:
                out[want[0]] = target
        if want[1] >= 0:
            out[want[1]] = frames.axes[i, 2, :, :n]
        if want[2] >= 0:
            out[want[2]] = frames.normals[i, :, :n]
        if want[3] >= 0 or want[4] >= 0:
            np.subtract(points, frames.origins[i + 1, :, :n], out=relative)
            if want[3] >= 0:
                cross_into(frames.normals[i, :, :n], relative, out[want[3]])
            if want[4] >= 0:
                cross_into(frames.axes[i + 1, 1, :, :n], relative, out[want[4]])


def marker_position_jacobian(q: ArrayLike, dh_table: ArrayLike, transform_base_to_world: ArrayLike,
                             marker_offsets: ArrayLike, beta: ArrayLike | None = None,
                             ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World marker positions and their DH Jacobian for N configurations and K markers on the
    flange.

    Args:
        q: (N, dof) or (dof,) joint angles, rad.
        dh_table: (dof, 4) DH table (theta_offset, d, a, alpha; rad, m).
        transform_base_to_world: (4, 4) base pose, m.
        marker_offsets: (K, 3) marker positions in DH frame 6 (``dh_flange``), m.
        beta: optional (dof,) Hayati betas, rad.

    Returns:
        ``(positions, jacobian)``: (N, K, 3) m and (N, K, 3, dof, 5), the derivatives by
        (theta_offset, d, a, alpha, beta) of each joint (m per m or per rad).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    table = np.asarray(dh_table, dtype=float)
    markers = np.atleast_2d(np.asarray(marker_offsets, dtype=float))
    dof = table.shape[0]
    count, marker_count = q.shape[0], markers.shape[0]
    frames = DHFrames(count, dof)
    frames.compute(
        np.ascontiguousarray(q.T + table[:, :1]),
        table,
        beta,
        np.asarray(transform_base_to_world, float),
    )
    rows = np.arange(dof * DH_COLUMN_COUNT).reshape(dof, DH_COLUMN_COUNT)
    positions = np.empty((count, marker_count, 3))
    jacobian = np.empty((count, marker_count, 3, dof, DH_COLUMN_COUNT))
    out = np.empty((dof * DH_COLUMN_COUNT, 3, count))
    for k in range(marker_count):
        points = frames.points(np.broadcast_to(markers[k][:, None], (3, count)))
        position_jacobian_into(frames, points, out, rows)
        positions[:, k] = points.T
        jacobian[:, k] = out.transpose(2, 1, 0).reshape(count, 3, dof, DH_COLUMN_COUNT)
    return positions, jacobian
