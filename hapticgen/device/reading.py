"""Reading device files: regular files of bounded size, UTF-8 text, and YAML that holds plain data only.

Device files are shared and downloaded, so what reads them bounds what it reads (``docs/device-format.md``,
*Files*):

- :func:`read_text` reads a regular file only (a FIFO, a device such as ``/dev/zero``, a directory or a
  socket is refused before it is opened, and checked again on the open file), of at most
  :data:`MAX_FILE_BYTES` bytes, and decodes it as UTF-8 (a byte order mark is allowed); anything else is an
  :class:`UnreadableFile` that says what was found (``not UTF-8 text (byte 0xe9 at offset 120, line 4)``).
- :func:`load_yaml_data` reads YAML with :class:`DataLoader`: the plain JSON-like types only (strings,
  integers, floats, booleans, null, lists, mappings, and ``<<`` merge keys); an explicit tag of another type
  (``!!timestamp``, ``!!binary``, ``!!set``, ``!!omap``, ``!!python/...``, a local ``!tag``) is refused, a
  date-like plain scalar (``2001-02-30``) stays a string, a value that its tag cannot read (``!!int abc``) is
  reported, and the nesting depth and the number of values (each alias counted as the values it stands for,
  so that nested aliases cannot expand into billions of values) are bounded by :data:`MAX_YAML_DEPTH` and
  :data:`MAX_YAML_NODES`.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Callable

import yaml
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError, SafeConstructor

from ..errors import DeviceError

#: Largest device file read (YAML or URDF), in bytes: 10 MiB.
MAX_FILE_BYTES = 10 * 1024 * 1024
#: Deepest nesting of lists and mappings in a YAML device file (the built-in files nest 4 deep).
MAX_YAML_DEPTH = 50
#: Most values (scalars, lists and mappings) in a YAML device file, each alias counted as the values it stands
#: for (a built-in file holds a few hundred).
MAX_YAML_NODES = 100_000
#: Most digits of an integer literal (Python's limit on converting decimal text to an integer).
MAX_INT_DIGITS = 4300

_TAG = "tag:yaml.org,2002:"
_NONBLOCK = getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))
_BOMS = ((b"\x00\x00\xfe\xff", "UTF-32"), (b"\xff\xfe\x00\x00", "UTF-32"), (b"\xfe\xff", "UTF-16"),
         (b"\xff\xfe", "UTF-16"))


class UnreadableFile(Exception):
    """A device file that is not read: the message says why (``not a regular file (a FIFO (named pipe))``)."""


def _check_regular(mode: int) -> None:
    """Raise :class:`UnreadableFile` unless ``mode`` (``st_mode``) is a regular file's, naming what it is."""
    if not stat.S_ISREG(mode):
        kind = next((name for test, name in _KINDS if test(mode)), "not a regular file")
        raise UnreadableFile(f"not a regular file ({kind}); a device file must be a regular file")


def _too_large(size: int | None) -> UnreadableFile:
    """The refusal of a file over :data:`MAX_FILE_BYTES` (``size``: its size, if known)."""
    found = f"{size} bytes" if size is not None else "it holds more"
    return UnreadableFile(f"larger than the limit of {MAX_FILE_BYTES} bytes (10 MiB) for a device file: {found}")


def read_text(path: str | os.PathLike) -> str:
    """The text of a device file: a regular file of at most :data:`MAX_FILE_BYTES` bytes, in UTF-8.

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    str
        Its text, decoded as UTF-8 (a leading byte order mark removed).

    Raises
    ------
    UnreadableFile
        The name holds a NUL character, the file cannot be opened (the system's reason), is not a regular file
        (refused before it is opened, so that a FIFO cannot block and ``/dev/zero`` cannot fill the memory), is
        larger than the limit, or is not UTF-8 text (the first offending byte, its offset and line).
    """
    name = os.fspath(path)
    if "\0" in (name if isinstance(name, str) else name.decode("latin-1")):
        raise UnreadableFile("the file name contains a NUL character")
    try:
        _check_regular(os.stat(name).st_mode)
        fd = os.open(name, os.O_RDONLY | _NONBLOCK)     # a FIFO swapped in after the check opens without waiting
    except OSError as exc:
        raise UnreadableFile(exc.strerror or str(exc)) from None
    with os.fdopen(fd, "rb") as fh:
        info = os.fstat(fh.fileno())
        _check_regular(info.st_mode)
        if info.st_size > MAX_FILE_BYTES:
            raise _too_large(info.st_size)
        data = fh.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        raise _too_large(None)
    return decode_text(data)


def decode_text(data: bytes) -> str:
    """``data`` decoded as UTF-8 (a leading byte order mark removed), or :class:`UnreadableFile` saying where not."""
    for bom, encoding in _BOMS:
        if data.startswith(bom):
            raise UnreadableFile(f"{encoding} text (it starts with a {encoding} byte order mark), not UTF-8; save "
                                 "it as UTF-8")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise UnreadableFile(f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}, line {line}); "
                             "save it as UTF-8") from None


