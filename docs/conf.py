"""Sphinx configuration of ftik's documentation.

Build (warnings are errors, as in CI)::

    pip install -e ".[docs]"
    sphinx-build -W --keep-going -b html docs docs/_build/html

The API pages under ``docs/api/`` are generated here from the package itself (one page per
public module, found with :mod:`pkgutil`), so a new or split module gets its page without
editing the docs. The CLI page is generated from :func:`ftik.tools.cli.build_parser` by
sphinx-argparse, the example gallery by executing ``examples/*.py`` (sphinx-gallery).
"""

from __future__ import annotations

import importlib
import inspect
import os
import pkgutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MPLBACKEND", "Agg")

import ftik  # noqa: E402

project = "ftik"
author = "the ftik developers"
copyright = "2026, the ftik developers"  # noqa: A001
release = version = ftik.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "sphinx_autodoc_typehints",
    "myst_parser",
    "sphinxarg.ext",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "**.ipynb_checkpoints", "auto_examples/*.ipynb", "auto_examples/*.py"]
html_theme = "furo"
smartquotes = False  # option names such as --ee-frame in help texts stay as typed
html_title = f"ftik {release}"

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# -- autodoc ----------------------------------------------------------------------------------
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_typehints = "description"  # sphinx-autodoc-typehints moves the hints into the text
typehints_use_signature = False
typehints_use_signature_return = False
always_document_param_types = False
typehints_document_rtype = True
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
napoleon_attr_annotations = True

# -- sphinx-gallery ---------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/.*\.py$",  # execute every example
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "image_scrapers": ("matplotlib",),
    "abort_on_example_error": True,
    "show_memory": False,
}

# -- generated API pages ----------------------------------------------------------------------
API = HERE / "api"


def _public_modules() -> list[str]:
    """Every module of the ftik package whose dotted name has no ``_``-prefixed part."""
    names = ["ftik"]
    for info in pkgutil.walk_packages(ftik.__path__, "ftik."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return sorted(names)


def _reexported(module: str) -> list[str]:
    """Names of ``module`` that ``ftik`` itself exports (documented once, on the ``ftik`` page)."""
    mod = importlib.import_module(module)
    out = []
    for name in ftik.__all__:
        obj = getattr(ftik, name)
        if inspect.ismodule(obj):
            continue
        if getattr(obj, "__module__", None) == module and getattr(mod, name, None) is obj:
            out.append(name)
    return out


def _write_api() -> None:
    API.mkdir(exist_ok=True)
    modules = _public_modules()
    pages = {}
    for module in modules:
        title = f"``{module}``"
        lines = [title, "=" * len(title), "", f".. automodule:: {module}"]
        if module == "ftik":
            lines += [
                "",
                "The public API: everything ``import ftik`` exports (``ftik.__all__``). The",
                "other pages of this section document each module where it is defined.",
                "",
            ]
        else:
            lines.append("   :ignore-module-all:")  # each object on its defining module's page
            skip = _reexported(module)
            if skip:
                lines.append(f"   :exclude-members: {', '.join(skip)}")
                lines += [
                    "",
                    "Also here, documented on the :doc:`ftik` page: "
                    + ", ".join(
                        f":class:`ftik.{n}`" if inspect.isclass(getattr(ftik, n)) else f":func:`ftik.{n}`" for n in skip
                    )
                    + ".",
                    "",
                ]
        pages[module] = "\n".join(lines) + "\n"
    index = [
        "API reference",
        "=============",
        "",
        "Generated from the docstrings. :doc:`ftik` is the public API; the other pages are the",
        "modules (objects that ``ftik`` re-exports are documented on the :doc:`ftik` page only).",
        "",
        ".. toctree::",
        "   :maxdepth: 1",
        "",
    ] + [f"   {m}" for m in modules]
    pages["index"] = "\n".join(index) + "\n"
    for stale in API.glob("*.rst"):
        if stale.stem not in pages:
            stale.unlink()
    for name, text in pages.items():
        target = API / f"{name}.rst"
        if not target.exists() or target.read_text() != text:  # keep incremental builds incremental
            target.write_text(text)


_write_api()


def _skip_foreign(app, what, name, obj, skip, options):  # noqa: ANN001, ANN202 - Sphinx event signature
    """Skip members a module merely imports from another library (rich's columns in the CLI...):
    their annotations refer to names ftik's docs cannot resolve."""
    module = getattr(obj, "__module__", None)
    if (
        what == "module"
        and isinstance(module, str)
        and not module.startswith("ftik")
        and (inspect.isclass(obj) or inspect.isfunction(obj))
    ):
        return True
    return None


def _lookup(dotted: str) -> object | None:
    """The object a dotted name refers to (module prefix imported, the rest by attribute)."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj: object = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for attr in parts[i:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        return obj
    return None


def _resolve_reexport(app, env, node, contnode):  # noqa: ANN001, ANN202 - Sphinx event signature
    """Resolve a reference to a re-exported name (``ftik.tools.campaign.RunSpec``,
    ``ftik.qp.fault_box`` written where the object is documented under another name) through
    the object's defining module, so docstrings may name objects as users import them."""
    if node.get("refdomain") != "py" or not str(node.get("reftarget", "")).startswith("ftik."):
        return None
    obj = _lookup(node["reftarget"])
    module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if not isinstance(module, str) or not isinstance(qualname, str):
        return None
    domain = env.get_domain("py")
    for target in (f"{module}.{qualname}", f"ftik.{qualname}"):
        if target != node["reftarget"] and target in domain.objects:
            return domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"], target, node, contnode)
    return None


def setup(app):  # noqa: ANN001, ANN201
    app.connect("autodoc-skip-member", _skip_foreign)
    app.connect("missing-reference", _resolve_reexport)
