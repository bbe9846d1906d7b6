"""Architecture guards: the layers, the package graph, module size and the seams' protocols.

Read from the source with the standard ``ast`` module (nothing is imported), over every
``.py`` file under ``tracking/`` and ``game/`` and ``main.py`` / ``bench.py`` (or a ``bench/``
package), function-local
and ``TYPE_CHECKING`` imports included. Each test collects every violation and fails with the
list (file:line, what, and the rule), so one run is the whole to-do list. The rules are
described in docs/architecture.md; the layer table below is the one place that assigns code
to layers.
"""
from __future__ import annotations

import ast
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# -- the layer table -----------------------------------------------------------------------
# Each unit is a dotted module prefix; a module belongs to the longest unit that prefixes it
# (``tracking.sim.truth`` -> ``tracking.sim``). The unit ``tracking`` holds only the package's
# own ``__init__`` and the modules directly in ``tracking/`` (hal, state, level, paths,
# compensation, rotations, the TOML/CSV/atomic/truth I/O helpers, whatever they are named):
# a new *sub-package* of ``tracking`` must be given a unit here, or the layering test fails.
# Units are also the nodes of the package graph checked for cycles (each module directly in
# tracking/ a node of its own).
#
#          main, bench, chaos                    entry: may import everything
#            /           \
#     evaluation         game                   game reaches an estimator only through
#         |     \       /                       make_tracker (tracking/state.py)
#         |      sources
#         |     /       \
#      estimators        .      sim             sim: the virtual patient, its sensor models,
#   (inertial with the   .       |              its simulated sources (opened by name through
#    baseline, optical)  .       |              the source registry, never imported by
#              \         .      /               sources, evaluation or game)
#         core (hal, state, body, geometry, io, truth, level, paths, compensation)
LAYER_UNITS: dict[str, tuple[str, ...]] = {
    "core": ("tracking", "tracking.body", "tracking.geometry", "tracking.io", "tracking.truth"),
    "sim": ("tracking.sim",),
    "estimators": ("tracking.inertial", "tracking.optical"),
    "sources": ("tracking.sources",),
    "evaluation": ("tracking.evaluation",),
    "game": ("game",),
    "entry": ("main", "bench", "chaos"),
}
# which layers each layer may import (its own included); everything else is a violation
MAY_IMPORT: dict[str, frozenset[str]] = {
    "core": frozenset({"core"}),
    "sim": frozenset({"core", "sim"}),
    "estimators": frozenset({"core", "estimators"}),
    "sources": frozenset({"core", "estimators", "sources"}),
    "evaluation": frozenset({"core", "estimators", "sources", "evaluation"}),
    "game": frozenset({"core", "sources", "game"}),
    "entry": frozenset(LAYER_UNITS),
}
# what is read: these modules or packages at the repository root (tests/ is not)
SCANNED = ("tracking", "game", "main", "bench", "chaos")
MAX_LINES = 500
# the seams' own modules, where the protocols are defined (and may inspect what they accept)
PROTOCOL_MODULES = frozenset({"tracking.hal", "tracking.state"})
# a getattr/hasattr whose first argument is named like one of these probes a source/tracker...
PROBED_NAMES = ("source", "src", "tracker", "inlet")
# ...and so does one asking for one of the protocols' members by name
PROTOCOL_MEMBERS = frozenset({"truth", "poll", "ended", "events", "health", "timed", "diag",
                              "history", "close"})
# Allowed, recognised by structure, not by file: a loop over a dataclass's fields,
# ``getattr(obj, f.name)`` inside ``for f in fields(...)`` or a comprehension over
# ``fields(...)``/``dataclasses.fields(...)``, with ``obj`` a plain name (``self``, the instance).


@dataclass(frozen=True)
class Module:
    name: str        # dotted, e.g. "tracking.sim.truth"; a package's __init__ is the package
    path: Path
    is_package: bool
    tree: ast.Module
    n_lines: int

    @property
    def rel(self) -> str:
        return self.path.relative_to(ROOT).as_posix()


@dataclass(frozen=True)
class Import:
    module: Module   # the importer
    line: int
    target: str      # the project module (or package) imported

    def where(self) -> str:
        return f"{self.module.rel}:{self.line}"


