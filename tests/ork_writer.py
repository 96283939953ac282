"""A small OpenRocket .ork writer for the import tests: any component, any format version
(1.0..1.7 place components by <position type=...>; 1.8 on write <axialoffset> too), and
each packaging (ZIP, gzip, plain XML)."""

from __future__ import annotations

import gzip
import io
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path


def comp(tag: str, *subs: ET.Element, pos=None, material=None, mount=None, **fields) -> ET.Element:
    """<tag> with <name>, child elements from ``fields`` (text; a dict gives attributes
    under the key '_attrs' and the text under '_text'), an optional position (method,
    value) written per version by ``document``, a material (type, density) and a motor
    mount element."""
    el = ET.Element(tag)
    ET.SubElement(el, "name").text = fields.pop("name", tag)
    if pos is not None:
        el.set("_pos", f"{pos[0]} {pos[1]!r}")
    if material is not None:
        m = ET.SubElement(el, "material", type=material[0], density=repr(material[1]))
        m.text = "test material"
    for k, val in fields.items():
        child = ET.SubElement(el, k)
        if isinstance(val, dict):
            for a, b in val.get("_attrs", {}).items():
                child.set(a, b)
            child.text = val.get("_text")
        elif isinstance(val, list):  # fin points
            for x, y in val:
                ET.SubElement(child, "point", x=repr(x), y=repr(y))
        else:
            child.text = str(val)
    if mount is not None:
        el.append(mount)
    if subs:
        box = ET.SubElement(el, "subcomponents")
        box.extend(subs)
    return el


def motor_mount(designation: str, delay="3.0", overhang=0.0, configid="cfg1", length=0.07):
    mm = ET.Element("motormount")
    ET.SubElement(mm, "ignitionevent").text = "automatic"
    ET.SubElement(mm, "ignitiondelay").text = "0.0"
    ET.SubElement(mm, "overhang").text = repr(overhang)
    m = ET.SubElement(mm, "motor", configid=configid)
    ET.SubElement(m, "type").text = "single"
    ET.SubElement(m, "manufacturer").text = "Test"
    ET.SubElement(m, "designation").text = designation
    ET.SubElement(m, "length").text = repr(length)
    ET.SubElement(m, "delay").text = str(delay)
    return mm


def simulation(configid="cfg1", flightdata=None, **conditions) -> ET.Element:
    sim = ET.Element("simulation", status="uptodate")
    ET.SubElement(sim, "name").text = "Simulation"
    cond = ET.SubElement(sim, "conditions")
    ET.SubElement(cond, "configid").text = configid
    for k, val in conditions.items():
        if isinstance(val, ET.Element):
            cond.append(val)
        else:
            ET.SubElement(cond, k).text = str(val)
    if flightdata:
        ET.SubElement(sim, "flightdata", {k: repr(x) for k, x in flightdata.items()})
    return sim


def _positions(el: ET.Element, minor: int) -> None:
    for e in el.iter():
        raw = e.attrib.pop("_pos", None)
        if raw is None:
            continue
        method, value = raw.split()
        if minor >= 8:
            e.insert(1, _mk("axialoffset", value, method=method))
        e.insert(1, _mk("position", value, type=method))


def _mk(tag, text, **attrs):
    x = ET.Element(tag, attrs)
    x.text = text
    return x


def document(
    stage_children, version="1.8", sims=(), name="Test rocket", stages=None, creator="test"
) -> bytes:
    root = ET.Element("openrocket", version=version, creator=creator)
    rocket = ET.SubElement(root, "rocket")
    ET.SubElement(rocket, "name").text = name
    mc = ET.SubElement(rocket, "motorconfiguration", configid="cfg1", default="true")
    ET.SubElement(mc, "stage", number="0", active="true")
    subs = ET.SubElement(rocket, "subcomponents")
    if stages is None:
        stages = [comp("stage", *stage_children, name="Sustainer")]
    subs.extend(stages)
    if sims:
        box = ET.SubElement(root, "simulations")
        box.extend(sims)
    _positions(root, int(version.split(".")[1]))
    return b'<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root)


def write(path: Path, xml: bytes, packaging: str = "zip") -> Path:
    if packaging == "zip":
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("rocket.ork", xml)
        path.write_bytes(buf.getvalue())
    elif packaging == "gzip":
        path.write_bytes(gzip.compress(xml))
    else:
        path.write_bytes(xml)
    return path
