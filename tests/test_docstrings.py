"""Every public name is documented in numpydoc form, and every Examples section runs.

In the spirit of python-control's ``docstrings_test.py``: for each public
function and class of :mod:`mimopi` (``mimopi.__all__``, the namespaces'
``__all__`` and their public submodules) and each public method and property of
those classes, the docstring must exist, its Parameters section must name
exactly the parameters of the signature (``*args`` and ``**kwargs`` spelled so;
a record, a dataclass whose constructor takes exactly its fields, may list them
under Attributes instead), a function that returns a value must have a Returns
(or Yields) section, and a public function or class must have an Examples
section. Every Examples section is then run as a doctest on the installed package.
"""

from __future__ import annotations

import ast
import dataclasses
import doctest
import inspect
import pathlib
import re
import textwrap

import pytest

import mimopi

#: Names whose examples are too slow for this module (marked ``+SKIP``), and the test that runs them instead.
SLOW_EXAMPLES = {"reproduce": "tests/test_reproduce.py::quick_run runs the skipped examples"}

#: Examples that need an optional extra, and the module that extra installs: they skip without it.
EXTRA_EXAMPLES = {
    "closed_loop_system": "control",
    "Plant.from_control": "control",
    "Certificate.closed_loop": "control",
}

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
NAMESPACES = [name for name in mimopi.__all__ if inspect.ismodule(getattr(mimopi, name))]


# ------------------------------------------------------------------ the public names
def _is_ours(obj):
    return (getattr(obj, "__module__", None) or "").split(".")[0] == "mimopi"


def _module_members(module, prefix):
    """``(qualified name, object)`` of a namespace's public names; its public submodules' names too."""
    names = getattr(module, "__all__", None)
    if names is None:  # a submodule such as mimopi.examples.uav: the public names defined in it
        names = [
            n
            for n, v in vars(module).items()
            if not n.startswith("_") and getattr(v, "__module__", None) == module.__name__
        ]
    objects = [(name, getattr(module, name)) for name in names]
    for name, obj in objects:
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and _is_ours(obj):
            yield f"{prefix}{name}", obj
    for name, obj in objects:  # after the module's own names, so that a name it re-exports keeps the short form
        if inspect.ismodule(obj):
            yield from _module_members(obj, f"{prefix}{name}.")


def _entry_points():
    """``(qualified name, object)`` of every public function and class, each object once (first name wins)."""
    seen, out = set(), []
    for name in mimopi.__all__:
        obj = getattr(mimopi, name)
        if inspect.ismodule(obj):
            members = list(_module_members(obj, f"{name}."))
        elif inspect.isfunction(obj) or inspect.isclass(obj):
            members = [(name, obj)]
        else:
            members = []
        for qual, member in members:
            if id(member) not in seen:
                seen.add(id(member))
                out.append((qual, member))
    return out


def _class_members(cls):
    """``(name, kind, function)`` of the public methods and properties a class defines itself."""
    for name, raw in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(raw, property):
            yield name, "property", raw.fget
        elif isinstance(raw, staticmethod):
            yield name, "staticmethod", raw.__func__
        elif isinstance(raw, classmethod):
            yield name, "classmethod", raw.__func__
        elif inspect.isfunction(raw):
            yield name, "method", raw


def _records():
    """``(qualified name, kind, object)`` of every public function and class and of their methods and properties."""
    out = []
    for qual, obj in _entry_points():
        out.append((qual, "class" if inspect.isclass(obj) else "function", obj))
        if inspect.isclass(obj):
            out += [(f"{qual}.{name}", kind, fn) for name, kind, fn in _class_members(obj)]
    return out


RECORDS = _records()


# ------------------------------------------------------------------ numpydoc parsing
_SECTION = re.compile(r"^(?P<title>[A-Z][A-Za-z ]+)\n(?P<rule>-{3,})$", re.MULTILINE)


def sections(doc):
    """``{title: body}`` of a numpydoc docstring (the summary under ``""``)."""
    doc = inspect.cleandoc(doc)
    heads = [m for m in _SECTION.finditer(doc) if len(m.group("rule")) == len(m.group("title"))]
    out = {"": doc[: heads[0].start()] if heads else doc}
    for m, nxt in zip(heads, heads[1:] + [None]):
        out[m.group("title")] = doc[m.end() : nxt.start() if nxt else len(doc)].strip("\n")
    return out


