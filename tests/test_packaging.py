"""The package as PyPI would show it: licence, metadata, a description whose links work off GitHub."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib", reason="tomllib is in the standard library from Python 3.11")

ROOT = Path(__file__).resolve().parents[1]


def test_the_licence_and_its_metadata():
    assert "Apache License" in (ROOT / "LICENSE").read_text() and \
        "Version 2.0, January 2004" in (ROOT / "LICENSE").read_text()
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "Apache-2.0"  # the SPDX expression, not the deprecated table
    assert "LICENSE" in project["license-files"]
    assert project["authors"] and project["urls"]
    assert any(c.startswith("Programming Language :: Python :: 3.") for c in project["classifiers"])


def test_the_package_description_has_no_relative_links():
    """The README is the package description: a relative link or image there is broken on PyPI."""
    readme = (ROOT / "README.md").read_text()
    targets = re.findall(r"!?\[[^\]]*\]\(([^)]+)\)", readme) + re.findall(r"""<img[^>]+src=["']([^"']+)""",
                                                                          readme)
    relative = [t for t in targets if not re.match(r"https?://", t)]
    assert not relative, relative
