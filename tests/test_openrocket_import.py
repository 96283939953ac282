"""`rocket-hil import`: OpenRocket designs written by tests/ork_writer.py, imported, then
loaded by the normal rocket-file loader. Geometry and mass figures are checked by hand."""

from __future__ import annotations

import math
import re
import shutil
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from dynamics.atmosphere import Atmosphere
from hil.cli import main
from hil.config.flight_setup import build_model
from hil.openrocket.archive import read_ork
from hil.openrocket.motor import matches
from hil.openrocket.rocket_source import load_rocket
from hil.reports.analysis_report import analysis
from tests.ork_writer import comp, document, motor_mount, simulation, write

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _fins(**over):
    f = dict(
        pos=("bottom", 0.0),
        material=("bulk", 680.0),
        fincount=3,
        rootchord=0.065,
        tipchord=0.030,
        height=0.045,
        sweeplength=0.035,
        thickness=0.0024,
        crosssection="square",
        cant=0.0,
        finish="smooth",
        name="tail",
    )
    f.update(over)
    return comp("trapezoidfinset", **f)


def model_subsonic(
    version="1.8", stage_override=True, tube_subs=(), nose_over=None, overhang=0.0, **sim_over
):
    """configs/model-subsonic.toml as an OpenRocket design: a 0.09 m ogive nose, a 0.45 m
    tube of 25 mm, three trapezoidal fins ending at the aft end (root LE at 0.475 m)."""
    auto = "auto" if int(version.split(".")[1]) < 5 else "auto 0.0125"
    nose = dict(
        material=("bulk", 1050.0),
        length=0.09,
        thickness=0.0015,
        shape="ogive",
        shapeparameter=1.0,
        aftradius=auto,
        finish="smooth",
    )
    nose.update(nose_over or {})
    tube = comp(
        "bodytube",
        _fins(),
        *tube_subs,
        material=("bulk", 680.0),
        length=0.45,
        thickness=0.0005,
        radius=0.0125,
        finish="smooth",
        mount=motor_mount("C6-3", overhang=overhang),
    )
    cond = dict(
        launchrodlength=1.0,
        launchrodangle=2.0,
        launchroddirection=90.0,
        windaverage=2.0,
        windturbulence=0.1,
        winddirection=math.radians(200.0),
        launchaltitude=420.0,
        launchlatitude=47.4,
        launchlongitude=8.5,
    )
    cond.update(sim_over)
    sim = simulation(flightdata={"maxaltitude": 150.0, "maxvelocity": 50.0}, **cond)
    stage_fields = {}
    if stage_override:  # model-subsonic.toml's [mass]: 55 g at 0.27 m
        stage_fields = dict(overridemass=0.055, overridecg=0.27, overridesubcomponents="true")
    stage = comp("stage", comp("nosecone", **nose), tube, name="Sustainer", **stage_fields)
    return document([], version=version, sims=[sim], stages=[stage])


def _import(tmp: Path, xml: bytes, packaging="zip", motor=True, extra=()):
    ork = write(tmp / "design.ork", xml, packaging)
    if motor:
        shutil.copy(CONFIGS / "motors" / "rh-c6.eng", tmp / "rh-c6.eng")
    out = tmp / "rocket.toml"
    rc = main(["import", str(ork), "-o", str(out), *extra])
    return rc, out


def _data(out: Path) -> dict:
    return tomllib.loads(out.read_text())


@pytest.mark.parametrize("packaging", ["zip", "gzip", "xml"])
@pytest.mark.parametrize("version", ["1.0", "1.5", "1.8", "1.10"])
def test_every_packaging_and_version_gives_the_hand_geometry(tmp_path, packaging, version):
    rc, out = _import(tmp_path, model_subsonic(version), packaging)
    assert rc == 0
    d = _data(out)
    nose, tube = d["body"]
    assert (nose["kind"], nose["shape"], nose["length"]) == ("nose", "ogive", 0.09)
    # the nose's auto radius ("auto" or "auto 0.0125") comes from the tube behind it
    assert nose["diameter"] == 0.025 and tube["diameter"] == 0.025 and tube["length"] == 0.45
    fin = d["fins"][0]
    # bottom-aligned on the tube (0.09..0.54): root LE at 0.54 - 0.065 = 0.475
    assert fin["root_chord"] == 0.065 and fin["position"] == pytest.approx(0.475)
    assert (fin["count"], fin["span"], fin["sweep_length"]) == (3, 0.045, 0.035)
    assert d["mass"]["dry_mass"] == 0.055 and d["mass"]["dry_cg"] == 0.27
    # launch: 2 deg from vertical is 88 deg elevation; the wind's radians become degrees
    assert d["launch"]["elevation_deg"] == 88.0 and d["launch"]["rail_length"] == 1.0
    assert d["wind"]["direction_deg"] == pytest.approx(200.0) and d["wind"]["speed"] == 2.0
    assert d["aero"]["roughness"] == 20e-6  # "smooth"
    # the motor C6-3 found beside the design, its aft end at the tube's (0.54 m, 70 mm long)
    assert d["motor"]["thrust_curve"] == "rh-c6.eng"
    assert d["motor"]["position"] == pytest.approx(0.54 - 0.035)
    # ejection: burnout + the configuration's 3 s delay; cd auto 0.8 x pi 0.3^2/4
    load_rocket(out)


