"""What a node process loads: our node modules keep rosidl's code generator (lark, hashlib, libcrypto) out, and
message type support still works without it (fcp_common.ros)."""
import json
import subprocess
import sys

import pytest

CODE = """
import json, sys
import {module}
import rclpy
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node("footprint_probe")
pub = node.create_publisher(JointState, "/footprint_probe", 10)
pub.publish(JointState(name=["a"], position=[1.0]))
loaded = [m for m in ("rosidl_generator_py.generate_py_impl", "rosidl_parser.parser", "lark", "hashlib")
          if sys.modules.get(m) is not None]
maps = open("/proc/self/maps").read()
print(json.dumps({{"loaded": loaded, "hashlib_so": "_hashlib" in maps, "topics": pub.topic_name}}))
"""


@pytest.mark.parametrize("module", ["fcp_segment.node", "fcp_sim_bridge.node", "fcp_planner.node",
                                    "fcp_bringup.launch.cli"])
def test_node_process_loads_no_code_generator(ros_env, module):
    out = subprocess.run([sys.executable, "-c", CODE.format(module=module)], env=ros_env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got == {"loaded": [], "hashlib_so": False, "topics": "/footprint_probe"}, got


def test_without_the_block_the_generator_is_loaded(ros_env):
    """The check above can fail: a process that does not import fcp_common.ros loads the generator."""
    code = CODE.format(module="os")
    out = subprocess.run([sys.executable, "-c", code], env=ros_env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert "lark" in got["loaded"] and got["hashlib_so"], got
