"""Imports flow one way: env core -> sensors -> tasks -> teleop -> demos -> study, and the policy
package over all of them; nothing in `vihateleop_envs` imports the policy package."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LAYERS = {
    "": 0, "errors": 0, "extras": 0, "files": 0, "stats": 0, "distributed": 0, "rotations": 0,
    "assets": 1, "scene": 1, "robot": 1, "kinematics": 1, "rendering": 1, "contacts": 1, "grasping": 1,
    "sensors": 2,
    "env": 3, "episode": 3, "tasks": 3,
    "teleop": 4,
    "demos": 5,
    "study": 6,
    "showcase": 7,
}  # fmt: skip
"""Layer of each part of vihateleop_envs (its first dotted name after the package)."""
REGISTRATION = ("vihateleop_envs.__init__", "vihateleop_envs.tasks")
"""The one allowed exception: importing the package registers its tasks with Gymnasium."""


def _imports(path: Path) -> list[tuple[str, int]]:
    """(imported vihateleop module, line) for every import in a file, function bodies included."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names if alias.name.startswith("vihateleop")]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0 and node.module.startswith("vihateleop"):
            found.append((node.module, node.lineno))
    return found


def _layer(module: str) -> int:
    parts = module.split(".")
    return LAYERS[parts[1] if len(parts) > 1 else ""]


def test_the_env_package_never_imports_upwards_or_the_policy():
    problems = []
    for path in sorted((REPO / "vihateleop_envs").rglob("*.py")):
        own = ".".join(path.relative_to(REPO).with_suffix("").parts)
        for module, line in _imports(path):
            where = f"{path.relative_to(REPO)}:{line} imports {module}"
            if module.startswith("vihateleop_policy"):
                problems.append(f"{where}: the envs never depend on the policy")
            elif _layer(module) > _layer(own.replace(".__init__", "")) and (own, module) != REGISTRATION:
                problems.append(f"{where}: upward (layer {_layer(own)} -> {_layer(module)})")
    assert not problems, "\n".join(problems)


def test_every_part_of_the_env_package_has_a_layer():
    parts = {p.stem if p.is_file() else p.name for p in (REPO / "vihateleop_envs").iterdir() if p.suffix == ".py" or (p.is_dir() and (p / "__init__.py").exists())}
    assert parts - {"__init__"} <= set(LAYERS), sorted(parts - set(LAYERS))


def test_packages_and_tests_never_import_the_root_scripts():
    for package in ("vihateleop_envs", "vihateleop_policy", "tests", "benchmarks"):
        for path in (REPO / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module] if isinstance(node, ast.ImportFrom) else []
                assert not {"evaluate", "train", "pipeline"} & set(filter(None, names)), f"{path} imports a root script"