def test_imported_aerodynamics_equal_the_hand_written_rocket(tmp_path):
    rc, out = _import(tmp_path, model_subsonic())
    assert rc == 0
    mine, hand = load_rocket(out), load_rocket(CONFIGS / "model-subsonic.toml")
    for mach in (0.1, 0.3, 0.8):
        a, b = analysis(mine, mach, 0.0, 0.0, 0.0), analysis(hand, mach, 0.0, 0.0, 0.0)
        for key in ("cn_alpha", "x_cp_m", "static_margin_cal"):
            assert a[key] == pytest.approx(b[key], rel=1e-9), (mach, key)


def test_mass_from_density_and_overrides_by_hand(tmp_path):
    # nose: 10 g by override at 0.06 m from its tip; fins and chute weightless; the tube
    # 680 kg/m^3 x pi (0.0125^2 - 0.012^2) x 0.45 m = 0.011779 kg at 0.09 + 0.225 m
    nose = dict(material=("bulk", 0.0), overridemass=0.01, overridecg=0.06)
    xml = model_subsonic(stage_override=False, nose_over=nose)
    rc, out = _import(tmp_path, _tube_only_density(xml))
    assert rc == 0
    m_tube = 680.0 * math.pi * (0.0125**2 - 0.012**2) * 0.45
    m = _data(out)["mass"]
    assert m["dry_mass"] == pytest.approx(0.01 + m_tube, rel=1e-5)
    cg = (0.01 * 0.06 + m_tube * 0.315) / (0.01 + m_tube)
    assert m["dry_cg"] == pytest.approx(cg, rel=1e-5)


def _tube_only_density(xml: bytes) -> bytes:
    """Zero every density but the body tube's (the one on the element after <bodytube>)."""
    head, sep, tail = xml.partition(b"<bodytube>")
    mat_end = tail.index(b"</material>")
    zero = lambda s: re.sub(rb'density="[0-9.]+"', b'density="0.0"', s)  # noqa: E731
    return zero(head) + sep + tail[:mat_end] + zero(tail[mat_end:])


