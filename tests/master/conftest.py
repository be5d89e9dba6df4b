"""Shared fixtures for the master tests: the native C FMUs, built once per session, and FMU rewriting helpers."""
from __future__ import annotations

import re
import zipfile
from pathlib import Path

import pytest

from tests.native.build import build_all, build_native


@pytest.fixture(scope="session")
def native_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("native_master")


@pytest.fixture(scope="session")
def fmus(native_dir) -> dict[tuple[str, int], Path]:
    """(kind, fmi_version) -> .fmu path, for every native kind."""
    return build_all(native_dir)


@pytest.fixture(scope="session")
def build(native_dir):
    """build(kind, version, identifier): a copy with its own model identifier (distinct shared library)."""
    def _build(kind: str, version: int, identifier: str) -> Path:
        return build_native(kind, version, native_dir, identifier)
    return _build


def rewrite_md(src: Path, dst: Path, edit) -> Path:
    """Copy the FMU `src` to `dst`, passing its modelDescription.xml text through `edit(text) -> text`."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                new = edit(data.decode("utf-8"))
                assert new != data.decode("utf-8"), "the edit changed nothing"
                data = new.encode("utf-8")
            zout.writestr(item, data)
    return dst


def set_unit(text: str, variable: str, unit: str) -> str:
    """Give `variable` the unit attribute `unit` (FMI 2 <Real .../> child or FMI 3 <Float64 .../>)."""
    pat2 = re.compile(rf'(<ScalarVariable name="{re.escape(variable)}"[^>]*>\s*<Real)')
    if pat2.search(text):
        return pat2.sub(rf'\1 unit="{unit}"', text, count=1)
    pat3 = re.compile(rf'(<Float64 name="{re.escape(variable)}")')
    return pat3.sub(rf'\1 unit="{unit}"', text, count=1)


def add_units(text: str, units: list[str]) -> str:
    """Declare UnitDefinitions (before DefaultExperiment), replacing any there are."""
    base = {"m": 'm="1"', "s": 's="1"', "Hz": 's="-1"', "1/s": 's="-1"'}
    body = "".join(f'    <Unit name="{u}"><BaseUnit {base[u]}/></Unit>\n' for u in units)
    text = re.sub(r"\s*<UnitDefinitions>.*?</UnitDefinitions>\n", "\n", text, flags=re.S)
    return text.replace("  <DefaultExperiment", f"  <UnitDefinitions>\n{body}  </UnitDefinitions>\n  <DefaultExperiment", 1)
