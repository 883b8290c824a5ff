"""The per-segment measures Fig. 10 invites (lag, landing, slip per segment), steps on inclined faces, and the
terrain geometry behind them, against hand-computed numbers. No ROS graph."""
import math

import numpy as np
import pytest
from fixtures import synthetic
from geometry_msgs.msg import Pose, PoseArray
from test_metrics import META, build, synthetic_messages

from fcp_bringup.analysis.feet import foot_events, steps_on_faces
from fcp_bringup.analysis.metrics import compute_metrics, worst_segments
from fcp_bringup.analysis.series import SeriesBuilder
from fcp_common import names
from fcp_common.ros import plan_msgs
from fcp_common.terrain import Terrain

R = 0.003                       # foot radius [m]
STAIRS = Terrain(kind="stairs", start_x=1.0, rise=0.08, tread=0.4, steps_up=1, plateau=0.4, steps_down=1,
                 face_angle_deg=60.0)
RUN = 0.08 / math.tan(math.radians(60.0))          # horizontal length of a face: 0.0462 m


# --- terrain ----------------------------------------------------------------------------------------------
def test_rest_height_of_a_sphere_by_hand():
    t = STAIRS
    assert t.rest_height(0.5, 0.0, R) == pytest.approx(R, abs=1e-12)               # flat ground: h + r
    xm = 1.0 + RUN / 2                                                             # mid-face, h = 0.04
    assert t.rest_height(xm, 0.0, R) == pytest.approx(0.04 + R / math.cos(math.radians(60)), abs=1e-12)  # + 2r
    assert t.rest_height(1.0, 0.0, R) == pytest.approx(2 * R, abs=1e-12)           # concave foot of the face
    assert t.rest_height(1.0 + RUN, 0.0, R) == pytest.approx(0.08 + R, abs=1e-12)  # convex top edge: the corner
    assert t.rest_height(1.2, 0.0, R) == pytest.approx(0.08 + R, abs=1e-12)        # tread
    assert Terrain().rest_height(3.0, 1.0, R) == R


def test_faces_and_inclined_contact_by_hand():
    t = STAIRS
    faces = t.faces()
    assert len(faces) == 2
    assert faces[0][0] == pytest.approx(1.0) and faces[0][1] == pytest.approx(1.0 + RUN)
    assert faces[0][2] == pytest.approx(60.0) and faces[1][2] == pytest.approx(60.0)
    xm = 1.0 + RUN / 2
    z = t.rest_height(xm, 0.0, R)
    assert t.inclined_contact(xm, z, R) == pytest.approx(60.0)          # resting on the face
    assert t.inclined_contact(xm, z - 0.002, R) == pytest.approx(60.0)  # pressed 2 mm into its pad
    assert t.inclined_contact(xm, z + 0.01, R) is None                  # 1 cm above it: not touching
    assert t.inclined_contact(1.2, 0.08 + R, R) is None                 # on a tread
    assert t.inclined_contact(1.0 + RUN + 0.0005, 0.08 + R, R) is None  # on the top edge (the corner is nearest)
    assert Terrain().inclined_contact(0.0, R, R) is None and Terrain().faces() == []


# --- lag and per-segment feet on the synthetic walk ------------------------------------------------------------
LAG0, DU = 0.05, synthetic.V - 0.1       # u(s, 0) 5 cm ahead of the body, delta_u 0.1 m/s slower than it


def schedule_messages():
    u0 = [synthetic.X0 - (s - 1) * synthetic.PITCH + LAG0 for s in range(1, synthetic.S + 1)]
    return [(names.PLAN_INITIAL_U, plan_msgs.initial_u_msg(u0)),
            (names.PLAN_SCHEDULE, plan_msgs.schedule_msg(DU, synthetic.U_END)),
            (names.PLAN_TERRAIN, plan_msgs.terrain_msg(Terrain()))]