def test_each_component_kind(tmp_path):
    trap = _fins(name="trap")
    ellip = comp(
        "ellipticalfinset",
        pos=("top", 0.1),
        material=("bulk", 680.0),
        fincount=4,
        rootchord=0.06,
        height=0.03,
        thickness=0.002,
        crosssection="rounded",
        cant=2.0,
        name="ellip",
    )
    # a free-form fin drawn as the trapezoid (0,0) (0.01,0.02) (0.03,0.02) (0.05,0): the
    # equivalent trapezoid must be that one: root 0.05, tip 0.02, span 0.02, sweep 0.01
    free = comp(
        "freeformfinset",
        pos=("top", 0.2),
        material=("bulk", 680.0),
        fincount=3,
        thickness=0.002,
        finpoints=[(0.0, 0.0), (0.01, 0.02), (0.03, 0.02), (0.05, 0.0)],
        name="free",
    )
    inner = comp(
        "innertube",
        comp("masscomponent", pos=("top", 0.0), mass=0.02, packedlength=0.01),
        pos=("bottom", 0.0),
        material=("bulk", 680.0),
        length=0.08,
        outerradius=0.0095,
        thickness=0.0005,
        clusterconfiguration="single",
        mount=motor_mount("C6", overhang=0.01),
    )
    parts = [
        inner,
        comp(
            "centeringring",
            pos=("bottom", -0.01),
            material=("bulk", 680.0),
            length=0.005,
            outerradius="auto",
            innerradius="auto",
        ),
        comp(
            "bulkhead",
            pos=("top", 0.01),
            material=("bulk", 680.0),
            length=0.005,
            outerradius="auto",
        ),
        comp(
            "launchlug",
            pos=("middle", 0.0),
            material=("bulk", 1200.0),
            radius=0.003,
            thickness=0.0005,
            length=0.03,
        ),
        comp(
            "railbutton",
            pos=("top", 0.1),
            material=("bulk", 1200.0),
            outerdiameter=0.01,
            height=0.005,
        ),
        comp(
            "railbutton",
            pos=("bottom", -0.05),
            material=("bulk", 1200.0),
            outerdiameter=0.01,
            height=0.005,
        ),
        comp(
            "shockcord",
            pos=("top", 0.03),
            material=("line", 0.003),
            cordlength=1.0,
            packedlength=0.02,
        ),
        comp(
            "streamer",
            pos=("top", 0.05),
            material=("surface", 0.05),
            striplength=0.5,
            stripwidth=0.05,
            cd="auto",
            deployevent="apogee",
            deploydelay=1.0,
            packedlength=0.02,
        ),
        comp(
            "parachute",
            pos=("top", 0.08),
            material=("surface", 0.05),
            diameter=0.5,
            cd=1.2,
            deployevent="altitude",
            deployaltitude=150.0,
            packedlength=0.02,
        ),
    ]
    nose = comp(
        "nosecone",
        material=("bulk", 1050.0),
        length=0.1,
        thickness=0.002,
        shape="power",
        shapeparameter=0.5,
        aftradius="auto 0.015",
    )
    tube = comp(
        "bodytube",
        trap,
        ellip,
        free,
        material=("bulk", 680.0),
        length=0.3,
        thickness=0.0005,
        radius="auto 0.0125",
        finish="normal",
    )
    aft = comp(
        "bodytube",
        *parts,
        material=("bulk", 680.0),
        length=0.2,
        thickness=0.0005,
        radius=0.0125,
        finish="normal",
    )
    boat = comp(
        "transition",
        material=("bulk", 1050.0),
        length=0.03,
        thickness=0.002,
        shape="conical",
        foreradius="auto",
        aftradius=0.010,
    )
    xml = document([nose, tube, aft, boat], version="1.9", sims=[simulation()])
    rc, out = _import(tmp_path, xml)
    assert rc == 0
    d = _data(out)
    assert [b["kind"] for b in d["body"]] == ["nose", "tube", "tube", "transition"]
    assert d["body"][0]["power"] == 0.5 and d["body"][3]["aft_diameter"] == 0.02
    assert d["body"][1]["diameter"] == 0.025  # auto: from the nose behind / tube after
    fins = {f["name"]: f for f in d["fins"]}
    # elliptical: same area pi/4 c h and root and span: tip = c (pi/2 - 1)
    e = fins["ellip"]
    assert e["tip_chord"] == pytest.approx(0.06 * (math.pi / 2 - 1), rel=1e-5)
    assert (e["position"], e["cant_deg"], e["profile"], e["count"]) == (0.2, 2.0, "rounded", 4)
    f = fins["free"]
    assert (f["root_chord"], f["tip_chord"], f["span"]) == pytest.approx((0.05, 0.02, 0.02))
    assert f["sweep_length"] == pytest.approx(0.01) and f["position"] == pytest.approx(0.3)
    # the motor: 70 mm, aft end at the inner tube's (0.6 m) + 10 mm overhang: past the
    # body's end at 0.63? no: the aft tube ends at 0.6, the boattail at 0.63 -> fits
    assert d["motor"]["nozzle_position"] == pytest.approx(0.61)
    assert d["motor"]["position"] == pytest.approx(0.61 - 0.035)
    # rail buttons: centres at 0.4 + 0.1 + 0.005 and 0.6 - 0.05 - 0.01 + 0.005
    assert d["launch"]["rail_buttons"] == pytest.approx([0.505, 0.545])
    assert d["recovery"]["drogue"]["trigger"] == "apogee"
    assert d["recovery"]["drogue"]["cd_area"] == pytest.approx(0.6 * 0.5 * 0.05)
    assert d["recovery"]["main"] == {
        "cd_area": pytest.approx(1.2 * math.pi * 0.25 / 4, rel=1e-6),
        "delay": 0.0,
        "trigger": "altitude",
        "altitude": 150.0,
    }
    # the lug: middle of the aft tube (0.4..0.6 m), 30 mm long: fore end 0.4 + 0.085;
    # radius 3 mm, wall 0.5 mm -> 6 mm outside, 5 mm bore
    assert d["launch_lug"] == [
        {
            "name": "launchlug",
            "length": 0.03,
            "outer_diameter": 0.006,
            "inner_diameter": pytest.approx(0.005),
            "position": pytest.approx(0.485),
            "count": 1,
        }
    ]
    # the buttons' drag: both stations, OpenRocket's defaults where the file has no value
    # (web 8 mm, base and flange 2 mm each: a web 5 - 4 = 1 mm tall)
    assert d["rail_buttons"] == {
        "stations": pytest.approx([0.505, 0.545]),
        "outer_diameter": 0.01,
        "inner_diameter": 0.008,
        "height": 0.005,
        "inner_height": pytest.approx(0.001),
    }
    text = out.read_text()
    assert "# Approximated or not carried over:" in text
    assert "free-form fin (4 points)" in text and "drag is not modelled" not in text
    load_rocket(out)


@pytest.mark.parametrize(
    "shape,param,want",
    [
        ("conical", 0.0, {"shape": "cone"}),
        ("ogive", 0.0, {"shape": "cone"}),
        ("ellipsoid", 0.0, {"shape": "elliptical"}),
        ("parabolic", 0.75, {"shape": "parabolic", "parabolic_k": 0.75}),
        ("haack", 0.0, {"shape": "vonkarman"}),
        ("haack", 0.333, {"shape": "haack", "haack_c": 0.333}),
    ],
)
def test_nose_shapes(tmp_path, shape, param, want):
    xml = model_subsonic(nose_over={"shape": shape, "shapeparameter": param})
    rc, out = _import(tmp_path, xml)
    assert rc == 0
    nose = _data(out)["body"][0]
    assert {k: nose[k] for k in want} == want


