# What `mono3d run --config config/demo.yaml` starts and what `mono3d demo` replays through it.
#
# nodes.<name>:         the ROS node name (also the params-file key); one process per node
#   executable:         console script (depth_tta_node, occupancy_node, mocap_node)
#   params_file:        ROS params file, relative to this file's folder
#   remap:              {from: to} topic remappings (-r from:=to)
#   parameters:         {name: value} overrides on top of the params file (-p name:=value)
#   bag:                sample bag this node is fed from in `mono3d demo` (relative to the working
#                       directory); default: the top-level `bag`.  Optional bags may be missing: the
#                       demo then skips their nodes and says so; a missing required bag is an error.
#   enabled:            false = not started
#   managed:            true = the lifecycle variant (`<executable> --managed`): it waits, unconfigured,
#                       for a lifecycle manager (change_state service) to configure and activate it
# bag, optional_bags:   the demo's default bag; bags whose absence is not an error
# duration_s:           the demo replays at most this many seconds of each bag (real time)
bag: bags/drive_source
optional_bags: [bags/indoor_sit]
duration_s: 20.0
nodes:
  depth_tta_node:
    executable: depth_tta_node
    params_file: depth_tta.yaml
    remap: {image: /camera/image_raw, camera_info: /camera/camera_info}
    parameters: {use_sim_time: true}
  occupancy_node:
    executable: occupancy_node
    params_file: occupancy.yaml
    remap: {image: /camera/image_raw, camera_info: /camera/camera_info}
    parameters: {use_sim_time: true}
  mocap_node:
    executable: mocap_node
    params_file: mocap.yaml
    bag: bags/indoor_sit
    remap: {image: /camera/image_raw, camera_info: /camera/camera_info, keypoints: /camera/keypoints,
            person_mask: /camera/person_mask}
    parameters: {use_sim_time: true}
