"""OC-SORT's box Kalman filter, with an optional depth channel, ORU freeze/re-update and DANC scaling.

State: [x, y, s, r, vx, vy, vs] (OC-SORT) or [x, y, s, r, d, vx, vy, vs, vd] (GRASPTrack), where
(x, y) is the box centre, s = w * h, r = w / h and d the object's mean depth. The arithmetic follows
OC-SORT's filter operation for operation (Joseph-form update, explicit inverse of S), because the
`ocsort` preset must reproduce its output; the ORU quirk of fusing the final observation twice is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DepthNoise:
    """Kalman variances of the depth channel, in the depth unit."""

    p0: float = 10.0
    velocity_p0: float = 1e4
    q: float = 1.0
    velocity_q: float = 0.01
    r: float = 1.0


def box_to_z(box: np.ndarray) -> np.ndarray:
    """x1, y1, x2, y2 -> [x, y, s, r] exactly as OC-SORT computes it (r = w / (h + 1e-6))."""
    w = box[2] - box[0]
    h = box[3] - box[1]
    return np.array([box[0] + w / 2.0, box[1] + h / 2.0, w * h, w / float(h + 1e-6)])


def state_to_box(state: np.ndarray) -> np.ndarray:
    """[x, y, s, r, ...] -> x1, y1, x2, y2 (w = sqrt(s r), h = s / w)."""
    w = np.sqrt(state[2] * state[3])
    h = state[2] / w
    return np.array([state[0] - w / 2.0, state[1] - h / 2.0, state[0] + w / 2.0, state[1] + h / 2.0])


def _transition(dim_x: int, dim_z: int) -> np.ndarray:
    """Constant velocity on every measured quantity except the aspect ratio r (index 3)."""
    f = np.eye(dim_x)
    moving = [i for i in range(dim_z) if i != 3]
    for k, i in enumerate(moving):
        f[i, dim_z + k] = 1.0
    return f


class BoxKalmanFilter:
    """One track's filter. `update(None)` marks a missed frame; ORU runs on the next real observation."""

    def __init__(self, z0: np.ndarray, depth_noise: DepthNoise | None = None) -> None:
        dim_z = 4 if depth_noise is None else 5
        dim_x = 7 if depth_noise is None else 9
        if z0.shape != (dim_z,):
            raise ValueError(f"initial measurement must have shape ({dim_z},), got {z0.shape}")
        self.dim_x, self.dim_z = dim_x, dim_z
        self.F = _transition(dim_x, dim_z)
        self.H = np.eye(dim_z, dim_x)
        # OC-SORT: R[2:, 2:] *= 10; P[4:, 4:] *= 1000; P *= 10; Q[-1, -1] *= 0.01; Q[4:, 4:] *= 0.01.
        r = [1.0, 1.0, 10.0, 10.0]
        p = [10.0] * 4 + [1e4] * 3
        q = [1.0] * 4 + [0.01, 0.01, 1e-4]
        if depth_noise is not None:
            r.append(depth_noise.r)
            p = [*p[:4], depth_noise.p0, *p[4:], depth_noise.velocity_p0]
            q = [*q[:4], depth_noise.q, *q[4:], depth_noise.velocity_q]
        self.R = np.diag(r)
        self._r_diag = np.array(r)
        self._r_by_size = {m: np.diag(r[:m]) for m in {4, dim_z}}
        self._identity = np.eye(dim_x)
        self.P = np.diag(p)
        self.Q = np.diag(q)
        self.x = np.zeros(dim_x)
        self.x[:dim_z] = z0
        self.noise_scale = 1.0
        """DANC factor applied to Q in each prediction until changed."""
        self.history_obs: list[np.ndarray | None] = []
        self.observed = False
        self._frozen: tuple[np.ndarray, np.ndarray, float, int] | None = None
        self.last_gap = 0
        """Frames between the last two real observations, set by the latest ORU re-update."""

    @property
    def area_velocity_index(self) -> int:
        """Index of vs, the area velocity, in the state."""
        return self.dim_z + 2

    @property
    def frozen(self) -> bool:
        """True while the filter holds a snapshot for ORU (the track is in a gap)."""
        return self._frozen is not None

    def predict(self) -> None:
        self.x = self.F @ self.x
        self.P = self.F @ self.P @ self.F.T + self.Q * self.noise_scale

    def update(self, z: np.ndarray | None) -> None:
        """Fuse a measurement, or record a missed frame (None). NaN depth is skipped (4-row update)."""
        self.history_obs.append(z)
        if z is None:
            if self.observed:
                # Keep the filter as it was one prediction past the last observation, for ORU.
                self._frozen = (self.x.copy(), self.P.copy(), self.noise_scale, len(self.history_obs))
            self.observed = False
            return
        if not self.observed:
            self._reupdate()
        self.observed = True
        self._fuse(z)

    def _fuse(self, z: np.ndarray) -> None:
        """Joseph-form update. H selects the first m state entries and R is diagonal, so H x, P H',
        K H and K R K' are formed by indexing; that is exactly what the full products evaluate to."""
        m = self.dim_z
        if m == 5 and not np.isfinite(z[4]):
            m, z = 4, z[:4]
        r = self._r_diag[:m]
        y = z - self.x[:m]
        pht = self.P[:, :m]
        s = pht[:m] + self._r_by_size[m]
        k = pht @ np.linalg.inv(s)
        self.x = self.x + k @ y
        i_kh = self._identity.copy()
        i_kh[:, :m] -= k
        self.P = i_kh @ self.P @ i_kh.T + (k * r) @ k.T

    def _reupdate(self) -> None:
        """Observation-centric re-update: replay a linear virtual trajectory through the missed frames.

        Restores the filter frozen at the first miss, interpolates x, y, w, h (and d) between the last
        observation and the new one, and runs update/predict per missed frame with no predict after the
        last; the caller then fuses the new observation again (OC-SORT's double fusion).
        """
        if self._frozen is None:
            return
        new_history = self.history_obs
        self.x, self.P, self.noise_scale, length = self._frozen
        self._frozen = None
        self.history_obs = new_history[: length - 1]
        observed_at = [i for i, obs in enumerate(new_history) if obs is not None]
        index1, index2 = observed_at[-2], observed_at[-1]
        box1, box2 = new_history[index1], new_history[index2]
        x1, y1, s1, r1 = box1[:4]
        x2, y2, s2, r2 = box2[:4]
        w1, h1 = np.sqrt(s1 * r1), np.sqrt(s1 / r1)
        w2, h2 = np.sqrt(s2 * r2), np.sqrt(s2 / r2)
        time_gap = index2 - index1
        self.last_gap = time_gap
        dx, dy = (x2 - x1) / time_gap, (y2 - y1) / time_gap
        dw, dh = (w2 - w1) / time_gap, (h2 - h1) / time_gap
        with_depth = self.dim_z == 5
        if with_depth:
            d1, d2 = box1[4], box2[4]
            dd = (d2 - d1) / time_gap
        self.observed = True
        for i in range(time_gap):
            x = x1 + (i + 1) * dx
            y = y1 + (i + 1) * dy
            w = w1 + (i + 1) * dw
            h = h1 + (i + 1) * dh
            virtual = [x, y, w * h, w / float(h)]
            if with_depth:
                virtual.append(d1 + (i + 1) * dd)
            self.history_obs.append(np.array(virtual))
            self._fuse(np.array(virtual))
            if i != time_gap - 1:
                self.predict()