def documented_parameters(body):
    """The names a Parameters section documents: ``name : type``, ``a, b : type``, ``*args``, ``**kwargs``."""
    names = []
    for line in body.splitlines():
        if not line.strip() or line[0].isspace():
            continue  # a description line
        head = line.split(" : ", 1)[0].strip()
        names += [n.strip() for n in head.split(",") if n.strip()]
    return names


def signature_parameters(fn, kind):
    params = list(inspect.signature(fn).parameters.values())
    if kind in ("method", "classmethod", "property") and params:
        params = params[1:]  # self / cls
    names = []
    for p in params:
        if p.name.startswith("_"):
            continue
        names.append({p.VAR_POSITIONAL: f"*{p.name}", p.VAR_KEYWORD: f"**{p.name}"}.get(p.kind, p.name))
    return names


def _class_signature_owner(cls):
    """The class's ``__init__`` when it is Python code (a builtin's, an exception's say, has no parameters to document)."""
    init = cls.__init__
    return init if inspect.isfunction(init) else None


def signature_section(obj, kind, parts):
    """``(title, body)`` of the section that must document the signature: Parameters, or for a record, Attributes.

    A dataclass whose constructor takes exactly its fields documents them once, under Attributes (numpydoc's
    section for a class's fields, used by the result records); a second list under Parameters would only drift.
    """
    if kind == "class" and "Parameters" not in parts and dataclasses.is_dataclass(obj):
        fields = [f.name for f in dataclasses.fields(obj) if f.init]
        if fields == signature_parameters(obj.__init__, "method"):
            return "Attributes", parts.get("Attributes", "")
    return "Parameters", parts.get("Parameters", "")


def returns_a_value(fn):
    """Does ``fn``'s own body (not a nested function's) ``return`` a value or ``yield``?"""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    except (OSError, TypeError, SyntaxError):
        return True
    node = tree.body[0]
    stack = list(node.body)
    while stack:
        sub = stack.pop()
        if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue
        if isinstance(sub, (ast.Yield, ast.YieldFrom)):
            return True
        if (
            isinstance(sub, ast.Return)
            and sub.value is not None
            and not (isinstance(sub.value, ast.Constant) and sub.value.value is None)
        ):
            return True
        stack.extend(ast.iter_child_nodes(sub))
    return False


def _own_doc(obj, kind):
    """A class's own docstring; a method's may be inherited from the method it overrides (numpydoc's rule)."""
    if kind != "class":
        return inspect.getdoc(obj)
    doc = obj.__doc__
    if doc and doc.startswith(f"{obj.__name__}("):
        return None  # the signature a dataclass writes when the class has no docstring
    return doc


# ------------------------------------------------------------------ the checks
@pytest.mark.parametrize("qual,kind,obj", [pytest.param(*record, id=record[0]) for record in RECORDS])
def test_numpydoc_docstring(qual, kind, obj):
    doc = _own_doc(obj, kind)
    assert doc and doc.strip(), f"{qual}: no docstring"
    parts = sections(doc)
    assert parts[""].strip(), f"{qual}: no summary line"
    if kind == "property":
        return
    fn = _class_signature_owner(obj) if kind == "class" else obj
    if fn is not None:
        wanted = signature_parameters(fn, "method" if kind == "class" else kind)
        title, body = signature_section(obj, kind, parts)
        documented = documented_parameters(body)
        missing = [n for n in wanted if n not in documented]
        extra = [n for n in documented if n not in wanted]
        assert not missing and not extra, f"{qual}: {title} section misses {missing}, documents unknown {extra}"
        assert len(documented) == len(set(documented)), f"{qual}: a parameter is documented twice: {documented}"
    if kind != "class" and returns_a_value(obj):
        assert "Returns" in parts or "Yields" in parts, f"{qual}: returns a value but has no Returns section"
    if kind in ("class", "function"):
        assert ">>>" in parts.get("Examples", ""), f"{qual}: no Examples section (a public entry point)"


