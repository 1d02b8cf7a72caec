"""Text printed into the generated C: comment escaping, C identifiers and the rules of the prefix.

Text from the device file or the options (a description, link and joint names, the device path, units,
notes) reaches the generated files only inside comments, through :func:`c_comment` (the templates' Jinja
filter ``c_comment``, registered by :mod:`hapticgen.codegen.render`).  The only name from the device file
that becomes part of a C identifier is the device name, as the default prefix; every prefix passes
:func:`check_prefix`: an ASCII C identifier that does not start with ``_``, is not a C keyword, and whose
exported names (``<prefix>_step``, ``<PREFIX>_NQ``, ...) do not collide with the generated code's own
file-scope names (:func:`internal_names`, read from the templates and runtime files themselves, so the
list cannot drift from the code).
"""

from __future__ import annotations

import functools
import os
import re
import unicodedata

#: The keywords of C89 to C23 (and the C11 underscore spellings): not a prefix.
C_KEYWORDS = frozenset("""
auto break case char const continue default do double else enum extern float for goto if inline int long
register restrict return short signed sizeof static struct switch typedef union unsigned void volatile while
_Alignas _Alignof _Atomic _Bool _Complex _Generic _Imaginary _Noreturn _Static_assert _Thread_local
alignas alignof bool constexpr false nullptr static_assert thread_local true typeof typeof_unqual
_BitInt _Decimal32 _Decimal64 _Decimal128
""".split())

_C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
#: Characters that end a line (or look like it in an editor): printed as one space.
_LINE_BREAKS = frozenset("\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029")
#: Bidirectional-text controls (the "Trojan Source" characters): printed visibly as <U+XXXX>.
_BIDI = frozenset("\u061c\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")


def _visible(ch: str) -> str:
    if ch in _LINE_BREAKS:
        return " "
    if ch != "\t" and (unicodedata.category(ch) == "Cc" or ch in _BIDI):
        return f"<U+{ord(ch):04X}>"
    return ch


def c_comment(text: object) -> str:
    """``text`` made safe inside a C ``/* ... */`` or ``//`` comment (and a CMake ``#`` comment).

    Ordinary text is returned unchanged.  Otherwise: ``*/`` and ``/*`` get a space between their two
    characters (``* /``, ``/ *``), so the text can neither end the comment nor open a nested one; line
    breaks (newline, carriage return, form feed, vertical tab, NEL, U+2028/U+2029) become a space, so a
    ``//`` comment cannot end early and no line is broken; other control characters and the bidirectional
    controls are printed as ``<U+XXXX>``; and a backslash (or the trigraph ``??/``) at the end of the
    text, which would splice the next line into the comment, is followed by a ``.``.

    Parameters
    ----------
    text : object
        The text (anything else is converted with ``str``).

    Returns
    -------
    str
    """
    s = str(text)
    if any(not ch.isprintable() and ch != " " for ch in s):
        s = "".join(_visible(ch) for ch in s)
    while "*/" in s or "/*" in s:
        s = s.replace("*/", "* /").replace("/*", "/ *")
    if s.rstrip(" \t").endswith(("\\", "??/")):
        s += "."
    return s


def is_c_identifier(name: object) -> bool:
    """Whether ``name`` is an ASCII C identifier (letters, digits, ``_``, not starting with a digit)."""
    return isinstance(name, str) and _C_IDENTIFIER.fullmatch(name) is not None


def _template_files(c_only: bool = False) -> list:
    """The texts of the templates (only the C ones, ``*.c.j2`` and ``*.h.j2``, if ``c_only``) and runtime files."""
    from .render import runtime_dir, template_dir

    out = []
    for d, ext in ((template_dir(), (".c.j2", ".h.j2") if c_only else (".j2",)), (runtime_dir(), (".h",))):
        for name in sorted(os.listdir(d)):
            if name.endswith(ext):
                with open(os.path.join(d, name), encoding="utf-8") as fh:
                    out.append(fh.read())
    return out


#: A Jinja expression in the template text, replaced by this word (names containing it are exported ones).
_JINJA_WORD = "HGJINJAEXPR"


def _c_text(template: str) -> str:
    """A template's C: Jinja comments and tags removed, expressions replaced by :data:`_JINJA_WORD`, C comments
    removed."""
    t = re.sub(r"\{#.*?#\}", "", template, flags=re.S)
    t = re.sub(r"\{%.*?%\}", "", t, flags=re.S)
    t = re.sub(r"\{\{.*?\}\}", _JINJA_WORD, t, flags=re.S)
    t = re.sub(r"/\*.*?\*/", " ", t, flags=re.S)
    return re.sub(r"//[^\n]*", "", t)


