"""Package boundaries, read from the source (ast) and each package's package.xml: a package
imports only the ROS, project and rosdep-keyed Python packages it declares; no import cycle
between the project's packages; myoe_agent's nodes/ and hardware/ do not import each other; and
what runs on a robot computer (the drivers, the robot interface) does not import torch."""

from __future__ import annotations

import ast
import xml.etree.ElementTree as ET
from functools import cache
from pathlib import Path

import pytest
from ament_index_python.packages import get_packages_with_prefixes

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGES = sorted(p.parent.name for p in SRC.glob("*/package.xml"))
PYTHON_PACKAGES = [p for p in PACKAGES if (SRC / p / p / "__init__.py").is_file()]
# Python modules whose package.xml key is a rosdep key of another name; the other third-party
# modules (torch, mujoco, rosbags, ...) have no key and are pinned in requirements.lock.
ROSDEP_KEYS = {"numpy": "python3-numpy", "yaml": "python3-yaml", "cv2": "python3-opencv",
               "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm",
               "psutil": "python3-psutil", "serial": "python3-serial",
               "dynamixel_sdk": "dynamixel_sdk"}
RUNTIME_TAGS = ("depend", "exec_depend")
# What a robot computer installs: it must run without torch (issue 17).
NO_TORCH = ("myoe_px100_driver", "myoe_7bot_driver", "myoe_robot_interface")
def declared(package: str) -> set[str]:
    root = ET.parse(SRC / package / "package.xml").getroot()
    return {e.text.strip() for tag in RUNTIME_TAGS for e in root.iter(tag) if e.text}


