"""SSP export and import: a write_ssp -> read_ssp round trip, and archives that must be refused."""
from __future__ import annotations

import os
import zipfile

import pytest
from fmpy import read_model_description

from master.errors import HilsError
from master.ssp import read_ssp, write_ssp
from master.system import Connection, System


def connectors(fmu):
    md = read_model_description(str(fmu))
    return [(v.name, v.causality, "Real", v.unit or "") for v in md.modelVariables
            if v.causality in ("input", "output", "parameter")]


def sample_system(fmus, stop=2.5):
    s = System("rt", start=0.5, stop=stop, step=2e-3, description="round trip")
    s.add("src", fmus["source", 2], {"amplitude": 1.5, "frequency": 0.1 + 0.2, "offset": -1e-17})
    s.add("g1", fmus["gain", 3], {"k": 2.0, "c": 1 / 3})
    s.add("g2", fmus["gain", 2])  # no parameters: no .ssv
    s.add("int", fmus["integrator", 2], {"x0": 0.25}, step_multiple=4)
    s.connect("src.y", "g1.u")
    s.connect("g1.y", "g2.u")
    s.connect("g2.y", "int.u")
    return s


def read(path):
    system, tmp = read_ssp(path)
    return system, tmp


def check_round_trip(fmus, s, tmp_path):
    conns = {name: connectors(spec.source) for name, spec in s.components.items()}
    out = write_ssp(s, tmp_path / "sub" / "rt.ssp", conns)
    assert out.exists() and not out.with_suffix(".ssp.part").exists()
    back, tmp = read(out)
    try:
        assert back.name == s.name and back.description == s.description
        assert back.start == s.start and back.stop == s.stop and back.step == s.step
        assert list(back.components) == list(s.components)
        for name, spec in s.components.items():
            b = back.components[name]
            assert b.parameters == spec.parameters, name
            assert all(type(b.parameters[k]) is float for k in b.parameters)
            assert b.step_multiple == spec.step_multiple, name
            assert b.source.read_bytes() == spec.source.read_bytes(), name  # the embedded FMU, byte for byte
        assert back.connections == s.connections
        assert back.connections[0] == Connection("src", "y", "g1", "u")
    finally:
        if tmp is not None:
            tmp.cleanup()
    return out


def test_round_trip(fmus, tmp_path):
    check_round_trip(fmus, sample_system(fmus), tmp_path)


def test_round_trip_without_stop_time(fmus, tmp_path):
    check_round_trip(fmus, sample_system(fmus, stop=None), tmp_path)


def test_round_trip_runs(fmus, tmp_path):
    """The system read back runs and gives the same numbers as the original."""
    import numpy as np
    import pyarrow.parquet as pq

    from master.execution import Execution
    from master.recorder import Recorder

    s = sample_system(fmus, stop=None)
    out = write_ssp(s, tmp_path / "rt.ssp", {n: connectors(c.source) for n, c in s.components.items()})
    back, tmp = read(out)
    try:
        r1 = Execution(s, "jacobi", [Recorder(tmp_path / "a.parquet")], stop=0.7).run()
        r2 = Execution(back, "jacobi", [Recorder(tmp_path / "b.parquet")], stop=0.7).run()
    finally:
        tmp.cleanup()
    assert r1.error is None and r2.error is None
    a, b = pq.read_table(tmp_path / "a.parquet"), pq.read_table(tmp_path / "b.parquet")
    assert a.column_names == b.column_names
    for c in a.column_names:
        assert np.array_equal(a[c].to_numpy(), b[c].to_numpy()), c


def test_same_fmu_file_embedded_once(fmus, tmp_path):
    s = sample_system(fmus, stop=None)
    out = write_ssp(s, tmp_path / "rt.ssp", {n: connectors(c.source) for n, c in s.components.items()})
    names = zipfile.ZipFile(out).namelist()
    assert names.count("resources/native_source_fmi2.fmu") == 1
    assert "resources/g2.ssv" not in names and "resources/g1.ssv" in names


SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" name="bad" version="1.0">
  <ssd:System name="bad">
    <ssd:Elements>
      <ssd:Component name="x" source="{source}" type="application/x-fmu-sharedlibrary"/>
    </ssd:Elements>
  </ssd:System>
</ssd:SystemStructureDescription>
"""


@pytest.mark.parametrize("source", ["../outside.fmu", "resources/../../outside.fmu", "/etc/outside.fmu"])
def test_component_source_outside_the_archive(fmus, tmp_path, source):
    (tmp_path / "outside.fmu").write_bytes(fmus["gain", 2].read_bytes())
    ssp = tmp_path / "a" / "bad.ssp"
    ssp.parent.mkdir()
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", SSD.format(source=source))
    with pytest.raises(HilsError, match="points outside the archive") as e:
        read_ssp(ssp)
    assert str(ssp) in str(e.value)


def test_archive_member_outside_the_archive(tmp_path):
    ssp = tmp_path / "slip.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", SSD.format(source="resources/x.fmu"))
        zf.writestr("../../evil.txt", "x")
    with pytest.raises(HilsError, match="points outside the archive"):
        read_ssp(ssp)
    assert not (tmp_path.parent / "evil.txt").exists()


def test_corrupt_ssp(tmp_path):
    ssp = tmp_path / "corrupt.ssp"
    ssp.write_bytes(os.urandom(4096))
    with pytest.raises(HilsError, match="corrupt") as e:
        read_ssp(ssp)
    assert str(ssp) in str(e.value)


def test_ssp_without_ssd_and_with_bad_xml(tmp_path):
    ssp = tmp_path / "empty.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("readme.txt", "nothing")
    with pytest.raises(HilsError, match="no SystemStructure.ssd"):
        read_ssp(ssp)
    ssp = tmp_path / "badxml.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", "<ssd:SystemStructureDescription")
    with pytest.raises(HilsError, match="not valid XML"):
        read_ssp(ssp)
    with pytest.raises(HilsError, match="no such SSP file"):
        read_ssp(tmp_path / "missing.ssp")
