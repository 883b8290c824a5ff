"""The ROS side of fcp_common: parameters, QoS, the topic catalogue, message conversions, node main.

Importing it keeps rosidl's code generator out of the process. rosidl_generator_py's package __init__ imports
its generator (generate_py_impl, with rosidl_parser's lark grammar, hashlib and OpenSSL's libcrypto, shutil,
bz2, lzma) the first time any message's type support is loaded, although a running node uses only
import_type_support from it; the __init__ itself treats an ImportError of the generator as normal (logged at
debug level). A None entry in sys.modules is Python's way to make that import fail: ~7 MB less RSS and ~0.1 s
less start-up per process (measured: a node with a publisher, 69.7 -> 62.7 MB; README "Speed"). Generating
message code (scripts/build_tf2_msgs.py) does not import this package.
"""
import sys

sys.modules.setdefault("rosidl_generator_py.generate_py_impl", None)
