"""Namespaces: two training graphs in /a and /b on one ROS domain, each learning from its own
head without seeing the other's topics; and QoS overrides by parameter.

The graphs are the training graph (head in lock-step, four aec nodes, recorder), composed, started
by ``aec-launch --namespace``, with different seeds. While they run, a probe in the root
namespace checks the ROS graph: every topic under /a has only /a's nodes as publishers and
subscribers (and the same for /b), no node of either graph uses a topic outside its namespace
but the shared /clock, /tf and /tf_static, and nothing is left at the root names (/head/...).
Then each trains to a checkpoint at ``FRAMES`` frames, and each bag holds its own graph only.
"""

from __future__ import annotations

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("sim_head.head")

from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import ReliabilityPolicy  # noqa: E402

from aec_nodes.bagio import BagReader  # noqa: E402
from aec_nodes.evaluation.streams import decode_image  # noqa: E402
from aec_wire import topics  # noqa: E402
from aec_wire.messages import stamp_to_frame  # noqa: E402
from aec_wire.qos import FRAME_QOS  # noqa: E402
from helpers import GraphRun, children  # noqa: E402

pytestmark = pytest.mark.ros

FRAMES = 200
NAMESPACES = {"/a": 1, "/b": 2}  # namespace -> seed of its graph
NODES = ("recorder", "encoder", "saliency", "vergence_policy", "saccade_scheduler", "sim_head")
SHARED = {"/clock", "/tf", "/tf_static", "/rosout", "/parameter_events"}


def _crosstalk(probe) -> list[str]:
    """Endpoints of the two graphs that cross a namespace: a node of /a on a topic outside /a
    (but the shared ones), or a topic under /a with a node of another namespace."""
    found = []
    for topic, _types in probe.get_topic_names_and_types():
        owner = next((ns for ns in NAMESPACES if topic.startswith(ns + "/")), None)
        infos = [("pub", i) for i in probe.get_publishers_info_by_topic(topic)]
        infos += [("sub", i) for i in probe.get_subscriptions_info_by_topic(topic)]
        for kind, info in infos:
            node = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
            if info.node_namespace == "/":
                if owner is not None and info.node_name != probe.get_name():
                    found.append(f"{kind} {topic} by root node {node}")
            elif info.node_namespace != owner and topic not in SHARED:
                found.append(f"{kind} {topic} by {node}")
    return found


# what rmw reports for an endpoint discovered before its node's name (a discovery race)
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"


def _wired(probe) -> bool:
    """Every node of both graphs is up with its endpoints, and every endpoint's node is known
    (discovery has settled)."""
    nodes = set(probe.get_node_names_and_namespaces())
    named = all(i.node_name != UNKNOWN_NODE
                for topic, _ in probe.get_topic_names_and_types()
                for i in (*probe.get_publishers_info_by_topic(topic),
                          *probe.get_subscriptions_info_by_topic(topic)))
    return named and all(
        {(n, ns) for n in NODES} <= nodes
        and probe.count_publishers(f"{ns}/head/command") == 2  # policy and scheduler
        and probe.count_publishers(f"{ns}/head/left/image_raw") >= 1  # the head's camera
        and probe.count_subscribers(f"{ns}/aec/fixation") >= 1  # the recorder found it
        for ns in NAMESPACES
    )


