"""Metrics (docs/DESIGN.md section 6) as pure functions, against hand-computed numbers. No ROS graph."""
import json
import math

import numpy as np
import pytest
from fixtures import synthetic
from geometry_msgs.msg import Pose, PoseArray, PoseStamped
from nav_msgs.msg import Path
from rclpy.serialization import serialize_message

from fcp_bringup.analysis.feet import foot_events, resolve_control_dt
from fcp_bringup.analysis.geometry import along_across_up, pose_errors, rotations
from fcp_bringup.analysis.metrics import compute_metrics, metrics_json
from fcp_bringup.analysis.outputs import write_outputs
from fcp_bringup.analysis.series import SeriesBuilder
from fcp_bringup.recording.markers import plan_markers
from fcp_common import names
from fcp_common.ros import plan_msgs, walk_msgs
from fcp_common.terrain import Terrain
from fcp_common.trajectory import Trajectory

CONTRACT_KEYS = ["scenario", "segments", "intersegment", "body_spacing", "mode", "completed", "reason", "u_end",
                 "u_reached", "sim_time_s", "wall_time_s", "real_time_factor", "falls", "segment_pitch_m",
                 "per_segment", "feet", "rejected_messages", "intruders"]
BODY_KEYS = {"position_error_mean_m", "position_error_max_m", "orientation_error_mean_deg",
             "orientation_error_max_deg", "tilt_mean_deg", "tilt_max_deg", "lag_mean_m", "lag_max_m"}
SEGMENT_FEET_KEYS = {"steps", "cp_landing_error_mean_m", "cp_landing_error_max_m", "stance_slip_max_m",
                     "stance_normal_max_m"}
SEGMENT_KEYS = BODY_KEYS | SEGMENT_FEET_KEYS
FEET_KEYS = {"steps", "cp_landing_error_mean_m", "cp_landing_error_max_m", "stance_slip_max_m", "stance_normal_max_m",
             "steps_on_faces"}


def q_yaw_roll(yaw_deg, roll_deg):
    """Quaternion (x, y, z, w) of Rz(yaw) Rx(roll)."""
    y, r = math.radians(yaw_deg) / 2, math.radians(roll_deg) / 2
    return (math.cos(y) * math.sin(r), math.sin(y) * math.sin(r), math.sin(y) * math.cos(r),
            math.cos(y) * math.cos(r))


# --- geometry ------------------------------------------------------------------------------------------------
def straight_f(z, n=101):
    """f along +x from the origin to x = 2 m at height z, sampled as /plan/trajectory is."""
    return Trajectory(2.0, [[x, 0.0, z] for x in np.linspace(0.0, 2.0, n)], [[1.0, 0.0, 0.0]] * n)


def test_nearest_straight_and_beyond_the_ends():
    f = straight_f(0.2)
    u, d, t = f.nearest_points([[0.5, 0.01, 0.2], [1.234, -0.03, 0.24], [-0.3, 0.0, 0.2], [2.5, 0.02, 0.2]])
    assert u == pytest.approx([0.5, 1.234, -0.3, 2.5], abs=1e-12)
    assert d == pytest.approx([0.01, 0.05, 0.0, 0.02], abs=1e-12)
    assert np.allclose(t, [[1, 0, 0]] * 4)


def test_nearest_on_an_arc():
    """Samples of a circle of radius 1.2 m with its tangents; a body 0.01 m outside it is 0.01 m from f, the
    tangent is the circle's (f between samples is a cubic, not the chord)."""
    R, u_end, n = 1.2, 1.2 * math.pi / 2, 80
    phi = np.linspace(0.0, math.pi / 2, n)
    f = Trajectory(u_end, np.column_stack([R * np.sin(phi), R - R * np.cos(phi), np.zeros(n)]),
                   np.column_stack([np.cos(phi), np.sin(phi), np.zeros(n)]))
    a = 0.6 + 0.37 * (math.pi / 2) / (n - 1)           # between two samples
    p = [(R + 0.01) * math.sin(a), R - (R + 0.01) * math.cos(a), 0.0]
    u, d, t = f.nearest_points([p])
    chord_sag = R * (1 - math.cos((math.pi / 2) / (n - 1) / 2))
    assert d[0] == pytest.approx(0.01, abs=chord_sag + 1e-9)
    assert u[0] == pytest.approx(R * a, abs=1e-3)
    tangent = np.array([math.cos(a), math.sin(a), 0.0])
    assert math.degrees(math.acos(min(1.0, float(t[0] @ tangent)))) < 0.05