def test_motor_designations_match_loosely():
    assert matches("L540", "2800CC172L-L540") == 1
    assert matches("2800CC172L-L540", "L540") == 1
    assert matches("C6-3", "RH-C6") == 1 and matches("rh-c6", "RH-C6") == 2
    assert matches("K600", "RH-M1800") == 0


def _error(capsys, rc) -> str:
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize(
    "content,expect",
    [
        (b"\x00\x01 garbage", "neither a ZIP, gzip nor XML"),
        (b"PK\x03\x04broken zip", "broken ZIP"),
        (b"\x1f\x8b\x08\x00broken", "broken gzip"),
        (b"<openrocket version='1.8'><rocket>", "broken XML"),
        (b"<?xml version='1.0'?><!DOCTYPE x [<!ENTITY a 'b'>]><openrocket/>", "DOCTYPE"),
        (b"<svg/>", "XML root is <svg>"),
        (b"<openrocket version='2.3'/>", "format '2.3' is not supported"),
        (b"<openrocket version='1.8'><rocket><subcomponents/></rocket></openrocket>", "no stage"),
    ],
)
def test_bad_files_are_one_line_errors(tmp_path, capsys, content, expect):
    rc, _ = _import(tmp_path, content, "xml")
    assert expect in _error(capsys, rc)


def test_unsupported_components_are_named(tmp_path, capsys):
    tube_fins = comp("tubefinset", pos=("bottom", 0.0), name="my tubes")
    rc, _ = _import(tmp_path, model_subsonic(tube_subs=[tube_fins]))
    assert "'my tubes': tube fin sets are not supported" in _error(capsys, rc)
    pod = comp("podset", name="side pod")
    rc, _ = _import(tmp_path, model_subsonic(tube_subs=[pod]))
    assert "'side pod': pods are not supported" in _error(capsys, rc)
    cluster = comp(
        "innertube",
        pos=("top", 0.0),
        length=0.1,
        outerradius=0.005,
        clusterconfiguration="3-ring",
        name="cl",
    )
    rc, _ = _import(tmp_path, model_subsonic(tube_subs=[cluster]))
    assert "clusters (3-ring) are not supported" in _error(capsys, rc)
    stages = [comp("stage", comp("nosecone", length=0.1, aftradius=0.01)), comp("stage")]
    rc, _ = _import(tmp_path, document([], stages=stages))
    assert "the stage 'stage' has no body components" in _error(capsys, rc)


def test_a_missing_motor_names_the_designation_and_both_ways(tmp_path, capsys):
    rc, _ = _import(tmp_path, model_subsonic(), motor=False)
    err = _error(capsys, rc)
    assert "'C6-3'" in err and "--motor FILE.eng" in err and "beside the design" in err
    # --motor supplies it
    eng = tmp_path / "sub" / "c.eng"
    eng.parent.mkdir()
    shutil.copy(CONFIGS / "motors" / "rh-c6.eng", eng)
    rc, out = _import(tmp_path, model_subsonic(), motor=False, extra=["--motor", str(eng)])
    assert rc == 0 and _data(out)["motor"]["thrust_curve"] == "sub/c.eng"


def test_fly_takes_motor_and_the_search_looks_in_a_motors_folder(tmp_path, capsys):
    import json

    ork = write(tmp_path / "design.ork", model_subsonic())
    # no curve anywhere: fly says how to give one, and --motor is an option of fly
    assert main(["fly", str(ork), "--until", "apogee"]) == 2
    err = capsys.readouterr().err
    assert "give --motor FILE.eng" in err and str(tmp_path / "motors") in err
    elsewhere = tmp_path / "curves" / "c6.eng"
    elsewhere.parent.mkdir()
    shutil.copy(CONFIGS / "motors" / "rh-c6.eng", elsewhere)
    argv = ["fly", str(ork), "--until", "apogee", "--json"]
    assert main([*argv, "--motor", str(elsewhere)]) == 0
    given = json.loads(capsys.readouterr().out)["apogee_m"]
    # the same curve in motors/ beside the design is found without --motor
    (tmp_path / "motors").mkdir()
    shutil.copy(CONFIGS / "motors" / "rh-c6.eng", tmp_path / "motors" / "rh-c6.eng")
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["apogee_m"] == given > 50.0
    # a rocket file names its own motor: --motor with one is refused in one line
    assert main(["analyze", str(CONFIGS / "model-subsonic.toml"), "--motor", str(elsewhere)]) == 2
    assert "goes with an OpenRocket design (.ork)" in capsys.readouterr().err


def test_simulation_out_of_range(tmp_path, capsys):
    rc, _ = _import(tmp_path, model_subsonic(), extra=["--simulation", "3"])
    err = _error(capsys, rc)
    assert "holds simulations 1..1: 1 " in err and "C6-3)" in err  # each with its motor


