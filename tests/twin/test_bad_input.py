"""Bad trajectory input: exit code 2 and one message naming the file, the column and the row."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from tests.twin.conftest import hils
from twin.analysis import HOME_CONFIG
from twin.trajectory import CSV_COLUMNS, write_csv


def good(n=5):
    t = np.arange(n) * 0.01
    return t, np.tile(HOME_CONFIG, (n, 1))


def write_rows(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(str(x) for x in r) for r in rows) + "\n")
    return path


def error_line(code, err):
    assert code == 2, err
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_missing_column(tmp_path):
    t, c = good()
    header = [h for h in CSV_COLUMNS if h != "ur10_q4"]
    rows = np.column_stack([t, np.delete(c, 10, axis=1)])
    p = write_rows(tmp_path / "plan.csv", header, rows)
    msg = error_line(*hils("twin", "preview", p)[::2])
    assert "missing column ur10_q4" in msg and "plan.csv" in msg


def test_non_monotonic_time(tmp_path):
    t, c = good()
    t[3] = t[1]
    p = write_csv(tmp_path / "plan.csv", t, c)
    msg = error_line(*hils("twin", "preview", p)[::2])
    assert "row 4 (line 5)" in msg and "variable time" in msg and "does not increase" in msg


def test_nan(tmp_path):
    t, c = good()
    c[2, 5] = np.nan
    p = write_csv(tmp_path / "plan.csv", t, c)
    msg = error_line(*hils("twin", "preview", p)[::2])
    assert "row 3 (line 4)" in msg and "variable ur5e_q5" in msg and "not a finite number" in msg


def test_not_a_number(tmp_path):
    t, c = good()
    rows = np.column_stack([t, c]).astype(object)
    rows[1, 3] = "abc"
    p = write_rows(tmp_path / "plan.csv", CSV_COLUMNS, rows)
    msg = error_line(*hils("twin", "preview", p)[::2])
    assert "row 2 (line 3)" in msg and "variable ur5e_q2" in msg and "'abc'" in msg


def test_degrees_where_radians_are_expected(tmp_path):
    t, c = good()
    c[:, 1:] = np.degrees(c[:, 1:])
    p = write_csv(tmp_path / "plan.csv", t, c)
    msg = error_line(*hils("twin", "preview", p)[::2])
    assert "row 1 (line 2)" in msg and "variable ur5e_q2" in msg and "degrees" in msg


def test_millimetres_where_metres_are_expected(tmp_path):
    t, c = good()
    c[:, 0] *= 1000.0
    p = write_csv(tmp_path / "plan.csv", t, c)
    msg = error_line(*hils("twin", "preview", p)[::2])
    assert "variable rail_s" in msg and "millimetres" in msg and "row 1" in msg


def test_run_without_lab_commands(space_run):
    msg = error_line(*hils("twin", "preview", space_run)[::2])
    assert "missing column *.rail_s_cmd" in msg and "signals.parquet" in msg


def test_run_with_bad_recorded_command(tmp_path, lab_run):
    import shutil

    import pyarrow.parquet as pq

    d = tmp_path / "run"
    shutil.copytree(lab_run, d)
    tab = pq.read_table(d / "signals.parquet").to_pydict()
    tab["mapping.q_ur5e_cmd[3]"][7] = float("nan")
    import pyarrow as pa

    pq.write_table(pa.table(tab), d / "signals.parquet")
    msg = error_line(*hils("twin", "preview", d)[::2])
    assert "row 8" in msg and "mapping.q_ur5e_cmd[3]" in msg


def test_bad_margin(tmp_path):
    t, c = good()
    p = write_csv(tmp_path / "plan.csv", t, c)
    msg = error_line(*hils("twin", "preview", p, "--margin", "0")[::2])
    assert "margin" in msg


def test_console_script_exit_codes(tmp_path):
    """Through a real process: 0 for a clear plan, 2 and one line for a missing file."""
    t, c = good()
    ok = write_csv(tmp_path / "ok.csv", t, c)
    r = subprocess.run([sys.executable, "-m", "master.cli", "twin", "preview", str(ok)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "CLEAR" in r.stdout and (tmp_path / "ok_preview" / "clearance.png").exists()
    r = subprocess.run([sys.executable, "-m", "master.cli", "twin", "preview", str(tmp_path / "nope.csv")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and r.stderr.startswith("error:") and "nope.csv" in r.stderr


@pytest.mark.parametrize("gap,code", [(-0.01, 1), (0.04, 0)])
def test_exit_code_not_clear(tmp_path, gap, code):
    from tests.twin.test_collision import plate_under_forearm, stretched

    scene = plate_under_forearm(tmp_path, gap)
    c = stretched()
    p = write_csv(tmp_path / "plan.csv", np.array([0.0, 0.1]), np.stack([c, c]))
    rc, out, err = hils("twin", "preview", p, "--scene", scene, "--report", tmp_path / "rep")
    assert rc == code, err
    assert (tmp_path / "rep" / "preview.json").exists() and (tmp_path / "rep" / "clearance.png").exists()
    if code == 1:
        assert "first contact" in out and "test_plate" in out