def test_body_axes_and_pose_errors_by_hand():
    f = straight_f(0.22)
    pos = np.array([[1.0, 0.01, 0.22], [1.0, 0.0, 0.25], [3.0, 0.0, 0.22]])
    quat = np.array([q_yaw_roll(2.0, 0.0), q_yaw_roll(0.0, 3.0), q_yaw_roll(-4.0, 1.5)])
    R = rotations(quat)
    ex, ey = R[:, :, 0], R[:, :, 1]
    assert ex[0] == pytest.approx([math.cos(math.radians(2)), math.sin(math.radians(2)), 0.0])
    assert ey[1] == pytest.approx([0.0, math.cos(math.radians(3)), math.sin(math.radians(3))])
    u, dist, ori, tilt, on = pose_errors(f, pos, quat)
    assert dist == pytest.approx([0.01, 0.03, 0.0], abs=1e-12)
    assert ori == pytest.approx([2.0, 0.0, 4.0], abs=1e-9)
    assert tilt == pytest.approx([0.0, 3.0, 1.5], abs=1e-9)
    assert list(on) == [True, True, False]            # u = 3 > u_end
    assert u[2] == pytest.approx(3.0)


def test_f_rejects_bad_input():
    with pytest.raises(ValueError, match="u_end"):
        Trajectory(0.0, [[0, 0, 0], [1, 0, 0]], [[1, 0, 0]] * 2)
    with pytest.raises(ValueError, match=">= 2 samples"):
        Trajectory(1.0, [[0, 0, 0]], [[1, 0, 0]])


# --- a series built from messages ----------------------------------------------------------------------------
def synthetic_messages(ticks):
    """(topic, message) of the synthetic walk (test/fixtures/synthetic.py), in publication order."""
    out = []
    path = Path()
    path.header.frame_id = names.WORLD_FRAME
    for j in range(int(round(synthetic.U_END / synthetic.DU)) + 1):
        ps = PoseStamped()
        ps.pose.position.x, ps.pose.position.z = j * synthetic.DU, synthetic.BODY_Z
        path.poses.append(ps)
    out.append((names.PLAN_TRAJECTORY, path))
    cps = PoseArray()
    for i in range(1, synthetic.N_CP + 1):
        p = Pose()
        p.position.x, p.position.y, p.position.z = synthetic.cp_position(i)
        cps.poses.append(p)
    out.append((names.PLAN_CONTACT_POINTS, cps))
    for k in range(ticks):
        ns = int(round(k * synthetic.DT * 1e9))
        bodies, feet = PoseArray(), PoseArray()
        for m in (bodies, feet):
            m.header.stamp.sec, m.header.stamp.nanosec = ns // 10**9, ns % 10**9
        for s in range(1, synthetic.S + 1):
            (x, y, z), q = synthetic.body_pose(s, k)
            p = Pose()
            p.position.x, p.position.y, p.position.z = x, y, z
            p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = q
            bodies.poses.append(p)
            for side in ("R", "L"):
                p = Pose()
                p.position.x, p.position.y, p.position.z = synthetic.foot_position(s, side, k)
                feet.poses.append(p)
        out += [(names.GROUND_TRUTH_BODIES, bodies), (names.GROUND_TRUTH_FEET, feet)]
        for s in range(1, synthetic.S + 1):
            mr, ml = synthetic.leg_mode("R", k), synthetic.leg_mode("L", k)
            out.append((names.frames(s), synthetic.gait_frames_msg(k, [mr, synthetic.leg_cp(s, "R", k) if mr == 4
                                                                       else -1, ml, synthetic.leg_cp(s, "L", k)
                                                                       if ml == 4 else -1])))
        if k % synthetic.STATUS_EVERY == 0:
            out.append((names.BRIDGE_STATUS, walk_msgs.bridge_status_msg(
                {"tick": k, "sim_time": k * synthetic.DT, "falls": 1 if k >= synthetic.FALL_TICK else 0},
                int(round(k * synthetic.DT * 1e9)))))
    return out


