"""`rocket-hil import` of multi-stage OpenRocket designs: the stages, the motor mounts'
ring clusters, and OpenRocket's ignition and separation events as our delays.

The synthetic designs are written by tests/ork_writer.py. OpenRocket's own two- and
three-stage examples are read from a local copy of OpenRocket's repository when one is
there (OPENROCKET_GIT: a bare clone of it; skipped otherwise): they are not
committed here. Their apogee is checked against the one OpenRocket stored in the design
(its <flightdata>, read by the import), not against our own flight code.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest

from hil.cli import main
from hil.commands.import_ork import fly_to_apogee
from hil.openrocket.design import import_design
from tests.ork_writer import comp, document, motor_mount, simulation, write

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
OR_GIT = Path(os.environ.get("OPENROCKET_GIT", "/nonexistent"))  # a bare clone of OpenRocket
EXAMPLES = "core/src/main/resources/datafiles/examples/"
RASAERO = "core/src/main/resources/datafiles/thrustcurves/RASAero/RASAero_Motors.eng"


def _git_show(path: str) -> bytes:
    return subprocess.run(
        ["git", "--git-dir", str(OR_GIT), "show", f"HEAD:{path}"], capture_output=True, check=True
    ).stdout


def _cut_motors(dest: Path, wanted: dict[str, str]) -> None:
    """Each wanted motor's entry (name -> manufacturer code) of OpenRocket's RASAero file
    into its own .eng file in ``dest``."""
    lines = _git_show(RASAERO).decode("latin-1").splitlines()
    dest.mkdir(exist_ok=True)
    for i, line in enumerate(lines):
        p = line.split()
        if len(p) >= 7 and wanted.get(p[0]) == p[6]:
            out, j = [line], i + 1
            while j < len(lines) and len(lines[j].split()) == 2:
                out.append(lines[j])
                j += 1
            (dest / f"{p[0]}.eng").write_text("\n".join(out) + "\n")


def _example(tmp: Path, name: str, motors: dict[str, str]) -> Path:
    if not (OR_GIT / "HEAD").exists():
        pytest.skip(f"no copy of OpenRocket's repository at {OR_GIT}")
    ork = tmp / f"{name}.ork"
    ork.write_bytes(_git_show(EXAMPLES + f"{name}.ork"))
    _cut_motors(tmp / "motors", motors)
    return ork


def _import_and_fly(tmp: Path, ork: Path, sim: int):
    out = tmp / f"sim{sim}.toml"
    assert main(["import", str(ork), "-o", str(out), "--simulation", str(sim)]) == 0
    imported = import_design(ork, out, None, sim)
    return tomllib.loads(out.read_text()), imported.flightdata, fly_to_apogee(out)


@pytest.mark.parametrize(
    "sim,booster_motor,sustainer_motor",
    [(1, "H148R.eng", "H148R.eng"), (2, "I357T.eng", "I59WN-P.eng")],
)
def test_openrockets_two_stage_example_flies_within_7_percent(
    tmp_path, sim, booster_motor, sustainer_motor
):
    ork = _example(
        tmp_path, "Two stage high power rocket", {"H148R": "AT", "I357T": "AT", "I59WN-P": "AT"}
    )
    data, theirs, ours = _import_and_fly(tmp_path, ork, sim)
    sustainer, booster = data["stages"]
    assert (sustainer["name"], booster["name"]) == ("Sustainer", "Booster")
    assert booster["motors"][0]["thrust_curve"].endswith(booster_motor)
    assert sustainer["motors"][0]["thrust_curve"].endswith(sustainer_motor)
    assert [m.get("count", 1) for m in sustainer["motors"] + booster["motors"]] == [1, 1]
    # simulation 1 separates at the booster's burnout, 2 at the sustainer's ignition, which
    # is at the booster's burnout (event "burnout", delay 0) in both: no delays
    assert booster["separation_delay_s"] == 0.0 and sustainer["ignition_delay_s"] == 0.0
    # the per-configuration deployment: the drogue at apogee, the main at 152.4 m
    assert sustainer["recovery"]["main"]["altitude"] == pytest.approx(152.4)
    assert ours["apogee_m"] == pytest.approx(theirs["maxaltitude"], rel=0.07)


def test_openrockets_three_stage_example_flies_within_7_percent(tmp_path):
    ork = _example(tmp_path, "Three stage low power rocket", {"B6-0": "ES", "C6": "ES"})
    data, theirs, ours = _import_and_fly(tmp_path, ork, 2)
    assert [s["name"] for s in data["stages"]] == [
        "Sustainer",
        "Booster stage",
        "Booster stage 2",
    ]
    # separation at the upper stage's ignition, which the booster's -0 ejection lights
    assert [s.get("separation_delay_s") for s in data["stages"]] == [None, 0.0, 0.0]
    assert [s.get("ignition_delay_s") for s in data["stages"]] == [0.0, 0.0, None]
    assert ours["apogee_m"] == pytest.approx(theirs["maxaltitude"], rel=0.07)


@pytest.mark.parametrize(
    "name,motors,expect",
    [
        ("Clustered motors", {"C6": "ES"}, "a cluster of 4 motors in a one-stage design"),
        ("Airstart timing", {"K550W": "AT", "I211W": "AT"}, "2 motor mounts with motors"),
    ],
)
def test_openrockets_one_stage_cluster_examples_are_refused_in_one_line(
    tmp_path, capsys, name, motors, expect
):
    ork = _example(tmp_path, name, motors)
    assert main(["import", str(ork), "-o", str(tmp_path / "x.toml")]) == 2
    err = capsys.readouterr().err.strip()
    assert expect in err and "\n" not in err


def _two_stage(cluster="3-ring", sep_event="upperignition", sep_delay=0.5, upper_event=None):
    """A 60 mm two-stage model: sustainer nose + tube with a C6-3 on the axis, booster tube
    with a cluster of 19 mm tubes (scale 1.2) of C6-3 motors, fins on each."""

    def fins(name):
        return comp(
            "trapezoidfinset",
            pos=("bottom", 0.0),
            material=("bulk", 680.0),
            fincount=3,
            rootchord=0.05,
            tipchord=0.03,
            height=0.04,
            sweeplength=0.02,
            thickness=0.002,
            name=name,
        )

    up_mount = motor_mount("C6-3", delay="3.0")
    if upper_event:
        up_mount.find("ignitionevent").text = upper_event
    up_tube = comp("innertube", pos=("bottom", 0.0), length=0.07, outerradius=0.009, mount=up_mount)
    sustainer = comp(
        "stage",
        comp(
            "nosecone",
            material=("bulk", 1050.0),
            length=0.09,
            thickness=0.0015,
            shape="ogive",
            aftradius=0.03,
        ),
        comp(
            "bodytube",
            fins("upper"),
            up_tube,
            material=("bulk", 680.0),
            length=0.4,
            thickness=0.0005,
            radius=0.03,
        ),
        name="Sustainer",
    )
    low_tube = comp(
        "innertube",
        pos=("bottom", 0.0),
        length=0.07,
        outerradius=0.0095,
        clusterconfiguration=cluster,
        clusterscale=1.2,
        clusterrotation=0.0,
        mount=motor_mount("C6-3", delay="3.0"),
    )
    booster = comp(
        "stage",
        comp(
            "bodytube",
            fins("lower"),
            low_tube,
            material=("bulk", 680.0),
            length=0.2,
            thickness=0.0005,
            radius=0.03,
        ),
        name="Booster",
        separationevent=sep_event,
        separationdelay=sep_delay,
    )
    return document([], sims=[simulation()], stages=[sustainer, booster])


def _synthetic(tmp: Path, xml: bytes):
    ork = write(tmp / "design.ork", xml)
    shutil.copy(CONFIGS / "motors" / "rh-c6.eng", tmp / "rh-c6.eng")
    out = tmp / "rocket.toml"
    return main(["import", str(ork), "-o", str(out)]), out


def test_a_ring_cluster_and_the_events_map_to_our_keys(tmp_path):
    rc, out = _synthetic(tmp_path, _two_stage(sep_event="burnout", sep_delay=0.5))
    assert rc == 0
    sustainer, booster = tomllib.loads(out.read_text())["stages"]
    cluster = booster["motors"][0]
    # 3 tubes of 19 mm touching at scale 1 sit on a circle of d / (2 sin 60 deg); x 1.2
    assert cluster["count"] == 3
    assert cluster["radial_position"] == pytest.approx(1.2 * 0.019 / (2 * math.sin(math.pi / 3)))
    # the sustainer lights on the booster's ejection (automatic): burnout + 3 s; the
    # booster separates at burnout + 0.5 s, so the sustainer lights 2.5 s after it
    assert booster["separation_delay_s"] == 0.5
    assert sustainer["ignition_delay_s"] == pytest.approx(3.0 - 0.5)
    # stations are each stage's own: the booster's nozzle at its tube's aft end, 0.2 m
    assert cluster["nozzle_position"] == pytest.approx(0.2)


@pytest.mark.parametrize(
    "kw,expect",
    [
        (dict(sep_event="upperignition"), None),
        (dict(cluster="4-line"), "cluster pattern '4-line' is not supported"),
        (dict(sep_event="altitude"), "separation event 'altitude'"),
        (dict(upper_event="launch"), "ignition event 'launch'"),
        (dict(sep_event="ejection", sep_delay=1.0), "lights 1 s before the stage below"),
    ],
)
def test_what_our_stages_do_not_model_is_one_line(tmp_path, capsys, kw, expect):
    rc, _ = _synthetic(tmp_path, _two_stage(**kw))
    err = capsys.readouterr().err
    if expect is None:  # separation at the ignition + 0.5 s: lit at once, separates later
        assert rc == 2 and "before the stage below separates" in err
    else:
        assert rc == 2 and expect in err and err.count("error") == 1
