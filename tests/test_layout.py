"""The package's shape: data flows one way through the stages, modules and functions stay small.

These read the source (``ast``), so they fail on the change that breaks the rule, not later.
"""

import ast
import pathlib

PKG = pathlib.Path(__file__).resolve().parent.parent / "hapticgen"

#: The pipeline's stages in data-flow order; a stage may import only from stages before it (and from
#: the shared leaves ``errors``, ``_version``, ``timing``, ``progress``).
STAGES = ["device", "model", "properties", "identification", "control", "codegen", "build", "cache", "pipeline",
          "builtins", "sim", "show", "cli"]
LEAVES = {"errors", "_version", "timing", "progress"}

MODULE_LINES = 400
FUNCTION_LINES = 80
#: Functions over FUNCTION_LINES lines, with the reason they stay whole.
LONG_FUNCTIONS = {
    "device/assemble.py:assemble": "one pass over the parsed description that issue 16 replaces by the schema "
                                   "validation, which reports every problem together",
    "device/yamlfile.py:parse_yaml": "likewise (issue 16: a schema for every nested mapping)",
    "device/urdf.py:parse_urdf": "likewise (issue 16: the URDF elements read, checked against a schema)",
    "identification/parameterization.py:parameterize": "40 of its lines are the documented parameters; the body "
                                                        "only runs the stages",
}


def _modules():
    for p in sorted(PKG.rglob("*.py")):
        rel = p.relative_to(PKG)
        parts = list(rel.with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield p, rel, ["hapticgen", *parts]


def _module_level_imports(path, name, is_pkg):
    """Absolute names of the hapticgen modules imported at module level (not inside functions)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.level:
            base = name if is_pkg else name[:-1]
            base = base[:len(base) - (node.level - 1)]
            target = base + (node.module.split(".") if node.module else [])
            out.add(tuple(target))
            out.update(tuple(target + [a.name]) for a in node.names)
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("hapticgen"):
            out.add(tuple(node.module.split(".")))
    return out


def _stage(name):
    return name[1] if len(name) > 1 else None


def test_stages_import_only_earlier_stages():
    names = {tuple(n) for _, _, n in _modules()}
    bad = []
    for path, rel, name in _modules():
        me = _stage(name)
        if me not in STAGES:
            continue
        for target in _module_level_imports(path, name, path.name == "__init__.py"):
            if target not in names:
                continue
            other = _stage(list(target))
            if other is None or other in LEAVES or other == me or other not in STAGES:
                continue
            if STAGES.index(other) > STAGES.index(me):
                bad.append(f"{rel} imports {'.'.join(target)}")
    assert not bad, "imports against the data flow: " + "; ".join(bad)


def test_no_import_cycles_between_modules():
    graph = {}
    names = {tuple(n) for _, _, n in _modules()}
    for path, _, name in _modules():
        graph[tuple(name)] = {t for t in _module_level_imports(path, name, path.name == "__init__.py")
                              if t in names and t != tuple(name)}
    state, cycle = {}, []

    def visit(u, stack):
        state[u] = 1
        for v in sorted(graph[u]):
            if state.get(v) == 1:
                cycle.append(stack[stack.index(v):] + [v])
            elif v not in state:
                visit(v, stack + [v])
        state[u] = 2

    for u in sorted(graph):
        if u not in state:
            visit(u, [u])
    assert not cycle, "import cycle: " + " -> ".join(".".join(m) for m in cycle[0])


def test_modules_and_functions_are_small():
    big_modules, long_functions = [], []
    for path, rel, _ in _modules():
        text = path.read_text(encoding="utf-8")
        if text.count("\n") > MODULE_LINES:
            big_modules.append(f"{rel} ({text.count(chr(10))} lines)")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                key = f"{rel.as_posix()}:{node.name}"
                if length > FUNCTION_LINES and key not in LONG_FUNCTIONS:
                    long_functions.append(f"{key} ({length} lines)")
    assert not big_modules, f"modules over {MODULE_LINES} lines: {big_modules}"
    assert not long_functions, f"functions over {FUNCTION_LINES} lines without a stated reason: {long_functions}"


def test_the_exempted_long_functions_still_exist():
    """An exemption whose function was split or renamed is removed from the list."""
    present = set()
    for path, rel, _ in _modules():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef):
                present.add(f"{rel.as_posix()}:{node.name}")
    assert set(LONG_FUNCTIONS) <= present, sorted(set(LONG_FUNCTIONS) - present)


def _statements(body):
    """The statements of a module or class body, including those inside top-level ``if`` and ``try`` blocks."""
    for node in body:
        if isinstance(node, ast.If):
            yield from _statements(node.body)
            yield from _statements(node.orelse)
        elif isinstance(node, ast.Try):
            for block in (node.body, *(h.body for h in node.handlers), node.orelse, node.finalbody):
                yield from _statements(block)
        else:
            yield node


def _public_functions(tree):
    """``(name, def, is_method)`` of the public module-level functions and of the public methods (and
    ``__init__``) of public classes; functions nested in functions are not visited."""
    defs = (ast.FunctionDef, ast.AsyncFunctionDef)
    for node in _statements(tree.body):
        if isinstance(node, defs) and not node.name.startswith("_"):
            yield node.name, node, False
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            for item in _statements(node.body):
                if isinstance(item, defs) and (item.name == "__init__" or not item.name.startswith("_")):
                    yield f"{node.name}.{item.name}", item, True


def _unannotated(fn, is_method: bool) -> list:
    """Names of the parameters without an annotation (not self/cls, *args, **kwargs), and "return" if that
    is missing."""
    params = [*fn.args.posonlyargs, *fn.args.args, *fn.args.kwonlyargs]
    static = any(isinstance(d, ast.Name) and d.id == "staticmethod" for d in fn.decorator_list)
    if is_method and not static:
        params = params[1:]   # self or cls
    missing = [a.arg for a in params if a.annotation is None]
    return missing + (["return"] if fn.returns is None else [])


def test_public_signatures_are_annotated():
    """Every public function and method annotates its parameters and its return type (``-> None`` too)."""
    bad, checked = [], 0
    for path, rel, _ in _modules():
        for name, fn, is_method in _public_functions(ast.parse(path.read_text(encoding="utf-8"))):
            checked += 1
            missing = _unannotated(fn, is_method)
            if missing:
                bad.append(f"{rel.as_posix()}:{fn.lineno} {name} ({', '.join(missing)})")
    assert checked > 100, f"only {checked} public functions found: the package layout changed?"
    assert not bad, f"{len(bad)} public signatures not fully annotated: " + "; ".join(bad)


def test_the_signature_check_sees_what_it_should():
    """The check of public signatures: what it flags and what it exempts."""
    src = '''
def f(a, b: int, *args, c, **kwargs): pass
def g(a: int) -> None:
    def nested(x): pass
def _private(a): pass
class A:
    def __init__(self, x): pass
    def m(self, y: int): pass
    @staticmethod
    def s(z) -> int: pass
    @classmethod
    def k(cls) -> None: pass
    def _p(self, w): pass
class _Hidden:
    def m(self, v): pass
'''
    found = {name: _unannotated(fn, is_method) for name, fn, is_method in _public_functions(ast.parse(src))}
    assert found == {"f": ["a", "c", "return"], "g": [], "A.__init__": ["x", "return"], "A.m": ["return"],
                     "A.s": ["z"], "A.k": []}