@cache
def modules() -> dict[str, Path]:
    """Every project module by dotted name (packages by their __init__)."""
    out = {}
    for package in PYTHON_PACKAGES:
        for path in sorted((SRC / package / package).rglob("*.py")):
            parts = list(path.relative_to(SRC / package).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def package_of(module: str) -> str:
    return module.split(".")[0]


class _Imports(ast.NodeVisitor):
    """(dotted name, line, eager) of each import; eager: run when the module is imported, i.e.
    outside function bodies and `if TYPE_CHECKING:` blocks. `from m import n` gives m and m.n."""

    def __init__(self, module: str, is_package: bool) -> None:
        self.base = module.split(".") if is_package else module.split(".")[:-1]
        self.found: list[tuple[str, int, bool]] = []
        self.type_only: set[int] = set()  # lines of imports under `if TYPE_CHECKING:`
        self.depth = 0
        self.typing = False

    def visit_FunctionDef(self, node: ast.AST) -> None:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_If(self, node: ast.If) -> None:
        if "TYPE_CHECKING" in ast.unparse(node.test):
            self.depth += 1
            self.typing = True
            self.generic_visit(node)
            self.typing = False
            self.depth -= 1
        else:
            self.generic_visit(node)

    def visit_Import(self, node: ast.Import) -> None:
        if self.typing:
            self.type_only.add(node.lineno)
        for alias in node.names:
            self.found.append((alias.name, node.lineno, self.depth == 0))

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if self.typing:
            self.type_only.add(node.lineno)
        if node.level:
            stem = self.base[:len(self.base) - node.level + 1]
            base = ".".join(stem + ([node.module] if node.module else []))
        else:
            base = node.module or ""
        self.found.append((base, node.lineno, self.depth == 0))
        for alias in node.names:
            self.found.append((f"{base}.{alias.name}", node.lineno, self.depth == 0))


@cache
def _visited(module: str) -> _Imports:
    path = modules()[module]
    visitor = _Imports(module, path.name == "__init__.py")
    visitor.visit(ast.parse(path.read_text(), str(path)))
    return visitor


def imports(module: str) -> tuple[tuple[str, int, bool], ...]:
    return tuple(_visited(module).found)


def runtime_imports(module: str) -> list[str]:
    """The names `module` imports when it runs, eagerly or inside a function: all but those
    under `if TYPE_CHECKING:`, which never run."""
    type_only = _visited(module).type_only
    return [name for name, line, _ in imports(module) if line not in type_only]


def package_modules(package: str) -> list[str]:
    return [m for m in modules() if package_of(m) == package]


@cache
def checked_names() -> frozenset[str]:
    """Top-level names a package.xml must declare when imported: ROS packages (the ament
    index, which holds the project's too), the project's packages, rosdep-keyed modules."""
    return frozenset(get_packages_with_prefixes()) | set(PACKAGES) | set(ROSDEP_KEYS)


def undeclared_imports(package: str) -> list[str]:
    deps, out = declared(package), []
    for module in package_modules(package):
        for name, line, _ in imports(module):
            top = package_of(name)
            key = ROSDEP_KEYS.get(top, top)
            if top and top != package and top in checked_names() and key not in deps:
                out.append(f"{modules()[module].relative_to(SRC)}:{line} imports {name} "
                           f"({key} is not in {package}/package.xml)")
    return sorted(set(out))


def project_edges() -> dict[str, set[str]]:
    """Package -> the project packages it imports or declares."""
    edges = {p: declared(p) & set(PACKAGES) - {p} for p in PACKAGES}
    for module in modules():
        for name, _, _ in imports(module):
            if package_of(name) in PACKAGES and package_of(name) != package_of(module):
                edges[package_of(module)].add(package_of(name))
    return edges


def find_cycle(edges: dict[str, set[str]]) -> list[str]:
    """One cycle of the graph as a path [a, b, ..., a], or [] when there is none."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str]:
        state[node] = 1
        path.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        state[node] = 2
        path.pop()
        return []

    for node in sorted(edges):
        if node not in state and (cycle := visit(node)):
            return cycle
    return []


def eager_closure(start: list[str]) -> set[str]:
    """The project modules that importing `start` runs (their packages' __init__ included)."""
    seen: set[str] = set()
    todo = list(start)
    while todo:
        module = todo.pop()
        parts = module.split(".")
        for i in range(1, len(parts) + 1):
            name = ".".join(parts[:i])
            if name in modules() and name not in seen:
                seen.add(name)
                todo.extend(n for n, _, eager in imports(name) if eager and n in modules())
    return seen


@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_every_imported_package_is_declared_in_package_xml(package):
    assert undeclared_imports(package) == []


def test_no_import_cycle_between_the_projects_packages():
    assert find_cycle(project_edges()) == []


def module_edges() -> dict[str, set[str]]:
    """Module -> the project modules it imports, eagerly or inside a function (a deferred
    import still ties the two into one unit: neither can be read, changed or moved alone);
    imports for type annotations only do not count."""
    return {module: {as_module(name) for name in runtime_imports(module)
                     if as_module(name) in modules() and as_module(name) != module}
            for module in modules()}


def test_no_import_cycle_between_modules():
    assert find_cycle(module_edges()) == []


def as_module(name: str) -> str:
    """The project module an imported name is or lies in (`a.b.Class` -> `a.b`)."""
    parts = name.split(".")
    while len(parts) > 1 and ".".join(parts) not in modules():
        parts.pop()
    return ".".join(parts)


def test_node_helpers_and_hardware_import_one_way():
    """The hardware base builds on the node helpers (qos, params, spin, run_node) and never the
    other way round, so the two cannot form a cycle (they did as myoe_agent's nodes/ and
    hardware/ before myoe_robot_interface); and myoe_agent holds no hardware/ any more."""
    hardware = "myoe_robot_interface.hardware"
    found = {(module, name) for module in package_modules("myoe_robot_interface")
             if not (module == hardware or module.startswith(hardware + "."))
             for name, _, _ in imports(module)
             if name == hardware or name.startswith(hardware + ".")}
    assert found == set()
    assert not list((SRC / "myoe_agent" / "myoe_agent" / "hardware").glob("*.py"))


@pytest.mark.parametrize("package", [p for p in NO_TORCH if p in PYTHON_PACKAGES])
def test_robot_side_packages_do_not_import_torch(package):
    direct = [f"{m}:{line}" for m in package_modules(package)
              for name, line, _ in imports(m) if package_of(name) == "torch"]
    assert direct == []
    reached = sorted({m for m in eager_closure(package_modules(package))
                      for name, _, eager in imports(m) if eager and package_of(name) == "torch"})
    assert reached == [], f"importing {package} imports torch in {reached[:5]}"


def test_the_checks_see_what_they_look_for():
    """The scanner on known facts of this tree, so a broken scanner cannot pass the checks."""
    assert "myoe_agent.core.runtime.agent" in modules()
    assert any(package_of(n) == "torch"
               for n, _, eager in imports("myoe_agent.core.runtime.agent") if eager)
    assert "rclpy" in checked_names() and "myoe_msgs" in checked_names()
    assert {"myoe_agent", "myoe_sim_bridge"} <= project_edges()["myoe_lab"]
    assert {"myoe_agent", "myoe_agent.core", "myoe_agent.core.conf.presets"} <= eager_closure(
        ["myoe_agent.core.runtime.agent"])  # the packages' __init__ and what config.py imports
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) == []
    assert "myoe_lab.run_record" in module_edges()["myoe_lab.in_process_run"]
    checks, config = "myoe_agent.core.conf.config_checks", "myoe_agent.core.conf.config"
    assert config not in module_edges()[checks]  # an import for annotations only
    assert config in {as_module(n) for n, _, _ in imports(checks)}


# myoe_agent.core's sub-packages, bottom floor first: a module imports only its own floor and
# those below (annotations aside), and no module lies in core/ itself.
CORE_FLOORS = ("conf", "data", "model", "replay", "runtime", "loops")


def core_floor(module: str) -> str | None:
    parts = module.split(".")
    return parts[2] if parts[:2] == ["myoe_agent", "core"] and len(parts) > 2 else None


def test_cores_floors_import_only_downward():
    core = [m for m in modules() if core_floor(m) is not None]
    assert {core_floor(m) for m in core} == set(CORE_FLOORS)  # every module on a floor
    up = sorted(f"{m} imports {dep}" for m in core for dep in module_edges()[m]
                if core_floor(dep) is not None
                and CORE_FLOORS.index(core_floor(dep)) > CORE_FLOORS.index(core_floor(m)))
    assert up == []
    assert "myoe_agent.core.model.qmop_ssm" in core  # the check sees the tree


MAX_LINES = 400  # a module longer than this holds more than one idea (issue 32)


def test_no_source_file_is_over_400_lines():
    long = {str(path.relative_to(SRC)): n for path in SRC.rglob("*.py")
            if (n := len(path.read_text().splitlines())) > MAX_LINES}
    assert long == {}
