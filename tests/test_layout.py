"""The package is laid out along the data's one-way path (docs/layout in the README): a module imports
only from its own floor or the floors below it, never back up."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "mps_opt"

# Top floor first. A module's floor is that of its longest listed prefix.
FLOORS = (
    ("mps_opt.sweep", "mps_opt.recommend", "mps_opt.__main__"),  # CLIs and orchestration
    ("mps_opt.report",),
    ("mps_opt.analysis",),
    ("mps_opt.runs",),
    ("mps_opt.study",),
    ("mps_opt.run",),  # simulate(config) and the single-run CLI
    # a resolved config needs the scene registry (scene defaults, checks): config sits on the scenes' floor
    ("mps_opt.scenes", "mps_opt.config", "mps_opt.methods", "mps_opt.budget", "mps_opt.io", "mps_opt.metrics",
     "mps_opt.analytic"),
    ("mps_opt.geometry",),  # solids, STL import, lattice walls: a pure library under the scenes, over the kernel
    ("mps_opt.kernel", "mps_opt.space", "mps_opt.data", "mps_opt"),
)


def floor_of(module: str) -> int:
    best, floor = -1, None
    for i, names in enumerate(FLOORS):
        for name in names:
            if (module == name or module.startswith(name + ".")) and len(name) > best:
                best, floor = len(name), i
    assert floor is not None, module
    return floor


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _package_of(path: Path) -> str:
    parts = path.resolve().relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts if parts[-1] == "__init__" else parts[:-1]).removesuffix(".__init__")


def _imports(path: Path) -> set[str]:
    """Every mps_opt module a file imports, at any depth (lazy imports inside functions included), relative
    imports resolved against the file's package."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = _package_of(path).split(".")
                pkg = pkg[: len(pkg) - (node.level - 1)]
                base = ".".join([*pkg, base] if base else pkg)
            names.add(base)
            names.update(f"{base}.{a.name}" for a in node.names)
    return {n for n in names if n == "mps_opt" or n.startswith("mps_opt.")}


MODULES = _modules()


def _resolve(name: str) -> str:
    """`from mps_opt.report import style` names the module mps_opt.report.style; `from x import f`, x."""
    while name not in MODULES:
        name = name.rsplit(".", 1)[0]
    return name


def test_floors_cover_every_module():
    for module in MODULES:
        floor_of(module)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_import_runs_back_up(module):
    here = floor_of(module)
    upward = sorted({t for t in map(_resolve, _imports(MODULES[module])) if floor_of(t) < here})
    assert not upward, f"{module} (floor {here}) imports from a floor above it: {upward}"


def test_the_layout_test_catches_an_upward_import(tmp_path):
    """The check itself: a study module importing the analysis layer is found."""
    bad = tmp_path / "bad.py"
    bad.write_text("from mps_opt.analysis.select import choose_optimum\n")
    assert _package_of(PACKAGE / "study" / "axes.py") == "mps_opt.study"
    upward = {t for t in map(_resolve, _imports(bad)) if floor_of(t) < floor_of("mps_opt.study.axes")}
    assert upward == {"mps_opt.analysis.select"}


def test_executor_kinds_of_the_study_schema_match_the_executor_registry():
    from mps_opt.runs.executors import EXECUTORS
    from mps_opt.study.settings import EXECUTOR_KINDS

    assert set(EXECUTOR_KINDS) == set(EXECUTORS)
