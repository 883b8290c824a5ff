"""Where the package's data (config/) lives: the source tree, or share/fcp_walker after an install."""
import os
import sys

_HERE = os.path.dirname(os.path.abspath(__file__))


PACKAGE = "fcp_walker"


def _ament_share() -> list:
    """share/fcp_walker of the ament index (AMENT_PREFIX_PATH; ament_index_python's rule, read directly so that
    this pure module imports no ROS): every prefix whose share/ament_index/resource_index/packages lists the
    package."""
    out = []
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix and os.path.isfile(os.path.join(prefix, "share", "ament_index", "resource_index", "packages",
                                                  PACKAGE)):
            out.append(os.path.join(prefix, "share", PACKAGE, "config"))
    return out


def config_dir() -> str:
    """The `config/` folder: next to the sources (editable install, clone), else the ament index's
    share/fcp_walker/config (a colcon or pip install on AMENT_PREFIX_PATH), else this interpreter's
    share/fcp_walker/config (setup.py's data_files)."""
    candidates = ([os.path.join(os.path.dirname(_HERE), "config")] + _ament_share()
                  + [os.path.join(sys.prefix, "share", PACKAGE, "config")])
    for path in candidates:
        if os.path.isfile(os.path.join(path, "robot.yaml")):
            return path
    raise FileNotFoundError("fcp_walker config/ not found in: " + ", ".join(candidates))


def robot_yaml() -> str:
    return os.path.join(config_dir(), "robot.yaml")


def scenario_yaml(name_or_path: str) -> str:
    """A scenario by name (config/scenarios/NAME.yaml) or by path."""
    if os.path.sep in name_or_path or name_or_path.endswith((".yaml", ".yml")):
        return name_or_path
    return os.path.join(config_dir(), "scenarios", name_or_path + ".yaml")


def scenario_names() -> list:
    folder = os.path.join(config_dir(), "scenarios")
    return sorted(f[:-5] for f in os.listdir(folder) if f.endswith(".yaml"))
