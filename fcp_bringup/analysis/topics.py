"""The topics a WalkSeries is built from, with their message types from the catalogue (fcp_common.ros.catalogue).

Gait topics are the /segN/frames of any segment s (names.frames(s): the gait rides on them); the others are fixed
names.
"""
import re
from typing import Optional

from fcp_common import names
from fcp_common.ros import catalogue

#: topics the metrics read besides the gait topics
METRIC_TOPICS = (names.GROUND_TRUTH_BODIES, names.GROUND_TRUTH_FEET, names.PLAN_CONTACT_POINTS,
                 names.PLAN_TRAJECTORY, names.BRIDGE_STATUS, names.CLOCK, names.REJECTED_MESSAGES,
                 names.PLAN_TERRAIN, names.PLAN_INITIAL_U, names.PLAN_SCHEDULE)

_GAIT_PREFIX, _GAIT_SUFFIX = names.frames(123456789).split("123456789")
_GAIT_RE = re.compile("^" + re.escape(_GAIT_PREFIX) + r"(\d+)" + re.escape(_GAIT_SUFFIX) + "$")
_TYPES = {t: catalogue.topic(t).type_name for t in METRIC_TOPICS}
_GAIT_TYPE = catalogue.topic(names.frames(1)).type_name


def gait_segment(topic: str) -> Optional[int]:
    """s if `topic` is names.frames(s) (which carries segment s's gait), else None."""
    m = _GAIT_RE.match(topic)
    return int(m.group(1)) if m else None


def is_metric_topic(topic: str) -> bool:
    """True for the topics a WalkSeries is built from."""
    return topic in METRIC_TOPICS or gait_segment(topic) is not None


def metric_topic_type(topic: str) -> Optional[str]:
    """The message type of a metric topic ('pkg/msg/Type'), None for other topics."""
    if topic in _TYPES:
        return _TYPES[topic]
    return _GAIT_TYPE if gait_segment(topic) is not None else None