def build(messages, raw=False):
    b = SeriesBuilder()
    for t, m in messages:
        if raw:
            b.add_raw(t, serialize_message(m))
        else:
            b.add(t, m)
    return b.build()


META = {"scenario": "synthetic", "segments": 3, "intersegment": "active", "mode": "lockstep", "completed": True,
        "reason": "completed", "u_end": synthetic.U_END, "sim_time_s": 2.99, "wall_time_s": 3.25,
        "segment_pitch_m": synthetic.PITCH}


def assert_matches_expected(m, ticks):
    exp = synthetic.expected_metrics(ticks)
    for s, e in exp["per_segment"].items():
        for k, v in e.items():
            assert m["per_segment"][s][k] == pytest.approx(v, abs=2e-6), (s, k)
    for k, v in exp["feet"].items():
        assert m["feet"][k] == pytest.approx(v, abs=2e-6), k
    assert m["falls"] == exp["falls"]
    assert m["u_reached"]["head"] == pytest.approx(exp["u_reached"]["head"], abs=2e-6)
    assert m["u_reached"]["tail"] == pytest.approx(exp["u_reached"]["tail"], abs=2e-6)


def test_metrics_of_the_synthetic_walk_equal_the_hand_computed_numbers():
    ticks = 300
    m = compute_metrics(build(synthetic_messages(ticks)), META)
    assert list(m) == CONTRACT_KEYS
    assert m["u_end"] == 2.0 and m["segments"] == 3 and m["completed"] is True
    assert m["real_time_factor"] == pytest.approx(2.99 / 3.25, abs=1e-6)
    assert set(m["per_segment"]) == {"1", "2", "3"}
    assert all(set(v) == SEGMENT_KEYS for v in m["per_segment"].values())
    assert set(m["feet"]) == FEET_KEYS
    assert_matches_expected(m, ticks)
    # the by-hand numbers themselves (S = 3): |y| = 0.01 s (1 + k mod 2), yaw = s deg, roll = 0.5 s deg
    assert m["per_segment"]["1"]["position_error_max_m"] == pytest.approx(0.02)
    assert m["per_segment"]["3"]["orientation_error_mean_deg"] == pytest.approx(3.0)
    assert m["per_segment"]["2"]["tilt_max_deg"] == pytest.approx(1.0)
    assert m["feet"]["cp_landing_error_max_m"] == pytest.approx(0.012)        # 0.004 m * s, s = 3
    assert m["feet"]["stance_slip_max_m"] == pytest.approx(0.0069)            # 23 ticks * 0.0001 m * 3


def test_interleaving_and_serialization_do_not_change_the_result():
    msgs = synthetic_messages(120)
    a = metrics_json(compute_metrics(build(msgs), META))
    rng = np.random.default_rng(1)
    # another interleaving of the topics (each topic's own order kept, as DDS does)
    by_topic = {}
    for t, m in msgs:
        by_topic.setdefault(t, []).append(m)
    shuffled = []
    idx = {t: 0 for t in by_topic}
    while idx:
        t = list(idx)[rng.integers(len(idx))]
        shuffled.append((t, by_topic[t][idx[t]]))
        idx[t] += 1
        if idx[t] == len(by_topic[t]):
            del idx[t]
    b = metrics_json(compute_metrics(build(shuffled, raw=True), META))
    assert a == b


def test_only_samples_on_f_count():
    """The tail starts behind u = 0 and the head ends beyond u_end: those samples are left out; a segment that
    is never on f has nulls."""
    msgs = synthetic_messages(40)         # tail x = -0.1975 + 0.005 k < 0 for every k < 40
    m = compute_metrics(build(msgs), META)
    assert {k: m["per_segment"]["3"][k] for k in BODY_KEYS} == {k: None for k in BODY_KEYS}
    assert m["per_segment"]["3"]["steps"] > 0            # its feet stepped all the same
    assert m["per_segment"]["1"]["position_error_mean_m"] == pytest.approx(0.015, abs=1e-6)
    assert m["u_reached"]["tail"] < 0


