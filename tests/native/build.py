"""Compile the native C stand-in FMUs (tests/native/*.c) with gcc and package them as FMI 2/3 .fmu files."""
from __future__ import annotations

import hashlib
import os
import subprocess
import tempfile
import threading
import uuid
import zipfile
from collections import defaultdict
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from xml.sax.saxutils import quoteattr

import fmpy

SRC_DIR = Path(__file__).resolve().parent
FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"

KINDS = ("source", "gain", "integrator", "discard", "nan", "me_integrator")
VERSIONS = {kind: (2,) if kind == "me_integrator" else (2, 3) for kind in KINDS}

_GAIN = [("u", "input", 0.0, None), ("y", "output", None, None), ("k", "parameter", 1.0, None), ("c", "parameter", 0.0, None)]
# (name, causality, start, unit) in value-reference order, starting at vr 1 (vr 0 = time in FMI 3); mirrors model.h
VARIABLES = {
    "source": [("y", "output", None, None), ("amplitude", "parameter", 1.0, None),
               ("frequency", "parameter", 1.0, "Hz"), ("offset", "parameter", 0.0, None)],
    "gain": _GAIN,
    "integrator": [("u", "input", 0.0, None), ("x", "output", None, None), ("x0", "parameter", 0.0, None)],
    "discard": _GAIN + [("t_discard", "parameter", 0.5, "s")],
    "nan": _GAIN + [("t_nan", "parameter", 0.5, "s")],
    "me_integrator": [("u", "input", 0.0, None), ("x", "output", None, None), ("der(x)", "local", None, None),
                      ("a", "parameter", 1.0, "1/s"), ("x0", "parameter", 1.0, None)],
}
VALUE_REFERENCES = {kind: {v[0]: i + 1 for i, v in enumerate(vs)} for kind, vs in VARIABLES.items()}
# kind -> inputs its (single) output depends on directly; absent: no direct feedthrough
_FEEDTHROUGH = {"gain": ["u"], "discard": ["u"], "nan": ["u"]}
_OBJECT_LOCKS: defaultdict[Path, threading.Lock] = defaultdict(threading.Lock)
_UNITS = {"s": 'BaseUnit s="1"', "Hz": 'BaseUnit s="-1"', "1/s": 'BaseUnit s="-1"'}


def _unit_definitions(kind: str) -> str:
    units = sorted({v[3] for v in VARIABLES[kind] if v[3]})
    if not units:
        return ""
    body = "".join(f'    <Unit name="{u}"><{_UNITS[u]}/></Unit>\n' for u in units)
    return f"  <UnitDefinitions>\n{body}  </UnitDefinitions>\n"


def _attrs(start, unit) -> str:
    return (f' start="{start!r}"' if start is not None else "") + (f' unit="{unit}"' if unit else "")


def _model_description(kind: str, version: int, identifier: str, guid: str) -> str:
    vrs = VALUE_REFERENCES[kind]
    outputs = [v[0] for v in VARIABLES[kind] if v[1] == "output"]
    feedthrough = " ".join(str(vrs[d]) for d in _FEEDTHROUGH.get(kind, []))  # FMI 2 index == vr
    head = (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="{version}.0" '
            f'modelName="{identifier}" description={quoteattr(f"native {kind} test FMU")} '
            f'generationTool="space-hils tests/native/build.py" ')
    experiment = '  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>\n'
    state = 'canGetAndSetFMUstate="true" canSerializeFMUstate="true"'
    if version == 2:
        if kind == "me_integrator":
            interface = f'  <ModelExchange modelIdentifier="{identifier}" {state}/>\n'
        else:
            interface = (f'  <CoSimulation modelIdentifier="{identifier}" '
                         f'canHandleVariableCommunicationStepSize="true" {state}/>\n')
        variables = []
        for name, causality, start, unit in VARIABLES[kind]:
            if causality == "parameter":
                kw = 'causality="parameter" variability="fixed"'
            elif causality == "input":
                kw = 'causality="input" variability="continuous"'
            else:
                kw = f'causality="{causality}" variability="continuous" initial="calculated"'
            real = f' derivative="{vrs["x"]}"' if name == "der(x)" else ""
            variables.append(f'    <ScalarVariable name="{name}" valueReference="{vrs[name]}" {kw}>'
                             f'<Real{real}{_attrs(start, unit)}/></ScalarVariable>\n')
        initial = [vrs[o] for o in outputs] + ([vrs["der(x)"]] if kind == "me_integrator" else [])
        structure = ("    <Outputs>\n"
                     + "".join(f'      <Unknown index="{vrs[o]}" dependencies="{feedthrough}"/>\n' for o in outputs)
                     + "    </Outputs>\n")
        if kind == "me_integrator":
            structure += (f'    <Derivatives>\n      <Unknown index="{vrs["der(x)"]}" '
                          f'dependencies="{vrs["u"]} {vrs["x"]}"/>\n    </Derivatives>\n')
        structure += ("    <InitialUnknowns>\n"
                      + "".join(f'      <Unknown index="{i}"/>\n' for i in sorted(initial))
                      + "    </InitialUnknowns>\n")
        return (head + f'guid="{guid}" numberOfEventIndicators="0" variableNamingConvention="structured">\n'
                + interface + _unit_definitions(kind) + experiment
                + "  <ModelVariables>\n" + "".join(variables) + "  </ModelVariables>\n"
                + "  <ModelStructure>\n" + structure + "  </ModelStructure>\n</fmiModelDescription>\n")
    interface = (f'  <CoSimulation modelIdentifier="{identifier}" canHandleVariableCommunicationStepSize="true" '
                 f'canGetAndSetFMUState="true" canSerializeFMUState="true"/>\n')
    variables = ['    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>\n']
    for name, causality, start, unit in VARIABLES[kind]:
        kw = {"parameter": 'causality="parameter" variability="fixed"', "input": 'causality="input"'}.get(
            causality, f'causality="{causality}" initial="calculated"')
        variables.append(f'    <Float64 name="{name}" valueReference="{vrs[name]}" {kw}{_attrs(start, unit)}/>\n')
    structure = "".join(f'    <Output valueReference="{vrs[o]}" dependencies="{feedthrough}"/>\n' for o in outputs)
    structure += "".join(f'    <InitialUnknown valueReference="{vrs[o]}"/>\n' for o in outputs)
    return (head + f'instantiationToken="{guid}">\n' + interface + _unit_definitions(kind) + experiment
            + "  <ModelVariables>\n" + "".join(variables) + "  </ModelVariables>\n"
            + "  <ModelStructure>\n" + structure + "  </ModelStructure>\n</fmiModelDescription>\n")


