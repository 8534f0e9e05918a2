"""Random mutations of a system file: each gives a clean run with finite outputs or a clean one-line error.

A mutated copy of a built benchmark archive (hypothesis draws the mutations) runs in the
worker process of tests/fmu_host.py, so a crash fails that case instead of pytest, and
a hang fails on the worker's timeout. Never a crash, a hang, a NaN or an unexpected
exception. The texts include SSP versions (2.0 is read when it uses 1.0 features only), units
(checked across every connection) and an SSP 2.0 connector kind (refused by name).
"""
import copy
import zipfile

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from lxml import etree


BASE = "benchmark-fast-ude.ssp"
SSD = "SystemStructure.ssd"
STOP_TIME = 0.01  # 100 steps of the benchmark's 1e-4 s
TEXTS = ["", "x", "NaN", "-INF", "-1", "0", "1e-3", "0.5", "1e308", "true", "plant", "controller", "d_y", "u",
         "resources/UdeSmc.fmu", "resources/../SystemStructure.ssd", "/etc/passwd", "http://example.com/x.fmu",
         "input", "output", "parameter", "inout", "2.0", "1.1", "m/s", "rad", "structuralParameter"]
XML_CHARACTERS = st.characters(blacklist_categories=("Cs", "Cc"))  # what an XML attribute can hold
DOCTYPE = '<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>'


@pytest.fixture(scope="module")
def base(fmu_dir):
    with zipfile.ZipFile(fmu_dir / BASE) as archive:
        return archive.read(SSD), {name: archive.read(name) for name in archive.namelist() if name != SSD}


def mutate(data, root):
    """One mutation of the parsed SSD, drawn by hypothesis; returns a description for the failure report."""
    elements = [e for e in root.iter() if isinstance(e.tag, str)]
    if len(elements) < 2:
        return "nothing left to mutate"
    kind = data.draw(st.sampled_from(["attribute", "real", "delete", "duplicate", "swap"]))
    element = data.draw(st.sampled_from(elements[1:]))
    reals = [e for e in elements if etree.QName(e).localname == "Real" and e.get("value") is not None]
    if kind == "attribute" and element.attrib:
        name = data.draw(st.sampled_from(sorted(element.attrib)))
        value = data.draw(st.sampled_from(TEXTS) | st.text(XML_CHARACTERS, max_size=12) |
                          st.floats(allow_nan=True, allow_infinity=True).map(repr))
        element.set(name, value)
        return f"{etree.QName(element).localname}@{name} = {value!r}"
    if kind == "real" and reals:
        target = data.draw(st.sampled_from(reals))
        value = data.draw(st.floats(allow_nan=True, allow_infinity=True))
        target.set("value", repr(value))
        return f"a Real value = {value!r}"
    if kind == "duplicate":
        element.addnext(copy.deepcopy(element))
        return f"{etree.QName(element).localname} duplicated"
    if kind == "swap" and element.get("startElement") is not None:
        element.set("startElement", element.get("endElement"))
        return "a connection's ends swapped"
    element.getparent().remove(element)
    return f"{etree.QName(element).localname} deleted"


@settings(max_examples=80, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_a_mutated_system_runs_cleanly_or_fails_cleanly(host, base, tmp_path_factory, data):
    ssd, others = base
    root = etree.fromstring(ssd)
    mutations = [mutate(data, root) for _ in range(data.draw(st.integers(1, 3)))]
    text = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
    ending = data.draw(st.sampled_from(["whole"] * 6 + ["truncated", "doctype"]))  # mostly well-formed XML
    if ending == "truncated":
        text = text[:data.draw(st.integers(0, len(text) - 1))]
    elif ending == "doctype":
        text = text.replace(b"?>", b"?>" + DOCTYPE.encode(), 1)
    mutations.append(ending)
    path = tmp_path_factory.mktemp("mutated") / "mutated.ssp"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr(SSD, text)
        for name, content in others.items():
            archive.writestr(name, content)
    outcome = host.simulate(path, stop_time=STOP_TIME)
    note = f"mutations: {mutations} -> {outcome}"
    event(outcome["outcome"] if outcome["outcome"] == "ran" else
          f"{outcome['outcome']}: {outcome.get('message', '')[:60]}")
    assert outcome["outcome"] in ("ran", "SspError", "CosimError"), note
    if outcome["outcome"] == "ran":
        assert outcome["finite"] and outcome["rows"] >= 1, note
    else:
        message = outcome["message"]
        assert message and "\n" not in message and "Traceback" not in message, note
    path.unlink()


def test_the_worker_reports_a_clean_run_and_a_clean_error(host, fmu_dir, tmp_path):
    assert host.simulate(fmu_dir / BASE, stop_time=STOP_TIME) == {"outcome": "ran", "finite": True,
                                                                   "rows": round(STOP_TIME / 1e-4) + 1}
    bad = tmp_path / "bad.ssp"
    bad.write_text("not a zip")
    outcome = host.simulate(bad, stop_time=STOP_TIME)
    assert outcome["outcome"] == "SspError" and "not a ZIP file" in outcome["message"]
