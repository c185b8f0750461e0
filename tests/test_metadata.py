"""The project's legal and citation metadata: LICENSE as pyproject declares it, CITATION.cff valid CFF 1.2."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

yaml = pytest.importorskip("yaml")  # PyYAML (comes with the test tools' dependencies)

ROOT = Path(__file__).resolve().parent.parent
PERSON_KEYS = {"family-names", "given-names", "name-particle", "name-suffix", "affiliation"}


def test_license_file_is_the_mit_license_of_pyproject() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]  # SPDX (PEP 639)
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License\n")
    assert "Copyright (c)" in text and "The navgame developers" in text.splitlines()[2]
    assert "Permission is hereby granted, free of charge" in text
    assert 'THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND' in text


def test_citation_cff_names_the_developers_as_an_entity() -> None:
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    # CFF 1.2.0's required keys, and the values it shares with pyproject.toml
    assert cff["cff-version"] == "1.2.0"
    assert {"cff-version", "message", "title", "authors"} <= set(cff)
    assert cff["type"] in ("software", "dataset")
    assert cff["license"] == "MIT" and str(cff["version"]) == project["version"]
    # an entity author is a mapping with a non-empty `name` and no person keys
    assert cff["authors"] == [{"name": "The navgame developers"}]
    for ref in cff.get("references", []):
        assert {"type", "title", "authors"} <= set(ref)
        for author in ref["authors"]:
            assert isinstance(author, dict) and (author.get("name") or author.get("family-names"))
            if "name" in author:
                assert not PERSON_KEYS & set(author)
    assert "contributors" not in (ROOT / "CITATION.cff").read_text().split("references:")[0]