def test_compare_prints_openrockets_stored_figures_beside_ours(tmp_path, capsys):
    rc, out = _import(tmp_path, model_subsonic(), extra=["--compare"])
    assert rc == 0
    table = capsys.readouterr().out
    row = next(line for line in table.splitlines() if line.startswith("apogee (m)"))
    theirs, ours, diff = row.split()[2:5]
    assert float(theirs) == 150.0  # the <flightdata maxaltitude> the writer stored
    # the same flight through `fly`
    assert main(["fly", str(out), "--until", "apogee", "--json"]) == 0
    import json

    apogee = json.loads(capsys.readouterr().out)["apogee_m"]
    assert float(ours) == pytest.approx(apogee, rel=1e-3)
    assert float(diff.rstrip("%")) == pytest.approx(100 * (apogee - 150) / 150, abs=0.06)


def test_compare_without_stored_results_imports_and_says_so(tmp_path, capsys):
    xml = re.sub(rb"<flightdata[^>]*/>", b"", model_subsonic())
    rc, out = _import(tmp_path, xml, extra=["--compare"])
    text = capsys.readouterr().out
    assert rc == 0 and out.exists()
    assert "--compare: nothing to compare" in text and "holds no stored results" in text
    assert "(1 warning)" in text or "warnings)" in text  # the plural follows the count


def test_a_design_our_loader_refuses_is_named_against_the_design(tmp_path, capsys):
    # fins whose root runs past the aft end: the loader's check, reported for the design
    fins = _fins(name="long", pos=("bottom", 0.05))
    rc, out = _import(tmp_path, model_subsonic(tube_subs=[fins]))
    err = _error(capsys, rc)
    assert "design.ork: the imported rocket is refused: fins[1].position" in err
    assert not out.exists() and not list(tmp_path.glob("*.tmp"))


def test_a_motor_overhanging_the_aft_end_flies(tmp_path, capsys):
    # 20 mm of overhang: the 70 mm C6's aft end at 0.54 + 0.02 m, its centre 35 mm ahead
    rc, out = _import(tmp_path, model_subsonic(overhang=0.02))
    assert rc == 0
    rocket = load_rocket(out)
    assert rocket.motor.nozzle_position == pytest.approx(0.56)
    assert rocket.motor.position == pytest.approx(0.56 - 0.035)
    capsys.readouterr()
    assert main(["fly", str(out), "--until", "apogee", "--json"]) == 0
    import json

    assert json.loads(capsys.readouterr().out)["apogee_m"] > 50.0


def test_every_command_takes_the_ork_itself(tmp_path, capsys):
    rc, out = _import(tmp_path, model_subsonic())
    assert rc == 0
    capsys.readouterr()
    ork = tmp_path / "design.ork"
    got = {}
    for path in (ork, out):
        assert main(["analyze", str(path), "--json"]) == 0
        import json

        got[path.suffix] = json.loads(capsys.readouterr().out)
    for key in ("cn_alpha", "x_cp_m", "static_margin_cal", "cd0"):
        assert got[".ork"][key] == got[".toml"][key]
    assert main(["fly", str(ork), "--until", "apogee"]) == 0
    assert "apogee" in capsys.readouterr().out
    # a campaign on the design and on its import: the same flights, to the digit
    flown = {}
    for path in (ork, out):
        spec = tmp_path / f"campaign{path.suffix}.toml"
        spec.write_text(
            f'[campaign]\nrocket = "{path}"\nflights = 3\nseed = 5\nuntil = "apogee"\n'
            '[vary."mass.dry_mass"]\nsigma = 0.002\n'
        )
        assert main(["campaign", str(spec), "--workers", "1", "--json"]) == 0
        flown[path.suffix] = json.loads(capsys.readouterr().out)["stats"]["apogee_m"]
    assert flown[".ork"] == flown[".toml"]


def test_a_mission_rocket_may_be_an_ork_with_overrides(tmp_path):
    from types import SimpleNamespace

    from hil.missions.mission_run import effective_rocket

    rc, _ = _import(tmp_path, model_subsonic())
    assert rc == 0
    mission = SimpleNamespace(
        rocket=tmp_path / "design.ork", overrides={"launch": {"rail_length": 2.5}}, name="m"
    )
    path = effective_rocket(mission, tmp_path / "staging")
    rocket = load_rocket(path)
    assert rocket.launch.rail_length == 2.5 and rocket.structure.mass == 0.055
    assert Path(rocket.raw["motor"]["thrust_curve"]) == (tmp_path / "rh-c6.eng").resolve()


