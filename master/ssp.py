"""SSP 1.0 import and export: SystemStructure.ssd, FMUs under resources/, parameter values in .ssv files."""
from __future__ import annotations

import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path, PurePosixPath
from typing import Any

from master.errors import HilsError
from master.system import System

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "hils": "urn:space-hils:ssp-annotations",
}
for _p, _u in NS.items():
    ET.register_namespace(_p, _u)

_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _parse_value(kind: str, text: str) -> Any:
    if kind == "Real":
        return float(text)
    if kind in ("Integer", "Enumeration"):
        return int(text)
    if kind == "Boolean":
        return text.strip().lower() in ("true", "1")
    return text


def _read_parameter_set(node, file: str, prefix: str = "") -> dict[str, Any]:
    values: dict[str, Any] = {}
    params = node.find("ssv:Parameters", NS)
    for p in (params if params is not None else []):
        name = p.get("name")
        for kind in _TYPES:
            v = p.find(f"ssv:{kind}", NS)
            if v is not None:
                try:
                    values[prefix + name if prefix and not name.startswith(prefix) else name] = _parse_value(
                        kind, v.get("value"))
                except (TypeError, ValueError):
                    raise HilsError(f"parameter {name}: value {v.get('value')!r} is not a valid {kind}",
                                    file=file) from None
                break
    return values


def _safe_member(root: Path, rel: str, file: str) -> Path:
    """Resolve an archive-relative reference, refusing anything that points outside the archive."""
    pure = PurePosixPath(rel)
    if pure.is_absolute() or ".." in pure.parts or "://" in rel:
        raise HilsError(f"entry {rel!r} points outside the archive", file=file)
    target = (root / pure).resolve()
    if not str(target).startswith(str(root.resolve())):
        raise HilsError(f"entry {rel!r} points outside the archive", file=file)
    return target


def read_ssp(path: str | Path) -> tuple[System, tempfile.TemporaryDirectory | None]:
    """Read an .ssp archive or a bare .ssd; returns the system and the temp dir that holds the unpacked FMUs."""
    path = Path(path)
    if not path.exists():
        raise HilsError("no such SSP file", file=str(path))
    tmp = None
    if path.suffix.lower() == ".ssd":
        root, ssd = path.parent, path
    else:
        if not zipfile.is_zipfile(path):
            raise HilsError("not a zip archive, the SSP is corrupt", file=str(path))
        tmp = tempfile.TemporaryDirectory(prefix="hils_ssp_")
        root = Path(tmp.name)
        with zipfile.ZipFile(path) as zf:
            for name in zf.namelist():
                _safe_member(root, name, str(path))
            zf.extractall(root)
        ssd = root / "SystemStructure.ssd"
        if not ssd.exists():
            tmp.cleanup()
            raise HilsError("no SystemStructure.ssd in the archive", file=str(path))
    try:
        return _read_ssd(ssd, root, str(path)), tmp
    except BaseException:
        if tmp is not None:
            tmp.cleanup()
        raise


