"""Shared fixtures. ROS tests isolate themselves on their own DDS domain, localhost only."""

import os
import random
import threading
import time
from collections.abc import Iterator

import pytest

# One BLAS thread per process: tests start several node processes on a 2-core machine, and
# oversubscribed BLAS threads made them 4-10x slower (set before numpy loads its BLAS).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


@pytest.fixture(scope="session")
def ros_domain_id() -> int:
    """A ROS_DOMAIN_ID for this test run, set in os.environ for in-process and child nodes.

    Claimed in 100..199 (tried in an order seeded by the pid; held until the session ends,
    aec_nodes.tools.ros_domain) so parallel test runs, main jobs and sweeps on one machine never
    share it; discovery is restricted to this host.
    """
    from aec_nodes.tools.ros_domain import claim_domain

    domain = claim_domain(100, 199, random.Random(os.getpid()))
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return domain


@pytest.fixture
def ros(ros_domain_id: int):
    """A fresh rclpy context and single-threaded executor; its nodes are destroyed afterwards."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    context = rclpy.context.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    try:
        yield executor
    finally:
        for node in list(executor.get_nodes()):
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.shutdown(context=context)


@pytest.fixture
def spin_until():
    """``spin_until(executor, done, timeout=10.0)``: spin until ``done()`` or fail the test."""

    def spin(executor, done, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for the nodes under test")
            executor.spin_once(timeout_sec=0.02)

    return spin


@pytest.fixture
def publisher(ros_domain_id: int) -> Iterator[dict]:
    """An in-test node publishing /test/chatter (String) and /test/cam/image_raw every 20 ms."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Image
    from std_msgs.msg import String

    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("test_publisher", context=ctx)
    chatter = node.create_publisher(String, "/test/chatter", 10)
    camera = node.create_publisher(Image, "/test/cam/image_raw", 10)
    sent = {"n": 0}

    def tick() -> None:
        chatter.publish(String(data=f"message {sent['n']}"))
        image = Image(height=2, width=2, encoding="mono8", step=2, data=bytes(4))
        image.header.frame_id = str(sent["n"])  # the tick, to check decimation
        camera.publish(image)
        sent["n"] += 1

    node.create_timer(0.02, tick)
    sent["subscribers"] = chatter.get_subscription_count
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    yield sent
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    thread.join(timeout=5)
