"""The package's layers (docs/design.md §1), read from the installed package's source: the core
imports nothing above it, the rig stands alone, and no two modules import each other round a
cycle."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import omnipolar.rig

# The imported omnipolar/: installed, or a developer's tree of links (scripts/dev_build.sh).
PACKAGE = Path(omnipolar.rig.__file__).parents[1]
CORE = (
    "omnipolar.capture",
    "omnipolar.calib",
    "omnipolar.pipeline",
    "omnipolar.cameras",
    "omnipolar.camera_record",
    "omnipolar.metrics",
    "omnipolar.files",
)  # with the bindings (omnipolar._core) and omnipolar/__init__.py
ABOVE_CORE = ("omnipolar.app", "omnipolar.rig", "omnipolar.service")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    files = [
        Path(folder) / name
        for folder, _, names in os.walk(PACKAGE, followlinks=True)
        for name in names
        if name.endswith(".py")
    ]
    return {_module_name(p): p for p in files}


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """Every omnipolar module that `name` imports, at module level or inside a function."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{anchor}.{base}" if base else anchor
            # `from omnipolar import capture` imports the module omnipolar.capture; a name that
            # is not a module comes from the package itself.
            for alias in node.names:
                module = f"{base}.{alias.name}"
                found.add(module if module in known else base)
    return {m for m in found if m.split(".")[0] == "omnipolar"} - {name}


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    known = set(modules)
    return {name: _imports(name, path, known) for name, path in modules.items()}


def _within(module: str, packages: tuple[str, ...]) -> bool:
    return any(module == p or module.startswith(p + ".") for p in packages)


def test_the_core_imports_nothing_above_it():
    graph = _graph()
    core = [m for m in graph if _within(m, CORE) or m == "omnipolar"]
    assert len(core) > 8, core  # the walk found the package
    reaching_up = {m: sorted(i for i in graph[m] if _within(i, ABOVE_CORE)) for m in core}
    assert {m: up for m, up in reaching_up.items() if up} == {}


def test_the_application_imports_the_service_only_at_the_composition_root():
    graph = _graph()
    app = [m for m in graph if _within(m, ("omnipolar.app",)) and m != "omnipolar.app.cli"]
    assert "omnipolar.app.lab" in app
    reaching_up = {
        m: sorted(i for i in graph[m] if _within(i, ("omnipolar.service",))) for m in app
    }
    assert {m: up for m, up in reaching_up.items() if up} == {}


def test_the_rig_imports_only_itself():
    graph = _graph()
    rig = [m for m in graph if _within(m, ("omnipolar.rig",))]
    outside = {m: sorted(i for i in graph[m] if not _within(i, ("omnipolar.rig",))) for m in rig}
    assert {m: o for m, o in outside.items() if o} == {}


def test_no_import_cycles():
    graph = _graph()
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    cycles = []

    def visit(module: str, path: list[str]) -> None:
        state[module] = 1
        for target in sorted(graph.get(module, ())):
            if state.get(target) == 1:
                cycles.append(path[path.index(target) :] + [target])
            elif target in graph and target not in state:
                visit(target, path + [target])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    assert cycles == []


# A machine without the camera stack: the extension and OpenCV cannot be imported at all.
_WITHOUT_CAMERA_STACK = textwrap.dedent(
    """
    import importlib.abc, sys

    class NoCameraStack(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "omnipolar._core" or name.split(".")[0] == "cv2":
                raise ImportError(f"{name} is not installed on this machine")
            return None

    sys.meta_path.insert(0, NoCameraStack())
    """
)


def test_the_rig_works_on_a_machine_without_the_camera_stack():
    script = _WITHOUT_CAMERA_STACK + textwrap.dedent(
        """
        from omnipolar.rig import GrblRig
        from omnipolar.rig.emulators import GrblEmulator

        emulator = GrblEmulator(settings={22: 1, 110: 60000.0, 113: 36000.0}).start()
        rig = GrblRig(emulator.port, axes={"x": "rail_mm", "a": "turntable_deg"})
        try:
            rig.connect()
            rig.home()
            rig.move_to(rail_mm=12.5, turntable_deg=30.0)
            print(rig.wait_idle(timeout_s=30))
        finally:
            rig.close()
            emulator.close()
        assert "omnipolar._core" not in sys.modules
        try:
            import omnipolar.capture  # noqa: F401
        except ImportError as error:
            print("capture:", error)
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "{'rail_mm': 12.5, 'turntable_deg': 30.0}" in done.stdout
    # The blocker works: the camera stack really was missing.
    assert "capture: omnipolar._core is not installed on this machine" in done.stdout