def _shorten(text: str, limit: int = 40) -> str:
    """``repr`` of a scalar's text for a message, cut after ``limit`` characters."""
    return repr(text) if len(text) <= limit else repr(text[:limit]) + f"... ({len(text)} characters)"


def _tag(tag: object) -> str:
    """A tag as written in the file: ``!!timestamp``, ``!local``."""
    text = str(tag)
    return _shorten("!!" + text[len(_TAG):] if text.startswith(_TAG) else text, 60)


def _refuse(loader: SafeConstructor, node: yaml.Node) -> None:
    """The constructor of every tag not in :attr:`DataLoader.yaml_constructors`: a YAML error at the node."""
    raise ConstructorError(None, None, f"the tag {_tag(node.tag)} is not accepted: a device file holds "
                           "strings, numbers, true/false, null, lists and mappings only", node.start_mark)


def _scalar(construct: Callable, what: str) -> Callable:
    """PyYAML's constructor ``construct`` of a scalar type, reporting a value it cannot read as a YAML error.

    PyYAML raises ValueError, KeyError, IndexError or AttributeError, outside its own exceptions, for
    ``!!int abc``, ``!!bool abc``, ``!!float _``, ``!!int ''`` and an integer of more than 4300 digits.
    """
    def build(loader: SafeConstructor, node: yaml.Node) -> object:
        if what == "an integer" and isinstance(node, yaml.ScalarNode) and \
                sum(c.isdigit() for c in node.value) > MAX_INT_DIGITS:
            raise ConstructorError(None, None, f"an integer of more than {MAX_INT_DIGITS} digits", node.start_mark)
        try:
            return construct(loader, node)
        except (ValueError, KeyError, IndexError, AttributeError, TypeError, OverflowError):
            raise ConstructorError(None, None, f"cannot read {_shorten(str(node.value))} as {what} "
                                   f"(tag {_tag(node.tag)})", node.start_mark) from None
    return build


_DROPPED = {_TAG + "timestamp", _TAG + "value"}    # kept as strings: `2001-02-30`, `=`


class DataLoader(yaml.SafeLoader):
    """PyYAML's safe loader restricted to plain data, with bounded nesting and size (see the module docstring)."""

    yaml_constructors = {
        _TAG + "null": SafeConstructor.construct_yaml_null,
        _TAG + "bool": _scalar(SafeConstructor.construct_yaml_bool, "a boolean (true or false)"),
        _TAG + "int": _scalar(SafeConstructor.construct_yaml_int, "an integer"),
        _TAG + "float": _scalar(SafeConstructor.construct_yaml_float, "a floating-point number"),
        _TAG + "str": SafeConstructor.construct_yaml_str,
        _TAG + "seq": SafeConstructor.construct_yaml_seq,
        _TAG + "map": SafeConstructor.construct_yaml_map,
        None: _refuse,
    }
    yaml_implicit_resolvers = {first: [(tag, rx) for tag, rx in resolvers if tag not in _DROPPED]
                               for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._sizes: dict = {}        # id(node) -> (values it stands for, height)

    def compose_node(self, parent: yaml.Node | None, index: object) -> yaml.Node:
        """Compose one node, refusing a recursive alias, deep nesting and too many values (expanded)."""
        alias = self.check_event(yaml.AliasEvent)
        mark = self.peek_event().start_mark
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise ComposerError(None, None, f"lists and mappings nested more than {MAX_YAML_DEPTH} deep", mark)
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        size = self._sizes.get(id(node))
        if size is None:
            if alias:
                raise ComposerError(None, None, "a recursive alias (it refers to the value that contains it)", mark)
            children = node.value if isinstance(node, yaml.SequenceNode) else \
                [c for pair in node.value for c in pair] if isinstance(node, yaml.MappingNode) else []
            sizes = [self._sizes[id(c)] for c in children]
            size = (1 + sum(s[0] for s in sizes), 1 + max((s[1] for s in sizes), default=0))
            self._sizes[id(node)] = size
        if size[0] > MAX_YAML_NODES:
            raise ComposerError(None, None, f"more than {MAX_YAML_NODES} values (each alias counted as the values "
                                "it stands for)", mark)
        if self._depth + size[1] > MAX_YAML_DEPTH:
            raise ComposerError(None, None, f"lists and mappings nested more than {MAX_YAML_DEPTH} deep (through "
                                "aliases)", mark)
        return node


def load_yaml_data(text: str, source: str) -> object:
    """The data of a YAML device file, read by :class:`DataLoader`.

    Parameters
    ----------
    text : str
        The file's text.
    source : str
        The file, for the message.

    Returns
    -------
    object
        ``None``, a scalar, a list or a mapping.

    Raises
    ------
    DeviceError
        The text is not valid YAML or holds something :class:`DataLoader` refuses (the message has the line
        and column).
    """
    try:
        loader = DataLoader(text)         # the reader checks the characters at once
        try:
            return loader.get_single_data()
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        raise DeviceError(source, [f"not valid YAML: {exc}"]) from None


__all__ = ["read_text", "decode_text", "load_yaml_data", "DataLoader", "UnreadableFile", "MAX_FILE_BYTES",
           "MAX_YAML_DEPTH", "MAX_YAML_NODES", "MAX_INT_DIGITS"]