def test_a_canted_elliptical_fin_design_flies_to_the_ground(tmp_path, capsys):
    # 5 deg of cant on three elliptical fins: the rocket spins up past 20 rev/s. The step
    # must follow the spin (pitch and yaw turn at about the roll rate in body axes): with
    # a step bound blind to the body rate the 20 ms steps diverged and `fly` crashed.
    fins = comp(
        "ellipticalfinset",
        pos=("bottom", 0.0),
        material=("bulk", 680.0),
        fincount=3,
        rootchord=0.065,
        height=0.045,
        thickness=0.003,
        cant=5.0,
    )
    nose = comp(
        "nosecone",
        material=("bulk", 1050.0),
        length=0.1,
        thickness=0.0015,
        shape="ogive",
        shapeparameter=1.0,
        aftradius="auto",
    )
    tube = comp(
        "bodytube",
        fins,
        material=("bulk", 680.0),
        length=0.45,
        thickness=0.0005,
        radius=0.0125,
        mount=motor_mount("C6"),
    )
    rc, out = _import(tmp_path, document([nose, tube], sims=[simulation(launchrodlength=1.0)]))
    assert rc == 0
    csv_path = tmp_path / "flight.csv"
    capsys.readouterr()
    assert main(["fly", str(out), "--csv", str(csv_path), "--json"]) == 0
    import csv
    import json

    assert json.loads(capsys.readouterr().out)["t_landing_s"] is not None
    rows = list(csv.DictReader(csv_path.open()))
    peak = max(abs(float(r["p_dps"])) for r in rows) / 360.0
    assert 10.0 < peak < 100.0  # spun up, and a finite, physical rate


@pytest.mark.parametrize(
    "version,flags",
    [
        ("1.7", {"overridesubcomponents": "true"}),  # one flag up to 1.7
        ("1.8", {"overridesubcomponentsmass": "true", "overridesubcomponentscg": "false"}),
    ],
)
def test_a_component_override_on_its_subcomponents(tmp_path, version, flags):
    # the tube's override covers its subcomponents: tube + fins = 0.1 kg; the nose is
    # weightless, so the dry mass is 0.1 kg (without the flag: 0.1 kg plus the fins')
    xml = model_subsonic(version, stage_override=False, nose_over={"material": ("bulk", 0.0)})
    head, sep, tail = xml.partition(b"<bodytube>")
    extra = b"<overridemass>0.1</overridemass>" + b"".join(
        f"<{k}>{x}</{k}>".encode() for k, x in flags.items()
    )
    rc, out = _import(tmp_path, head + sep + extra + tail)
    assert rc == 0
    assert _data(out)["mass"]["dry_mass"] == pytest.approx(0.1, rel=1e-8)


def test_the_stage_cd_override_becomes_a_cd_table(tmp_path):
    xml = model_subsonic()
    xml = xml.replace(b"<overridemass>", b"<overridecd>0.55</overridecd><overridemass>", 1)
    rc, out = _import(tmp_path, xml)
    assert rc == 0
    aero = _data(out)["aero"]
    assert aero == {"drag": "table", "cd_table": [[0.0, 0.55], [10.0, 0.55]]}
    assert load_rocket(out).airframe.aero.cd_table == ((0.0, 0.55), (10.0, 0.55))


def test_a_component_override_without_the_flag_keeps_the_subcomponents(tmp_path):
    # fins: 3 x 0.5 x 0.045 x (0.065 + 0.030) m^2 x 2.4 mm x 680 kg/m^3 = 0.0104652 kg
    # on top of the tube's own mass, overridden to 0.1 kg (the nose is weightless)
    xml = model_subsonic("1.8", stage_override=False, nose_over={"material": ("bulk", 0.0)})
    head, sep, tail = xml.partition(b"<bodytube>")
    rc, out = _import(tmp_path, head + sep + b"<overridemass>0.1</overridemass>" + tail)
    assert rc == 0
    fins = 3 * 0.5 * 0.045 * 0.095 * 0.0024 * 680.0
    assert _data(out)["mass"]["dry_mass"] == pytest.approx(0.1 + fins, rel=1e-6)


def test_ring_and_bulkhead_masses_by_hand(tmp_path):
    # in the 25 mm tube (0.5 mm wall: inside radius 12 mm), weightless otherwise:
    # a centering ring, auto outside (12 mm), 9.5 mm inside, 5 mm long, 680 kg/m^3:
    #   680 pi (0.012^2 - 0.0095^2) 0.005 = 5.7403e-4 kg
    # a bulkhead, auto outside, solid, 8 mm: 680 pi 0.012^2 0.008 = 2.4610e-3 kg
    ring = comp(
        "centeringring",
        pos=("top", 0.1),
        material=("bulk", 680.0),
        length=0.005,
        outerradius="auto",
        innerradius=0.0095,
    )
    bulk = comp(
        "bulkhead", pos=("top", 0.2), material=("bulk", 680.0), length=0.008, outerradius="auto"
    )
    xml = model_subsonic(
        stage_override=False, tube_subs=[ring, bulk], nose_over={"material": ("bulk", 0.0)}
    )
    head, sep, tail = xml.partition(b"<bodytube>")
    # the tube and its fins weightless: every density up to the ring's is zeroed
    cut = tail.index(b"<centeringring>")
    zero = lambda s: re.sub(rb'density="[0-9.]+"', b'density="0.0"', s)  # noqa: E731
    rc, out = _import(tmp_path, head + sep + zero(tail[:cut]) + tail[cut:])
    assert rc == 0
    m_ring = 680 * math.pi * (0.012**2 - 0.0095**2) * 0.005
    m_bulk = 680 * math.pi * 0.012**2 * 0.008
    m = _data(out)["mass"]
    assert m["dry_mass"] == pytest.approx(m_ring + m_bulk, rel=1e-6)
    # stations: tube front 0.09; ring centre 0.09 + 0.1 + 0.0025, bulkhead 0.09 + 0.2 + 0.004
    cg = (m_ring * 0.1925 + m_bulk * 0.294) / (m_ring + m_bulk)
    assert m["dry_cg"] == pytest.approx(cg, rel=1e-6)


