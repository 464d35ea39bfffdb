"""ROS 2 launch files in YAML: every ``*.launch.yaml`` of the repository is read by aec-launch
into the nodes it starts, the subset of the format is read as launch reads it, and, where
``launch`` imports, launch's own parser accepts the files."""

from __future__ import annotations

import re
import subprocess
import textwrap
from pathlib import Path

import pytest
import yaml

from aec_nodes import launch_file
from aec_nodes.graph_spec import GraphError, graph_document, load_graph
from aec_nodes.launch_file import EXECUTABLES, launch_arguments, load_launch_file
from aec_nodes.tools import launch as launcher

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / "ros_ws/src/aec_nodes/launch"
PARAMS = ROOT / "ros_ws/src/aec_nodes/params/train_head.yaml"
LEARNERS = ("encoder", "saliency", "vergence_policy", "saccade_scheduler")
SEEDED = ("encoder", "vergence_policy", "saccade_scheduler")

# Each launch file of the repository, with the nodes aec-launch starts for its defaults
# (a new launch file needs its line here).
EXPECTED = {
    "train_head.launch.yaml": ("recorder", *LEARNERS, "sim_head"),
    "learners.launch.yaml": LEARNERS,
}


def _repository_launch_files() -> list[Path]:
    listed = subprocess.run(["git", "ls-files", "*.launch.yaml", "*.launch.yml"], cwd=ROOT,
                            capture_output=True, text=True, check=True).stdout.split()  # fmt: skip
    return sorted({ROOT / p for p in listed} | set(LAUNCH.glob("*.launch.yaml")))


def _params_file_section(node: str) -> dict:
    """The node's section of the params file, read independently of the launcher."""
    return yaml.safe_load(PARAMS.read_text())[f"/**/{node}"]["ros__parameters"]