def _module_name(path: Path) -> tuple[str, bool]:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        return ".".join(parts[:-1]), True
    return ".".join(parts), False


@lru_cache(maxsize=None)
def project_modules() -> dict[str, Module]:
    """Every module of the project by dotted name."""
    paths = [ROOT / f"{name}.py" for name in SCANNED]
    for top in SCANNED:
        paths += sorted(p for p in (ROOT / top).rglob("*.py") if "__pycache__" not in p.parts)
    modules = {}
    for path in paths:
        if not path.is_file():
            continue
        text = path.read_text(encoding="utf-8")
        name, is_package = _module_name(path)
        modules[name] = Module(name, path, is_package, ast.parse(text, filename=str(path)),
                               len(text.splitlines()))
    return modules


def _resolve(importer: Module, node: ast.ImportFrom) -> str:
    """The absolute dotted name ``from <...> import`` refers to."""
    if node.level == 0:
        return node.module or ""
    package = importer.name if importer.is_package else importer.name.rpartition(".")[0]
    parts = package.split(".")
    base = ".".join(parts[:len(parts) - (node.level - 1)])
    return f"{base}.{node.module}" if node.module else base


def _project_target(name: str, known: dict[str, Module]) -> str | None:
    """``name`` or its longest prefix that is a project module; None for third-party code."""
    while name:
        if name in known:
            return name
        name = name.rpartition(".")[0]
    return None


def imports_of(module: Module, known: dict[str, Module]) -> list[Import]:
    """The project modules ``module`` imports, wherever the import statement stands."""
    found = []
    for node in ast.walk(module.tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, node)
            # ``from pkg import sub`` imports the submodule ``pkg.sub`` when there is one
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        else:
            continue
        for name in dict.fromkeys(names):
            target = _project_target(name, known)
            if target is not None and target != module.name:
                found.append(Import(module, node.lineno, target))
    return sorted(found, key=lambda i: (i.line, i.target))


@lru_cache(maxsize=None)
def all_imports() -> tuple[Import, ...]:
    known = project_modules()
    return tuple(i for m in known.values() for i in imports_of(m, known))


def unit_of(name: str) -> str | None:
    """The layer-table unit a module belongs to (None: not assigned)."""
    best = None
    for units in LAYER_UNITS.values():
        for unit in units:
            if (name == unit or name.startswith(unit + ".")) and (best is None or len(unit) > len(best)):
                best = unit
    if best == "tracking" and name != "tracking":
        # only modules directly in tracking/ are core; sub-packages need their own unit
        sub = project_modules().get(f"tracking.{name.split('.')[1]}")
        if sub is None or sub.is_package:
            return None
    return best


def graph_node(name: str) -> str | None:
    """The node of the package graph a module belongs to: its unit, except that each module
    directly in tracking/ is a node of its own (they are the core's single-module concepts,
    not one package: hal importing nothing of level is what matters, not ``tracking``)."""
    unit = unit_of(name)
    return name if unit == "tracking" else unit


def _layer_of_unit(unit: str | None) -> str | None:
    return next((layer for layer, units in LAYER_UNITS.items() if unit in units), None)


def layer_of(name: str) -> str | None:
    return _layer_of_unit(unit_of(name))


def _fmt(lines: list[str]) -> str:
    return "\n  " + "\n  ".join(sorted(set(lines), key=_natural))


def _natural(s: str):
    head, _, rest = s.partition(":")
    num = rest.split(" ", 1)[0]
    return (head, int(num) if num.isdigit() else 0, s)


# -- the guards ----------------------------------------------------------------------------
def test_the_layer_table_is_a_hierarchy_without_cycles():
    assert set(MAY_IMPORT) == set(LAYER_UNITS)
    for layer, allowed in MAY_IMPORT.items():
        assert layer in allowed and allowed <= set(LAYER_UNITS), layer
    order = []
    pending = dict(MAY_IMPORT)
    while pending:  # peel layers whose allowed imports are all already placed
        ready = [l for l, allowed in pending.items() if allowed - {l} <= set(order)]
        assert ready, f"the layer table has a cycle among {sorted(pending)}"
        order += ready
        for l in ready:
            del pending[l]