@pytest.mark.parametrize("filled", [False, True])
def test_nose_cone_mass_by_hand(tmp_path, filled):
    # a conical nose, L = 0.1 m, r = 12.5 mm, 1000 kg/m^3, everything else weightless:
    # shell of 1 mm: rho t pi r sqrt(L^2 + r^2), its CG 2/3 L from the tip;
    # filled: rho pi r^2 L / 3, its CG 3/4 L from the tip
    nose = {
        "material": ("bulk", 1000.0),
        "shape": "conical",
        "length": 0.1,
        "thickness": "filled" if filled else 0.001,
    }
    xml = model_subsonic(stage_override=False, nose_over=nose)
    head, sep, tail = xml.partition(b"<bodytube>")
    zero = lambda s: re.sub(rb'density="[0-9.]+"', b'density="0.0"', s)  # noqa: E731
    rc, out = _import(tmp_path, head + sep + zero(tail))
    assert rc == 0
    r, length = 0.0125, 0.1
    if filled:
        m, cg = 1000 * math.pi * r * r * length / 3, 0.75 * length
    else:
        m, cg = 1000 * 0.001 * math.pi * r * math.hypot(length, r), 2 * length / 3
    got = _data(out)["mass"]
    assert got["dry_mass"] == pytest.approx(m, rel=2e-3)  # 60 slices of the profile
    assert got["dry_cg"] == pytest.approx(cg, rel=2e-3)


def _wind(model: str, **children):
    import xml.etree.ElementTree as ET

    el = ET.Element("wind", model=model)
    for k, x in children.items():
        if k == "levels":
            for alt, speed, direction in x:
                ET.SubElement(
                    el,
                    "windlevel",
                    altitude=repr(alt),
                    speed=repr(speed),
                    direction=repr(direction),
                    standarddeviation="0.0",
                )
        else:
            ET.SubElement(el, k).text = repr(x)
    return el


@pytest.mark.parametrize("kind", ["Average", "MultiLevel"])
def test_format_1_10_wind_models_and_launch_into_the_wind(tmp_path, kind):
    # 1.10 writes both models and names the one in use; the rod leans 5 deg into the wind
    average = _wind("average", speed=3.0, direction=math.radians(250.0), standarddeviation=0.3)
    multi = _wind(
        "multilevel", levels=[(0.0, 1.0, math.radians(90.0)), (500.0, 6.0, math.radians(120.0))]
    )
    xml = model_subsonic(
        "1.10",
        wind_a=average,
        wind_m=multi,
        windmodeltype=kind,
        launchintowind="true",
        launchrodangle=5.0,
    )
    rc, out = _import(tmp_path, xml)
    assert rc == 0
    d = _data(out)
    if kind == "Average":
        assert d["wind"]["speed"] == 3.0 and d["wind"]["direction_deg"] == pytest.approx(250.0)
        # intensity 0.3 / 3 = 0.1 -> W20 = 10 x 0.1 x 3 m/s
        assert d["wind"]["turbulence"] == pytest.approx(3.0)
        assert d["launch"]["azimuth_deg"] == pytest.approx(250.0)
    else:
        assert d["wind"] == {
            "profile": "table",
            "table": [[0.0, 1.0, pytest.approx(90.0)], [500.0, 6.0, pytest.approx(120.0)]],
        }
    assert d["launch"]["elevation_deg"] == 85.0


def test_a_free_form_fin_keeps_area_span_root_and_centroid(tmp_path):
    # an L-shaped fin: a 30 x 30 mm square ahead of a 30 x 15 mm strip, root 60 mm.
    # area A = 0.0009 + 0.00045 = 0.00135 m^2; chordwise centroid
    # (0.0009 x 0.015 + 0.00045 x 0.045) / 0.00135 = 0.025 m from the root LE.
    # trapezoid: tip = 2 A / span - root = 0.09 - 0.06 = 0.03 m; the sweep s from
    # x_c = (s (cr + 2 ct) + cr^2 + cr ct + ct^2) / (3 (cr + ct)): 0.12 s + 0.0063 = 0.00675
    # -> s = 0.00375 m
    pts = [(0.0, 0.0), (0.0, 0.03), (0.03, 0.03), (0.03, 0.015), (0.06, 0.015), (0.06, 0.0)]
    free = comp(
        "freeformfinset",
        pos=("top", 0.1),
        material=("bulk", 680.0),
        fincount=4,
        thickness=0.002,
        finpoints=pts,
        name="L",
    )
    rc, out = _import(tmp_path, model_subsonic(tube_subs=[free]))
    assert rc == 0
    fin = {f["name"]: f for f in _data(out)["fins"]}["L"]
    assert fin["root_chord"] == pytest.approx(0.06)
    assert fin["span"] == pytest.approx(0.03)
    assert fin["tip_chord"] == pytest.approx(0.03)
    assert fin["sweep_length"] == pytest.approx(0.00375)
    assert "area centroid" in out.read_text()


