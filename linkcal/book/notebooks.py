"""Chapters as notebooks: read parameters cells, convert with jupytext, run with papermill.

The book's chapters are MyST-markdown notebooks (``book/*.md``). Golden
notebooks for nbval (``tests/golden``, made by :mod:`linkcal.book.golden`) are these chapters executed by
papermill with the small parameters of ``tests/golden/parameters.yaml``.
"""

from __future__ import annotations

import ast
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import yaml

from linkcal.errors import InputError
from linkcal.files import json_scalar, write_json_atomic

__all__ = ["ROOT", "BOOK_DIR", "GOLDEN_DIR", "ChapterParameter", "chapter_files", "read_chapter",
           "chapter_parameters", "check_parameter_values", "code_cells", "execute_chapter", "golden_parameters",
           "RESULTS_ENV", "record_result", "logging_kernel_manager"]

ROOT = Path(__file__).resolve().parents[2]
BOOK_DIR = ROOT / "book"
GOLDEN_DIR = ROOT / "tests" / "golden"
INJECTED_TAG = "injected-parameters"


@dataclass(frozen=True)
class ChapterParameter:
    """One typed default of a chapter's ``parameters`` cell."""

    name: str
    type: str
    default: object
    comment: str


def chapter_files() -> list[Path]:
    """The book's notebook chapters (MyST markdown with a jupytext header)."""
    return sorted(p for p in BOOK_DIR.glob("*.md") if "jupytext:" in p.read_text(encoding="utf-8")[:400])


def read_chapter(path):
    """A chapter as an ``nbformat`` notebook (via jupytext)."""
    import jupytext

    notebook = jupytext.read(Path(path), fmt="md:myst")
    # jupytext draws random cell ids; fixed ones keep regenerated goldens byte-stable
    for index, cell in enumerate(notebook.cells):
        cell["id"] = f"cell-{index:03d}"
    return notebook


def code_cells(notebook) -> list:
    return [cell for cell in notebook.cells if cell.cell_type == "code"]


def chapter_parameters(path) -> dict[str, ChapterParameter]:
    """The typed, commented defaults of a chapter's first code cell.

    Raises :class:`InputError` when that cell is not tagged ``parameters`` or
    holds anything but ``name: type = literal  # comment`` lines.
    """
    path = Path(path)
    cells = code_cells(read_chapter(path))
    if not cells or "parameters" not in cells[0].metadata.get("tags", []):
        raise InputError("the first code cell must be tagged 'parameters'", str(path))
    source = cells[0].source
    out = {}
    for number, line in enumerate(source.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        code, _, comment = line.partition("#")
        try:
            node = ast.parse(code.strip()).body[0]
        except (SyntaxError, IndexError):
            raise InputError(f"cannot parse parameters line {line!r}", str(path), where="parameters") from None
        if not (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.value is not None):
            raise InputError(f"parameters line {number} is not 'name: type = value  # comment'",
                             str(path), where="parameters")
        if not comment.strip():
            raise InputError(f"parameter {node.target.id!r} has no comment", str(path), where="parameters")
        out[node.target.id] = ChapterParameter(node.target.id, ast.unparse(node.annotation),
                                               ast.literal_eval(node.value), comment.strip())
    return out


_TYPES = {"int": int, "float": (int, float), "str": str, "bool": bool}


def check_parameter_values(path, values: dict, declared: dict | None = None) -> None:
    """Raise :class:`InputError` unless ``values`` are known parameters of the right types.

    ``declared`` is the chapter's :func:`chapter_parameters` when the caller has read them already.
    """
    declared = chapter_parameters(path) if declared is None else declared
    for name, value in values.items():
        if name not in declared:
            raise InputError(f"unknown parameter {name!r}; the chapter declares "
                             f"{', '.join(declared)}", str(path), where=name)
        expected = _TYPES.get(declared[name].type)
        wrong_bool = isinstance(value, bool) and declared[name].type in ("int", "float")
        if expected is not None and (not isinstance(value, expected) or wrong_bool):
            raise InputError(f"parameter {name!r} must be {declared[name].type}, got {value!r}",
                             str(path), where=name)


def execute_chapter(chapter, output, parameters: dict | None = None, cwd=None, progress: bool = False,
                    extra_cells=(), **engine_kwargs):
    """Convert ``chapter`` with jupytext and execute it with papermill into ``output``.

    ``extra_cells`` are code-cell sources appended after the chapter's last
    cell (tagged ``linkcal-extra``); ``engine_kwargs`` go to
    ``papermill.execute_notebook`` (for example ``kernel_manager_class``).
    """
    import nbformat
    import papermill

    parameters = parameters or {}
    check_parameter_values(chapter, parameters)
    notebook = read_chapter(chapter)
    for source in extra_cells:
        notebook.cells.append(nbformat.v4.new_code_cell(source, metadata={"tags": ["linkcal-extra"]}))
    notebook.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    source = output.with_suffix(".source.ipynb")
    nbformat.write(notebook, source)
    try:
        papermill.execute_notebook(
            str(source), str(output), parameters=parameters, kernel_name="python3",
            cwd=str(cwd or Path(chapter).parent), progress_bar=progress, language="python",
            **engine_kwargs,
        )
    finally:
        source.unlink(missing_ok=True)
    return output


RESULTS_ENV = "LINKCAL_RESULTS"


def record_result(name: str, value) -> None:
    """Record one named result of a chapter for ``linkcal batch``; a no-op outside a batch run.

    A batch run sets the environment variable ``LINKCAL_RESULTS`` of the
    chapter's kernel to a JSON file; each call adds or replaces ``name`` in
    it, atomically. Without the variable (the book build, nbval, a reader's
    Jupyter) nothing is written and nothing is shown, but ``name`` and
    ``value`` are still checked: ``value`` must be a number, a string, a
    bool or None (numpy scalars are unwrapped; NaN and infinities become
    None), one column of the batch's results table.
    """
    if not isinstance(name, str) or not name or name != name.strip() or "\n" in name:
        raise ValueError(f"record_result needs a non-empty one-line name, got {name!r}")
    value = json_scalar(value)
    path = os.environ.get(RESULTS_ENV)
    if not path:
        return
    path = Path(path)
    try:
        recorded = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        recorded = {}
    recorded[name] = value
    write_json_atomic(path, recorded)


_PR_SET_PDEATHSIG = 1


def _prctl():
    """Linux's ``prctl`` from the C library, or None elsewhere."""
    import ctypes

    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):  # pragma: no cover - a libc without prctl
        return None