def test_every_module_is_in_a_layer():
    modules = project_modules()
    assert len(modules) > 50 and "tracking.hal" in modules and "game.loop" in modules
    unassigned = [f"{m.rel}: module {m.name} has no unit in LAYER_UNITS (tests/test_architecture.py)"
                  for m in modules.values() if layer_of(m.name) is None]
    assert not unassigned, "modules outside the layer table:" + _fmt(unassigned)


def test_modules_import_only_their_own_layer_or_lower_ones():
    bad = []
    for imp in all_imports():
        src, dst = layer_of(imp.module.name), layer_of(imp.target)
        if src is None or dst is None:
            continue  # reported by test_every_module_is_in_a_layer
        if dst not in MAY_IMPORT[src]:
            bad.append(f"{imp.where()} {imp.module.name} ({src}) imports {imp.target} ({dst}); "
                       f"{src} may import only {', '.join(sorted(MAY_IMPORT[src]))}")
    assert not bad, f"{len(bad)} imports break the layering:" + _fmt(bad)


def _strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm; the components with more than one node."""
    index, low, on_stack, stack, comps = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return comps


def test_the_package_graph_has_no_cycle():
    edges: dict[tuple[str, str], list[str]] = {}
    for imp in all_imports():
        a, b = graph_node(imp.module.name), graph_node(imp.target)
        if a is not None and b is not None and a != b:
            edges.setdefault((a, b), []).append(f"{imp.where()} -> {imp.target}")
    graph: dict[str, set[str]] = {}
    for a, b in edges:
        graph.setdefault(a, set()).add(b)
    report = []
    for comp in _strongly_connected(graph):
        report.append(f"cycle among {', '.join(comp)}; the imports inside it against the layer table:")
        inside = sorted((a, b) for a, b in edges if a in comp and b in comp)
        against = [(a, b) for a, b in inside if layer_of(b) not in MAY_IMPORT[layer_of(a)]]
        for a, b in against or inside:  # a cycle within one layer: all its edges
            report += [f"  {a} -> {b}: {w}" for w in sorted(edges[a, b], key=_natural)]
        report += [f"  (and {a} -> {b}: {len(edges[a, b])} imports)" for a, b in inside
                   if against and (a, b) not in against]
    assert not report, "import cycles between packages:\n  " + "\n  ".join(report)


def test_no_module_is_over_500_lines():
    big = [f"{m.rel}: {m.n_lines} lines" for m in project_modules().values() if m.n_lines > MAX_LINES]
    assert not big, f"modules over {MAX_LINES} lines:" + _fmt(big)


def _is_fields_call(node: ast.AST) -> bool:
    return (isinstance(node, ast.Call)
            and (isinstance(node.func, ast.Name) and node.func.id == "fields"
                 or isinstance(node.func, ast.Attribute) and node.func.attr == "fields"
                 and isinstance(node.func.value, ast.Name) and node.func.value.id == "dataclasses"))


class _ProbeFinder(ast.NodeVisitor):
    """getattr/hasattr calls that probe a source or a tracker, and __getattr__ proxies."""

    def __init__(self, module: Module):
        self.module = module
        self.field_vars: list[str] = []   # loop variables iterating over dataclasses.fields(...)
        self.found: list[str] = []

    def _loop(self, targets_iters, body):
        pushed = [t.id for t, it in targets_iters if isinstance(t, ast.Name) and _is_fields_call(it)]
        self.field_vars += pushed
        for node in body:
            self.visit(node)
        del self.field_vars[len(self.field_vars) - len(pushed):]

    def visit_For(self, node: ast.For):
        self.visit(node.iter)
        self._loop([(node.target, node.iter)], node.body + node.orelse)

    def _comprehension(self, node, elts):
        for gen in node.generators:
            self.visit(gen.iter)
        self._loop([(g.target, g.iter) for g in node.generators],
                   elts + [c for g in node.generators for c in g.ifs])

    def visit_ListComp(self, node):
        self._comprehension(node, [node.elt])

    visit_SetComp = visit_GeneratorExp = visit_ListComp

    def visit_DictComp(self, node):
        self._comprehension(node, [node.key, node.value])

    def visit_FunctionDef(self, node: ast.FunctionDef):
        if node.name == "__getattr__" and self.module.name not in PROTOCOL_MODULES:
            self.found.append(f"{self.module.rel}:{node.lineno} def __getattr__: a forwarding proxy "
                              f"hides which protocol the wrapped object has")
        self.generic_visit(node)

    def visit_Call(self, node: ast.Call):
        self.generic_visit(node)
        if not (isinstance(node.func, ast.Name) and node.func.id in ("getattr", "hasattr")
                and len(node.args) >= 2):
            return
        obj, attr = node.args[0], node.args[1]
        if (isinstance(obj, ast.Name) and isinstance(attr, ast.Attribute) and attr.attr == "name"
                and isinstance(attr.value, ast.Name) and attr.value.id in self.field_vars):
            return  # a dataclass-field loop: getattr(self, f.name) for f in fields(self)
        obj_name = ast.unparse(obj)
        by_name = any(word in obj_name.lower() for word in PROBED_NAMES)
        by_member = isinstance(attr, ast.Constant) and attr.value in PROTOCOL_MEMBERS
        if by_name or by_member:
            self.found.append(f"{self.module.rel}:{node.lineno} {ast.unparse(node)}")


def probes_in(module: Module) -> list[str]:
    finder = _ProbeFinder(module)
    finder.visit(module.tree)
    if module.name in PROTOCOL_MODULES:
        return [f for f in finder.found if "__getattr__" in f]  # proxies: none anywhere else
    return finder.found


def test_sources_and_trackers_are_not_probed_with_getattr_outside_the_protocols():
    found = [p for m in project_modules().values() for p in probes_in(m)]
    assert not found, ("sources/trackers probed instead of typed by a protocol of tracking/hal.py "
                       "or tracking/state.py:" + _fmt(found))


# -- the guards' own machinery, on known snippets (so a guard cannot pass by seeing nothing) --
def _snippet(name: str, code: str, is_package: bool = False) -> Module:
    path = ROOT / (name.replace(".", "/") + ("/__init__.py" if is_package else ".py"))
    return Module(name, path, is_package, ast.parse(code), len(code.splitlines()))


def test_imports_are_found_in_functions_and_resolved_when_relative():
    known = {n: _snippet(n, "") for n in ("tracking.sim.arm_ik", "tracking.level", "tracking.hal")}
    known["tracking.sim"] = _snippet("tracking.sim", "", is_package=True)
    mod = _snippet("tracking.sim.truth", "import numpy\nfrom . import arm_ik\n"
                   "def f():\n    from ..level import load_level\n    import tracking.hal as h\n")
    assert [(i.line, i.target) for i in imports_of(mod, known)] == [
        (2, "tracking.sim.arm_ik"), (4, "tracking.level"), (5, "tracking.hal")]
    assert layer_of("tracking.sim.truth") == "sim" and layer_of("tracking.hal") == "core"
    assert "sim" not in MAY_IMPORT["game"] and "game" not in MAY_IMPORT["core"]
    assert _strongly_connected({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_probes_are_recognised_and_dataclass_field_loops_are_not():
    mod = _snippet("game.x", "\n".join([
        "from dataclasses import fields",
        "if hasattr(r.source, 'push_input'): pass",        # 2: named like a source
        "t = getattr(thing, 'truth', None)",               # 3: a protocol member by name
        "d = {f.name: getattr(self, f.name) for f in fields(self)}",
        "for f in fields(cfg):\n    v = getattr(cfg, f.name)",
        "for f in other:\n    v = getattr(tracker, f.name)",  # 8: not a fields() loop
        "v = getattr(args, 'seed', 0)",
        "class P:\n    def __getattr__(self, name): pass",  # 11: a proxy
    ]))
    assert [p.split(" ", 1)[0] for p in probes_in(mod)] == ["game/x.py:2", "game/x.py:3", "game/x.py:8",
                                                            "game/x.py:11"]