def test_control_dt_from_meta_status_or_stamps():
    s = build(synthetic_messages(60))
    assert resolve_control_dt(s, {"control_dt": 0.02}) == 0.02
    assert resolve_control_dt(s, {}) == pytest.approx(synthetic.DT)          # /bridge/status tick and sim_time
    s.status_ticks = []
    assert resolve_control_dt(s, None) == pytest.approx(synthetic.DT)        # ground-truth stamp spacing
    b = SeriesBuilder()
    b.add(names.BRIDGE_STATUS, walk_msgs.bridge_status_msg({"tick": 3, "sim_time": 0.0625, "control_dt": 5 / 240},
                                                           62_500_000))
    assert resolve_control_dt(b.build(), None) == 5 / 240                      # the bridge says it


def test_foot_events_by_hand():
    """One leg: stance (initial), swing 1-2-3, touch-down on C_2 at tick 5 with a foot 3 cm off, 1 cm slip."""
    b = SeriesBuilder()
    cps = PoseArray()
    for x in (0.0, 1.0):
        p = Pose()
        p.position.x = x
        cps.poses.append(p)
    b.add(names.PLAN_CONTACT_POINTS, cps)
    modes = [4, 1, 2, 3, 3, 4, 4, 4]
    feet_x = [0.0, 0.2, 0.5, 0.9, 1.0, 1.03, 1.035, 1.04]
    for k, (mode, x) in enumerate(zip(modes, feet_x)):
        b.add(names.frames(1), synthetic.gait_frames_msg(k, [mode, 2 if mode == 4 and k >= 5 else
                                                             (1 if mode == 4 else -1), 4, 1]))
        feet = PoseArray()
        feet.header.stamp.nanosec = k * 10_000_000
        for xx in (x, 0.0):
            p = Pose()
            p.position.x = xx
            feet.poses.append(p)
        b.add(names.GROUND_TRUTH_FEET, feet)
    s = b.build()
    ev = foot_events(s, 0.01)
    assert [(e["side"], e["tick"], e["cp"]) for e in ev.touchdowns] == [("R", 5, 2)]
    assert ev.touchdowns[0]["error_m"] == pytest.approx(0.03)
    slips = {(e["side"], e["tick"]): e["slip_m"] for e in ev.stances}
    assert slips[("R", 0)] == pytest.approx(0.0)
    assert slips[("R", 5)] == pytest.approx(0.01)
    assert slips[("L", 0)] == pytest.approx(0.0)
    m = compute_metrics(s, {"control_dt": 0.01, "segments": 1})
    assert m["feet"] == {"steps": 1, "cp_landing_error_mean_m": 0.03, "cp_landing_error_max_m": 0.03,
                         "stance_slip_max_m": 0.01, "stance_normal_max_m": 0.0,
                         "steps_on_faces": None}     # no /plan/terrain


def test_falls_and_recorder_from_status_and_meta():
    s = build(synthetic_messages(200))
    m = compute_metrics(s, dict(META, recorder={"dropped": 0, "received": 10}))
    assert m["falls"] == 1
    assert m["recorder"] == {"dropped": 0, "received": 10}
    s.falls = 0
    assert compute_metrics(s, META)["falls"] == 0
    assert "recorder" not in compute_metrics(s, META)


def test_empty_series_gives_nulls_not_errors(tmp_path):
    m = write_outputs(SeriesBuilder().build(), {"segments": 3}, str(tmp_path))
    assert list(m) == CONTRACT_KEYS
    assert m["per_segment"]["2"] == dict({k: None for k in SEGMENT_KEYS}, steps=0)
    assert m["feet"]["steps"] == 0 and m["falls"] == 0
    assert json.loads((tmp_path / "metrics.json").read_text()) == m
    assert (tmp_path / "errors.png").stat().st_size > 0 and (tmp_path / "path.png").stat().st_size > 0


