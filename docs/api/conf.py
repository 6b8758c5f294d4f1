"""Sphinx configuration of the API reference (``docs/api``), built from the docstrings with numpydoc.

Build: ``python -m sphinx -W -b html docs/api docs/api/_build`` (the test suite builds it with warnings as
errors, ``tests/test_api_docs.py``).
"""

project = "kkv-analysis"
author = "kkv-analysis developers"
extensions = ["sphinx.ext.autodoc", "numpydoc"]
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the signatures stay short; the numpydoc sections give the types
numpydoc_show_class_members = False  # the members are documented by autodoc itself (no stub pages)
numpydoc_class_members_toctree = False
exclude_patterns = ["_build"]
html_theme = "alabaster"