def _atmosphere(model: str, **values) -> ET.Element:
    el = ET.Element("atmosphere", model=model)
    for k, x in values.items():
        ET.SubElement(el, k).text = repr(x)
    return el


def test_site_temperature_and_pressure_come_in_and_go_out(tmp_path):
    # OpenRocket's extended ISA: 300 K and 96,000 Pa at the 420 m launch altitude
    xml = model_subsonic(
        "1.10", atmosphere=_atmosphere("extendedisa", basetemperature=300.0, basepressure=96000.0)
    )
    rc, out = _import(tmp_path, xml)
    assert rc == 0
    assert _data(out)["environment"] == {"ground_temperature": 300.0, "ground_pressure": 96000.0}
    rocket = load_rocket(out)
    t, p, rho, _, _ = build_model(rocket).atmosphere.at(420.0)
    assert (t, p) == (pytest.approx(300.0, abs=1e-9), pytest.approx(96000.0, rel=1e-9))
    # and out again: the same air at the launch altitude
    ork = tmp_path / "again.ork"
    assert main(["export", str(out), "-o", str(ork)]) == 0
    atm = read_ork(ork).root.find("simulations/simulation/conditions/atmosphere")
    assert atm.get("model") == "extendedisa"
    assert float(atm.findtext("basetemperature")) == 300.0
    assert float(atm.findtext("basepressure")) == 96000.0


def test_a_site_pressure_outside_our_range_is_held_with_a_warning(tmp_path, capsys):
    # 101,325 Pa at a 420 m pad is 1.05 of the standard there: in range; 120,000 is not
    xml = model_subsonic("1.10", atmosphere=_atmosphere("extendedisa", basepressure=120000.0))
    rc, out = _import(tmp_path, xml)
    assert rc == 0
    env = _data(out)["environment"]
    p_std = Atmosphere().at(420.0)[1]
    assert env["ground_pressure"] == pytest.approx(1.10 * p_std, rel=1e-5)
    assert "site pressure 120000 Pa held at" in capsys.readouterr().err
    load_rocket(out)


def test_the_standard_atmosphere_sets_no_site_air(tmp_path):
    xml = model_subsonic("1.10", atmosphere=_atmosphere("isa", basetemperature=300.0))
    rc, out = _import(tmp_path, xml)
    assert rc == 0 and "environment" not in _data(out)


def test_lug_instances_and_cd_overrides_on_lugs_and_buttons(tmp_path, capsys):
    # two instances of a lug, 40 mm apart; a lug whose CD OpenRocket overrides to 0 and
    # buttons likewise (no drag, as our export writes stations-only buttons); a lug with a
    # non-zero override is flown with its own drag, with a warning
    lug = dict(material=("bulk", 1200.0), radius=0.004, thickness=0.0005, length=0.03)
    subs = (
        comp("launchlug", pos=("top", 0.1), instancecount=2, instanceseparation=0.04, **lug),
        comp("launchlug", pos=("top", 0.2), overridecd=0.0, name="quiet", **lug),
        comp("launchlug", pos=("top", 0.3), overridecd=0.5, name="loud", **lug),
        comp(
            "railbutton",
            pos=("top", 0.15),
            material=("bulk", 1200.0),
            instancecount=2,
            instanceseparation=0.2,
            outerdiameter=0.01,
            height=0.008,
            overridecd=0.0,
        ),
    )
    rc, out = _import(tmp_path, model_subsonic("1.8", tube_subs=subs))
    assert rc == 0
    d = _data(out)
    # the tube starts at 0.09 m: lugs at 0.19 (x2) and 0.39 (the loud one)
    assert [(lg["name"], lg["position"], lg["count"]) for lg in d["launch_lug"]] == [
        ("launchlug", pytest.approx(0.19), 2),
        ("loud", pytest.approx(0.39), 1),
    ]
    assert d["launch_lug"][0]["inner_diameter"] == pytest.approx(0.007)
    # the buttons set the rail exit (centres 0.245 and 0.445) but have no drag table
    assert d["launch"]["rail_buttons"] == pytest.approx([0.245, 0.445])
    assert "rail_buttons" not in d
    err = capsys.readouterr().err
    assert "launchlug 'loud': OpenRocket's CD override is not carried over" in err
    assert "'quiet'" not in err
    load_rocket(out)


def test_export_says_when_openrocket_does_not_know_the_motor(tmp_path, capsys):
    # the shipped motors are synthetic (manufacturer "rocket-hil" in their .eng header)
    out = tmp_path / "m.ork"
    assert main(["export", str(CONFIGS / "model-subsonic.toml"), "-o", str(out)]) == 0
    got = capsys.readouterr()
    assert "OpenRocket does not know the motor 'RH-C6' (manufacturer 'rocket-hil'" in got.err
    assert "user-defined thrust curves" in got.err and "(2 warnings)" in got.out
