"""Sphinx configuration of the flycas documentation site.

Build (from the repository root; ``pip install ".[docs]"`` first)::

    python -m sphinx -W -b html docs docs/_build/html

``-W`` turns every warning into an error: broken cross-references (``nitpicky``), a public name of ``flycas`` or
``flycas.periodic`` without a docstring (``_ext/flycas_docs.py``), a notebook or gallery example that fails.
"""

from __future__ import annotations

import os
import pathlib
import sys
import warnings

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

import flycas  # noqa: E402

project = "flycas"
author = "flycas developers"
copyright = "flycas developers (MIT licence)"
version = release = flycas.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_nb",
    "sphinxarg.ext",
    "sphinx_gallery.gen_gallery",
    "sphinx_copybutton",
    "sphinx-mathjax-offline",   # MathJax 3 copied into _static: equations render without a network
    "flycas_docs",              # the generated reference pages and the docstring check (docs/_ext)
]

# --- sources -------------------------------------------------------------------------------------------------
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
smartquotes = False          # values such as 'shooting' are shown as typed in a problem file
exclude_patterns = [
    "_build",
    "readme_parts",            # the developers' README notes, not part of the site
    "data",                    # committed result files (read by the gallery and the results page)
    "figures",                 # committed PNGs (included by the results page)
    "ARCHITECTURE.md",         # included by developers.md
    "examples",                # sphinx-gallery's sources; it writes the pages to auto_examples/
    "auto_examples/*.ipynb",
    "auto_examples/*.py",
    "auto_examples/*.zip",
    "auto_examples/*.md5",
    "auto_examples/*.json",
    "notebooks/.ipynb_checkpoints",
    "**/.ipynb_checkpoints",
    "Thumbs.db",
    ".DS_Store",
]

# --- MyST and myst-nb: the notebooks are executed (and committed with outputs) by the test suite ---------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist", "attrs_inline"]
myst_heading_anchors = 3
myst_ref_domains = ["std", "py"]   # [`flycas.params`](#flycas.params) in docs/MODEL.md links the module here and reads as text on GitHub
myst_dmath_double_inline = True
nb_execution_mode = "off"
nb_merge_streams = True
nb_output_stderr = "remove"

# --- autodoc and numpydoc: the public names only, listed from __all__ by flycas_docs --------------------------
autodoc_member_order = "bysource"
autodoc_typehints = "none"          # numpydoc sections carry the types; signatures stay readable
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()
# numpydoc reports a malformed section (e.g. "Attributes (...)") as a Python warning, which -W does not see: an error
warnings.filterwarnings("error", message="Unknown section", category=UserWarning, module="numpydoc")

# --- cross-references: a broken one is a warning (and so an error under -W) ---------------------------------
nitpicky = True
nitpick_ignore_regex = [
    # names of other packages (no network here, so no intersphinx inventories)
    (r"py:.*", r"(np|numpy|ca|casadi|xr|xarray|scipy|dask|concurrent|pathlib|os|typing|collections|tomllib)\..*"),
    (r"py:.*", r"(float|int|str|bool|dict|list|tuple|set|object|callable|complex|None|Any|Sequence|Mapping)"),
    (r"py:.*", r"(ValueError|Exception|RuntimeError|UserWarning|Warning|KeyboardInterrupt|TypeError)"),
]

# --- the gallery: small examples executed at every build (seconds each) ----------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "matplotlib_animations": (True, "jshtml"),   # plot_09: the flight animated, frames embedded in the page
    "show_memory": False,
    "line_numbers": False,
    "min_reported_time": 1,
    "reset_modules_order": "both",
    "write_computation_times": False,   # its page would load a table script from a CDN
}

# --- HTML ----------------------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"flycas {release}"
html_static_path: list[str] = []
html_show_sourcelink = False
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "navbar_align": "left",
    "header_links_before_dropdown": 7,
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_context = {"default_mode": "light"}
# pages without sub-pages need no section navigation on the left
html_sidebars = {page: [] for page in ("index", "getting_started", "MODEL", "tutorials", "results", "developers")}
copybutton_prompt_text = r">>> |\.\.\. |\$ "
copybutton_prompt_is_regexp = True
