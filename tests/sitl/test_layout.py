"""The hall's shape, checked on the source: nothing outside ``sitl/cli`` imports the CLI (at any
level, lazy imports included); the rooms never import one another nor the hall; and the hall's
module-level imports follow the data flow (configuration → world → bridges → simulation →
offline tools, datasets, evaluation → runs → API → CLI). Lazy imports inside functions may reach
further up: that is how the closed loop reaches the bridges it drives only when a camera is on."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ROOMS = ("scenes", "vision", "autopilot_stub")
# Layer of each hall sub-package: a module may import, at module level, only its own layer or lower.
LAYERS = {
    "errors": 0, "config": 1, "world": 2, "output": 2, "bridges": 3, "sim": 4,
    "datasets": 5, "offline": 5, "evaluation": 5, "runs": 6, "api": 7, "__init__": 7, "cli": 8,
}


def _imports(path: Path, module_level_only: bool) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    nodes = tree.body if module_level_only else list(ast.walk(tree))
    out: set[str] = set()
    for n in nodes:
        if isinstance(n, ast.Import):
            out |= {a.name for a in n.names}
        elif isinstance(n, ast.ImportFrom) and n.module and n.level == 0:
            out.add(n.module)
            out |= {f"{n.module}.{a.name}" for a in n.names}
    return out


def _modules(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


def _name(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")


def test_nothing_outside_the_cli_imports_it() -> None:
    offenders = []
    for package in ("sitl", *ROOMS):
        for p in _modules(package):
            if p.is_relative_to(ROOT / "sitl" / "cli"):
                continue
            bad = sorted(i for i in _imports(p, False) if i == "sitl.cli" or i.startswith("sitl.cli."))
            if bad:
                offenders.append(f"{_name(p)} imports {bad}")
    assert not offenders, offenders


@pytest.mark.parametrize("room", ROOMS)
def test_rooms_import_neither_each_other_nor_the_hall(room: str) -> None:
    others = {"sitl", *ROOMS} - {room}
    offenders = []
    for p in _modules(room):
        bad = sorted(i for i in _imports(p, False) if i.split(".")[0] in others)
        if bad:
            offenders.append(f"{_name(p)} imports {bad}")
    assert not offenders, offenders


def _layer(module: str) -> int:
    parts = module.split(".")
    key = parts[1] if len(parts) > 1 else "__init__"
    assert key in LAYERS, f"{module}: a hall sub-package with no layer in this test (add it to LAYERS)"
    return LAYERS[key]


def test_module_level_imports_follow_the_data_flow() -> None:
    offenders = []
    for p in _modules("sitl"):
        me = _name(p)
        for imp in _imports(p, True):
            if imp.startswith("sitl.") and _layer(imp) > _layer(me):
                offenders.append(f"{me} (layer {_layer(me)}) imports {imp} (layer {_layer(imp)})")
    assert not offenders, offenders


def test_no_function_below_the_cli_takes_an_argparse_namespace() -> None:
    offenders = []
    for p in _modules("sitl"):
        if p.is_relative_to(ROOT / "sitl" / "cli"):
            continue
        text = p.read_text(encoding="utf-8")
        if "argparse" in text:
            offenders.append(_name(p))
    assert not offenders, offenders


def test_the_rule_has_teeth(tmp_path: Path) -> None:
    bad = tmp_path / "m.py"
    bad.write_text("def f():\n    from sitl.cli.run import cmd_run\n")
    assert "sitl.cli.run" in _imports(bad, False) and not _imports(bad, True)