def test_plots_are_written(tmp_path):
    write_outputs(build(synthetic_messages(100)), META, str(tmp_path))
    for name in ("metrics.json", "errors.png", "path.png"):
        assert (tmp_path / name).stat().st_size > 1000, name
    with open(tmp_path / "errors.png", "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"


def test_plan_markers():
    msgs = dict(synthetic_messages(1))
    ma = plan_markers(msgs[names.PLAN_CONTACT_POINTS], msgs[names.PLAN_TRAJECTORY])
    kinds = [(m.ns, m.type, m.action) for m in ma.markers]
    assert kinds[0][2] == 3                                           # DELETEALL first
    spheres = [m for m in ma.markers if m.ns == "contact_points"]
    assert len(spheres) == 1 and len(spheres[0].points) == synthetic.N_CP
    assert spheres[0].points[4].x == pytest.approx(synthetic.cp_position(5)[0])
    line = [m for m in ma.markers if m.ns == "trajectory"][0]
    assert line.type == 4 and len(line.points) == 101                 # LINE_STRIP through every sample of f
    labels = [m.text for m in ma.markers if m.ns == "contact_point_labels"]
    assert labels[:3] == ["C1", "C2", "C3"]
    assert all(m.header.frame_id == names.WORLD_FRAME for m in ma.markers)


def test_foxglove_layout_shows_the_scene_and_the_error_plots():
    import os

    from fcp_common import paths
    with open(os.path.join(paths.config_dir(), "foxglove_layout.json")) as f:
        layout = json.load(f)
    panels = layout["configById"]

    def leaves(node):
        if isinstance(node, str):
            return [node]
        return leaves(node["first"]) + leaves(node["second"])

    shown = leaves(layout["layout"])
    assert set(shown) == set(panels)
    scene = panels[next(p for p in shown if p.startswith("3D!"))]
    assert scene["followTf"] == names.WORLD_FRAME
    for t in (names.PLAN_MARKERS, names.VIEW_SCENE, names.VIEW_PLAN):
        assert scene["topics"][names.canonical(t) if not t.startswith("/") else t]["visible"], t
    assert scene["layers"]["urdf"]["topic"] == names.canonical(names.ROBOT_DESCRIPTION)
    series = [path for p in shown if p.startswith("Plot!") for path in panels[p]["paths"]]
    plotted = [path["value"] for path in series]
    fields = {names.METRICS_ERRORS_FIELDS.index(f) for f in ("position_error_m", "orientation_error_deg",
                                                               "tilt_deg")}
    assert {int(v.split("[")[1].rstrip("]")) for v in plotted} == fields
    assert all(v.split(".")[1].startswith("position[") for v in plotted)
    # any S: the head, segment 2 (S >= 3) and the tail's own topic; against sim time (header stamps)
    heads = (names.metrics_errors(1), names.metrics_errors(2), names.METRICS_TAIL_ERRORS)
    assert {v.split(".")[0] for v in plotted} == {names.canonical(t) for t in heads}
    assert {path["timestampMethod"] for path in series} == {"headerStamp"}


def test_bringup_modules_import_each_other_without_a_circle():
    """The modules of fcp_bringup form no import circle (the metrics never import the plots that draw them)."""
    import ast
    import os

    import fcp_bringup
    root = os.path.dirname(fcp_bringup.__file__)
    deps = {}
    for folder, _, files in os.walk(root):
        for f in files:
            if not f.endswith(".py"):
                continue
            rel = os.path.relpath(os.path.join(folder, f), os.path.dirname(root))[:-3].replace(os.sep, ".")
            mod = rel[:-len(".__init__")] if rel.endswith(".__init__") else rel
            pkg = mod if f == "__init__.py" else mod.rsplit(".", 1)[0]
            out = deps.setdefault(mod, set())
            for node in ast.walk(ast.parse(open(os.path.join(folder, f)).read())):
                if isinstance(node, ast.ImportFrom) and node.level:
                    base = pkg.rsplit(".", node.level - 1)[0] if node.level > 1 else pkg
                    target = f"{base}.{node.module}" if node.module else base
                    out.update({target} if node.module else {f"{base}.{a.name}" for a in node.names})
                elif isinstance(node, ast.ImportFrom) and node.module.startswith("fcp_bringup"):
                    out.add(node.module)
    state = {}

    def visit(m, path):
        if state.get(m) == "done":
            return
        assert state.get(m) != "open", "import circle: " + " -> ".join(path + [m])
        state[m] = "open"
        for d in deps.get(m, ()):
            visit(d, path + [m])
        state[m] = "done"

    for m in deps:
        visit(m, [])
    plots = deps["fcp_bringup.analysis.plots"]
    assert "fcp_bringup.analysis.geometry" in plots and "fcp_bringup.analysis.metrics" not in plots


def _one_stance_series(feet_xyz, terrain=None):
    """One leg in stance for len(feet_xyz) ticks (after a touch-down on C_1 from mode 3), its foot at feet_xyz."""
    b = SeriesBuilder()
    cps = PoseArray()
    p = Pose()
    p.position.x, p.position.y, p.position.z = feet_xyz[0]
    cps.poses.append(p)
    b.add(names.PLAN_CONTACT_POINTS, cps)
    if terrain is not None:
        b.add(names.PLAN_TERRAIN, plan_msgs.terrain_msg(terrain))
    modes = [3] + [4] * len(feet_xyz) + [1]
    xyz = [feet_xyz[0]] + list(feet_xyz) + [feet_xyz[-1]]
    for k, (mode, f) in enumerate(zip(modes, xyz)):
        b.add(names.frames(1), synthetic.gait_frames_msg(k, [mode, 1 if mode in (3, 4) else -1, 4, 1]))
        feet = PoseArray()
        feet.header.stamp.nanosec = k * 10_000_000
        for q in (f, (0.0, 0.0, 0.0)):
            pp = Pose()
            pp.position.x, pp.position.y, pp.position.z = q
            feet.poses.append(pp)
        b.add(names.GROUND_TRUTH_FEET, feet)
    return b.build()


def test_stance_slip_is_the_sliding_in_the_ground_plane_and_the_pad_is_apart():
    """Stance slip counts the foot sliding on the ground, not the pad pressed in: a foot that sinks 5 mm (the
    compliant pad taking load) and slides 2 mm along x slipped 2 mm, with 5 mm normal to the ground; on a pi/3
    face the same split holds along the face's normal (the sinking into the face, 4 mm, is not slip; sliding
    3 mm down the face is)."""
    s = _one_stance_series([(1.0, 0.2, 0.003), (1.001, 0.2, 0.0), (1.002, 0.2, -0.002)])
    m = compute_metrics(s, {"control_dt": 0.01, "segments": 1})
    assert m["feet"]["stance_slip_max_m"] == pytest.approx(0.002, abs=1e-9)
    assert m["feet"]["stance_normal_max_m"] == pytest.approx(0.005, abs=1e-9)
    t = Terrain(kind="stairs", start_x=1.0, rise=0.08, tread=0.3, steps_up=1, plateau=0.5, steps_down=1)
    a = np.radians(60.0)
    x0 = 1.0 + 0.5 * t.face_run
    n = np.array([-np.sin(a), 0.0, np.cos(a)])              # outward normal of a face rising in +x at 60 deg
    down = -np.array([np.cos(a), 0.0, np.sin(a)])           # down the face
    c0 = np.array([x0, 0.2, float(t.height(x0))]) + 0.003 * n
    feet = [tuple(c0), tuple(c0 - 0.004 * n + 0.003 * down)]
    m = compute_metrics(_one_stance_series(feet, t), {"control_dt": 0.01, "segments": 1})
    assert m["feet"]["stance_slip_max_m"] == pytest.approx(0.003, abs=1e-9)
    assert m["feet"]["stance_normal_max_m"] == pytest.approx(0.004, abs=1e-9)


def test_a_displacement_splits_along_across_and_up_at_its_nearest_point_on_f():
    """On f = the line y = -x (heading -45 deg), a step (0, -2, 1) cm from a point near f is sqrt 2 cm along f,
    sqrt 2 cm to the right of it (across: negative) and 1 cm up."""
    u = np.linspace(0.0, 2.0, 21)
    c = 1 / np.sqrt(2)
    f = Trajectory(2.0, np.stack([c * u, -c * u, np.zeros_like(u)], axis=1), np.tile([c, -c, 0.0], (len(u), 1)))
    along, across, up = along_across_up(f, [0.71, -0.69, 0.3], [0.0, -0.02, 0.01])
    assert along == pytest.approx(0.02 * c, abs=1e-12)
    assert across == pytest.approx(-0.02 * c, abs=1e-12)
    assert up == pytest.approx(0.01, abs=1e-15)
