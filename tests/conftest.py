"""Session-wide test hooks: the test process leaves like the `hils` command, without interpreter teardown.

The tests load many Python FMUs into this process; pythonfmu keeps Python objects in C++ statics, and tearing the
interpreter down under them can corrupt the heap at exit (seen once in a `hils run`: glibc "corrupted double-linked
list" after the run had completed). By the last hook every test has run and every report is written.
"""
from __future__ import annotations

import os
import sys

_status = {"code": 0}


def pytest_sessionfinish(session, exitstatus):
    _status["code"] = int(exitstatus)


def pytest_unconfigure(config):
    if os.environ.get("HILS_PYTEST_HARD_EXIT", "1") == "1" and not hasattr(sys, "_called_from_pytester"):
        import atexit
        atexit._run_exitfuncs()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_status["code"])
