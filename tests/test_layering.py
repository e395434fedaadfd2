"""The package's layering (docs/ARCHITECTURE.md): no import cycles, no cross-module private imports, and a
periodic-orbit engine that knows nothing of the fly.  Imports inside functions count."""

import ast
import collections
import pathlib

import flycas

ROOT = pathlib.Path(flycas.__file__).resolve().parent
ENGINE_MAY_IMPORT = {"flycas.errors", "flycas.backend"}
THIRD_PARTY_FOR_ENGINE = {"casadi", "numpy", "scipy", "slycot", "__future__", "dataclasses", "typing", "functools",
                          "hashlib", "math", "time", "difflib", "collections", "warnings", "itertools", "contextlib",
                          "io", "logging", "re", "threading", "copy", "importlib"}


def _modules():
    return {".".join(p.relative_to(ROOT.parent).with_suffix("").parts).removesuffix(".__init__"): p
            for p in ROOT.rglob("*.py")}


def _imports(mods):
    """(edges between flycas modules, private names imported across modules, every imported top-level module)."""
    edges, private, external = collections.defaultdict(set), [], collections.defaultdict(set)
    for m, p in mods.items():
        pkg = m if p.name == "__init__.py" else m.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    base = ".".join(parts + ([base] if base else []))
                if not base.startswith("flycas"):
                    external[m].add(base.split(".")[0])
                    continue
                for a in node.names:
                    target = f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base
                    if target in mods and target != m:
                        edges[m].add(target)
                    if a.name.startswith("_") and not a.name.startswith("__") and base != m:
                        private.append(f"{m} imports {base}.{a.name}")
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name in mods and a.name != m:
                        edges[m].add(a.name)
                    elif not a.name.startswith("flycas"):
                        external[m].add(a.name.split(".")[0])
    return edges, private, external


def _cycles(edges):
    out, seen = [], set()
    state = {}

    def dfs(u, stack):
        state[u] = 1
        for v in sorted(edges.get(u, ())):
            if state.get(v) == 1:
                c = stack[stack.index(v):]
                if frozenset(c) not in seen:
                    seen.add(frozenset(c))
                    out.append(" -> ".join(c + [v]))
            elif state.get(v) is None:
                dfs(v, stack + [v])
        state[u] = 2

    for m in sorted(edges):
        if state.get(m) is None:
            dfs(m, [m])
    return out


def test_no_import_cycles():
    edges, _, _ = _imports(_modules())
    assert _cycles(edges) == []


def test_cycle_detector_detects_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a -> b -> c -> a"]


def test_no_cross_module_private_imports():
    _, private, _ = _imports(_modules())
    assert private == []


def test_engine_imports_nothing_of_the_fly():
    mods = _modules()
    edges, _, external = _imports(mods)
    for m in mods:
        if m.startswith("flycas.periodic"):
            fly = {t for t in edges.get(m, ()) if not t.startswith("flycas.periodic")} - ENGINE_MAY_IMPORT
            assert not fly, f"{m} imports {sorted(fly)}"
            assert external[m] <= THIRD_PARTY_FOR_ENGINE, f"{m} imports {sorted(external[m] - THIRD_PARTY_FOR_ENGINE)}"


# The equilibria's small dense systems (f(x) = 0 with its arclength row, the Hopf and fold defining systems: a few
# dozen unknowns, dense) are solved by CasADi's Newton in their own modules, with the same rule -- the residual
# measured after the solve within the requested tolerance -- but not through the orbits' bordered-sparse assembler.
DENSE_EQUILIBRIUM_SOLVES = {"flycas.periodic.equilibrium", "flycas.periodic.equilibrium_continuation",
                            "flycas.periodic.equilibrium_fold", "flycas.periodic.hopf"}


def test_one_assembler_and_one_solve_path():
    """Every square system of the orbits is a PeriodicSystem built in system.py, and every Newton or IPOPT solve of
    one goes through solvers.py (issue 27: no second assembler, no second acceptance rule)."""
    mods = _modules()
    for m, p in mods.items():
        if not m.startswith("flycas.periodic") or m in ("flycas.periodic.system", "flycas.periodic.solvers"):
            continue
        if m in DENSE_EQUILIBRIUM_SOLVES:
            continue
        tree = ast.parse(p.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                fn = node.func
                name = fn.attr if isinstance(fn, ast.Attribute) else getattr(fn, "id", "")
                assert name != "PeriodicSystem", f"{m} builds a PeriodicSystem itself"
                if name in ("nlpsol", "rootfinder") and m != "flycas.periodic.orbit_continuation":
                    # the homoclinic end's equilibrium (continuation) is a small root of f, not a square system
                    raise AssertionError(f"{m} calls casadi.{name}: solves go through flycas.periodic.solvers")
            if (isinstance(node, ast.Attribute) and node.attr in ("residual_parts_m", "chain_blocks")
                    and m not in ("flycas.periodic.shooting", "flycas.periodic.collocation")):
                raise AssertionError(f"{m} assembles from the transcription's parts ({node.attr})")


def test_no_package_attribute_shadows_a_module():
    """``import flycas.periodic.orbit_continuation`` must give the module, not a function of the same name."""
    import importlib
    import pkgutil
    import types

    for pkgname in ("flycas", "flycas.periodic", "flycas.control"):
        pkg = importlib.import_module(pkgname)
        for info in pkgutil.iter_modules(pkg.__path__):
            attr = getattr(pkg, info.name, None)
            assert attr is None or isinstance(attr, types.ModuleType), f"{pkgname}.{info.name} is a {type(attr)}"
