"""Start the mono3d_ros nodes on a machine with a full ROS 2 install (launch, launch_ros).

    ros2 launch mono3d_ros mono3d.launch.py
    ros2 launch mono3d_ros mono3d.launch.py nodes:=depth_tta_node image:=/front/image_raw \
        camera_info:=/front/camera_info use_sim_time:=true
    ros2 launch mono3d_ros mono3d.launch.py managed:=true   # lifecycle nodes, for a lifecycle manager

Each node gets its installed params file (share/mono3d_ros/config/<node>.yaml, the same files that
``mono3d run`` uses here) and the remappings of the launch arguments.  ``mono3d run --config
config/demo.yaml`` is the equivalent on machines without the launch package.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node

PACKAGE = "mono3d_ros"
# executable (= node name) -> its params file in share/mono3d_ros/config
NODES = {"depth_tta_node": "depth_tta.yaml", "occupancy_node": "occupancy.yaml", "mocap_node": "mocap.yaml"}
# launch argument = the node's relative input topic name -> default remapping target
INPUTS = {"image": "/camera/image_raw", "camera_info": "/camera/camera_info", "semantic": "/camera/semantic",
          "keypoints": "/camera/keypoints", "person_mask": "/camera/person_mask"}


def _nodes(context, *_args, **_kwargs):
    chosen = [n.strip() for n in LaunchConfiguration("nodes").perform(context).split(",") if n.strip()]
    unknown = [n for n in chosen if n not in NODES]
    if unknown:
        raise RuntimeError(f"unknown node(s) {unknown}; choose from {sorted(NODES)}")
    config = os.path.join(get_package_share_directory(PACKAGE), "config")
    remappings = [(name, LaunchConfiguration(name)) for name in INPUTS]
    use_sim_time = _flag(LaunchConfiguration("use_sim_time").perform(context))
    managed = _flag(LaunchConfiguration("managed").perform(context))
    action, extra = (LifecycleNode, {"namespace": "", "arguments": ["--managed"]}) if managed else (Node, {})
    return [action(package=PACKAGE, executable=name, name=name, output="screen", emulate_tty=True,
                   parameters=[os.path.join(config, NODES[name]), {"use_sim_time": use_sim_time}],
                   remappings=remappings, **extra)
            for name in chosen]


def _flag(text):
    return text.lower() in ("1", "true", "yes")


def generate_launch_description():
    arguments = [DeclareLaunchArgument("nodes", default_value=",".join(NODES),
                                       description="comma-separated nodes to start"),
                 DeclareLaunchArgument("use_sim_time", default_value="false",
                                       description="follow /clock (e.g. a bag replayed with --clock)"),
                 DeclareLaunchArgument("managed", default_value="false",
                                       description="lifecycle nodes that wait to be configured and activated")]
    arguments += [DeclareLaunchArgument(name, default_value=target, description=f"topic of the '{name}' input")
                  for name, target in INPUTS.items()]
    return LaunchDescription(arguments + [OpaqueFunction(function=_nodes)])