def test_lag_per_segment_by_hand():
    """u_body = x on the straight f, so lag(s, k) = LAG0 - 0.1 m/s * k DT = 0.05 - 0.001 k, on f only.
    Segment 1 is on f for k = 0 .. 279 (x = 0.6025 + 0.005 k <= 2), segment 3 for k = 40 .. 299."""
    m = compute_metrics(build(schedule_messages() + synthetic_messages(300)), META)
    p = m["per_segment"]
    assert p["1"]["lag_mean_m"] == pytest.approx(0.05 - 0.001 * 139.5, abs=1e-6)     # -0.0895
    assert p["1"]["lag_max_m"] == pytest.approx(0.05 - 0.001 * 279, abs=1e-6)        # -0.229 (largest |lag|)
    assert p["3"]["lag_mean_m"] == pytest.approx(0.05 - 0.001 * 169.5, abs=1e-6)     # -0.1195
    assert p["3"]["lag_max_m"] == pytest.approx(0.05 - 0.001 * 299, abs=1e-6)        # -0.249
    # the same from the run description when the plan topics are missing
    m2 = compute_metrics(build(synthetic_messages(300)), dict(META, du=DU, u0=[
        synthetic.X0 - (s - 1) * synthetic.PITCH + LAG0 for s in range(1, 4)]))
    assert m2["per_segment"]["1"]["lag_mean_m"] == p["1"]["lag_mean_m"]
    assert compute_metrics(build(synthetic_messages(300)), META)["per_segment"]["1"]["lag_mean_m"] is None
    assert m["feet"]["steps_on_faces"] == 0                         # flat terrain


def test_landing_and_slip_per_segment_by_hand():
    """Every foot of segment s lands LANDING_OFFSET s = 4 s mm from its CP and slides 0.1 s mm a tick for 23
    ticks of stance: 2.3 s mm; the steps are shared equally."""
    m = compute_metrics(build(synthetic_messages(300)), META)
    total = m["feet"]["steps"]
    for s in (1, 2, 3):
        e = m["per_segment"][str(s)]
        assert e["cp_landing_error_mean_m"] == pytest.approx(0.004 * s, abs=1e-6)
        assert e["cp_landing_error_max_m"] == pytest.approx(0.004 * s, abs=1e-6)
        assert e["stance_slip_max_m"] == pytest.approx(0.0023 * s, abs=1e-6)
        assert e["steps"] == total // 3
    w = worst_segments(m)
    assert w["cp_landing_error_max_m"] == (3, pytest.approx(0.012, abs=1e-6))
    assert w["stance_slip_max_m"] == (3, pytest.approx(0.0069, abs=1e-6))
    assert w["tilt_max_deg"] == (3, pytest.approx(1.5, abs=1e-6))


def test_steps_on_faces_by_hand():
    """Three touch-downs of one leg: on the middle of the first face, on the tread after it, and on the top edge.
    Only the first is on a face."""
    xm = 1.0 + RUN / 2
    places = [(xm, STAIRS.rest_height(xm, 0.0, R) - 0.001), (1.2, 0.08 + R), (1.0 + RUN, 0.08 + R)]
    b = SeriesBuilder()
    b.add(names.PLAN_TERRAIN, plan_msgs.terrain_msg(STAIRS))
    cps = PoseArray()
    for x, z in places:
        p = Pose()
        p.position.x, p.position.z = x, z
        cps.poses.append(p)
    b.add(names.PLAN_CONTACT_POINTS, cps)
    k = 0
    for i, (x, z) in enumerate(places, start=1):
        for mode in (3, 4, 4, 1):
            b.add(names.frames(1), synthetic.gait_frames_msg(k, [mode, i if mode == 4 else -1, 4, 1]))
            feet = PoseArray()
            feet.header.stamp.nanosec = k * 10_000_000
            for xx, zz in ((x, z if mode == 4 else z + 0.05), (0.0, R)):
                p = Pose()
                p.position.x, p.position.z = xx, zz
                feet.poses.append(p)
            b.add(names.GROUND_TRUTH_FEET, feet)
            k += 1
    s = b.build()
    ev = foot_events(s, 0.01)
    assert len(ev.touchdowns) == 3
    assert steps_on_faces(s, ev, R, 0.01) == 1
    assert steps_on_faces(s, ev, None, 0.01) is None
    assert compute_metrics(s, {"control_dt": 0.01, "segments": 1, "foot_radius_m": R})["feet"]["steps_on_faces"] == 1


def test_summary_names_the_worst_segment():
    from fcp_bringup.launch.summary import summary
    m = compute_metrics(build(schedule_messages() + synthetic_messages(300)), META)
    text = summary(m, "/tmp/x", ["metrics.json"])
    assert "worst segment: lag mean -119.5 mm (segment 3)" in text
    assert "landing max 12.0 mm (segment 3)" in text and "slip max 6.9 mm (segment 3)" in text
    assert np.isfinite(m["per_segment"]["2"]["lag_max_m"])
