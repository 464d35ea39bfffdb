"""Launcher: graph parsing, overrides, process supervision (prefixes, stop, no orphans)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml

from aec_nodes.graph_spec import (
    GraphError,
    apply_initial_state,
    apply_overrides,
    in_namespace,
    load_graph,
    ros_params_document,
)

ROOT = Path(__file__).resolve().parents[1]

# A stand-in node: records its pid and argv, prints, then runs until SIGINT or for `life` s.
DUMMY = textwrap.dedent(
    """
    import os, signal, sys, time
    name = sys.argv[sys.argv.index("-r") + 1].split(":=")[1]
    out = os.environ["DUMMY_DIR"]
    with open(os.path.join(out, name + ".pid"), "w") as fh:
        fh.write(str(os.getpid()))
    print("hello from", name, flush=True)
    life = float(os.environ.get("LIFE_" + name, "60"))
    code = int(os.environ.get("CODE_" + name, "0"))
    signal.signal(signal.SIGINT, lambda *a: sys.exit(0))
    end = time.monotonic() + life
    while time.monotonic() < end:
        time.sleep(0.02)
    sys.exit(code)
    """
)


def _write_graph(tmp_path: Path, nodes: dict) -> Path:
    path = tmp_path / "g.yaml"
    path.write_text(yaml.safe_dump({"graph": "test", "nodes": nodes}))
    return path


@pytest.fixture()
def dummy_graph(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    (tmp_path / "dummy_node.py").write_text(DUMMY)
    monkeypatch.setenv("PYTHONPATH", f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    monkeypatch.setenv("DUMMY_DIR", str(tmp_path))
    return _write_graph(
        tmp_path,
        {"a": {"module": "dummy_node", "params": {"x": 1}}, "b": {"module": "dummy_node"}},
    )


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _launch(graph: Path, *extra: str, env: dict | None = None) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "aec_nodes.tools.launch", str(graph), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )


def _wait_pids(tmp_path: Path, names: tuple[str, ...], timeout: float = 10.0) -> dict[str, int]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        files = [tmp_path / f"{n}.pid" for n in names]
        if all(f.exists() and f.read_text() for f in files):
            return {n: int(f.read_text()) for n, f in zip(names, files)}
        time.sleep(0.05)
    raise AssertionError(f"dummy nodes {names} did not start")


def test_overrides_parse_yaml_values_and_reject_unknown_nodes(tmp_path: Path) -> None:
    graph = load_graph(_write_graph(tmp_path, {"enc": {"module": "m", "params": {"a": 1}}}))
    out = apply_overrides(graph, ["enc.a=2.5", "enc.kind=lbaim", "enc.flag=true"])
    assert out.node("enc").params == {"a": 2.5, "kind": "lbaim", "flag": True}
    assert graph.node("enc").params == {"a": 1}, "the input graph must not be modified"
    with pytest.raises(GraphError, match="'nope'"):
        apply_overrides(graph, ["nope.a=1"])
    with pytest.raises(GraphError, match="node.param=value"):
        apply_overrides(graph, ["enc-a=1"])


def test_malformed_graph_is_rejected_with_the_reason(tmp_path: Path) -> None:
    with pytest.raises(GraphError, match="'module'"):
        load_graph(_write_graph(tmp_path, {"enc": {"params": {}}}))
    with pytest.raises(GraphError, match="unknown keys"):
        load_graph(_write_graph(tmp_path, {"enc": {"module": "m", "parms": {}}}))


def test_initial_state_picks_the_newest_checkpoint_per_node(tmp_path: Path) -> None:
    graph = load_graph(_write_graph(tmp_path, {"encoder": {"module": "m"}, "x": {"module": "m"}}))
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    for frame in (100, 2000, 300):
        (ckpt / f"encoder_{frame:08d}.npz").write_bytes(b"")
    out = apply_initial_state(graph, ckpt)
    assert out.node("encoder").params["initial_state"].endswith("encoder_00002000.npz")
    assert "initial_state" not in out.node("x").params
    with pytest.raises(GraphError, match="expected a folder"):
        apply_initial_state(graph, tmp_path / "g.yaml")
    with pytest.raises(GraphError, match="no <node>_<frame>.npz"):
        apply_initial_state(load_graph(tmp_path / "g.yaml"), tmp_path)


def test_params_document_enables_sim_time_for_every_node(tmp_path: Path) -> None:
    graph = load_graph(_write_graph(tmp_path, {"a": {"module": "m", "params": {"k": 3}}}))
    assert ros_params_document(graph.nodes) == {
        "a": {"ros__parameters": {"use_sim_time": True, "k": 3}}
    }


def test_a_namespace_comes_from_the_graph_file_or_the_command_line(tmp_path: Path) -> None:
    path = tmp_path / "g.yaml"
    path.write_text(yaml.safe_dump({"graph": "t", "namespace": "/r1", "nodes": {"a": {"module": "m"}}}))
    graph = load_graph(path)
    assert graph.namespace == "/r1"
    assert in_namespace(graph, "/r2/x").namespace == "/r2/x"
    assert apply_overrides(graph, ["a.k=1"]).namespace == "/r1"  # overrides keep it
    assert load_graph(_write_graph(tmp_path, {"a": {"module": "m"}})).namespace == "/"
    for bad in ("r1", "/r1/", "/1r"):
        with pytest.raises(GraphError, match="expected an absolute ROS namespace"):
            in_namespace(graph, bad)


def test_params_document_keys_nodes_by_their_full_name_in_a_namespace(tmp_path: Path) -> None:
    """A bare ``a:`` section matches only /a (rcl), so a namespaced graph needs /r1/a."""
    graph = load_graph(_write_graph(tmp_path, {"a": {"module": "m", "params": {"k": 3}}}))
    assert list(ros_params_document(graph.nodes, "/r1")) == ["/r1/a"]


def test_params_file_sections_may_use_the_any_namespace_wildcard(tmp_path: Path) -> None:
    (tmp_path / "p.yaml").write_text(yaml.safe_dump({"/**/a": {"ros__parameters": {"k": 4}},
                                                     "/b": {"ros__parameters": {"k": 5}}}))
    path = tmp_path / "g.yaml"
    path.write_text(yaml.safe_dump({"graph": "t", "params_file": "p.yaml",
                                    "nodes": {"a": {"module": "m"}, "b": {"module": "m"}}}))
    graph = load_graph(path)
    assert graph.node("a").params == {"k": 4} and graph.node("b").params == {"k": 5}


def test_sigterm_stops_every_node_and_prefixes_output(dummy_graph: Path) -> None:
    proc = _launch(dummy_graph)
    pids = _wait_pids(dummy_graph.parent, ("a", "b"))
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    assert "[a] hello from a" in out and "[b] hello from b" in out
    assert not any(_alive(p) for p in pids.values()), "a node outlived the launcher"


def test_a_burst_of_signals_still_stops_every_node(dummy_graph: Path) -> None:
    """Hundreds of SIGINT/SIGTERM in a row stop the graph like one. (The stop flag's handler
    once took a lock, and a signal arriving inside it deadlocked the launcher in a graph test;
    this burst did not reproduce that race on the old code in 3 tries, so it guards the
    behaviour, not the race.)"""
    proc = _launch(dummy_graph)
    pids = _wait_pids(dummy_graph.parent, ("a", "b"))
    for i in range(400):
        proc.send_signal(signal.SIGTERM if i % 2 else signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert not any(_alive(p) for p in pids.values()), "a node outlived the launcher"


def test_a_dying_node_stops_the_graph_with_nonzero_exit(
    dummy_graph: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("LIFE_b", "0.5")
    # 5: no status of its own (2, refused parameters, and 3, a full disk, are passed on:
    # tests/test_bad_start.py, tests/test_disk_full.py)
    monkeypatch.setenv("CODE_b", "5")
    proc = _launch(dummy_graph)
    pids = _wait_pids(dummy_graph.parent, ("a", "b"))
    out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 1, out
    assert "b died (exit status 5)" in out
    assert not _alive(pids["a"])


def test_composed_with_no_composable_node_runs_every_node_as_a_process(dummy_graph: Path) -> None:
    graph = _write_graph(dummy_graph.parent, {
        "a": {"module": "dummy_node", "composable": False},
        "b": {"module": "dummy_node", "composable": False},
    })  # fmt: skip
    proc = _launch(graph, "--composed")
    pids = _wait_pids(dummy_graph.parent, ("a", "b"))
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    assert "started a, b" in out and "composed" not in out
    assert not any(_alive(p) for p in pids.values())


def test_killing_the_launcher_leaves_no_orphans(dummy_graph: Path) -> None:
    proc = _launch(dummy_graph)
    pids = _wait_pids(dummy_graph.parent, ("a", "b"))
    proc.kill()
    proc.communicate(timeout=10)
    deadline = time.monotonic() + 5
    while any(_alive(p) for p in pids.values()) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(p) for p in pids.values())


@pytest.mark.ros
def test_ros_parameters_reach_a_real_rclpy_node(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, ros_domain_id: int
) -> None:
    (tmp_path / "param_node.py").write_text(
        textwrap.dedent(
            """
            import rclpy
            from rclpy.node import Node
            rclpy.init()
            node = Node("default_name")
            value = node.declare_parameter("gain", 0.0).value
            sim = node.get_parameter("use_sim_time").value
            print(f"name={node.get_name()} gain={value} sim={sim}", flush=True)
            node.destroy_node()
            rclpy.shutdown()
            """
        )
    )
    monkeypatch.setenv("PYTHONPATH", f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    graph = _write_graph(tmp_path, {"probe": {"module": "param_node", "params": {"gain": 1.0}}})
    proc = _launch(graph, "--set", "probe.gain=2.5")
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert "[probe] name=probe gain=2.5 sim=True" in out


@pytest.mark.ros
def test_namespace_and_a_qos_override_reach_a_real_rclpy_node(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, ros_domain_id: int
) -> None:
    """--namespace: the node runs in /ns1, finds its parameter section, resolves the graph's
    relative names there, and a qos_overrides parameter (--set, through the params file the
    launcher writes) sets its publisher's depth."""
    (tmp_path / "ns_node.py").write_text(
        textwrap.dedent(
            """
            import rclpy
            from rclpy.node import Node
            from std_msgs.msg import String
            from aec_wire import topics
            from aec_wire.qos import FRAME_QOS, make_publisher
            rclpy.init()
            node = Node("default_name")
            gain = node.declare_parameter("gain", 0.0).value
            pub = make_publisher(node, String, topics.REWARD, FRAME_QOS)
            print(f"fqn={node.get_fully_qualified_name()} gain={gain} topic={pub.topic_name} "
                  f"depth={pub.qos_profile.depth}", flush=True)
            node.destroy_node()
            rclpy.shutdown()
            """
        )
    )
    monkeypatch.setenv("PYTHONPATH", f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    graph = _write_graph(tmp_path, {"probe": {"module": "ns_node", "params": {"gain": 1.5}}})
    proc = _launch(graph, "--namespace", "/ns1",
                   "--set", "probe.qos_overrides./ns1/aec/reward.publisher.depth=2")  # fmt: skip
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert "[probe] fqn=/ns1/probe gain=1.5 topic=/ns1/aec/reward depth=2" in out, out
    assert "in namespace /ns1" in out
    bad = _launch(graph, "--namespace", "ns1")
    out, _ = bad.communicate(timeout=30)
    assert bad.returncode == 2 and "expected an absolute ROS namespace" in out
