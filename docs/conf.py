"""Sphinx configuration of mimopi's documentation site (``pip install '.[docs]'``; see the README)."""

import inspect
import os
import pathlib

import mimopi

project = "mimopi"
author = "the mimopi developers"
release = version = mimopi.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "auto_examples/*.ipynb", "auto_examples/*.py", "auto_examples/*.zip"]
templates_path = ["_templates"]
html_theme = "alabaster"
html_static_path = []

autosummary_generate = True
numpydoc_show_class_members = False  # the class template lists the members itself
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
myst_heading_anchors = 3
suppress_warnings = ["myst.header"]

os.environ.setdefault("MPLBACKEND", "Agg")
sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
}


def _qualified(module, name):
    obj = getattr(module, name)
    role = "class" if inspect.isclass(obj) else "func" if callable(obj) else "data"
    return f":{role}:`mimopi.{name}`"


API_PAGE = pathlib.Path(__file__).with_name("api.rst")


def write_api_reference(path=API_PAGE):
    """api.rst from ``mimopi.__all__`` and the namespaces' ``__all__``: every public name, each documented once."""
    flat = [n for n in mimopi.__all__ if not inspect.ismodule(getattr(mimopi, n)) and n != "__version__"]
    seen = {id(getattr(mimopi, n)) for n in flat}
    lines = ["API reference", "=============", "", ".. currentmodule:: mimopi", ""]
    lines += ["Every public name of :mod:`mimopi` (the flat API) and of its namespaces; the modules behind them are"]
    lines += ["private. This page is generated from ``__all__`` when the site is built.", ""]
    lines += ["The flat API", "------------", "", ".. autosummary::", "   :toctree: generated", "   :nosignatures:", ""]
    lines += [f"   {n}" for n in flat]
    for ns in (n for n in mimopi.__all__ if inspect.ismodule(getattr(mimopi, n))):
        mod = getattr(mimopi, ns)
        names = [k for k in getattr(mod, "__all__", ()) if not inspect.ismodule(getattr(mod, k, None))]
        again = [k for k in names if id(getattr(mod, k)) in seen]
        own = [k for k in names if id(getattr(mod, k)) not in seen]
        lines += ["", f"mimopi.{ns}", "-" * (7 + len(ns)), "", f".. automodule:: mimopi.{ns}", "   :no-members:", ""]
        if again:
            lines += ["Also in the flat API above: " + ", ".join(_qualified(mod, k) for k in again) + ".", ""]
        if own:
            lines += [f".. currentmodule:: mimopi.{ns}", "", ".. autosummary::", "   :toctree: generated"]
            lines += ["   :nosignatures:", ""] + [f"   {k}" for k in own]
    text = "\n".join(lines) + "\n"
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


write_api_reference()
