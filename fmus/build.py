"""Builds every project FMU with pythonfmu into fmus/dist/, then completes its model description (units, structure)."""
from __future__ import annotations

import fcntl
import hashlib
import importlib
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from interfaces.units import BASE, parse

ROOT = Path(__file__).resolve().parent.parent
DIST = ROOT / "fmus" / "dist"
# component name -> "module:AdapterClass"; each FMU's slave module is hils_<name>.py, unique across our FMUs
FMUS: dict[str, str] = {
    "Orbit": "fmus.orbit:OrbitAdapter",
    "Target": "fmus.target:TargetAdapter",
    "Chaser": "fmus.chaser:ChaserAdapter",
    # lab devices (issue 5)
    "UR5e": "fmus.devices:UR5eAdapter",
    "UR10": "fmus.devices:UR10Adapter",
    "Rail": "fmus.devices:RailAdapter",
    "HexE": "fmus.devices:HexEAdapter",
    "D415": "fmus.devices:D415Adapter",
    "ZED": "fmus.devices:ZEDAdapter",
    "SunLamp": "fmus.devices:SunLampAdapter",
    "LabMapping": "fmus.devices:LabMappingAdapter",
    # capture (issue 4)
    "Controller": "fmus.controller:ControllerAdapter",
    "RG2": "fmus.rg2:RG2Adapter",
    "Contact": "fmus.contact:ContactAdapter",
}
# third-party packages an FMU's Python code imports from the host (pythonfmu embeds no interpreter)
REQUIREMENTS = ("numpy", "scipy", "sgp4", "pin", "casadi", "pythonfmu")
_PACKAGES = ("interfaces", "models", "fmus")


def adapter_class(name: str):
    mod, _, cls = FMUS[name].partition(":")
    return getattr(importlib.import_module(mod), cls)


def _pinned(names) -> str:
    lock = ROOT / "requirements.lock"
    pins = {}
    if lock.exists():
        for line in lock.read_text().splitlines():
            if "==" in line and not line.startswith("#"):
                n, _, v = line.partition("==")
                pins[n.strip().lower()] = v.strip()
    return "".join(f"{n}=={pins[n]}\n" if n in pins else f"{n}\n" for n in names)


def _stage(tmp: Path) -> list[Path]:
    """A clean copy of the project packages the FMU carries in resources/ (no build output, no caches), with the
    models' compiled steps (models.native, compiled here once per source version when gcc is there) in every FMU: in
    one process the models package is imported from whichever FMU came first, so a run never compiles."""
    out = []
    for pkg in _PACKAGES:
        dst = tmp / "project" / pkg
        shutil.copytree(ROOT / pkg, dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "dist", "build.py",
                                                                      "check.py", "_native"))
        out.append(dst)
    from models import native

    libs = native.compile_all()
    if libs:
        (tmp / "project" / "models" / "_native").mkdir()
        for lib in libs:
            shutil.copyfile(lib, tmp / "project" / "models" / "_native" / lib.name)
    return out


_DIGESTS: dict[tuple, str] = {}  # (path, mtime, size) of every source file -> their digest, for this process


def _packages_digest() -> str:
    """sha256 over every source file of the packages an FMU carries; read again only when a file's mtime or size
    changed (a script builds six FMUs: one pass, not six)."""
    files = [f for pkg in _PACKAGES for f in sorted((ROOT / pkg).rglob("*"))
             if f.is_file() and "__pycache__" not in f.parts and "dist" not in f.relative_to(ROOT).parts
             and "_native" not in f.parts]
    stamp = tuple((str(f), st.st_mtime_ns, st.st_size) for f in files for st in (f.stat(),))
    if stamp not in _DIGESTS:
        h = hashlib.sha256()
        for f in files:
            h.update(str(f.relative_to(ROOT)).encode())
            h.update(f.read_bytes())
        _DIGESTS.clear()
        _DIGESTS[stamp] = h.hexdigest()
    return _DIGESTS[stamp]


def _source_hash(name: str) -> str:
    import pythonfmu

    h = hashlib.sha256(name.encode())
    h.update(_packages_digest().encode())
    h.update(pythonfmu.__version__.encode())
    return h.hexdigest()[:16]


