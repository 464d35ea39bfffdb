"""Shared fixtures. ROS tests isolate themselves on their own DDS domain, localhost only."""

import os
import random

import pytest


@pytest.fixture(scope="session")
def ros_domain_id() -> int:
    """A ROS_DOMAIN_ID for this test session, set in os.environ for in-process and child nodes.

    Chosen at random in 100..199 (seeded by the pid) so parallel test runs on one machine do
    not cross-talk; discovery is restricted to this host.
    """
    domain = random.Random(os.getpid()).randint(100, 199)
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return domain
