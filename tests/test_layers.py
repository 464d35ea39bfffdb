"""The layer order of docs/architecture.md holds: import-linter's contracts (pyproject.toml) pass,
every module is placed in a layer, a wrong import breaks them, and the tests use benchmarks only
as command lines."""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")
PACKAGES = ("aec_nodes", "aec_wire", "sim_head")
BENCHMARKS = ("aec_nodes.bench", "aec_nodes.bench_graph", "aec_nodes.bench_learning",
              "aec_nodes.bench_saliency", "sim_head.bench")


def _config() -> dict:
    with open(ROOT / "pyproject.toml", "rb") as fh:
        return tomllib.load(fh)["tool"]["importlinter"]


def _lint(cwd: Path) -> subprocess.CompletedProcess:
    if not LINT_IMPORTS.exists():
        pytest.skip(f"import-linter not installed next to {sys.executable} (scripts/setup.sh)")
    return subprocess.run([str(LINT_IMPORTS), "--no-cache"], cwd=cwd, capture_output=True,
                          text=True, timeout=120, env={"PYTHONPATH": str(cwd), "PATH": "/usr/bin:/bin"})


def _tracked_modules(package: str) -> set[str]:
    """The modules git tracks in ``package`` (a file not yet added is not checked)."""
    listed = subprocess.run(["git", "ls-files", "--", f"{package}/*.py"], cwd=ROOT,
                            capture_output=True, text=True, check=False).stdout.split()
    if not listed:
        listed = [str(p.relative_to(ROOT)) for p in (ROOT / package).rglob("*.py")]
    out = set()
    for name in listed:
        parts = Path(name).with_suffix("").parts
        if parts[-1] in ("__init__", "__main__"):
            parts = parts[:-1]
        out.add(".".join(parts))
    return out


def test_the_import_contracts_hold():
    result = _lint(ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert re.search(r"Contracts: \d+ kept, 0 broken", result.stdout), result.stdout


def test_every_module_is_in_a_layer():
    """A module outside every layer would be unconstrained; new modules must be placed."""
    layers = next(c for c in _config()["contracts"] if c["type"] == "layers")["layers"]
    placed = {m.strip() for layer in layers for m in re.split(r"[|:]", layer)}
    for module in sorted(set().union(*(_tracked_modules(p) for p in PACKAGES))):
        owners = [p for p in placed if module == p or module.startswith(p + ".")]
        assert owners or module in PACKAGES, f"{module} is in no layer of pyproject.toml"


def test_an_upward_import_breaks_the_contracts(tmp_path):
    """The same contracts on a copy of the packages in which a core imports rclpy and the
    simulator imports the learning package."""
    for package in PACKAGES:
        shutil.copytree(ROOT / package, tmp_path / package,
                        ignore=shutil.ignore_patterns("__pycache__", "data", "urdf"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    with open(tmp_path / "aec_nodes/gassom.py", "a") as fh:
        fh.write("\nimport rclpy  # a core importing ROS\n")
    with open(tmp_path / "sim_head/scene.py", "a") as fh:
        fh.write("\nfrom aec_nodes import training  # the simulator importing upwards\n")
    result = _lint(tmp_path)
    assert result.returncode != 0, result.stdout
    assert "aec_nodes.gassom -> rclpy" in result.stdout, result.stdout
    assert "sim_head.scene -> aec_nodes.training" in result.stdout, result.stdout
    assert re.search(r"Contracts: \d+ kept, [1-9]\d* broken", result.stdout), result.stdout


def _imports(path: Path) -> list[tuple[str, list[str]]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.append((node.module, [a.name for a in node.names]))
        elif isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names]
    return out


def test_tests_use_benchmarks_only_as_command_lines():
    """A test may run a benchmark's ``main``; anything else it needs lives in the package."""
    for path in sorted((ROOT / "tests").glob("*.py")):
        for module, names in _imports(path):
            if module in BENCHMARKS:
                assert names == ["main"], f"{path.name} imports {names} from {module}"
            assert not any(f"{module}.{n}" in BENCHMARKS for n in names), (path.name, module)


def test_no_test_module_imports_another():
    """Shared test code lives in conftest.py fixtures or in tests/helpers.py, not in test modules
    (importing one re-runs its module-level set-up and collects its fixtures twice)."""
    test_modules = {p.stem for p in (ROOT / "tests").glob("test_*.py")}
    for path in sorted((ROOT / "tests").glob("*.py")):
        imported = {module.split(".")[-1] for module, _ in _imports(path)}
        assert not imported & test_modules, f"{path.name} imports {sorted(imported & test_modules)}"
