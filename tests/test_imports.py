"""The import graph of mech_envs, training and the benchmarks is a ladder, read from the source
with ast: no module reaches itself through its imports, and no import points up the ladder's rungs
(docs/architecture.md, "The layers").  Imports count wherever they stand, at the top of a file or
inside a function: a lazy import that breaks a circle at run time still ties the two files into
one room."""

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("mech_envs", "training", "benchmarks")

#: the rungs, bottom first: a module may import its own rung and the ones below it.  A module's
#: rung is that of the longest name here that is it or a package holding it.
LADDER = (
    (
        "foundations",
        (
            "mech_envs.arrays",
            "mech_envs.validation",
            "mech_envs.fast",
            "mech_envs.background",
            "mech_envs.codegen",
            "mech_envs.integrators",
            "mech_envs.formula",
            "mech_envs.rotations",
        ),
    ),
    ("physics", ("mech_envs.systems",)),
    ("pictures", ("mech_envs.render",)),
    ("the task contract", ("mech_envs.envs.compiled", "mech_envs.envs.task")),
    ("what varies", ("mech_envs.variation", "mech_envs.challenges")),
    ("one env", ("mech_envs.envs.base",)),
    ("the tasks", ("mech_envs.envs",)),
    ("batches", ("mech_envs.threads", "mech_envs.vector", "mech_envs.sb3", "mech_envs.wrappers")),
    ("the front", ("mech_envs",)),  # registry, ladders, controllers, lagrangian, the package
    ("training", ("training",)),
    ("benchmarks", ("benchmarks",)),
)


def modules() -> dict[str, pathlib.Path]:
    found = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            found[name.removesuffix(".__init__")] = path
    return found


def imports(name: str, path: pathlib.Path, known) -> set[str]:
    """The project's modules that ``name`` imports: ``from a import b`` is an arrow to ``a.b``
    where that is a module, else to ``a`` (a package's ``__init__`` runs first either way, but it
    is the module asked for that the importer depends on)."""
    out = set()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name in known}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parent + ([base] if base else []))
            subs = [f"{base}.{a.name}" for a in node.names]
            out |= {s for s in subs if s in known}
            if any(s not in known for s in subs) and base in known:
                out.add(base)
    out.discard(name)
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def rung(name: str) -> int:
    """The index in LADDER of the rung that holds module ``name``."""
    best, found = -1, None
    for k, (_, prefixes) in enumerate(LADDER):
        for prefix in prefixes:
            if (name == prefix or name.startswith(prefix + ".")) and len(prefix) > best:
                best, found = len(prefix), k
    if found is None:
        raise LookupError(f"{name} stands on no rung of the ladder: give it one in LADDER")
    return found


def graph() -> dict[str, set[str]]:
    known = modules()
    return {name: imports(name, path, known) for name, path in known.items()}


def test_the_import_graph_has_no_circle():
    found = cycles(graph())
    assert not found, "import circles (each a set of modules that reach one another): " + "; ".join(
        " <-> ".join(c) for c in found
    )


def test_no_import_points_up_the_ladder():
    up = [
        f"{a} ({LADDER[rung(a)][0]}) imports {b} ({LADDER[rung(b)][0]})"
        for a, targets in sorted(graph().items())
        for b in sorted(targets)
        if rung(b) > rung(a)
    ]
    assert not up, "imports up the ladder:\n" + "\n".join(up)


def test_every_module_stands_on_a_rung():
    for name in modules():
        rung(name)
    assert LADDER[rung("mech_envs.systems.lagrangian_model")][0] == "physics"
    assert LADDER[rung("mech_envs.envs.base")][0] == "one env"
    assert LADDER[rung("mech_envs.envs.lagrangian_env")][0] == "the tasks"
    assert LADDER[rung("mech_envs.lagrangian")][0] == "the front"


def test_the_cycle_finder_finds_a_circle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_the_controllers_are_reached_from_the_package():
    """``import mech_envs`` then ``mech_envs.controllers`` (as the README writes it), in a fresh
    interpreter: this one has imported the submodule already."""
    import subprocess
    import sys

    code = (
        "import sys, mech_envs; assert 'mech_envs.controllers' not in sys.modules; "
        "print(mech_envs.controllers.classical_controller.__name__)"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300
    )
    assert result.returncode == 0 and result.stdout.strip() == "classical_controller", result.stderr
