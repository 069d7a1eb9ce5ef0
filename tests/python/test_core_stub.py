"""_core.pyi against the compiled module: the same names at module and class level, the same
constants, and EnvConfig's fields typed as they are. A binding added without its stub fails here."""

import ast
from pathlib import Path

import numpy as np

import plumeseek
from plumeseek import _core

STUB = ast.parse((Path(plumeseek.__file__).parent / "_core.pyi").read_text())


def public(names) -> set[str]:
    return {n for n in names if not n.startswith("_")}


def defined(body) -> dict[str, ast.AST]:
    out = {}
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            out[node.name] = node
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = node
    return out


def test_the_stub_names_what_the_module_has():
    stubbed = defined(STUB.body)
    assert public(stubbed) == public(dir(_core)) - {"annotations"}
    for name, node in stubbed.items():
        if isinstance(node, ast.ClassDef):
            members = public(defined(node.body))
            actual = public(dir(getattr(_core, name)))
            assert members == actual, name


def test_the_stub_constants_are_the_module_values():
    for name, node in defined(STUB.body).items():
        if isinstance(node, ast.AnnAssign) and node.value is not None and not name.startswith("_"):
            assert ast.literal_eval(node.value) == getattr(_core, name), name


def test_the_compiled_core_says_its_version_and_build():
    assert _core.__version__ == plumeseek.__version__
    assert _core.BUILD_INFO.startswith("Eigen 3.")


def test_envconfig_fields_are_typed_as_they_are():
    fields = {
        name: node
        for name, node in defined(defined(STUB.body)["EnvConfig"].body).items()
        if isinstance(node, ast.AnnAssign) and not name.startswith("_")
    }
    config = _core.EnvConfig()
    assert set(fields) == set(config.to_dict())
    for name, node in fields.items():
        value = getattr(config, name)
        expected = "numpy.typing.NDArray[numpy.bool_]" if isinstance(value, np.ndarray) else type(value).__name__
        assert ast.unparse(node.annotation) == expected, name