def _write(tmp_path: Path, text: str, name: str = "t.launch.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_every_launch_file_is_known_and_starts_its_nodes() -> None:
    files = _repository_launch_files()
    assert {p.name for p in files} == set(EXPECTED), "a launch file without an EXPECTED entry"
    assert not list(LAUNCH.glob("*.launch.py")), "the Python launch files are gone"
    for path in files:
        graph = load_graph(path)
        assert graph.names == EXPECTED[path.name], path.name
        assert graph.namespace == "/"
        for spec in graph.nodes:
            assert (spec.module, spec.cls) in EXECUTABLES.values()
            inline = {k: v for k, v in spec.params.items() if k not in _params_file_section(spec.name)}
            # the params file's section, then the launch file's own values
            assert {**_params_file_section(spec.name), **inline} == spec.params, spec.name


def test_the_graph_links_are_the_launch_files() -> None:
    """ros_ws/graphs/*.yaml (the older command lines' paths) are links, not second copies."""
    for link in (ROOT / "ros_ws/graphs").glob("*.yaml"):
        assert link.is_symlink() and link.resolve().parent == LAUNCH, link
        assert load_graph(link) == load_graph(link.resolve())


def test_train_head_defaults_match_the_params_file_and_the_arguments() -> None:
    graph = load_graph(LAUNCH / "train_head.launch.yaml")
    head = graph.node("sim_head").params
    assert head["start_after_node"] == "recorder" and head["publish_tf"] is True
    assert graph.node("saliency").params["kind"] == "lbaim"
    assert all(graph.node(n).params["seed"] == 0 for n in (*SEEDED, "sim_head"))
    assert graph.node("recorder").params["output"] == ""  # a timestamped bag each run
    assert graph.node("recorder").params["output_prefix"] == "train_head"
    assert all(graph.node(n).params["use_sim_time"] is False for n in (*LEARNERS, "sim_head"))
    assert graph.node("recorder").params["use_sim_time"] is True


def test_train_head_arguments() -> None:
    path = LAUNCH / "train_head.launch.yaml"
    graph = load_graph(path, {"record": "false", "seed": "7", "saccades": "gbaim",
                              "namespace": "/r1"})  # fmt: skip
    assert graph.names == (*LEARNERS, "sim_head") and graph.namespace == "/r1"
    # no recorder: the head waits for nobody (the node's default), no empty-string parameter
    assert "start_after_node" not in graph.node("sim_head").params
    assert all(graph.node(n).params["seed"] == 7 for n in (*SEEDED, "sim_head"))
    assert graph.node("saliency").params["kind"] == "gbaim"
    with pytest.raises(GraphError, match="expected one of"):
        load_graph(path, {"saccades": "sideways"})
    with pytest.raises(GraphError, match="no launch argument 'sede'"):
        load_graph(path, {"sede": "1"})
    # robot_state_publisher has no wheel: aec-launch says so instead of starting half a graph
    with pytest.raises(GraphError, match="ros2 launch"):
        load_graph(path, {"robot_state_publisher": "true"})


def test_robot_state_publisher_gets_the_urdf_and_the_joint_states(monkeypatch) -> None:
    monkeypatch.setitem(EXECUTABLES, ("robot_state_publisher", "robot_state_publisher"),
                        ("robot_state_publisher", None))  # fmt: skip
    graph = load_graph(LAUNCH / "train_head.launch.yaml", {"robot_state_publisher": "true"})
    rsp = graph.node("robot_state_publisher")
    assert rsp.params["robot_description"] == (ROOT / "sim_head/urdf/icub_head.urdf").read_text()
    assert rsp.params["use_sim_time"] is True
    assert rsp.remaps == (("joint_states", "head/joint_states"),)
    assert graph.node("sim_head").params["publish_tf"] is False


def test_learners_take_use_sim_time_from_the_params_file() -> None:
    text = (LAUNCH / "learners.launch.yaml").read_text()
    assert "use_sim_time" not in [line.split("#")[0] for line in text.splitlines()][-1]
    graph = load_graph(LAUNCH / "learners.launch.yaml")
    for name in LEARNERS:
        assert graph.node(name).params["use_sim_time"] == _params_file_section(name)["use_sim_time"]
    assert {a.name for a in launch_arguments(LAUNCH / "learners.launch.yaml")} == {
        "saccades", "seed", "namespace", "params_file"}  # fmt: skip


def test_the_command_line_takes_launch_arguments_and_package_file(monkeypatch, capsys) -> None:
    started = []
    monkeypatch.setattr(launcher, "run_graph", lambda graph, composed: started.append(graph) or 0)
    assert launcher.main(["aec_nodes", "train_head.launch.yaml", "record:=false", "seed:=2",
                          "--set", "sim_head.seed=5", "--namespace", "/x"]) == 0  # fmt: skip
    (graph,) = started
    assert graph.names == (*LEARNERS, "sim_head") and graph.namespace == "/x"
    assert graph.node("encoder").params["seed"] == 2 and graph.node("sim_head").params["seed"] == 5
    assert launcher.main([str(LAUNCH / "train_head.launch.yaml"), "--show-args"]) == 0
    assert "'record':" in capsys.readouterr().out
    assert launcher.main([str(LAUNCH / "train_head.launch.yaml"), "seed=3"]) == 2
    err = capsys.readouterr().err
    assert "name:=value" in err and len(err.strip().splitlines()) == 1


def test_the_resolved_document_round_trips(tmp_path: Path) -> None:
    """What the launcher hands the composed process reads back as the same graph."""
    graph = load_graph(LAUNCH / "train_head.launch.yaml", {"namespace": "/n"})
    doc = tmp_path / "g.yaml"
    doc.write_text(yaml.safe_dump(graph_document(graph), sort_keys=False))
    assert load_graph(doc) == graph


# --- the format, as launch reads it ---------------------------------------------------------


def test_params_are_typed_as_launch_ros_types_them(tmp_path: Path) -> None:
    path = _write(tmp_path, """
        launch:
        - arg: {name: n, default: "10"}
        - let: {name: empty, value: ""}
        - node:
            pkg: aec_nodes
            exec: encoder
            name: encoder
            param:
            - {name: plain, value: "10"}
            - {name: number, value: 10}
            - {name: from_var, value: $(var n)}
            - {name: as_str, type: str, value: $(var n)}
            - {name: as_float, type: float, value: $(var n)}
            - {name: list, value: [1, 2]}
            - {name: blank, value: $(var empty)}
            - {name: quoted, value: "$(if 'false' a 'b c')"}
            - name: nested
              param:
              - {name: depth, value: 3}
        """)  # fmt: skip
    params = load_launch_file(path).node("encoder").params
    assert params == {"plain": "10", "number": 10, "from_var": 10, "as_str": "10",
                      "as_float": 10.0, "list": [1, 2], "blank": "", "quoted": "b c",
                      "nested.depth": 3}  # fmt: skip


def test_groups_scope_lets_and_includes_take_arguments(tmp_path: Path) -> None:
    _write(tmp_path, """
        launch:
        - arg: {name: who, default: nobody}
        - node: {pkg: aec_nodes, exec: saliency, name: saliency,
                 param: [{name: kind, value: $(var who)}]}
        """, "inner.launch.yaml")  # fmt: skip
    path = _write(tmp_path, """
        launch:
        - arg: {name: flag, default: "true"}
        - group:
            scoped: true
            children:
            - let: {name: k, value: inside}
        - group:
            if: $(and $(var flag) $(all $(not false) $(any 0 1 0)))
            children:
            - push-ros-namespace: {namespace: robot1}
            - include:
                file: $(dirname)/inner.launch.yaml
                arg: [{name: who, value: $(var k outside)}]
        """)  # fmt: skip
    graph = load_launch_file(path)
    assert graph.namespace == "/robot1" and graph.node("saliency").params == {"kind": "outside"}
    with pytest.raises(GraphError, match="these arguments start no node"):
        load_launch_file(path, {"flag": "false"})
    with pytest.raises(GraphError, match="true/false/1/0"):
        load_launch_file(path, {"flag": "yes"})


def test_what_aec_launch_does_not_read_is_named(tmp_path: Path) -> None:
    cases = {
        "- executable: {cmd: ls}": "does not support 'executable'",
        "- node: {pkg: aec_nodes, exec: encoder, name: e, respawn: 'true'}": "respawn",
        "- node: {pkg: aec_nodes, exec: encoder, name: e, namespace: $(nope x)}": "unknown substitution",
        "- node: {pkg: aec_nodes, exec: encoder, name: $(command 'echo e')}": "does not evaluate $(command",
        "- node: {pkg: aec_nodes, exec: encoder, name: e, namespace: $(var ns}": "unterminated",
        "- node: {pkg: aec_nodes, exec: talker, name: e}": "starts only the project's nodes",
        "- arg: {name: a}": "has no default",
        "- arg: {name: a, default: 1}": "quote it",
    }  # fmt: skip
    for action, message in cases.items():
        path = _write(tmp_path, f"launch:\n{action}\n")
        with pytest.raises(GraphError, match=re.escape(message)):
            load_launch_file(path)
    # a branch that is not taken is still checked, but not evaluated
    path = _write(tmp_path, """
        launch:
        - node: {pkg: aec_nodes, exec: encoder, name: e}
        - group:
            if: "false"
            children:
            - node: {pkg: aec_nodes, exec: encoder, name: e2, namespace: $(command 'x')}
        """)  # fmt: skip
    assert load_launch_file(path).names == ("e",)
    bad = path.read_text().replace("namespace:", "namspace:")
    with pytest.raises(GraphError, match="namspace"):
        load_launch_file(_write(tmp_path, bad))


def test_find_pkg_share_falls_back_to_the_source_packages(monkeypatch) -> None:
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    assert launch_file.find_package_share("aec_nodes") == ROOT / "ros_ws/src/aec_nodes"
    # the source tree mirrors the installed share/sim_head/urdf
    assert (launch_file.find_package_share("sim_head") / "urdf/icub_head.urdf").is_file()
    with pytest.raises(GraphError, match="no package 'nope'"):
        launch_file.find_package_share("nope")


@pytest.mark.ros
@pytest.mark.slow
def test_record_false_trains_without_a_recorder(tmp_path: Path, ros_domain_id: int) -> None:
    """``record:=false``: no recorder, and the head does not wait for one (frames flow)."""
    import os
    import signal
    import sys
    import time

    ckpt = tmp_path / "ckpt"
    log_path = tmp_path / "launch.log"
    # output to a file (a pipe nobody reads would fill and stall the launcher), in a session of
    # its own so that on a timeout the launcher and its node processes are killed together
    with log_path.open("w") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "aec_nodes.tools.launch", "aec_nodes", "train_head.launch.yaml",
             "record:=false", "--set", "sim_head.stall_timeout=1.0",
             *(f"--set={n}.checkpoint_dir={ckpt}" for n in ("encoder", "vergence_policy")),
             "--set=encoder.checkpoint_every_frames=20"],
            cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
        )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not (ckpt / "encoder_00000020.npz").exists():
            assert proc.poll() is None, f"the launcher ended early:\n{log_path.read_text()}"
            assert time.monotonic() < deadline, f"no checkpoint in 120 s:\n{log_path.read_text()}"
            time.sleep(0.2)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
            raise AssertionError(f"the launcher did not stop:\n{log_path.read_text()}") from None
    out = log_path.read_text()
    assert proc.returncode == 0, out
    started = out.split("started ", 1)[1].splitlines()[0]
    assert started == "encoder, saliency, vergence_policy, saccade_scheduler, sim_head", out
    assert not (tmp_path / "bags").exists()
