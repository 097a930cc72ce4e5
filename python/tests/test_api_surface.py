"""The package's surface (issue 26): the namespace exports only its API and `__version__`;
`Mpc`, `Decision`, `Solution` and `OnlineMonitor` have a repr; and the type stub
`stlc/_stlc.pyi` matches the extension module: the same classes, methods, parameters (names,
kinds, literal defaults), properties and attributes."""

import ast
import inspect
import pathlib
import re

import numpy as np

import stlc
from stlc import _stlc

STUB = pathlib.Path(stlc.__file__).with_name("_stlc.pyi")
ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_the_namespace_is_the_api():
    public = {n for n in dir(stlc) if not n.startswith("_")}
    assert public == set(stlc.__all__) - {"__version__"}
    for leaked in ["List", "Mapping", "Optional", "Union", "os", "annotations"]:
        assert leaked not in public


def test_no_docstring_shows_rust_links_or_paths():
    """`help(stlc.fit)` once said "see [`episodes`]": a rustdoc link to a private Rust
    function, which a Python user cannot follow. Diagnostic codes (`stlc::...`) are fine."""
    found = []
    for name in stlc.__all__:
        obj = getattr(stlc, name)
        members = [(name, obj)]
        if inspect.isclass(obj):
            members += [(f"{name}.{k}", v) for k, v in vars(obj).items() if not k.startswith("__")]
        for where, member in members:
            doc = getattr(member, "__doc__", None) or ""
            found += [(where, m) for m in re.findall(r"\[`[^`]+`\]|\b[a-z_]+::[A-Za-z_:]+", doc)
                      if not m.startswith("stlc::")]
    assert len(stlc.__all__) > 10
    assert found == []


def test_version_is_the_packages():
    pyproject = (ROOT / "python" / "pyproject.toml").read_text()
    version = re.search(r'^version = "([^"]+)"', pyproject, flags=re.M).group(1)
    assert stlc.__version__ == version


def test_reprs():
    spec = stlc.Spec.parse("period 60 s;\ninput q in [0, 5];\noutput t in [0, 40];\n"
                           "spec s = always[0 s, 2 min] (t >= 20);\n")
    model = stlc.LinearModel([[0.9]], [[0.5]], period=60.0, states=["t"], inputs=["q"])
    mpc = stlc.Mpc(spec, model, horizon=3, cost={"outputs": {"t": (1.0, 21.0)}})
    assert repr(mpc) == ("Mpc(inputs=[\"q\"], horizon=3, end_sample=None, next_sample=0, "
                         "monitor=False)")
    d = mpc.plan(0, [21.0])
    assert re.fullmatch(r'Decision\(sample=0, status="optimal", inputs=\[[-0-9.e]+\]\)',
                        repr(d)), repr(d)
    s = stlc.solve(spec, model, [21.0], horizon=3)
    assert repr(s).startswith('Solution(status="optimal", rho=')
    assert repr(spec.online()).startswith("OnlineMonitor(")


def stub_module():
    return ast.parse(STUB.read_text())


def stub_params(fn: ast.FunctionDef):
    """(name, kind, default) of a stub function's parameters, without `self`."""
    a = fn.args
    out = []
    positional = a.posonlyargs + a.args
    defaults = [None] * (len(positional) - len(a.defaults)) + list(a.defaults)
    for arg, default in zip(positional, defaults):
        out.append((arg.arg, "positional", default))
    for arg, default in zip(a.kwonlyargs, a.kw_defaults):
        out.append((arg.arg, "keyword", default))
    return [p for p in out if p[0] not in ("self", "cls")]


def runtime_params(obj):
    sig = inspect.signature(obj)
    kinds = {inspect.Parameter.KEYWORD_ONLY: "keyword"}
    return [(p.name, kinds.get(p.kind, "positional"), p.default)
            for p in sig.parameters.values() if p.name not in ("self", "cls", "$self", "$cls")]


def compare(label, stub_fn, runtime):
    want = stub_params(stub_fn)
    got = runtime_params(runtime)
    assert [(n, k) for n, k, _ in want] == [(n, k) for n, k, _ in got], label
    for (name, _, sd), (_, _, rd) in zip(want, got):
        if sd is None or (isinstance(sd, ast.Constant) and sd.value is ...):
            continue
        value = ast.literal_eval(sd)
        assert rd == value, f"{label}: default of `{name}` is {rd!r} at run time, {value!r} in the stub"


def is_property(fn):
    return any(isinstance(d, ast.Name) and d.id == "property" for d in fn.decorator_list)


def test_the_stub_matches_the_extension_module():
    tree = stub_module()
    classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
    runtime_classes = {n for n, v in vars(_stlc).items() if isinstance(v, type)}
    assert set(classes) == runtime_classes
    functions = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    runtime_functions = {n for n, v in vars(_stlc).items() if callable(v) and not isinstance(v, type)}
    assert set(functions) == runtime_functions
    for name, fn in functions.items():
        compare(name, fn, getattr(_stlc, name))
    for name, node in classes.items():
        cls = getattr(_stlc, name)
        if issubclass(cls, BaseException):
            continue
        declared = set()
        for item in node.body:
            if isinstance(item, ast.FunctionDef):
                declared.add(item.name)
                if item.name == "__init__":
                    compare(f"{name}()", item, cls)
                elif is_property(item):
                    assert isinstance(inspect.getattr_static(cls, item.name),
                                      type(inspect.getattr_static(_stlc.Spec, "period"))), \
                        f"{name}.{item.name} is not a property at run time"
                elif not item.name.startswith("__"):
                    member = inspect.getattr_static(cls, item.name)
                    assert member is not None, f"{name}.{item.name}"
                    compare(f"{name}.{item.name}", item, getattr(cls, item.name))
            elif isinstance(item, ast.AnnAssign):
                declared.add(item.target.id)
                assert hasattr(cls, item.target.id), f"{name}.{item.target.id}"
        public = {m for m in vars(cls) if not m.startswith("_")}
        missing = public - declared
        assert not missing, f"{name}: {sorted(missing)} not in the stub"
