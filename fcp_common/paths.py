"""Where the package's data (config/) lives: the source tree, or share/fcp_walker after an install."""
import os
import sys

_HERE = os.path.dirname(os.path.abspath(__file__))


def config_dir() -> str:
    """The `config/` folder: next to the sources (editable install, clone) or in share/fcp_walker."""
    candidates = [
        os.path.join(os.path.dirname(_HERE), "config"),
        os.path.join(sys.prefix, "share", "fcp_walker", "config"),
    ]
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
