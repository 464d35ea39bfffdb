"""ros2 launch aec_nodes learners.launch.py [saccades:=lbaim] [seed:=0] [namespace:=/robot1]

The equivalent of ``aec-launch ros_ws/graphs/learners.yaml`` for a real ROS 2 Jazzy install:
the four aec nodes only, for a real stereo head (or any head) that publishes the README topics.
Set ``use_sim_time:=false`` when the head does not publish ``/clock``; ``namespace`` must be the
head's (its topics are then ``<namespace>/head/...``).
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description() -> LaunchDescription:
    params = str(Path(get_package_share_directory("aec_nodes")) / "params" / "train_head.yaml")
    seed = ParameterValue(LaunchConfiguration("seed"), value_type=int)
    sim_time = ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)

    def node(executable: str, **extra) -> Node:
        return Node(
            package="aec_nodes", executable=executable, name=executable, output="screen",
            namespace=LaunchConfiguration("namespace"),
            parameters=[params, {"use_sim_time": sim_time}, extra],
        )  # fmt: skip

    return LaunchDescription(
        [
            DeclareLaunchArgument("saccades", default_value="lbaim",
                                  description="random | itti | aim | gbaim | lbaim"),
            DeclareLaunchArgument("seed", default_value="0", description="seed of every node"),
            DeclareLaunchArgument("use_sim_time", default_value="true",
                                  description="false for a real head without /clock"),
            DeclareLaunchArgument("namespace", default_value="",
                                  description="ROS namespace of the head and the learners"),
            node("encoder", seed=seed),
            node("saliency", kind=LaunchConfiguration("saccades")),
            node("vergence_policy", seed=seed),
            node("saccade_scheduler", seed=seed),
        ]
    )
