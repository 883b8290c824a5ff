"""The ROS side of fcp_common: parameters, QoS, the topic catalogue, message conversions, node main."""