def _gcc(*args: str) -> None:
    result = subprocess.run(["gcc", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall", *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"gcc {' '.join(args)} failed:\n{result.stderr}")


def _object(kind: str, fmi_version: int, source_key: str, out_dir: Path) -> Path:
    """Compile fmi<version>.c for one kind once; every model identifier of it is only a re-link."""
    obj = out_dir / ".objects" / f"{kind}_fmi{fmi_version}_{source_key[:16]}.o"
    with _OBJECT_LOCKS[obj]:  # threads building copies of one kind compile it once
        if not obj.is_file():
            obj.parent.mkdir(parents=True, exist_ok=True)
            part = obj.with_name(f"{obj.name}.{os.getpid()}.part")  # other processes: last os.replace wins
            _gcc("-c", f"-DKIND_{kind.upper()}", f"-I{FMI_HEADERS}", str(SRC_DIR / f"fmi{fmi_version}.c"),
                 "-o", str(part))
            os.replace(part, obj)
    return obj


def build_native(kind: str, fmi_version: int, out_dir: Path, model_identifier: str | None = None) -> Path:
    """Build (or reuse from cache) out_dir/<model_identifier>.fmu and return its path."""
    if kind not in KINDS or fmi_version not in VERSIONS[kind]:
        raise ValueError(f"no native FMU of kind {kind!r} for FMI {fmi_version}")
    identifier = model_identifier or f"native_{kind}_fmi{fmi_version}"
    if not identifier.isidentifier():
        raise ValueError(f"model identifier {identifier!r} is not a C identifier")
    digest = hashlib.sha256()
    for part in (SRC_DIR / f"fmi{fmi_version}.c", SRC_DIR / "model.h", Path(__file__)):
        digest.update(part.read_bytes())
    digest.update(f"{kind}|{fmi_version}".encode())
    source_key = digest.hexdigest()
    key = hashlib.sha256(f"{source_key}|{identifier}".encode()).hexdigest().encode()
    out_dir = Path(out_dir)
    fmu = out_dir / f"{identifier}.fmu"
    if fmu.is_file():
        try:
            with zipfile.ZipFile(fmu) as zf:
                if zf.comment == key:
                    return fmu
        except zipfile.BadZipFile:
            pass
    guid = "{%s}" % uuid.uuid5(uuid.NAMESPACE_URL, key.decode())  # distinct per identifier: importers cache by GUID
    platform = "linux64" if fmi_version == 2 else "x86_64-linux"
    out_dir.mkdir(parents=True, exist_ok=True)
    obj = _object(kind, fmi_version, source_key, out_dir)
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        so, guid_c = Path(tmp) / f"{identifier}.so", Path(tmp) / "guid.c"
        guid_c.write_text(f'const char native_guid[] = "{guid}";\n')
        _gcc("-shared", str(obj), str(guid_c), "-o", str(so), "-lm")
        part = Path(tmp) / "fmu.zip"
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", _model_description(kind, fmi_version, identifier, guid))
            zf.write(so, f"binaries/{platform}/{identifier}.so")
            zf.comment = key
        os.replace(part, fmu)  # atomic: concurrent builders never see half an FMU
    return fmu


def build_all(out_dir: Path) -> dict[tuple[str, int], Path]:
    """Build every kind for every FMI version it exists in, in parallel."""
    jobs = [(kind, version) for kind in KINDS for version in VERSIONS[kind]]
    with ThreadPoolExecutor(max_workers=min(len(jobs), os.cpu_count() or 1)) as pool:
        paths = pool.map(lambda job: build_native(job[0], job[1], out_dir), jobs)
        return dict(zip(jobs, paths))


if __name__ == "__main__":
    import sys
    import time

    t0 = time.perf_counter()
    for (kind, version), path in build_all(Path(sys.argv[1] if len(sys.argv) > 1 else "build/native")).items():
        print(f"{kind:14s} FMI{version}  {path}")
    print(f"built in {time.perf_counter() - t0:.2f} s")
