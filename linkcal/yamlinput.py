"""YAML read from outside: safe tags only, no anchors or aliases, bounded size and depth.

Every YAML file linkcal reads (chain files, ``recording.yaml``, campaign
configurations, batch specs) is a small hand-written document that needs no
anchors or aliases; refusing them removes the "billion laughs" alias bomb,
which expands a few hundred bytes into gigabytes. Size and nesting depth are
bounded for the same reason (deep nesting also exhausts Python's recursion).
Errors are :class:`~linkcal.errors.InputError` s of one line naming file,
line and column.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import yaml

from linkcal.errors import InputError
from linkcal.files import file_kind

__all__ = ["StrictLoader", "MAX_YAML_BYTES", "MAX_YAML_DEPTH", "read_bytes", "read_text", "load_yaml", "yaml_error"]

#: largest YAML document read, bytes (the largest shipped chain file is a few kB)
MAX_YAML_BYTES = 4_000_000
#: deepest nesting of mappings and lists (chain files nest 4 levels)
MAX_YAML_DEPTH = 40


class StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses anchors, aliases and nesting beyond :data:`MAX_YAML_DEPTH`."""

    _depth = 0

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise yaml.composer.ComposerError(None, None, "anchors and aliases (& and *) are not allowed",
                                              event.start_mark)
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            self._depth += 1
            if self._depth > MAX_YAML_DEPTH:
                raise yaml.composer.ComposerError(None, None, f"nested deeper than {MAX_YAML_DEPTH} levels",
                                                  event.start_mark)
            try:
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1
        return super().compose_node(parent, index)


#: longest number read (Python refuses to convert integers of more than 4300 digits)
MAX_NUMBER_CHARACTERS = 100


def _construct_bounded_number(loader, node):
    if len(node.value) > MAX_NUMBER_CHARACTERS:
        raise yaml.constructor.ConstructorError(
            None, None, f"a number of {len(node.value)} characters is too long (at most {MAX_NUMBER_CHARACTERS})",
            node.start_mark)
    constructor = (yaml.SafeLoader.construct_yaml_int if node.tag.endswith(":int")
                   else yaml.SafeLoader.construct_yaml_float)
    return constructor(loader, node)


StrictLoader.add_constructor("tag:yaml.org,2002:int", _construct_bounded_number)
StrictLoader.add_constructor("tag:yaml.org,2002:float", _construct_bounded_number)


def read_bytes(path, what: str = "file", max_bytes: int = MAX_YAML_BYTES, lift: str = "") -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes`` of them; one-line :class:`InputError`
    otherwise.

    A folder, device, FIFO or socket is refused before it is opened (``/dev/zero`` never ends, a FIFO
    without a writer never answers); ``lift`` says how to raise the size limit, where one can.
    """
    path = Path(path)
    source = str(path)
    try:
        mode = os.stat(path).st_mode
        if stat.S_ISDIR(mode):
            raise InputError(f"is a folder, expected a {what}", source)
        if not stat.S_ISREG(mode):
            raise InputError(f"is {file_kind(mode)}, expected a {what}: linkcal reads regular files only", source)
        with open(path, "rb") as stream:
            data = stream.read(max_bytes + 1)
    except OSError as exc:
        raise InputError(f"cannot read {what}: {exc.strerror or exc}", source) from None
    if len(data) > max_bytes:
        raise InputError(f"{what} larger than the limit of {max_bytes} bytes{lift}", source)
    return data


def read_text(path, what: str = "file", max_bytes: int = MAX_YAML_BYTES) -> str:
    """The UTF-8 text of ``path`` (a byte-order mark is dropped); one-line :class:`InputError` otherwise.

    Names the line and column of the first byte that is not UTF-8, and refuses
    files larger than ``max_bytes`` or that are not regular files (:func:`read_bytes`).
    """
    source = str(path)
    data = read_bytes(path, what, max_bytes)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line_start = data.rfind(b"\n", 0, exc.start) + 1
        column = len(data[line_start:exc.start].decode("utf-8", errors="replace")) + 1
        raise InputError(f"byte 0x{data[exc.start]:02x} is not UTF-8 text; save the file as UTF-8", source,
                         line=data.count(b"\n", 0, exc.start) + 1, column=column) from None


def yaml_error(exc: yaml.YAMLError, source: str, text: str | None = None) -> InputError:
    """A PyYAML error as a one-line :class:`InputError` at its mark (``text`` locates a bad character)."""
    if isinstance(exc, yaml.reader.ReaderError):
        line = column = None
        if text is not None and isinstance(exc.position, int):
            line = text.count("\n", 0, exc.position) + 1
            column = exc.position - (text.rfind("\n", 0, exc.position) + 1) + 1
        character = exc.character if isinstance(exc.character, int) else ord(str(exc.character)[:1] or "?")
        return InputError(f"invalid YAML: control character #x{character:04x} is not allowed", source,
                          line, column)
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    problem = getattr(exc, "problem", None) or getattr(exc, "context", None) or str(exc)
    problem = " ".join(str(problem).split())
    return InputError(f"invalid YAML: {problem}", source, mark.line + 1 if mark else None,
                      mark.column + 1 if mark else None)


def load_yaml(text: str, source: str, loader=StrictLoader):
    """Parse one YAML document with ``loader`` (a :class:`StrictLoader` subclass)."""
    if len(text) > MAX_YAML_BYTES:
        raise InputError(f"larger than {MAX_YAML_BYTES} characters", source)
    try:
        return yaml.load(text, Loader=loader)
    except yaml.YAMLError as exc:
        raise yaml_error(exc, source, text) from None
    except RecursionError:
        raise InputError(f"nested too deeply (at most {MAX_YAML_DEPTH} levels)", source) from None
