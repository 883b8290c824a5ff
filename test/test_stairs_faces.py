"""The paper's stairs scene with feet on the pi/3 faces: the planner's `cp_faces: centre` option and the
stairs_faces scenario."""
import numpy as np
import pytest
import yaml

from fcp_common.errors import ConfigError
from fcp_common.robot import load_robot
from fcp_common.scenario import load_scenario
from fcp_planner.plan import make_plan


@pytest.fixture(scope="module", params=[5, 10])
def faces_plan(request):
    robot = load_robot(segments=request.param)
    return make_plan(robot, load_scenario("stairs_faces"))


def test_the_scenario_is_the_papers_scene():
    t = load_scenario("stairs_faces").terrain
    assert t.rise >= 0.08 and t.face_angle_deg == pytest.approx(60.0)          # pi/3 faces, rise >= 8 cm
    assert all(f[2] == pytest.approx(60.0) for f in t.faces()) and len(t.faces()) == 6


def test_one_cp_on_the_centre_of_every_face(faces_plan):
    plan = faces_plan
    t = plan.scenario.terrain
    r = plan.robot.leg.foot_radius
    over = [c for c in plan.cps if t.start_x <= c[0] <= t.end_x]
    on_face = [c for c in over if t.inclined_contact(c[0], c[2], r) is not None]
    assert len(on_face) * 4 >= len(over)                                    # at least one CP in four
    for x0, x1, _ in t.faces():                                              # exactly one on each face, at its middle
        here = [c for c in on_face if x0 <= c[0] <= x1]
        assert len(here) == 1
        assert here[0][0] == pytest.approx(0.5 * (x0 + x1), abs=1e-6)
        # the foot sphere's centre rests on the face: r / cos 60 = 2 r above the face's surface point below it
        assert here[0][2] - float(t.height(here[0][0])) == pytest.approx(2 * r, abs=1e-9)
    for c in over:                                                           # the others keep off the faces
        if t.inclined_contact(c[0], c[2], r) is None:
            assert not t.on_face(c[0], r)
            assert c[2] == pytest.approx(float(t.height(c[0])) + r, abs=1e-12)
    assert np.all(np.diff(plan.cp_u) > 0)
    assert np.allclose(plan.cps[0::2, 1], 0.32) and np.allclose(plan.cps[1::2, 1], -0.32)
    # a face CP moved at most L/4 from its station
    L = plan.robot.segment_pitch
    grid = plan.u0[-1] - L / 4 + (L / 2) * np.arange(len(plan.cps))
    assert np.max(np.abs(plan.cp_u - grid)) <= L / 4 + 1e-9


def test_the_default_still_keeps_every_cp_off_the_faces(tmp_path):
    with open(load_scenario("stairs_faces").source) as f:
        data = yaml.safe_load(f)
    del data["cp_faces"]
    p = tmp_path / "stairs_avoid.yaml"
    p.write_text(yaml.safe_dump(data))
    robot = load_robot(segments=5)
    plan = make_plan(robot, load_scenario(str(p)))
    t, r = plan.scenario.terrain, robot.leg.foot_radius
    assert all(t.inclined_contact(c[0], c[2], r) is None and not t.on_face(c[0], r) for c in plan.cps)


@pytest.mark.parametrize("value, msg", [("onto", "cp_faces = 'onto': allowed avoid | centre"),
                                        (True, "cp_faces = 'True': allowed avoid | centre")])
def test_a_bad_cp_faces_is_refused_with_its_name(tmp_path, value, msg):
    with open(load_scenario("stairs_faces").source) as f:
        data = yaml.safe_load(f)
    data["cp_faces"] = value             # YAML's bare `on` is True: refused, not silently taken
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=msg):
        load_scenario(str(p))
