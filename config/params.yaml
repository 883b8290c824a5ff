# fcp_walker parameters, keyed by node name (the standard ROS 2 parameters file). Every value here is the node's
# default: the file is a template that changes nothing until edited.
#
#   any node:  fcp-segment --ros-args -p segment_index:=3 -p num_segments:=10 -p use_sim_time:=true \
#                          --params-file config/params.yaml
#   a walk:    fcp-walk --segments 10 --scenario straight --out /tmp/walk --params-file config/params.yaml
#
# Keys: `/**` applies to every node, `planner`, `sim_bridge`, `seg3` to that node in the root namespace, `/**/seg3`
# to seg3 in any namespace. fcp-walk forwards to each node only the parameters it declares (a node refuses an
# unknown parameter by name), moves relative keys into --namespace, and drops (with a note) the parameters it sets
# itself: its options (--intersegment, --realtime, --model, --perception-noise), segment_index, num_segments,
# use_sim_time, control_dt, scenario and the bridge's run control (plan, start_gate, duration, wait_for_segments,
# startup_timeout). `fcp-segment --help` (fcp-planner, fcp-sim-bridge) lists every parameter with its range.
/**:
  ros__parameters:
    robot_file: ""                 # robot description YAML; "" = config/robot.yaml (planner, bridge, segments)
planner:
  ros__parameters: {}
sim_bridge:
  ros__parameters:
    solver_iterations: 100         # pybullet constraint solver iterations
    virtual_spring: true           # the anti-slip virtual spring of Sec. 4.1 on stance feet
    timeout: 10.0                  # [s, wall] a segment silent this long after its first command stops the run
seg3:
  ros__parameters:
    latency_compensation: true     # carry one-tick-old neighbour frames along the desired motion
    neighbour_timeout: 10.0        # [s, wall] wait for a neighbour's message of the previous tick
    plan_timeout: 60.0             # [s, wall] wait for the plan and the neighbours' connections
