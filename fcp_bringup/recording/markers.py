"""The plan as visualization_msgs/MarkerArray for viewers (Foxglove, RViz): what the recorder writes on
``names.PLAN_MARKERS``.

Markers, all in the ``world`` frame: one DELETEALL (so a re-published plan replaces the old one), the contact
points C_i as a sphere list (right = CPs with even index, left = odd; both the same colour, see the labels),
a text label "C<i>" above every CP, and the desired trajectory f as a line strip.
"""
from typing import Optional

from builtin_interfaces.msg import Duration as DurationMsg
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from fcp_common import names

CP_DIAMETER = 0.05         # m
LINE_WIDTH = 0.01          # m
LABEL_HEIGHT = 0.06        # m, text size
LABEL_LIFT = 0.08          # m above the CP


def _marker(ns: str, mid: int, mtype: int, header) -> Marker:
    m = Marker()
    m.header.frame_id = names.WORLD_FRAME
    if header is not None:
        m.header.stamp = header.stamp
    m.ns = ns
    m.id = mid
    m.type = mtype
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.lifetime = DurationMsg()          # forever
    m.frame_locked = False
    return m


def plan_markers(contact_points=None, trajectory=None) -> MarkerArray:
    """MarkerArray of the plan from a geometry_msgs/PoseArray of CPs and a nav_msgs/Path of f (either may be
    None)."""
    out = MarkerArray()
    clear = Marker()
    clear.header.frame_id = names.WORLD_FRAME
    clear.action = Marker.DELETEALL
    out.markers.append(clear)
    if contact_points is not None and len(contact_points.poses):
        m = _marker("contact_points", 0, Marker.SPHERE_LIST, contact_points.header)
        m.scale.x = m.scale.y = m.scale.z = CP_DIAMETER
        m.color = ColorRGBA(r=0.95, g=0.45, b=0.1, a=1.0)
        for p in contact_points.poses:
            m.points.append(Point(x=p.position.x, y=p.position.y, z=p.position.z))
        out.markers.append(m)
        for i, p in enumerate(contact_points.poses, start=1):
            t = _marker("contact_point_labels", i, Marker.TEXT_VIEW_FACING, contact_points.header)
            t.pose.position = Point(x=p.position.x, y=p.position.y, z=p.position.z + LABEL_LIFT)
            t.scale.z = LABEL_HEIGHT
            t.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=0.9)
            t.text = f"C{i}"
            out.markers.append(t)
    if trajectory is not None and len(trajectory.poses) >= 2:
        m = _marker("trajectory", 0, Marker.LINE_STRIP, trajectory.header)
        m.scale.x = LINE_WIDTH
        m.color = ColorRGBA(r=0.1, g=0.6, b=1.0, a=1.0)
        for ps in trajectory.poses:
            q = ps.pose.position
            m.points.append(Point(x=q.x, y=q.y, z=q.z))
        out.markers.append(m)
    return out


def plan_markers_from_bytes(cp_data: Optional[bytes], traj_data: Optional[bytes]) -> MarkerArray:
    """plan_markers from the serialized (CDR) plan messages."""
    from geometry_msgs.msg import PoseArray
    from nav_msgs.msg import Path
    from rclpy.serialization import deserialize_message
    cps = deserialize_message(cp_data, PoseArray) if cp_data else None
    traj = deserialize_message(traj_data, Path) if traj_data else None
    return plan_markers(cps, traj)
