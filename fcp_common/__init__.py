"""fcp_common: what every node of fcp_walker shares (no ROS import outside fcp_common.ros)."""