def _doctests():
    finder = doctest.DocTestFinder(exclude_empty=True)
    tests = []
    for qual, obj in _entry_points():
        tests += [(t, qual) for t in finder.find(obj, qual, module=False, globs={})]
    for name in NAMESPACES:
        tests += [
            (t, name) for t in finder.find(getattr(mimopi, name), name, module=False, globs={}) if t.name == name
        ]  # the module docstring; its members are found above
    return sorted(tests, key=lambda item: item[0].name)


DOCTESTS = _doctests()


@pytest.mark.parametrize("test", [pytest.param(t, id=t.name) for t, _owner in DOCTESTS])
def test_examples_run(test, tmp_path, monkeypatch):
    if test.name in EXTRA_EXAMPLES:
        pytest.importorskip(EXTRA_EXAMPLES[test.name])
    monkeypatch.chdir(tmp_path)  # an example that writes a file writes it here
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    report = []
    try:
        runner.run(test, out=report.append, clear_globs=True)
    finally:
        _close_figures()
    assert runner.failures == 0, "".join(report)


def _close_figures():
    import sys

    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")


def test_examples_are_skipped_only_where_another_test_runs_them():
    skipped = sorted({owner for t, owner in DOCTESTS for ex in t.examples if ex.options.get(doctest.SKIP)})
    assert skipped == sorted(SLOW_EXAMPLES)


def test_the_walk_finds_the_public_api():
    names = {q for q, *_ in RECORDS}
    for expected in (
        "Plant",
        "Plant.from_sympy",
        "Box.grid",
        "reproduce",
        "plots.plot_field",
        "examples.uav_guidance",
        "InputError",
        "Limits.symmetric",
    ):
        assert expected in names
    assert not [q for q in names if q.split(".")[-1].startswith("_")]


def test_sections_and_parameters_are_parsed_as_numpydoc():
    doc = """Summary.

    Parameters
    ----------
    a, b : int
        Two.
    **kwargs
        Passed on.

    Returns
    -------
    float
    """
    parts = sections(doc)
    assert set(parts) == {"", "Parameters", "Returns"}
    assert documented_parameters(parts["Parameters"]) == ["a", "b", "**kwargs"]

    def f(x, *args, _private=None, **kw):
        def inner():
            return 1

        return x

    def g(x):
        def inner():
            return 1

        if x:
            return
        print(x)

    assert signature_parameters(f, "function") == ["x", "*args", "**kw"]
    assert returns_a_value(f) and not returns_a_value(g)


def test_a_record_documents_its_fields_under_attributes_and_nothing_else_does():
    fields = sections("""Summary.

    Attributes
    ----------
    a : int
    """)

    @dataclasses.dataclass
    class Record:
        a: int

    class Plain:
        def __init__(self, a):
            self.a = a

    @dataclasses.dataclass
    class Built:  # its own constructor: the fields are not its parameters
        a: int

        def __init__(self, b):
            self.a = b

    assert signature_section(Record, "class", fields) == ("Attributes", "a : int")
    assert signature_section(Plain, "class", fields) == ("Parameters", "")
    assert signature_section(Built, "class", fields) == ("Parameters", "")
    assert signature_section(Record, "class", {**fields, "Parameters": "a : int"}) == ("Parameters", "a : int")


def _source_root():
    """The repository's ``src/`` when the tests run from a clone, else the installed package."""
    src = pathlib.Path(__file__).resolve().parent.parent / "src"
    return src if src.is_dir() else pathlib.Path(mimopi.__file__).parent


def _source_files():
    root = _source_root()
    for path in sorted(root.rglob("*")):
        # compiled files and the metadata an editable install writes beside the package are not sources
        if path.is_file() and "__pycache__" not in path.parts and not any(p.endswith(".egg-info") for p in path.parts):
            yield path.relative_to(root).as_posix(), path


@pytest.mark.parametrize("path", [pytest.param(path, id=rel) for rel, path in _source_files()])
def test_no_file_under_src_mentions_the_developer_notes(path):
    # The docstrings state the maths or cite the paper's equations; the notes are not shipped.
    assert "SPEC" not in path.read_text(encoding="utf-8", errors="replace")
