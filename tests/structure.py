"""The house rules that a reader of the code relies on, checked from the sources (no import of
the package): no import circles between Python modules or between Rust modules, the library
never imports its evaluation package, and no library function is longer than 60 lines (its
docstring counted; tests, benchmarks, docs scripts and the evaluation package aside).

Run as a script to print every finding; ``tests/test_structure.py`` asserts there are none.
"""

from __future__ import annotations

import ast
import re
import sys
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "python" / "sensormodels"
CRATES = [ROOT / "crates" / "sensormodels" / "src", ROOT / "crates" / "sensormodels-py" / "src"]
MAX_LINES = 60
#: The applications on top of the library: they may use the evaluation package.
APPLICATIONS = {
    "sensormodels.cli",
    "sensormodels.cli_benchmark",
    "sensormodels.cli_landmarks",
    "sensormodels.demo",
}
EVALUATION = "sensormodels.evaluation"


def python_modules() -> dict[str, Path]:
    """Dotted name -> file of every module of the package."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def python_imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that ``name`` imports anywhere in its file (lazy imports in a
    function count: they are the usual way of hiding a circle)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for target in targets:
            # The longest module prefix of the imported name.
            parts = target.split(".")
            for k in range(len(parts), 0, -1):
                candidate = ".".join(parts[:k])
                if candidate in modules and candidate != name:
                    found.add(candidate)
                    break
    # A package's own submodules are its contents, not a dependency that can close a circle.
    return {m for m in found if not (path.name == "__init__.py" and m.startswith(name + "."))}


def rust_modules(src: Path) -> dict[str, Path]:
    """Module path (``crate::a::b``) -> file of one crate."""
    out = {}
    for path in sorted(src.rglob("*.rs")):
        parts = list(path.relative_to(src).with_suffix("").parts)
        if parts[-1] in ("mod", "lib"):
            parts.pop()
        out["::".join(["crate", *parts])] = path
    return out


def strip_rust_tests(text: str) -> str:
    """The file without its ``#[cfg(test)] mod tests { ... }`` block (tests may use anything)."""
    at = text.find("#[cfg(test)]\nmod tests")
    return text if at < 0 else text[:at]


def rust_imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The crate's modules that ``name`` refers to by a ``crate::`` or ``super::`` path."""
    text = strip_rust_tests(path.read_text())
    text = re.sub(r"//[^\n]*", "", text)
    is_dir = path.name in ("mod.rs", "lib.rs")
    own = name if is_dir else name.rpartition("::")[0]
    found = set()
    # use a::{b, c::{d}} is expanded one level: enough for this code base's use lines.
    children = {c.rpartition("::")[2] for c in modules if c.rpartition("::")[0] == name}
    pattern = r"(?<![\w:])(crate|super|self|\w+)((?:::\w+)*)(?:::\{([^;]*?)\})?"
    for m in re.finditer(pattern, text):
        if not (m.group(2) or m.group(3)):
            continue
        head = {"crate": "crate", "super": own.rpartition("::")[0] if is_dir else own}.get(
            m.group(1), own
        )
        if m.group(1) not in ("crate", "super", "self"):
            if not is_dir or m.group(1) not in children:
                continue  # another crate's path (std::, rayon::) or a type's (Vec::new)
            head = f"{name}::{m.group(1)}"
        base = head + m.group(2)
        branches = [""]
        if m.group(3):
            branches = ["::" + b.strip().split("::")[0] for b in m.group(3).split(",") if b.strip()]
        for branch in branches:
            parts = (base + branch).split("::")
            for k in range(len(parts), 0, -1):
                candidate = "::".join(parts[:k])
                if candidate in modules:
                    if candidate != name:
                        found.add(candidate)
                    break
    return found


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    sys.setrecursionlimit(10_000)
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def python_graph() -> dict[str, set[str]]:
    modules = python_modules()
    return {name: python_imports(name, path, modules) for name, path in modules.items()}


def rust_graphs() -> Iterator[tuple[Path, dict[str, set[str]]]]:
    for src in CRATES:
        modules = rust_modules(src)
        yield src, {name: rust_imports(name, path, modules) for name, path in modules.items()}


def evaluation_users() -> list[str]:
    """Library modules (not the evaluation package, not the applications) importing it."""
    return sorted(
        name
        for name, deps in python_graph().items()
        if not name.startswith(EVALUATION)
        and name not in APPLICATIONS
        and any(d == EVALUATION or d.startswith(EVALUATION + ".") for d in deps)
    )


def long_python_functions() -> list[str]:
    """Functions of the library (not the evaluation package) longer than MAX_LINES, docstrings
    and decorators counted."""
    out = []
    for name, path in python_modules().items():
        if name.startswith(EVALUATION):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                lines = (node.end_lineno or node.lineno) - first + 1
                if lines > MAX_LINES:
                    out.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({lines})")
    return out


FN = re.compile(r"^(\s*)(?:pub(?:\([^)]*\))?\s+)?(?:unsafe\s+)?fn\s+(\w+)", re.M)


def long_rust_functions() -> list[str]:
    """Functions of both crates (test modules aside) longer than MAX_LINES, counted from the
    ``fn`` line (with its attributes) to the closing brace at the same indentation (``///``
    documentation sits above the ``fn`` line and is not counted)."""
    out = []
    for src in CRATES:
        for path in sorted(src.rglob("*.rs")):
            lines = strip_rust_tests(path.read_text()).split("\n")
            for m in FN.finditer("\n".join(lines)):
                start = "\n".join(lines).count("\n", 0, m.start())
                indent = m.group(1)
                if lines[start].rstrip().endswith(";"):
                    continue  # a declaration (extern)
                end = next(
                    (i for i in range(start + 1, len(lines)) if lines[i] == indent + "}"),
                    start,
                )
                first = start
                while first > 0 and lines[first - 1].strip().startswith("#["):
                    first -= 1
                if end - first + 1 > MAX_LINES:
                    rel = path.relative_to(ROOT)
                    out.append(f"{rel}:{start + 1} {m.group(2)} ({end - first + 1})")
    return out


def findings() -> dict[str, list[str]]:
    """Every breach of the rules, by rule."""
    rust = []
    for src, graph in rust_graphs():
        rust += [f"{src.relative_to(ROOT)}: {' <-> '.join(c)}" for c in cycles(graph)]
    return {
        "python import circles": [" <-> ".join(c) for c in cycles(python_graph())],
        "rust module circles": rust,
        "library modules importing the evaluation package": evaluation_users(),
        f"python functions over {MAX_LINES} lines": long_python_functions(),
        f"rust functions over {MAX_LINES} lines": long_rust_functions(),
    }


if __name__ == "__main__":
    bad = 0
    for rule, items in findings().items():
        print(f"{rule}: {len(items)}")
        for item in items:
            print(f"  {item}")
        bad += len(items)
    sys.exit(1 if bad else 0)
