"""The type stub (python/racesim/_racesim.pyi) against the compiled module, as mypy's stubtest
would check it: the same public names, the same parameters in the same order and kind for every
function and method PyO3 gives a signature, properties where the module has getters. And the
env option names, written in several places, against the one list Rust exports
(`racesim.DEFAULTS`)."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

import racesim
from racesim import _racesim

STUB = Path(racesim.__file__).with_name("_racesim.pyi")


def _stub() -> ast.Module:
    return ast.parse(STUB.read_text())


def _public(names) -> set[str]:
    return {n for n in names if not n.startswith("_")}


def _stub_names(body) -> dict[str, ast.AST]:
    out: dict[str, ast.AST] = {}
    for node in body:
        if isinstance(node, ast.FunctionDef | ast.ClassDef):
            out.setdefault(node.name, node)  # overloads: the first stands for all
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = node
    return out


def _params(fn: ast.FunctionDef) -> list[tuple[str, str]]:
    """(name, kind) of a stub function's parameters, self/cls left out."""
    a = fn.args
    out = [(p.arg, "positional") for p in a.posonlyargs + a.args]
    if a.vararg:
        out.append((a.vararg.arg, "*args"))
    out += [(p.arg, "keyword") for p in a.kwonlyargs]
    if a.kwarg:
        out.append((a.kwarg.arg, "**kwargs"))
    return [p for p in out if p[0] not in ("self", "cls")]


KINDS = {
    inspect.Parameter.POSITIONAL_ONLY: "positional",
    inspect.Parameter.POSITIONAL_OR_KEYWORD: "positional",
    inspect.Parameter.VAR_POSITIONAL: "*args",
    inspect.Parameter.KEYWORD_ONLY: "keyword",
    inspect.Parameter.VAR_KEYWORD: "**kwargs",
}


def _runtime_params(obj) -> list[tuple[str, str]] | None:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return None  # no text signature: nothing to compare
    return [(n, KINDS[p.kind]) for n, p in sig.parameters.items() if n not in ("self", "cls")]


def test_the_stub_names_exactly_the_modules_public_names():
    stub = _stub_names(_stub().body)
    assert _public(stub) == _public(dir(_racesim)), (
        f"only in the stub: {sorted(_public(stub) - _public(dir(_racesim)))}; "
        f"only in the module: {sorted(_public(dir(_racesim)) - _public(stub))}"
    )
    for cls in (n for n in stub.values() if isinstance(n, ast.ClassDef)):
        runtime = getattr(_racesim, cls.name)
        members = _stub_names(cls.body)
        assert _public(members) == _public(vars(runtime)), cls.name


def test_every_signature_in_the_stub_is_the_modules():
    stub = _stub_names(_stub().body)
    checked = 0
    for name, node in stub.items():
        if isinstance(node, ast.FunctionDef):
            items = [(name, node, getattr(_racesim, name))]
        elif isinstance(node, ast.ClassDef):
            runtime = getattr(_racesim, name)
            items = [
                # the constructor's signature is the class's (PyO3 defines __new__)
                (f"{name}()", fn, runtime)
                if m == "__init__"
                else (f"{name}.{m}", fn, vars(runtime)[m])
                for m, fn in _stub_names(node.body).items()
                if isinstance(fn, ast.FunctionDef) and (not m.startswith("_") or m == "__init__")
            ]
        else:
            continue
        for qual, fn, obj in items:
            is_property = any(
                isinstance(d, ast.Name) and d.id == "property" for d in fn.decorator_list
            )
            if isinstance(obj, property) or type(obj).__name__ == "getset_descriptor":
                assert is_property, f"{qual} is a property in the module, not in the stub"
                continue
            assert not is_property, f"{qual} is a property in the stub, a method in the module"
            runtime = _runtime_params(obj)
            if runtime is None:
                continue
            assert _params(fn) == runtime, f"{qual}: stub {_params(fn)} != module {runtime}"
            checked += 1
    assert checked >= 10  # the comparison ran (PyO3 gives these signatures)


ENV_ONLY = {"num_envs", "track", "seed", "render_mode", "autoreset_mode", "copy"}
"""RaceVectorEnv's arguments that are not env options (the batch, the track, its seed, Gymnasium's
own), so have no default in racesim.DEFAULTS."""


@pytest.mark.parametrize(
    "name, callable_, not_options",
    [
        ("RaceVectorEnv", lambda: racesim.RaceVectorEnv.__init__, ENV_ONLY),
        ("Batch", lambda: _racesim.Batch, {"track", "num_envs", "seed", "autoreset"}),
    ],
)
def test_the_env_options_are_the_defaults_rust_exports(name, callable_, not_options):
    params = set(inspect.signature(callable_()).parameters) - {"self"}
    options = params - not_options - {"normalized_actions"}  # a flag of the action space
    assert options == set(racesim.DEFAULTS), (
        f"{name}: only as arguments {sorted(options - set(racesim.DEFAULTS))}, only in "
        f"DEFAULTS {sorted(set(racesim.DEFAULTS) - options)}"
    )