#: File-scope declarations in the templates' style (each starts a line): macros, static functions and
#: arrays, other functions, typedefs (one-line and the closing line of a struct typedef).
_FILE_SCOPE = (
    re.compile(r"^[ \t]*#[ \t]*define[ \t]+([A-Za-z_]\w*)", re.M),
    re.compile(r"^static\b[^;{=]*?\b([A-Za-z_]\w*)\s*[(\[=]", re.M),
    re.compile(r"^(?:extern\s+)?(?:const\s+)?[A-Za-z_]\w*[\s*]+([A-Za-z_]\w*)\s*\(", re.M),
    re.compile(r"^typedef\b[^;{]*?\b([A-Za-z_]\w*)\s*;", re.M),
    re.compile(r"^typedef\s+struct\s*\{[^}]*\}\s*([A-Za-z_]\w*)\s*;", re.M),
    re.compile(r"^\}\s*([A-Za-z_]\w*)\s*;", re.M),
)


@functools.lru_cache(maxsize=1)
def internal_names() -> frozenset:
    """The generated code's own file-scope names, for every controller and device.

    Read from the templates and the runtime files (not a copied list): every macro, static function,
    static array, typedef and non-exported function (``main``) they declare, whatever the device.  The
    exported names (those built from the prefix) are not in it.

    Returns
    -------
    frozenset of str
    """
    names = set()
    for template in _template_files(c_only=True):
        text = _c_text(template)
        for pattern in _FILE_SCOPE:
            names.update(m for m in pattern.findall(text) if _JINJA_WORD not in m)
    return frozenset(names - C_KEYWORDS)


@functools.lru_cache(maxsize=1)
def _exported_suffixes() -> tuple:
    lower, upper = set(), set()
    for template in _template_files():
        lower.update(re.findall(r"\{\{\s*prefix\s*\}\}(_\w+)", template))
        upper.update(re.findall(r"\{\{\s*PREFIX\s*\}\}(_\w+)", template))
    return tuple(sorted(lower)), tuple(sorted(upper))


def exported_names(prefix: str) -> frozenset:
    """The names the generated files build from ``prefix``: ``<prefix>_step``, ``<PREFIX>_NQ``, ... (read from the
    templates)."""
    lower, upper = _exported_suffixes()
    return frozenset([prefix + s for s in lower] + [prefix.upper() + s for s in upper])


def prefix_problem(prefix: object) -> str | None:
    """Why ``prefix`` cannot prefix the generated C names, or ``None`` if it can (see :func:`check_prefix`)."""
    if not is_c_identifier(prefix):
        return "must be a C identifier (ASCII letters, digits and _, not starting with a digit)"
    if prefix.startswith("_"):
        return "must not start with '_' (such file-scope names are reserved for the C implementation)"
    if prefix in C_KEYWORDS:
        return "is a C keyword"
    clash = sorted(exported_names(prefix) & internal_names())
    if clash:
        return (f"collides with the generated code's internal name(s) {', '.join(clash)} "
                f"(the exported names {prefix}_* and {prefix.upper()}_* must not be internal names)")
    return None


def check_prefix(prefix: object, origin: str = "prefix") -> str:
    """Check the prefix of the generated C names.

    A prefix is an ASCII C identifier that does not start with ``_``, is not a C keyword, and whose
    exported names (:func:`exported_names`) are none of the generated code's internal names
    (:func:`internal_names`).

    Parameters
    ----------
    prefix : object
        The prefix.
    origin : str
        Where it came from, for the message (e.g. ``"the device name"``).

    Returns
    -------
    str
        ``prefix``.

    Raises
    ------
    ValueError
        ``"prefix must be a C identifier ..."`` naming the prefix and what it collides with.
    """
    problem = prefix_problem(prefix)
    if problem is not None:
        where = "" if origin == "prefix" else f" ({origin})"
        raise ValueError(f"prefix must be a C identifier usable for the generated names; {prefix!r}{where} "
                         f"{problem}")
    return prefix


__all__ = ["c_comment", "is_c_identifier", "check_prefix", "prefix_problem", "internal_names", "exported_names",
           "C_KEYWORDS"]