def build(name: str, dist: Path = DIST, force: bool = False) -> Path:
    """Build one FMU (skipped when its sources are unchanged) and return its path."""

    dist.mkdir(parents=True, exist_ok=True)
    target = dist / f"{name}.fmu"
    stamp = dist / f".{name}.hash"
    digest = _source_hash(name)
    if not force and target.exists() and stamp.exists() and stamp.read_text() == digest:
        return target
    # several processes (parallel runs, tests) may ask at once: one builds, the others wait and reuse its FMU
    with open(dist / f".{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not force and target.exists() and stamp.exists() and stamp.read_text() == digest:
            return target
        _build_locked(name, target, stamp, digest)
    return target


def _build_locked(name: str, target: Path, stamp: Path, digest: str) -> None:
    from pythonfmu.builder import FmuBuilder

    mod, _, cls = FMUS[name].partition(":")
    with tempfile.TemporaryDirectory(prefix=f"hils_build_{name}_") as td:
        tmp = Path(td)
        script = tmp / f"hils_{name.lower()}.py"
        script.write_text(
            f'"""FMU entry point of {name}: the shell class over {FMUS[name]}."""\n'
            "import ctypes as _ctypes\n\n"
            f"from fmus.shell import make_slave_class as _shell\nfrom {mod} import {cls} as _adapter\n\n\n"
            f"class {name}(_shell(_adapter)):\n    pass\n\n\n"
            "# pythonfmu 0.7 re-executes this file at every fmi2Instantiate and then releases one reference to this\n"
            "# module's globals that it never took; taking one here each time keeps the module alive.\n"
            "_ctypes.pythonapi.Py_IncRef(_ctypes.py_object(globals()))\n"
            "del _shell, _adapter\n")
        (tmp / "requirements.txt").write_text(_pinned(REQUIREMENTS))
        files = _stage(tmp) + [tmp / "requirements.txt"]
        out = FmuBuilder.build_FMU(script, dest=tmp / "out", project_files=files, canGetAndSetFMUstate=True,
                                   canSerializeFMUstate=True, needsExecutionTool=True)
        complete_model_description(Path(out), adapter_class(name).component)
        partial = target.with_name(f".{name}.{os.getpid()}.partial")
        shutil.copyfile(out, partial)
        os.replace(partial, target)  # atomic: a reader sees the old FMU or the new one, never half of one
    stamp.write_text(digest)


def build_all(dist: Path = DIST, force: bool = False) -> dict[str, Path]:
    return {name: build(name, dist, force) for name in FMUS}


def complete_model_description(fmu: Path, component) -> None:
    """Add what pythonfmu leaves out: units with UnitDefinitions, output dependencies (no direct feedthrough:
    outputs change only in doStep) and ModelStructure/InitialUnknowns for every output."""
    with zipfile.ZipFile(fmu) as zf:
        entries = {n: zf.read(n) for n in zf.namelist()}
    root = ET.fromstring(entries["modelDescription.xml"])
    units = {}
    port_of = {}
    unit_of = {}
    for p in component.ports:
        for n, u in zip(p.scalar_names(), p.element_units()):
            port_of[n] = p
            unit_of[n] = u
    mv = root.find("ModelVariables")
    indices = {}
    for i, sv in enumerate(mv.findall("ScalarVariable"), start=1):
        name = sv.get("name")
        indices[name] = i
        p = port_of.get(name)
        real = sv.find("Real")
        if p is not None and real is not None and unit_of[name]:
            real.set("unit", unit_of[name])
            units[unit_of[name]] = parse(unit_of[name])
        if p is not None and p.causality == "output":
            sv.set("initial", "calculated")
            for child in sv:
                child.attrib.pop("start", None)
    if units:
        ud = ET.Element("UnitDefinitions")
        for u, (exps, factor) in sorted(units.items()):
            un = ET.SubElement(ud, "Unit", {"name": u})
            attrs = {b: str(exps[b]) for b in BASE if exps.get(b)}
            if factor != 1.0:
                attrs["factor"] = repr(factor)
            ET.SubElement(un, "BaseUnit", attrs)
        pos = list(root).index(root.find("CoSimulation")) + 1
        for tag in ("LogCategories",):
            if root.find(tag) is not None:
                pos = list(root).index(root.find(tag))
        old = root.find("UnitDefinitions")
        if old is not None:
            root.remove(old)
        root.insert(pos, ud)
    ms = root.find("ModelStructure")
    if ms is not None:
        root.remove(ms)
    ms = ET.SubElement(root, "ModelStructure")
    outs = [n for n, p in port_of.items() if p.causality == "output"]
    if outs:
        o = ET.SubElement(ms, "Outputs")
        for n in outs:
            ET.SubElement(o, "Unknown", {"index": str(indices[n]), "dependencies": ""})
        iu = ET.SubElement(ms, "InitialUnknowns")
        for n in outs:
            ET.SubElement(iu, "Unknown", {"index": str(indices[n])})
    ET.indent(root)
    entries["modelDescription.xml"] = ET.tostring(root, encoding="utf-8", xml_declaration=True)
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for n, data in entries.items():
            zf.writestr(n, data)
    tmp.replace(fmu)
