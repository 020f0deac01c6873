"""The box Kalman filter against filterpy (same matrices) and against hand-derived ORU behaviour."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from tracker.kalman import BoxKalmanFilter, DepthNoise, box_to_z, state_to_box


def filterpy_twin(ours: BoxKalmanFilter) -> KalmanFilter:
    """A filterpy filter with our F, H, P, Q, R and state: the textbook reference."""
    kf = KalmanFilter(dim_x=ours.dim_x, dim_z=ours.dim_z)
    kf.F, kf.H, kf.P, kf.Q, kf.R = ours.F.copy(), ours.H.copy(), ours.P.copy(), ours.Q.copy(), ours.R.copy()
    kf.x = ours.x.reshape(-1, 1).copy()
    return kf


def joseph_update(kf: KalmanFilter, z: np.ndarray) -> None:
    """filterpy's update with the Joseph form OC-SORT uses (filterpy's default is the same form)."""
    kf.update(z.reshape(-1, 1))


def test_ocsort_matrices() -> None:
    kf = BoxKalmanFilter(box_to_z(np.array([10.0, 20.0, 50.0, 120.0])))
    assert np.array_equal(np.diag(kf.R), [1, 1, 10, 10])
    assert np.array_equal(np.diag(kf.P), [10, 10, 10, 10, 1e4, 1e4, 1e4])
    assert np.array_equal(np.diag(kf.Q), [1, 1, 1, 1, 0.01, 0.01, 1e-4])
    # Constant velocity on x, y, s; the aspect ratio r has no velocity.
    assert kf.F[0, 4] == kf.F[1, 5] == kf.F[2, 6] == 1 and kf.F[3, 4:].sum() == 0


def test_depth_state_matrices() -> None:
    noise = DepthNoise(p0=10.0, velocity_p0=1e4, q=1.0, velocity_q=0.01, r=0.25)
    kf = BoxKalmanFilter(np.append(box_to_z(np.array([0.0, 0.0, 10.0, 30.0])), 4.0), noise)
    assert kf.dim_x == 9 and kf.x[4] == 4.0
    assert np.array_equal(np.diag(kf.R), [1, 1, 10, 10, 0.25])
    assert np.array_equal(np.diag(kf.Q), [1, 1, 1, 1, 1.0, 0.01, 0.01, 1e-4, 0.01])
    assert kf.F[4, 8] == 1 and kf.F[3, 5:].sum() == 0


@pytest.mark.parametrize("with_depth", [False, True])
def test_predict_update_equal_filterpy(with_depth: bool) -> None:
    rng = np.random.default_rng(3)
    z0 = box_to_z(np.array([100.0, 50.0, 140.0, 160.0]))
    noise = DepthNoise(r=0.5) if with_depth else None
    ours = BoxKalmanFilter(np.append(z0, 6.0) if with_depth else z0, noise)
    ref = filterpy_twin(ours)
    for _ in range(25):
        ours.predict()
        ref.predict()
        z = ours.x[: ours.dim_z] + rng.normal(0, 2.0, ours.dim_z)
        ours.update(z)
        joseph_update(ref, z)
        np.testing.assert_allclose(ours.x, ref.x.ravel(), rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(ours.P, ref.P, rtol=1e-12, atol=1e-9)


def test_hand_computed_first_update() -> None:
    """One update from P0 = 10 I (positions): gain 10 / (10 + R) per measured entry."""
    z0 = np.array([0.0, 0.0, 100.0, 0.5])
    kf = BoxKalmanFilter(z0)
    kf.update(np.array([11.0, 0.0, 100.0, 0.5]))
    assert kf.x[0] == pytest.approx(11.0 * 10.0 / 11.0)
    assert kf.P[0, 0] == pytest.approx(10.0 * 1.0 / 11.0)


def test_missing_depth_is_a_four_row_update() -> None:
    noise = DepthNoise()
    z0 = np.append(box_to_z(np.array([0.0, 0.0, 20.0, 60.0])), 5.0)
    ours = BoxKalmanFilter(z0, noise)
    ref = filterpy_twin(ours)
    ours.predict()
    ref.predict()
    z = np.array([2.0, 1.0, 1250.0, 0.33, np.nan])
    ours.update(z)
    ref.update(z[:4].reshape(-1, 1), R=ref.R[:4, :4], H=ref.H[:4])
    np.testing.assert_allclose(ours.x, ref.x.ravel(), rtol=1e-12)
    np.testing.assert_allclose(ours.P, ref.P, rtol=1e-12)


def test_danc_scales_process_noise() -> None:
    kf = BoxKalmanFilter(box_to_z(np.array([0.0, 0.0, 10.0, 10.0])))
    base = kf.P.copy()
    kf.noise_scale = 1.0 + 3.0 * 0.5
    kf.predict()
    np.testing.assert_allclose(kf.P, kf.F @ base @ kf.F.T + 2.5 * kf.Q)


def test_oru_replays_a_linear_virtual_trajectory_and_fuses_twice() -> None:
    """After a 3-frame gap the filter equals: restore at the first miss, update with each virtual box,
    predict between them, then fuse the real observation a second time (OC-SORT's quirk)."""
    boxes = [np.array([0.0, 0.0, 20.0, 50.0]) + np.array([4.0, 1.0, 4.0, 1.0]) * k for k in range(8)]
    ours = BoxKalmanFilter(box_to_z(boxes[0]))
    ref = filterpy_twin(ours)
    for k in (1, 2):
        for kf in (ours, ref):
            kf.predict()
        ours.update(box_to_z(boxes[k]))
        ref.update(box_to_z(boxes[k]).reshape(-1, 1))
    frozen_x, frozen_p = None, None
    for step in range(3):  # frames 3, 4, 5 are missed
        ours.predict()
        ref.predict()
        if step == 0:
            frozen_x, frozen_p = ref.x.copy(), ref.P.copy()
        ours.update(None)
        assert ours.frozen
    ours.predict()
    z_new = box_to_z(boxes[6])
    ours.update(z_new)
    assert not ours.frozen and ours.last_gap == 4

    # The reference path, written out: virtual boxes linear in (x, y, w, h) between frames 2 and 6.
    ref.x, ref.P = frozen_x, frozen_p
    z_old = box_to_z(boxes[2])
    w1, h1 = np.sqrt(z_old[2] * z_old[3]), np.sqrt(z_old[2] / z_old[3])
    w2, h2 = np.sqrt(z_new[2] * z_new[3]), np.sqrt(z_new[2] / z_new[3])
    for i in range(4):
        t = (i + 1) / 4
        x, y = z_old[0] + t * (z_new[0] - z_old[0]), z_old[1] + t * (z_new[1] - z_old[1])
        w, h = w1 + t * (w2 - w1), h1 + t * (h2 - h1)
        ref.update(np.array([[x], [y], [w * h], [w / h]]))
        if i != 3:
            ref.predict()
    ref.update(z_new.reshape(-1, 1))
    np.testing.assert_allclose(ours.x, ref.x.ravel(), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ours.P, ref.P, rtol=1e-9, atol=1e-9)
    # History keeps one entry per frame, the gap now filled by the virtual boxes.
    assert len(ours.history_obs) == 6 and all(obs is not None for obs in ours.history_obs)


def test_newborn_filter_does_not_freeze() -> None:
    """OC-SORT's filter starts unobserved: a miss before the first update leaves nothing to re-update."""
    kf = BoxKalmanFilter(box_to_z(np.array([0.0, 0.0, 10.0, 10.0])))
    kf.predict()
    kf.update(None)
    assert not kf.frozen


def test_box_state_round_trip() -> None:
    box = np.array([12.5, 30.0, 52.5, 130.0])
    np.testing.assert_allclose(state_to_box(box_to_z(box)), box, atol=1e-6)
    z = box_to_z(box)
    assert z[3] == 40.0 / (100.0 + 1e-6)  # OC-SORT's r = w / (h + 1e-6)
