"""The layout is the architecture: the core never imports the thesis's material, the book or the CLI."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import linkcal

PACKAGE = Path(linkcal.__file__).parent
CORE = ("kinematics", "identification", "measurement", "selection", "calibration")
OUTSIDE_CORE = ("linkcal.thesis", "linkcal.book", "linkcal.cli")


def core_modules() -> list[Path]:
    # the top-level modules (errors, files, YAML input) are core utilities every package shares
    files = sorted(p for p in PACKAGE.glob("*.py") if p.name != "__init__.py")
    for package in CORE:
        files += sorted((PACKAGE / package).glob("*.py"))
    return files


def imported_names(path: Path) -> set[str]:
    """Every module an ``import`` or ``from ... import`` anywhere in the file names, functions included."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                raise AssertionError(f"{path}: relative import (use absolute imports)")
            names.add(node.module or "")
            names |= {f"{node.module}.{alias.name}" for alias in node.names}
    return names


@pytest.mark.parametrize("path", core_modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_a_core_module_imports_nothing_outside_the_core(path):
    outside = sorted(n for n in imported_names(path) if n.startswith(OUTSIDE_CORE) or n == "linkcal.cli")
    assert outside == []


def test_importing_the_whole_core_loads_no_thesis_book_or_cli_module():
    modules = [".".join(p.relative_to(PACKAGE.parent).with_suffix("").parts) for p in core_modules()]
    code = ("import sys\n" + "".join(f"import {m}\n" for m in modules)
            + "print('\\n'.join(sorted(m for m in sys.modules if m.startswith(('linkcal.thesis', 'linkcal.book', "
              "'linkcal.cli')))))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert loaded == []


def test_calibrating_a_chain_file_loads_no_thesis_module_and_no_sympy(tmp_path):
    """``linkcal calibrate --chain`` as a whole process: the command line builds only its own subcommand."""
    from linkcal.kinematics.chainfile import load_chain
    from linkcal.measurement.poses import PoseSet, write_poses

    chain_file = PACKAGE.parent / "data" / "models" / "textbook" / "positioner_2r.yaml"
    chain = load_chain(chain_file)
    q = chain.random_configurations(np.random.default_rng(3), 30)
    table = write_poses(tmp_path / "poses.csv", PoseSet(q, chain.forward(q), tuple(chain.joints)), chain)
    code = ("import runpy, sys\n"
            f"sys.argv = ['linkcal', 'calibrate', '--chain', {str(chain_file)!r}, '--poses', {str(table)!r}, "
            "'--held', 'auto', '--json']\n"
            "try:\n    runpy.run_module('linkcal.cli', run_name='__main__')\n"
            "except SystemExit as end:\n    assert end.code == 0, end.code\n"
            "print('\\n'.join(sorted(m for m in sys.modules if m.startswith(('linkcal', 'sympy')))), file=sys.stderr)")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = run.stderr.split()
    assert "linkcal.calibration.fit" in loaded  # the command ran
    assert [m for m in loaded if m.startswith(("linkcal.thesis", "linkcal.book", "sympy"))] == []
    assert [m for m in loaded if m.startswith("linkcal.cli.")] == ["linkcal.cli.args", "linkcal.cli.calibrate",
                                                                   "linkcal.cli.commands"]


def test_every_public_name_resolves_to_a_core_object():
    for name in linkcal.__all__:
        if name == "__version__":
            continue
        value = getattr(linkcal, name)
        assert value.__module__.startswith("linkcal.") and not value.__module__.startswith(OUTSIDE_CORE), name
