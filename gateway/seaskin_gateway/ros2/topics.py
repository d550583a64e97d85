"""seaskin's ROS 2 topic names: ``<root>/<vehicle>/gripper/<finger>/wrench`` … (absolute;
``root`` is ``[ros2] topic_root``, ``/seaskin`` by default; vehicle and finger names are
ROS name tokens when [ros2] is on, the config checks it)."""

from __future__ import annotations

ROOT = "/seaskin"


def wrench(vehicle: str, finger: str, root: str = ROOT) -> str:
    return f"{root}/{vehicle}/gripper/{finger}/wrench"


def wrench_filtered(vehicle: str, finger: str, root: str = ROOT) -> str:
    return f"{root}/{vehicle}/gripper/{finger}/wrench_filtered"


def taxels(vehicle: str, finger: str, root: str = ROOT) -> str:
    return f"{root}/{vehicle}/gripper/{finger}/taxels"


def depth(vehicle: str, root: str = ROOT) -> str:
    return f"{root}/{vehicle}/depth"



def summary(vehicle: str, fingers: list[str], *, mode: str = "rmw_zenoh", domain_id: int = 0,
            router: str = "", root: str = ROOT) -> str:
    """One line: where a ROS 2 user finds the wrenches (the demo prints it)."""
    where = (f"rmw_zenoh, domain {domain_id}" if mode == "rmw_zenoh"
             else "zenoh-plugin-ros2dds keys")
    names = [wrench(vehicle, f, root) for f in fingers]
    shown = names[0] + (f" … {names[-1]}" if len(names) > 1 else "")
    via = f" through the router on {router}" if router else ""
    return (f"ROS 2 ({where}): {shown} (geometry_msgs/msg/WrenchStamped) and "
            f"{depth(vehicle, root)} (sensor_msgs/msg/FluidPressure){via}; "
            "RMW_IMPLEMENTATION=rmw_zenoh_cpp, see docs/ros2.md")
