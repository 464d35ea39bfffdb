"""ros2 launch aec_nodes train_head.launch.py [saccades:=lbaim] [seed:=0] [record:=true]
    [robot_state_publisher:=false] [namespace:=/robot1]

The equivalent of ``aec-launch ros_ws/graphs/train_head.yaml`` for a real ROS 2 Jazzy install
(colcon-built ``ros_ws``): the simulated head, the four aec nodes and the recorder, with the
parameters of ``share/aec_nodes/params/train_head.yaml``, use_sim_time included (true for the
recorder, the one node that reads a clock). Launch arguments override the saccade policy, the
seed of every node and whether to record; ``namespace`` puts every node (and so every topic
but ``/clock`` and ``/tf``) under it, as ``aec-launch --namespace`` does.

TF: by default the head publishes ``robot_description``, ``/tf_static`` and ``/tf`` itself
(from ``share/sim_head/urdf/icub_head.urdf``). With ``robot_state_publisher:=true``,
robot_state_publisher does, from the same URDF and ``head/joint_states`` (the URDF's joint
names), and the head's ``publish_tf`` is off, so each topic has one publisher.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import IfElseSubstitution, LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description() -> LaunchDescription:
    params = str(Path(get_package_share_directory("aec_nodes")) / "params" / "train_head.yaml")
    urdf = Path(get_package_share_directory("sim_head")) / "urdf" / "icub_head.urdf"
    seed = ParameterValue(LaunchConfiguration("seed"), value_type=int)
    with_rsp = LaunchConfiguration("robot_state_publisher")
    namespace = LaunchConfiguration("namespace")

    def node(package: str, executable: str, name: str, **extra) -> Node:
        # use_sim_time per node from the params file (only the recorder reads a clock)
        return Node(
            package=package, executable=executable, name=name, output="screen",
            namespace=namespace, parameters=[params, extra], **({} if name != "recorder" else {
                "condition": IfCondition(LaunchConfiguration("record"))}),
        )  # fmt: skip

    return LaunchDescription(
        [
            DeclareLaunchArgument("saccades", default_value="lbaim",
                                  description="random | itti | aim | gbaim | lbaim"),
            DeclareLaunchArgument("seed", default_value="0", description="seed of every node"),
            DeclareLaunchArgument("record", default_value="true", description="run the recorder"),
            DeclareLaunchArgument("robot_state_publisher", default_value="false",
                                  description="TF from robot_state_publisher instead of the head"),
            DeclareLaunchArgument("namespace", default_value="",
                                  description="ROS namespace of every node, e.g. /robot1"),
            node("aec_nodes", "recorder", "recorder"),
            node("aec_nodes", "encoder", "encoder", seed=seed),
            node("aec_nodes", "saliency", "saliency", kind=LaunchConfiguration("saccades")),
            node("aec_nodes", "vergence_policy", "vergence_policy", seed=seed),
            node("aec_nodes", "saccade_scheduler", "saccade_scheduler", seed=seed),
            # frame 0 waits for the recorder only when there is one (params: start_after_node)
            node("sim_head", "sim_head_node", "sim_head", seed=seed, start_after_node=IfElseSubstitution(
                LaunchConfiguration("record"), if_value="recorder", else_value=""),
                publish_tf=ParameterValue(IfElseSubstitution(with_rsp, if_value="false", else_value="true"),
                                          value_type=bool)),
            # stamps /tf with the joint states' (sim) stamps; its clock only stamps /tf_static
            Node(package="robot_state_publisher", executable="robot_state_publisher",
                 name="robot_state_publisher", output="screen", condition=IfCondition(with_rsp),
                 namespace=namespace,
                 parameters=[{"robot_description": urdf.read_text(), "use_sim_time": True}],
                 remappings=[("joint_states", "head/joint_states")]),
        ]
    )