def _read_ssd(ssd: Path, root: Path, file: str) -> System:
    try:
        tree = ET.parse(ssd)
    except ET.ParseError as e:
        raise HilsError(f"SystemStructure.ssd is not valid XML: {e}", file=file) from None
    doc = tree.getroot()
    if doc.tag != _q("ssd", "SystemStructureDescription"):
        raise HilsError("SystemStructure.ssd has no ssd:SystemStructureDescription root", file=file)
    sysnode = doc.find("ssd:System", NS)
    if sysnode is None:
        raise HilsError("SystemStructure.ssd has no ssd:System", file=file)
    system = System(name=sysnode.get("name", doc.get("name", "system")), description=sysnode.get("description", ""))
    de = doc.find("ssd:DefaultExperiment", NS)
    if de is not None:
        system.start = float(de.get("startTime", 0.0))
        system.stop = float(de.get("stopTime")) if "stopTime" in de.attrib else None
        for fs in de.iter(_q("osp", "FixedStepAlgorithm")):
            system.step = float(fs.get("baseStepSize"))
        for hs in de.iter(_q("hils", "Step")):
            system.step = float(hs.get("baseStepSize"))
    elements = sysnode.find("ssd:Elements", NS)
    for comp in (elements if elements is not None else []):
        if comp.tag != _q("ssd", "Component"):
            if comp.tag == _q("ssd", "System"):
                raise HilsError("nested ssd:System elements are not supported yet", file=file)
            continue
        name = comp.get("name")
        source = comp.get("source")
        if not name or not source:
            raise HilsError("a component lacks its name or source", file=file, component=name)
        fmu = _safe_member(root, source, file)
        params: dict[str, Any] = {}
        bindings = comp.find("ssd:ParameterBindings", NS)
        for b in (bindings if bindings is not None else []):
            prefix = b.get("prefix", "")
            if b.get("source"):
                ssv = _safe_member(root, b.get("source"), file)
                if not ssv.exists():
                    raise HilsError(f"parameter file {b.get('source')} is missing", file=file, component=name)
                try:
                    ps = ET.parse(ssv).getroot()
                except ET.ParseError as e:
                    raise HilsError(f"{b.get('source')} is not valid XML: {e}", file=file, component=name) from None
                vals = _read_parameter_set(ps, file)
            else:
                pv = b.find("ssd:ParameterValues/ssv:ParameterSet", NS)
                vals = _read_parameter_set(pv, file) if pv is not None else {}
            for k, v in vals.items():
                params[k[len(prefix):] if prefix and k.startswith(prefix) else k] = v
        multiple = 1
        for hint in comp.iter(_q("hils", "StepMultiple")):
            multiple = int(hint.get("value"))
        spec = system.add(name, fmu, params, step_multiple=multiple)
        for hint in comp.iter(_q("osp", "StepSizeHint")):
            spec._step_hint = float(hint.get("value"))  # resolved against the base step below
    if system.step:
        for spec in system.components.values():
            hint = getattr(spec, "_step_hint", None)
            if hint and spec.step_multiple == 1:
                spec.step_multiple = max(1, round(hint / system.step))
    conns = sysnode.find("ssd:Connections", NS)
    for c in (conns if conns is not None else []):
        s, sc, d, dc = (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
        if not (s and d and sc and dc):
            raise HilsError("a connection to or from the system boundary is not supported yet", file=file)
        system.connect(f"{s}.{sc}", f"{d}.{dc}")
    return system


def _type_name(logical: str) -> str:
    return {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String"}[logical]


def _value_text(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_ssp(system: System, out: str | Path, connectors: dict[str, list[tuple[str, str, str, str]]]) -> Path:
    """Write `system` as a self-contained .ssp; `connectors[comp]` lists (name, kind, logical type, unit)."""
    out = Path(out)
    doc = ET.Element(_q("ssd", "SystemStructureDescription"), {"name": system.name, "version": "1.0"})
    sysnode = ET.SubElement(doc, _q("ssd", "System"), {"name": system.name})
    if system.description:
        sysnode.set("description", system.description)
    elements = ET.SubElement(sysnode, _q("ssd", "Elements"))
    ssv_files: dict[str, bytes] = {}
    fmu_files: dict[str, Path] = {}
    for spec in system.components.values():
        arc = f"resources/{spec.source.name}"
        if arc in fmu_files and fmu_files[arc].resolve() != spec.source.resolve():
            arc = f"resources/{spec.name}_{spec.source.name}"
        fmu_files[arc] = spec.source
        comp = ET.SubElement(elements, _q("ssd", "Component"),
                             {"name": spec.name, "source": arc, "type": "application/x-fmu-sharedlibrary"})
        cons = ET.SubElement(comp, _q("ssd", "Connectors"))
        for name, kind, logical, unit in connectors.get(spec.name, []):
            cn = ET.SubElement(cons, _q("ssd", "Connector"), {"name": name, "kind": kind})
            t = ET.SubElement(cn, _q("ssc", _type_name(logical)))
            if unit and logical == "Real":
                t.set("unit", unit)
        if spec.parameters:
            ssv_name = f"resources/{spec.name}.ssv"
            ps = ET.Element(_q("ssv", "ParameterSet"), {"version": "1.0", "name": f"{spec.name}-parameters"})
            plist = ET.SubElement(ps, _q("ssv", "Parameters"))
            kinds = {n: lt for n, _k, lt, _u in connectors.get(spec.name, [])}
            for pname, value in spec.parameters.items():
                logical = kinds.get(pname) or ("Boolean" if isinstance(value, bool) else "Integer" if isinstance(
                    value, int) else "Real" if isinstance(value, float) else "String")
                p = ET.SubElement(plist, _q("ssv", "Parameter"), {"name": pname})
                ET.SubElement(p, _q("ssv", _type_name(logical)), {"value": _value_text(value)})
            ET.indent(ps)
            ssv_files[ssv_name] = ET.tostring(ps, encoding="utf-8", xml_declaration=True)
            pb = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
            ET.SubElement(pb, _q("ssd", "ParameterBinding"), {"source": ssv_name})
        if system.step:
            ann = ET.SubElement(ET.SubElement(comp, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                                {"type": "com.opensimulationplatform"})
            ET.SubElement(ann, _q("osp", "StepSizeHint"), {"value": repr(system.step * spec.step_multiple)})
            ann2 = ET.SubElement(comp.find("ssd:Annotations", NS), _q("ssc", "Annotation"),
                                 {"type": "urn:space-hils"})
            ET.SubElement(ann2, _q("hils", "StepMultiple"), {"value": str(spec.step_multiple)})
    conns = ET.SubElement(sysnode, _q("ssd", "Connections"))
    for c in system.connections:
        ET.SubElement(conns, _q("ssd", "Connection"), {"startElement": c.src, "startConnector": c.src_var,
                                                      "endElement": c.dst, "endConnector": c.dst_var})
    de = ET.SubElement(doc, _q("ssd", "DefaultExperiment"), {"startTime": repr(float(system.start))})
    if system.stop is not None:
        de.set("stopTime", repr(float(system.stop)))
    if system.step:
        anns = ET.SubElement(de, _q("ssd", "Annotations"))
        a = ET.SubElement(anns, _q("ssc", "Annotation"), {"type": "com.opensimulationplatform"})
        alg = ET.SubElement(a, _q("osp", "Algorithm"))
        ET.SubElement(alg, _q("osp", "FixedStepAlgorithm"), {"baseStepSize": repr(float(system.step))})
        a2 = ET.SubElement(anns, _q("ssc", "Annotation"), {"type": "urn:space-hils"})
        ET.SubElement(a2, _q("hils", "Step"), {"baseStepSize": repr(float(system.step))})
    ET.indent(doc)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", ET.tostring(doc, encoding="utf-8", xml_declaration=True))
        for arc, data in ssv_files.items():
            zf.writestr(arc, data)
        for arc, src in fmu_files.items():
            if not src.exists():
                raise HilsError("FMU to embed is missing", file=str(src))
            zf.write(src, arc)
    shutil.move(tmp, out)
    return out


def connectors_from_fmus(system: System) -> dict[str, list[tuple[str, str, str, str]]]:
    """Each component's inputs, outputs and parameters as SSP connectors, read from its model description."""
    from master.slave import logical_type, read_fmu
    from master.wiring import unit_of

    out: dict[str, list[tuple[str, str, str, str]]] = {}
    for spec in system.components.values():
        md = read_fmu(spec.source, spec.name)
        rows = []
        for v in md.modelVariables:
            if v.causality in ("input", "output", "parameter") and logical_type(v) in (
                    "Real", "Integer", "Boolean", "String"):
                rows.append((v.name, v.causality, logical_type(v), unit_of(v)))
        out[spec.name] = rows
    return out


def export_ssp(system: System, out: str | Path) -> Path:
    """write_ssp with connectors taken from the FMUs themselves."""
    return write_ssp(system, out, connectors_from_fmus(system))
