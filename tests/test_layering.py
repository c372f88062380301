"""The package's layers, read from the imports (ast): downward only, no cycles, no hidden imports.

:data:`LAYERS` is the declared order, bottom first (docs/evaluation.md, "Architecture"). A module
may import modules of its own layer or of a lower one; the import graph has no cycle; no module
but ``__main__`` imports the ``stt_env`` facade; imports inside functions are only of
:data:`LAZY` (optional or slow third-party modules). A new module goes into a layer here.
"""

import ast
import fnmatch
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Bottom first; names are module patterns (fnmatch) under the installed package names.
LAYERS = (
    (
        "base",
        [
            "stt_env._checkout",
            "stt_env.validate",
            "stt_env.bernstein",
            "stt_env.geometry",
            "stt_env.policy",
            "stt_env.tables",
            "stt_env.progress",
            "stt_env.outputs",
            "stt_env.names",
            "stt_env.results",
            "stt_env.kernels",
            "stt_env.kernels.*",
        ],
    ),
    (
        "model",
        [
            "stt_env.dynamics",
            "stt_env.dynamics.*",
            "stt_env.scenarios",
            "stt_env.tubes",
            "stt_env.tube_batch",
            "stt_env.options",
            "stt_env.paper",
            "stt_env.stl",
            "stt_env.stl.*",
        ],
    ),
    ("verification", ["stt_env.verification", "stt_env.plot"]),
    ("synthesis", ["stt_env.synthesis", "stt_env.synthesis.*", "stt_env.task_bank"]),
    ("core", ["stt_env.scoring", "stt_env.core"]),
    ("envs", ["stt_env.render", "stt_env.environment", "stt_env.vector", "stt_env.bank_env"]),
    (
        "policies",
        [
            "stt_env.policy_registry",
            "stt_env.controller",
            "stt_env.shielding",
            "stt_env.shield_wrapper",
            "stt_env.stt_law",
            "stt_env.baselines",
            "stt_env.baselines.*",
        ],
    ),
    ("suites", ["stt_env.suites", "stt_env.gym_registry"]),
    ("rollout", ["stt_env.rollout"]),
    ("execution", ["stt_env.execution", "stt_env.ray_backend"]),
    ("evaluation", ["stt_env.evaluation"]),
    ("reports", ["stt_env.compare", "stt_env.leaderboard"]),
    ("cli", ["stt_env.cli", "stt_env.cli.*"]),
    ("facade", ["stt_env", "stt_env.__main__"]),
)

#: Third-party modules that may be imported inside a function: optional, or slow to import.
LAZY = (
    "matplotlib",
    "mpl_toolkits",
    "ray",
    "torch",
    "pymunk",
    "z3",
    "scipy.stats",
    "scipy.ndimage",
    "scipy.sparse",
)


def _modules() -> dict[str, tuple[Path, bool]]:
    """Module name -> (file, is a package): stt_env/ and baselines/ (as stt_env.baselines)."""
    out = {}
    for base, prefix in (
        (ROOT / "stt_env", ["stt_env"]),
        (ROOT / "baselines", ["stt_env", "baselines"]),
    ):
        for f in base.rglob("*.py"):
            parts = prefix + list(f.relative_to(base).with_suffix("").parts)
            pkg = parts[-1] == "__init__"
            out[".".join(parts[:-1] if pkg else parts)] = (f, pkg)
    return out


MODULES = _modules()


def _imports(name: str) -> tuple[set[str], list[tuple[int, str]]]:
    """(stt_env modules imported anywhere, (line, module) of every import inside a function)."""
    file, is_pkg = MODULES[name]
    package = name if is_pkg else name.rpartition(".")[0]
    found: set[str] = set()
    inner: list[tuple[int, str]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            nested = in_function or isinstance(
                child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)
            )
            targets: list[str] = []
            if isinstance(child, ast.Import):
                targets = [a.name for a in child.names]
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")[: len(package.split(".")) - child.level + 1]
                    module = ".".join(base + ([child.module] if child.module else []))
                else:
                    module = child.module
                if module == "stt_env" or module.startswith("stt_env."):
                    subs = [
                        f"{module}.{a.name}" for a in child.names if f"{module}.{a.name}" in MODULES
                    ]
                    targets = subs or [module]
                else:  # "from scipy import stats" imports scipy.stats
                    targets = [f"{module}.{a.name}" for a in child.names]
            for t in targets:
                if t == "stt_env" or t.startswith("stt_env."):
                    found.add(t)
                if nested:
                    inner.append((child.lineno, t))
            visit(child, nested)

    visit(ast.parse(file.read_text()), False)
    return found, inner


def _layer(name: str) -> int:
    hits = [
        i for i, (_, pats) in enumerate(LAYERS) if any(fnmatch.fnmatchcase(name, p) for p in pats)
    ]
    assert len(hits) == 1, (
        f"module {name} is in {len(hits)} layers of LAYERS (tests/test_layering.py); put it in one"
    )
    return hits[0]


def test_every_module_has_one_layer():
    for name in MODULES:
        _layer(name)


def test_imports_point_down_or_sideways_only():
    bad = []
    for name in MODULES:
        for target in _imports(name)[0]:
            if name != "stt_env.__main__" and target == "stt_env" and name != "stt_env":
                bad.append(f"{name} imports the stt_env facade")
            elif target in MODULES and _layer(target) > _layer(name):
                bad.append(
                    f"{name} ({LAYERS[_layer(name)][0]}) imports {target} "
                    f"({LAYERS[_layer(target)][0]})"
                )
    assert bad == []


def test_the_import_graph_has_no_cycle():
    graph = {n: sorted(t for t in _imports(n)[0] if t in MODULES and t != n) for n in MODULES}
    state: dict[str, int] = {}
    cycles = []

    def walk(n: str, path: list[str]) -> None:
        state[n] = 1
        for m in graph[n]:
            if state.get(m) == 1:
                cycles.append(
                    " -> ".join(path[path.index(m) :] + [n, m]) if m in path else f"{n} -> {m}"
                )
            elif m not in state:
                walk(m, path + [n])
        state[n] = 2

    for n in graph:
        if n not in state:
            walk(n, [])
    # a package's __init__ importing its own submodules is not a cycle unless they import it back
    assert cycles == []


def test_no_imports_inside_functions_but_optional_heavy_ones():
    bad = []
    for name in MODULES:
        for line, target in _imports(name)[1]:
            if not any(target == lazy or target.startswith(lazy + ".") for lazy in LAZY):
                bad.append(
                    f"{MODULES[name][0].relative_to(ROOT)}:{line} imports {target} "
                    "inside a function"
                )
    assert bad == []


def test_the_checker_sees_a_violation(tmp_path, monkeypatch):
    """The checks are not vacuous: an upward import and an in-function import are caught."""
    f = tmp_path / "fake.py"
    f.write_text("from .compare import compare\n\ndef g():\n    import json\n")
    monkeypatch.setitem(MODULES, "stt_env.tubes", (f, False))
    found, inner = _imports("stt_env.tubes")
    assert "stt_env.compare" in found and _layer("stt_env.compare") > _layer("stt_env.tubes")
    assert inner == [(4, "json")]
