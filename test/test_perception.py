"""The perception sensor of segments 1 and 2 (assumption 5, fcp_common.perception): only CPs ahead of the head's
legs, at most 6 and at least 2, in the perceiving body's frame, with seeded noise and a range."""
import numpy as np
import pytest

from fcp_common import names
from fcp_common.perception import PerceptionSensor, held_at_start, seen_indices
from fcp_common.transforms import homogeneous, rot_x, rot_z

# CPs alternate right (odd) and left (even), 0.2 m apart along x, 0.32 m to the side
CPS = np.array([[0.2 * i, (-0.32 if i % 2 else 0.32), 0.015] for i in range(1, 31)])


def test_seen_are_the_next_cps_of_each_head_leg():
    assert seen_indices({"R": 5, "L": 6}, 30, 3) == [7, 8, 9, 10, 11, 12]
    assert seen_indices({"R": 5, "L": 6}, 30, 2) == [7, 8, 9, 10]
    assert seen_indices({"R": 7, "L": 4}, 30, 2) == [6, 8, 9, 11]       # each leg's own side, after its CP
    assert seen_indices({"R": 27, "L": 28}, 30, 3) == [29, 30]          # the end of the plan
    assert seen_indices(held_at_start(None), 30, 2) == [1, 2, 3, 4]     # nothing held yet


@pytest.mark.parametrize("held", [{"R": 1, "L": 2}, {"R": 11, "L": 8}, {"R": 3, "L": 14}])
def test_nothing_behind_or_under_the_head_legs_and_two_to_six(held):
    for k in (2, 3):
        idx = seen_indices(held, 30, k)
        assert 2 <= len(idx) <= 6
        for j in idx:
            side = "R" if j % 2 else "L"
            assert j > held[side]                     # strictly ahead of that side's leg


def test_positions_are_in_the_body_frame():
    T = homogeneous(rot_z(0.4) @ rot_x(0.05), [1.1, 0.2, 0.25])          # a body somewhere
    sensor = PerceptionSensor(CPS, {"R": 5, "L": 6}, cps_per_leg=3, range_m=5.0)
    idx, pos = sensor.observe(T)
    assert idx.tolist() == [7, 8, 9, 10, 11, 12]
    Tinv = np.linalg.inv(T)                                              # independent of the sensor's formula
    for i, p in zip(idx, pos):
        np.testing.assert_allclose(p, (Tinv @ np.append(CPS[i - 1], 1.0))[:3], atol=1e-12)


def test_the_head_gait_moves_what_is_seen():
    sensor = PerceptionSensor(CPS, held_at_start([5, 6]), cps_per_leg=2, range_m=5.0)
    sensor.head_gait([names.SWING_UP, -1, names.STANCE, 6])               # R lifted from C_5: still last held
    assert sensor.observe(np.eye(4))[0].tolist() == [7, 8, 9, 10]
    sensor.head_gait([names.STANCE, 7, names.STANCE, 6])                  # R down on C_7
    assert sensor.observe(np.eye(4))[0].tolist() == [8, 9, 10, 11]


def test_range_and_seeded_noise():
    far = PerceptionSensor(CPS, {"R": 5, "L": 6}, cps_per_leg=3, range_m=1.0)
    idx, pos = far.observe(homogeneous(np.eye(3), [1.2, 0.0, 0.25]))
    assert idx.tolist() and np.all(np.linalg.norm(pos, axis=1) <= 1.0) and len(idx) < 6
    a = PerceptionSensor(CPS, {"R": 5, "L": 6}, noise_sigma=0.005, seed=3, range_m=5.0)
    b = PerceptionSensor(CPS, {"R": 5, "L": 6}, noise_sigma=0.005, seed=3, range_m=5.0)
    clean = PerceptionSensor(CPS, {"R": 5, "L": 6}, range_m=5.0).observe(np.eye(4))[1]
    errs = []
    for _ in range(400):
        pa, pb = a.observe(np.eye(4))[1], b.observe(np.eye(4))[1]
        np.testing.assert_array_equal(pa, pb)                            # same seed, same draws
        errs.append(pa - clean)
    sigma = np.std(np.array(errs))
    assert 0.0045 < sigma < 0.0055
