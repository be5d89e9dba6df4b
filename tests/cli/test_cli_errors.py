"""Every bad input ends with exit code 2 and one message naming the file, component, variable and time."""
from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pyarrow.csv as pacsv
import pytest

from tests.native.build import build_native

HILS = [sys.executable, "-m", "master.cli"]


def hils(*args, cwd=None):
    return subprocess.run(HILS + [str(a) for a in args], capture_output=True, text=True, cwd=cwd, timeout=300)


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    d = tmp_path_factory.mktemp("native")
    return {(k, v): build_native(k, v, d) for k in ("source", "gain", "discard", "nan") for v in (2, 3)}


def one_line_error(p) -> str:
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    err = [ln for ln in p.stderr.strip().splitlines() if ln.startswith("error:")]
    assert len(err) == 1, p.stderr
    assert "Traceback" not in p.stderr
    return err[0]


def test_missing_file(tmp_path):
    msg = one_line_error(hils("simulate", tmp_path / "nope.fmu"))
    assert "no such FMU file" in msg and "nope.fmu" in msg


def test_corrupt_zip(tmp_path):
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"PK\x03\x04 this is not a real archive" * 10)
    msg = one_line_error(hils("info", bad))
    assert "corrupt" in msg and "bad.fmu" in msg


def _rewrite(src: Path, dst: Path, fn) -> Path:
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for n in zi.namelist():
            data = zi.read(n)
            out = fn(n, data)
            if out is not None:
                zo.writestr(n, out)
    return dst


def test_invalid_model_description(native, tmp_path):
    bad = _rewrite(native[("gain", 2)], tmp_path / "badmd.fmu",
                   lambda n, d: d.replace(b"<ModelVariables>", b"<ModelVariablez>") if n == "modelDescription.xml"
                   else d)
    msg = one_line_error(hils("simulate", bad))
    assert "invalid model description" in msg and "badmd.fmu" in msg


def test_no_binary_for_platform(native, tmp_path):
    bad = _rewrite(native[("gain", 3)], tmp_path / "nobin.fmu",
                   lambda n, d: None if n.startswith("binaries/") else d)
    msg = one_line_error(hils("simulate", bad))
    assert "no binary for platform x86_64-linux" in msg and "nobin.fmu" in msg


def test_ssp_entry_outside_archive(tmp_path):
    ssp = tmp_path / "evil.ssp"
    with zipfile.ZipFile(ssp, "w") as z:
        z.writestr("SystemStructure.ssd", '<?xml version="1.0"?><ssd:SystemStructureDescription '
                   'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" name="x" version="1.0">'
                   '<ssd:System name="x"><ssd:Elements><ssd:Component name="a" source="../../etc/a.fmu"/>'
                   '</ssd:Elements></ssd:System></ssd:SystemStructureDescription>')
    msg = one_line_error(hils("simulate", ssp, "--stop", "1", "--step", "0.1"))
    assert "points outside the archive" in msg and "evil.ssp" in msg


def test_discard_keeps_results(native, tmp_path):
    out = tmp_path / "d.csv"
    p = hils("simulate", native[("discard", 3)], "--output", out)
    msg = one_line_error(p)
    assert "discard" in msg and "native_discard_fmi3" in msg and "t=0.5 s" in msg
    t = pacsv.read_csv(out)
    assert t.num_rows == 501 and t.column("time").to_pylist()[-1] == pytest.approx(0.5)


def test_nan_names_variable_and_time(native, tmp_path):
    out = tmp_path / "n.parquet"
    msg = one_line_error(hils("simulate", native[("nan", 2)], "--output", out))
    assert "NaN" in msg and "variable y" in msg and "t=0.5 s" in msg and "native_nan_fmi2" in msg
    import pyarrow.parquet as pq

    assert pq.read_table(out).num_rows == 501


def test_unknown_input_column(native, tmp_path):
    inp = tmp_path / "in.csv"
    inp.write_text("time,uu\n0,1\n1,2\n")
    msg = one_line_error(hils("simulate", native[("gain", 2)], "--input", inp, "--output", tmp_path / "o.csv"))
    assert "unknown variable" in msg and "variable uu" in msg and "closest: u" in msg


def test_input_time_not_monotonic(native, tmp_path):
    inp = tmp_path / "in.csv"
    inp.write_text("time,u\n0,1\n0.5,2\n0.2,3\n")
    msg = one_line_error(hils("simulate", native[("gain", 2)], "--input", inp))
    assert "not monotonic at row 4" in msg and "in.csv" in msg


def test_input_drives_gain(native, tmp_path):
    inp = tmp_path / "in.csv"
    inp.write_text("time,u\n0,1\n0.5,3\n")
    out = tmp_path / "o.csv"
    p = hils("simulate", native[("gain", 3)], "--input", inp, "--output", out, "--stop", "1", "--step", "0.1")
    assert p.returncode == 0, p.stderr
    y = pacsv.read_csv(out).column("y").to_pylist()
    # zero-order hold; the input set at t_k is seen by the output at t_(k+1) (set after the sample at t_k)
    assert y[1:6] == [1.0] * 5 and y[6:] == [3.0] * 5


def test_parameter_refused_by_project_fmu(tmp_path):
    from fmus.build import build

    orbit = build("Orbit")
    script = tmp_path / "bad_tle.py"
    script.write_text(f"from master.system import System\n"
                      f"def system():\n    s = System('t', stop=2.0, step=1.0)\n"
                      f"    s.add('orbit', r'{orbit}')\n    return s\n")
    p = hils("run", script, "--out", tmp_path / "run", "--set", "orbit.tle_line1=garbage")
    msg = one_line_error(p)
    assert "tle_line1" in msg and "component orbit" in msg and "t=0 s" in msg
    assert (tmp_path / "run" / "summary.json").exists()


def test_unknown_parameter_in_set(tmp_path, native):
    script = tmp_path / "s.py"
    script.write_text(f"from master.system import System\n"
                      f"def system():\n    s = System('t', stop=0.1, step=0.01)\n"
                      f"    s.add('g', r'{native[('gain', 2)]}')\n    return s\n")
    msg = one_line_error(hils("run", script, "--out", tmp_path / "r", "--set", "g.kk=2"))
    assert "unknown variable" in msg and "variable kk" in msg and "closest: k" in msg


@pytest.mark.parametrize("src,dst,words", [
    ("src.yy", "g.u", ["unknown variable", "component src", "variable yy", "closest: y"]),
    ("src.y", "g.y", ["causality output, not input", "component g", "variable y"]),
    ("src.amplitude", "g.u", ["causality parameter, not output", "component src", "variable amplitude"]),
])
def test_bad_connection(tmp_path, native, src, dst, words):
    script = tmp_path / "s.py"
    script.write_text(f"from master.system import System\n"
                      f"def system():\n    s = System('t', stop=0.1, step=0.01)\n"
                      f"    s.add('src', r'{native[('source', 2)]}')\n    s.add('g', r'{native[('gain', 3)]}')\n"
                      f"    s.connect('{src}', '{dst}')\n    return s\n")
    msg = one_line_error(hils("run", script, "--out", tmp_path / "r"))
    for w in words:
        assert w in msg, msg


def test_project_fmus_in_one_process(tmp_path):
    """Python FMUs in one process share modules imported from the first one's resources/: it must outlive it."""
    from fmus.build import build

    p = hils("fmus", "check", build("Orbit"), build("Target"), build("Chaser"), "--steps", "3", cwd=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    assert p.stdout.count("ok  ") == 9 and "FAIL" not in p.stdout