def logging_kernel_manager(extra_env: dict, log_path, on_start=None, die_with_parent: bool = False):
    """A kernel manager class that adds ``extra_env`` to the kernel's environment and sends what the
    kernel process writes to stdout and stderr to ``log_path`` (for ``execute_chapter``'s
    ``kernel_manager_class``).

    Thread-safe, unlike changing ``os.environ`` (Dask workers run tasks in threads).
    ``on_start(pid)`` is called once the kernel process exists, before it is ready; jupyter_client
    starts it in a session of its own (its process group id is its pid), so a terminal's Ctrl-C
    never reaches it. ``die_with_parent``: Linux sends the kernel SIGKILL when the thread that
    started it ends (``PR_SET_PDEATHSIG``), so use it only from the main thread of a process that
    runs one chapter, such as a batch worker.
    """
    import signal

    from jupyter_client import AsyncKernelManager

    parent_pid = os.getpid()
    prctl = _prctl() if die_with_parent else None

    def kill_with_parent():  # runs in the kernel's process between fork and exec: nothing to import
        prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        if os.getppid() != parent_pid:  # the worker ended before the line above
            os.kill(os.getpid(), signal.SIGKILL)

    class BatchKernelManager(AsyncKernelManager):
        async def _async_pre_start_kernel(self, **kw):
            kw["env"] = {**os.environ, **(kw.get("env") or {}), **extra_env}
            self._linkcal_log = open(log_path, "ab")
            kw.setdefault("stdout", self._linkcal_log)
            kw.setdefault("stderr", self._linkcal_log)
            if prctl is not None:
                kw["preexec_fn"] = kill_with_parent
            return await super()._async_pre_start_kernel(**kw)

        async def _async_post_start_kernel(self, **kw):
            try:
                if on_start is not None:
                    on_start(self.provisioner.pid)
                await super()._async_post_start_kernel(**kw)
            finally:
                log = getattr(self, "_linkcal_log", None)
                if log is not None:
                    log.close()

    return BatchKernelManager


def golden_parameters() -> dict[str, dict]:
    """Small CI parameters per chapter stem, from ``tests/golden/parameters.yaml``."""
    path = GOLDEN_DIR / "parameters.yaml"
    return yaml.safe_load(path.read_text(encoding="utf-8")) or {}