@pytest.mark.slow
def test_two_graphs_in_two_namespaces_share_a_domain_without_crosstalk(tmp_path, ros, spin_until):
    runs: dict[str, GraphRun] = {}
    try:
        for ns, seed in NAMESPACES.items():
            folder = tmp_path / ns.strip("/")
            folder.mkdir()
            runs[ns] = GraphRun(
                folder, seed, *(f"{n}.checkpoint_every_frames={FRAMES}"
                                for n in ("encoder", "vergence_policy")),
                "recorder.use_sim_time=false",  # two heads: two /clock sources on one domain
                composed=True, namespace=ns,
            )  # fmt: skip
        probe = Node("probe", context=ros.context)
        ros.add_node(probe)
        try:
            spin_until(ros, lambda: _wired(probe), timeout=90.0)
        except AssertionError:
            raise AssertionError("graphs not up:\n" + "\n".join(r.output() for r in runs.values()))
        assert _crosstalk(probe) == []
        for ns in NAMESPACES:
            assert probe.count_publishers(f"{ns}/head/left/image_raw") == 1  # its own head only
            assert {i.node_namespace for i in
                    probe.get_subscriptions_info_by_topic(f"{ns}/head/left/image_raw")} == {ns}
            services = dict(probe.get_service_names_and_types_by_node("sim_head", ns))
            clients = dict(probe.get_client_names_and_types_by_node("saccade_scheduler", ns))
            assert f"{ns}/head/randomize_scene" in services and f"{ns}/head/randomize_scene" in clients
        for root in ("/head/left/image_raw", "/head/command", "/aec/reward"):
            assert probe.count_publishers(root) == probe.count_subscribers(root) == 0
        for run in runs.values():
            run.wait_checkpoints(FRAMES, timeout=240.0)
    finally:
        codes = {ns: run.stop() for ns, run in runs.items()}
    assert codes == {ns: 0 for ns in NAMESPACES}, [r.output() for r in runs.values()]
    assert not any(children(run.tag) for run in runs.values())

    first_left = {}
    for ns, run in runs.items():
        with BagReader(run.bag) as reader:
            names = {t.name for t in reader.topics}
            assert names and all(topics.in_namespace(t, ns) for t in names), names
            assert topics.resolve(topics.REWARD, ns) in names
            lefts: dict[int, list[np.ndarray]] = {}
            for _, msg in reader.decoded([topics.resolve(topics.image_raw("left"), ns)]):
                lefts.setdefault(stamp_to_frame(msg.header.stamp), []).append(decode_image(msg))
        assert set(range(FRAMES)) <= set(lefts), ns
        # one head per namespace: a frame seen twice (a lock-step re-send) has the same pixels;
        # two heads on one topic would give two pictures per stamp
        assert all(all(np.array_equal(i, same[0]) for i in same) for same in lefts.values()), ns
        first_left[ns] = lefts[0][0]
    # the seeds differ, so the scenes do: each graph saw its own head's images
    assert not np.array_equal(first_left["/a"], first_left["/b"])


def test_a_qos_override_parameter_sets_one_subscription_and_reaches_the_middleware(ros):
    """``qos_overrides.<topic>.subscription.<policy>`` parameters change that subscription only;
    the shared profile stays as it was (rclpy writes overrides into the profile it gets)."""
    from aec_nodes.nodes.encoder_node import EncoderNode

    left, right = (topics.resolve(topics.image_raw(e)) for e in topics.EYES)
    depth, reliability = (f"qos_overrides.{left}.subscription.depth",
                          f"qos_overrides.{right}.subscription.reliability")  # fmt: skip
    encoder = EncoderNode(context=ros.context, parameter_overrides=[
        Parameter(depth, value=1), Parameter(reliability, value="best_effort")])  # fmt: skip
    ros.add_node(encoder)
    subs = {s.topic_name: s.qos_profile for s in encoder.subscriptions}
    assert subs[left].depth == 1 and subs[left].reliability == ReliabilityPolicy.RELIABLE
    assert subs[right].depth == 5 and subs[right].reliability == ReliabilityPolicy.BEST_EFFORT
    assert FRAME_QOS.depth == 5 and FRAME_QOS.reliability == ReliabilityPolicy.RELIABLE
    assert encoder.get_parameter(depth).value == 1 and encoder.describe_parameter(depth).read_only
    # the middleware has the override, as a probe sees it
    infos = encoder.get_subscriptions_info_by_topic(right)
    assert [i.qos_profile.reliability for i in infos] == [ReliabilityPolicy.BEST_EFFORT]
