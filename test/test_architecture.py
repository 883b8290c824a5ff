"""The house rules, checked on the source: the pure core imports no ROS and no simulator, and the packages
depend on each other only as docs/DESIGN.md draws it:

    fcp_common  <-  {fcp_segment, fcp_planner, fcp_sim_bridge}  <-  fcp_bringup

(fcp_common.ros is the ROS side of fcp_common; nothing in fcp_common outside it imports ROS.)"""
import ast
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ("fcp_common", "fcp_segment", "fcp_planner", "fcp_sim_bridge", "fcp_bringup")
ROS_OR_SIM = ("rclpy", "pybullet", "rcl_interfaces", "builtin_interfaces", "geometry_msgs", "sensor_msgs",
              "std_msgs", "nav_msgs", "rosgraph_msgs", "visualization_msgs", "diagnostic_msgs", "tf2_msgs",
              "mcap", "rosbags")
# which project packages each package may import
ALLOWED = {"fcp_common": {"fcp_common"}, "fcp_segment": {"fcp_common", "fcp_segment"},
           "fcp_planner": {"fcp_common", "fcp_planner"}, "fcp_sim_bridge": {"fcp_common", "fcp_sim_bridge"},
           "fcp_bringup": set(PACKAGES)}
# the ROS shells: every other module of these packages is pure (numpy, yaml, the standard library)
SHELLS = {"fcp_segment": {"node.py"}, "fcp_planner": {"node.py"}}


def modules(package: str):
    for folder, _, files in os.walk(os.path.join(ROOT, package)):
        for f in sorted(files):
            if f.endswith(".py"):
                path = os.path.join(folder, f)
                yield os.path.relpath(path, os.path.join(ROOT, package)), path


def imported(path: str, package: str, rel: str):
    """Top-level names of every module the file imports (relative imports resolved inside the package)."""
    tree = ast.parse(open(path).read(), path)
    depth_here = rel.count(os.sep)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name.split(".")[0], node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                yield node.module.split(".")[0], node.lineno
            elif node.level - 1 > depth_here:
                yield "<outside the package>", node.lineno
            else:
                yield package, node.lineno


def pure(package: str, rel: str) -> bool:
    if package == "fcp_common":
        return not rel.startswith("ros" + os.sep)
    return rel not in SHELLS.get(package, set())


@pytest.mark.parametrize("package", PACKAGES)
def test_packages_import_only_what_the_dependency_rule_allows(package):
    bad = []
    for rel, path in modules(package):
        for name, line in imported(path, package, rel):
            if name.startswith("fcp_") and name not in ALLOWED[package]:
                bad.append(f"{package}/{rel}:{line} imports {name}")
            if name == "<outside the package>":
                bad.append(f"{package}/{rel}:{line} imports above its package")
    assert not bad, "dependency rule broken:\n" + "\n".join(bad)


@pytest.mark.parametrize("package", ["fcp_common", "fcp_segment", "fcp_planner"])
def test_the_core_imports_no_ros_and_no_simulator(package):
    bad = []
    for rel, path in modules(package):
        if not pure(package, rel):
            continue
        for name, line in imported(path, package, rel):
            if name in ROS_OR_SIM:
                bad.append(f"{package}/{rel}:{line} imports {name}")
    assert not bad, "the pure core imports ROS or the simulator:\n" + "\n".join(bad)


def test_importing_the_core_loads_no_ros_and_no_simulator():
    """What the static check says, at run time: every pure module imported, and neither rclpy nor pybullet (nor
    a message package) in sys.modules afterwards."""
    mods = []
    for package in ("fcp_common", "fcp_segment", "fcp_planner"):
        for rel, _ in modules(package):
            if pure(package, rel):
                name = rel[:-3].replace(os.sep, ".")
                mods.append(package + ("" if name == "__init__" else "." + name.removesuffix(".__init__")))
    code = ("import sys\n" + "".join(f"import {m}\n" for m in mods)
            + f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {ROS_OR_SIM!r})\nprint(' '.join(bad))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "", f"importing the core loaded {r.stdout.strip()}"
    assert "fcp_segment.controller" in mods and "fcp_common.trajectory" in mods and "fcp_planner.plan" in mods


def test_the_rule_checker_catches_a_violation(tmp_path):
    """The checker itself: a file that breaks each rule is reported."""
    f = tmp_path / "bad.py"
    f.write_text("import rclpy\nfrom fcp_sim_bridge.world import World\nfrom ..x import y\n")
    names = [n for n, _ in imported(str(f), "fcp_segment", "bad.py")]
    assert names == ["rclpy", "fcp_sim_bridge", "<outside the package>"]
    assert "fcp_sim_bridge" not in ALLOWED["fcp_segment"] and "rclpy" in ROS_OR_SIM
    assert pure("fcp_segment", "controller.py") and not pure("fcp_segment", "node.py")
    assert pure("fcp_common", "trajectory.py") and not pure("fcp_common", os.path.join("ros", "params.py"))


def project_imports(path: str):
    """(module, name, line) of every `from fcp_X... import name` in the file, function bodies included."""
    for node in ast.walk(ast.parse(open(path).read(), path)):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module.split(".")[0] in PACKAGES:
            for a in node.names:
                yield node.module, a.name, node.lineno


def _resolves(module: str, name: str) -> bool:
    import importlib
    try:
        mod = importlib.import_module(module)
    except ImportError:
        return False
    if hasattr(mod, name):
        return True
    try:
        importlib.import_module(f"{module}.{name}")
        return True
    except ImportError:
        return False


@pytest.mark.parametrize("folder", ["benchmarks", os.path.join("test", "fixtures")])
def test_every_project_name_the_tools_import_exists(folder):
    """The benchmarks and test tools import lazily (inside functions) and no test runs all of them: a name moved or
    removed in the packages must not leave a tool that fails only when a user runs it."""
    bad = []
    for f in sorted(os.listdir(os.path.join(ROOT, folder))):
        if f.endswith(".py"):
            path = os.path.join(ROOT, folder, f)
            bad += [f"{folder}/{f}:{line}: from {m} import {n}" for m, n, line in project_imports(path)
                    if not _resolves(m, n)]
    assert bad == []


def test_the_import_checker_catches_a_missing_name(tmp_path):
    f = tmp_path / "tool.py"
    f.write_text("def run():\n    from fcp_common.trajectory import NoSuchThing, Trajectory\n")
    found = [(m, n, _resolves(m, n)) for m, n, _ in project_imports(str(f))]
    assert found == [("fcp_common.trajectory", "NoSuchThing", False), ("fcp_common.trajectory", "Trajectory", True)]
