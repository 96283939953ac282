"""Suspect flights: the three rules on constructed results (energy audit, tumble, robust
outlier), and campaigns that list them, leave them out of the statistics and say so."""

import csv
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from hil.campaign.result import energy_fields
from hil.campaign.suspect import (
    MAD_SCALE,
    OUTLIER_MIN_FLIGHTS,
    flight_reasons,
    outlier_reasons,
    robust_scale,
    suspects,
)
from hil.cli import main

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def row(i: int, status: str = "ok", **values) -> dict:
    out = {"flight": i, "status": status, "apogee_m": None, "max_alpha_deg": 3.0}
    out.update(values)
    return out


# ------------------------------------------------------------------ per-flight rules


def test_energy_audit_from_the_flight_summary():
    failing = {
        "energy_audit": {
            "max_rise_j_per_kg": 5210.0,
            "t_s": 12.25,
            "tolerance": 150.0,
            "within_tolerance": False,
        }
    }
    got = energy_fields(failing)
    assert got == {
        "energy_audit": "failed",
        "energy_rise_j_per_kg": 5210.0,
        "energy_tolerance_j_per_kg": 150.0,
        "energy_rise_t_s": 12.25,
    }
    r = row(3, **got)
    assert flight_reasons(r) == [
        "energy audit: +5210 J/kg above the tolerance 150 J/kg at t = 12.25 s"
    ]
    passing = {"energy_audit": {**failing["energy_audit"], "within_tolerance": True}}
    passing["energy_audit"]["max_rise_j_per_kg"] = 20.0
    assert energy_fields(passing)["energy_audit"] == "passed"
    assert flight_reasons(row(3, **energy_fields(passing))) == []
    # a summary without the audit (before it existed) passes; a rise with no time says so
    assert energy_fields({"apogee_m": 5600.0})["energy_audit"] == ""
    assert flight_reasons(row(3, **energy_fields({}))) == []
    no_t = energy_fields({"energy_audit": {**failing["energy_audit"], "t_s": None}})
    assert flight_reasons(row(3, **no_t)) == [
        "energy audit: +5210 J/kg above the tolerance 150 J/kg"
    ]


def test_tumble_is_alpha_above_the_limit_and_a_failed_flight_is_never_suspect():
    assert flight_reasons(row(1, max_alpha_deg=129.0)) == ["tumbled: max alpha 129.0 deg > 45 deg"]
    assert flight_reasons(row(1, max_alpha_deg=45.0)) == []  # at the limit: not above it
    assert flight_reasons(row(1, max_alpha_deg=30.0), alpha_limit=20.0) == [
        "tumbled: max alpha 30.0 deg > 20 deg"
    ]
    assert flight_reasons(row(1, max_alpha_deg=None)) == []
    broken = row(2, "failed", max_alpha_deg=129.0, energy_audit="failed")
    assert flight_reasons(broken) == [] and suspects([broken]) == {}


# ------------------------------------------------------------------ outlier rule

# 11 flights 2 m apart around 1000 m and one at 1200 m. Median of the 12: (1000 +
# 1002) / 2 = 1001; distances to it 1, 1, 3, 3, 5, 5, 7, 7, 9, 9, 11, 199, median (5 +
# 7) / 2 = 6, so the robust sigma is 6 x 1.4826 = 8.8956 m and the 8-sigma limit 1001 +-
# 71.165 m.
APOGEES = [990.0, 992, 994, 996, 998, 1000, 1002, 1004, 1006, 1008, 1010, 1200]


def test_robust_scale_by_hand():
    med, sigma = robust_scale(APOGEES)
    assert med == 1001.0 and sigma == pytest.approx(6 * 1.4826, rel=1e-12)
    assert MAD_SCALE == pytest.approx(1.0 / 0.6744897501960817, rel=1e-4)  # 1 / Phi^-1(3/4)
    # median 3, distances 2, 1, 0, 10, 40: median 2
    assert robust_scale([1.0, 2, 3, 13, 43]) == pytest.approx((3.0, 2 * 1.4826), rel=1e-12)
    assert robust_scale([5.0] * 20) is None  # no spread: nothing to measure against
    assert robust_scale([5.0] * 11 + [6.0]) is None  # more than half agree exactly


def test_outlier_rule_by_hand():
    rows = [row(i, apogee_m=v) for i, v in enumerate(APOGEES)]
    got = outlier_reasons(rows)
    # 1200 is (1200 - 1001) / 8.8956 = 22.37 sigmas above
    assert got == {
        11: ["outlier: apogee_m 1200 is 22.4 robust sigmas above the median 1001 (limit 8)"]
    }
    # against the same flights, 1072.16 is 7.9995 sigmas out, 1072.17 is 8.0006 and
    # 929.8 (71.2 m below) 8.004
    probe = [row(20, apogee_m=1072.16), row(21, apogee_m=1072.17), row(22, apogee_m=929.8)]
    got = outlier_reasons(probe, reference=rows)
    assert sorted(got) == [21, 22]
    assert got[22] == [
        "outlier: apogee_m 929.8 is 8.0 robust sigmas below the median 1001 (limit 8)"
    ]
    assert outlier_reasons(probe, sigma=10.0, reference=rows) == {}
    # fewer flights than the rule needs: nothing is judged
    assert OUTLIER_MIN_FLIGHTS == 12
    assert outlier_reasons(rows[1:]) == {}


def test_outliers_are_found_while_nearly_half_the_flights_are_thrown():
    # A broken step control throws many flights one way (24 % of a high-power campaign).
    # 60 flights at 5600 +- 30 m and 40 thrown 1500..6000 m higher: the median is the
    # 50th flight, an honest one (about 5629 m), and half the distances to it are those
    # of 50 of the 60 honest flights (within about 58 m: sigma about 86 m), so every
    # thrown flight is over 1400 m, 16 sigmas, out. (A MAD of the upper side alone would
    # be that of 40 thrown flights among 50 and see none.)
    rng = np.random.default_rng(4)
    honest = 5600.0 + 30.0 * rng.normal(size=60)
    thrown = 5600.0 + np.linspace(1500.0, 6000.0, 40)
    rows = [row(i, apogee_m=float(v)) for i, v in enumerate([*honest, *thrown])]
    med, sigma = robust_scale(r["apogee_m"] for r in rows)
    assert 5600.0 < med < 5660.0 and 60.0 < sigma < 110.0
    assert sorted(outlier_reasons(rows)) == list(range(60, 100))


def test_suspects_combines_the_rules_and_measures_against_the_clean_flights():
    rows = [row(i, apogee_m=v) for i, v in enumerate(APOGEES[:11])]
    rows.append(row(11, apogee_m=1000.0, max_alpha_deg=129.0))  # tumbled, apogee typical
    rows.append(row(12, apogee_m=5000.0, max_alpha_deg=60.0))  # tumbled and far out
    rows.append(row(13, "failed", apogee_m=9000.0))
    got = suspects(rows)
    # 11 clean flights (the tumbled and failed ones are not): too few for the outlier rule
    assert got == {
        11: ["tumbled: max alpha 129.0 deg > 45 deg"],
        12: ["tumbled: max alpha 60.0 deg > 45 deg"],
    }
    # a 12th clean flight: the rule applies, against the clean flights' median 1001 and
    # sigma 5 x 1.4826 (distances 1, 1, 2, 3, 3, 5, 5, 7, 7, 9, 9, 11), so the tumbled
    # flight at 5000 m is also far out and the one at 1000 m is not
    rows.append(row(14, apogee_m=1003.0))
    got = suspects(rows)
    assert list(got) == [11, 12]
    assert got[12][0].startswith("tumbled") and got[12][1].startswith("outlier: apogee_m 5000")


def test_a_normal_campaign_of_10000_flights_flags_nothing_and_real_outliers_are_found():
    # The rule's promise (hil/campaign/suspect.py): normal outcomes on all three keys,
    # 10,000 flights, are never 8 sigma out (3e4 x 1.2e-15). Three flights 30 sigma out
    # on one key each are exactly the suspects.
    rng = np.random.default_rng(21)
    a, t, d = rng.normal(size=(3, 10_000))
    rows = [
        row(
            i,
            apogee_m=5600 + 150 * a[i],
            t_apogee_s=30 + 0.5 * t[i],
            landing_distance_m=900 + 200 * d[i],
        )
        for i in range(10_000)
    ]
    assert suspects(rows) == {}
    rows[17]["apogee_m"] = 5600 + 30 * 150.0
    rows[4242]["t_apogee_s"] = 30 - 30 * 0.5
    rows[9999]["landing_distance_m"] = 900 + 30 * 200.0
    got = suspects(rows)
    assert list(got) == [17, 4242, 9999]
    assert got[4242][0].startswith("outlier: t_apogee_s 15 is ")
    assert all(len(v) == 1 for v in got.values())


# ------------------------------------------------------------------ campaigns

SUBSONIC = CONFIGS / "model-subsonic.toml"
HIGHPOWER = CONFIGS / "highpower-transonic.toml"

SPREAD = """
[vary."motor.thrust_scale"]
sigma = 0.02
[vary."launch.elevation_deg"]
uniform = [84.0, 86.0]
[vary."wind.speed"]
uniform = [0.0, 6.0]
[vary."wind.direction_deg"]
uniform = [0.0, 360.0]
"""


def _campaign(tmp_path: Path, rocket: Path, flights: int, until: str, extra: str = "") -> Path:
    p = tmp_path / "c.toml"
    p.write_text(
        f'[campaign]\nrocket = "{rocket}"\nflights = {flights}\nseed = 5\nuntil = "{until}"\n'
        f"{extra}{SPREAD if rocket == SUBSONIC else ''}"
    )
    return p


def _run(capsys, *argv) -> dict:
    rc = main(["campaign", *map(str, argv), "--json"])
    out = capsys.readouterr().out
    assert rc == 0
    return json.loads(out)


def _csv(path: Path) -> list[dict]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_a_campaign_lists_its_suspects_and_leaves_them_out(tmp_path, capsys):
    # 8 subsonic flights to apogee; then the same folder judged with the tumble limit
    # set between the 4th and 5th largest max alpha, so exactly 4 flights are above it
    # (8 flights: too few for the outlier rule). The limit is not part of the campaign's
    # identity: the folder resumes with nothing to fly and is judged again.
    out = tmp_path / "out"
    f = _campaign(tmp_path, SUBSONIC, 8, "apogee")
    first = _run(capsys, f, "--workers", "1", "--out", out)
    assert first["suspect"] == [] and first["stats_flights"] == 8
    flights = _csv(out / "outputs.csv")
    alpha = {int(r["flight"]): float(r["max_alpha_deg"]) for r in flights}
    ranked = sorted(alpha.values())
    assert ranked[3] < ranked[4]
    limit = (ranked[3] + ranked[4]) / 2.0
    f = _campaign(tmp_path, SUBSONIC, 8, "apogee", f"suspect_alpha_deg = {limit!r}\n")
    junit = tmp_path / "c.xml"
    s = _run(capsys, f, "--out", out, "--junit", junit)
    assert s["flown_now"] == 0 and s["resumed"] == 8
    high = sorted(i for i, a in alpha.items() if a > limit)
    assert len(high) == 4
    assert [x["flight"] for x in s["suspect"]] == high
    for x in s["suspect"]:
        assert x["reasons"] == [f"tumbled: max alpha {alpha[x['flight']]:.1f} deg > {limit:g} deg"]
    # each suspect's inputs are its inputs.csv row: it can be flown again alone
    drawn = {int(r["flight"]): r for r in _csv(out / "inputs.csv")}
    for x in s["suspect"]:
        row_in = drawn[x["flight"]]
        assert set(x["inputs"]) == set(row_in) - {"flight"}
        for key, value in x["inputs"].items():
            assert value == (int if key == "environment.seed" else float)(row_in[key])
    assert s["ok"] == 8 and s["failed"] == []
    assert s["stats_exclude"] == ["failed", "suspect"] and s["stats_flights"] == 4
    assert s["suspect_rules"]["alpha_deg"] == limit and s["suspect_rules"]["sigma"] == 8.0
    # the statistics are those of the other 4 flights, from outputs.csv
    kept = [r for r in flights if int(r["flight"]) not in high]
    apogee = [float(r["apogee_m"]) for r in kept]
    assert s["stats"]["apogee_m"]["n"] == 4
    assert s["stats"]["apogee_m"]["mean"] == pytest.approx(np.mean(apogee), rel=1e-12)
    assert s["stats"]["apogee_m"]["max"] == max(apogee)
    lo, hi = s["apogee_ci95_m"]
    assert lo < np.mean(apogee) < hi
    # the folder's outputs.csv says which flights are suspect, and why
    again = {int(r["flight"]): r["suspect"] for r in _csv(out / "outputs.csv")}
    assert again == {i: (s_reason(s, i) if i in high else "") for i in alpha}
    # JUnit: a suspect flight's case fails, type "suspect"
    suite = ET.parse(junit).getroot()
    assert suite.get("tests") == "8" and suite.get("failures") == "4"
    failing = sorted(
        int(c.get("classname").rsplit("-", 1)[1])
        for c in suite.findall("testcase")
        if c.find("failure") is not None and c.find("failure").get("type") == "suspect"
    )
    assert failing == high
    # the text output counts and lists them
    assert main(["campaign", str(f), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "(8 ok, 0 failed, 4 suspect)" in text
    assert "statistics below are of the 4 flights neither failed nor suspect" in text
    for x in s["suspect"]:
        assert f"  flight {x['flight']} suspect: {x['reasons'][0]}" in text


def s_reason(summary: dict, flight: int) -> str:
    return " | ".join(next(x["reasons"] for x in summary["suspect"] if x["flight"] == flight))


@pytest.mark.parametrize(
    ("line", "says"),
    [
        ("suspect_alpha_deg = 0.0", "suspect_alpha_deg: must be positive"),
        ("suspect_alpha_deg = 200.0", "suspect_alpha_deg: out of range"),
        ("suspect_sigma = 1.0", "suspect_sigma: out of range"),
        ('suspect_sigma = "8"', "suspect_sigma: wrong type"),
        ("suspect_sigmaa = 8.0", "did you mean 'suspect_sigma'"),
    ],
)
def test_bad_suspect_limits_are_one_line_and_exit_2(tmp_path, capsys, line, says):
    f = _campaign(tmp_path, SUBSONIC, 3, "apogee", line + "\n")
    assert main(["campaign", str(f)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and says in err, err


def test_the_summary_of_constructed_flights(tmp_path):
    # summarize() on results built here (nothing flown): 30 flights, flight 4 failed the
    # energy audit, flights 10..34 tumbled (25 of them: the text lists 20 and says how
    # many more), the rest clean; the landing centre is that of the clean ones.
    from hil.campaign.result import OUTPUT_KEYS
    from hil.campaign.spec import load_campaign
    from hil.commands.campaign import format_summary, summarize

    campaign = load_campaign(_campaign(tmp_path, SUBSONIC, 40, "ground"))
    rng = np.random.default_rng(3)
    rows, inputs = {}, {}
    for i in range(40):
        r = dict.fromkeys(OUTPUT_KEYS)
        r.update(flight=i, status="ok", error="", warnings="", energy_audit="passed")
        r.update(apogee_m=220.0 + rng.normal(), t_apogee_s=5.4 + 0.01 * rng.normal())
        r.update(landing_north_m=100.0 + 10 * rng.normal(), landing_east_m=10 * rng.normal())
        r.update(max_alpha_deg=60.0 if 10 <= i < 35 else 8.0)
        r["landing_distance_m"] = math.hypot(r["landing_north_m"], r["landing_east_m"])
        rows[i], inputs[i] = r, {"wind.speed": float(i)}
    rows[4].update(
        energy_audit="failed",
        energy_rise_j_per_kg=900.0,
        energy_tolerance_j_per_kg=50.0,
        energy_rise_t_s=3.5,
    )
    rows[39].update(status="failed", error="step_limit", max_alpha_deg=170.0)
    s = summarize(campaign, inputs, rows, 1.0)
    listed = [x["flight"] for x in s["suspect"]]
    assert listed == [4, *range(10, 35)]
    assert s["suspect"][0]["reasons"] == [
        "energy audit: +900 J/kg above the tolerance 50 J/kg at t = 3.50 s"
    ]
    clean = [rows[i] for i in range(40) if i not in listed and i != 39]
    assert s["stats_flights"] == len(clean) == 13 and s["ok"] == 39
    assert s["stats"]["apogee_m"]["n"] == 13
    centre = np.mean([r["landing_north_m"] for r in clean])
    assert s["landing_ellipses"][0]["center_north_m"] == pytest.approx(centre, rel=1e-12)
    text = format_summary(s)
    assert "(39 ok, 1 failed, 26 suspect)" in text
    assert text.count(" suspect: ") == 20
    assert "... and 6 more suspect flights (see --json)" in text
    assert "flight 4 suspect: energy audit: +900 J/kg" in text
    # the figures draw the suspect flights in their own colour (pixels of it appear
    # only when there are suspects)
    from matplotlib.colors import to_rgb
    from matplotlib.image import imread

    from hil.campaign.plots import SUSPECT_COLOR, plot_campaign

    def coloured(png: str) -> int:
        rgb = imread(png)[..., :3]
        return int(np.sum(np.all(np.abs(rgb - np.array(to_rgb(SUSPECT_COLOR))) < 0.02, axis=-1)))

    written = plot_campaign(s, list(rows.values()), tmp_path / "plots")
    assert [Path(p).name for p in written] == ["landing.png", "apogee.png", "sensitivity.png"]
    assert coloured(written[0]) > 20 and coloured(written[1]) > 20
    clean_summary = {**s, "suspect": []}
    plain = plot_campaign(clean_summary, clean, tmp_path / "plain")
    assert coloured(plain[0]) == 0 and coloured(plain[1]) == 0


def test_the_high_power_cant_campaign_names_every_suspect_and_sees_the_cant(tmp_path, capsys):
    # The check: the high-power example, tail fin cant normal(0, 0.2 deg), 12
    # flights to apogee. Every suspect flight carries a reason that its own figures in
    # outputs.csv bear out (recomputed here with numpy), no flight that breaks a rule is
    # missed, and the cant's first-order index is above 0. The turbulence is one draw for
    # all flights (environment.seed fixed), so the apogee is a function of the cant alone:
    # whatever its shape (even in the cant, as a roll-induced loss or a broken step
    # control gives), its index is Var(E[Y|cant]) / Var(Y) > 0 where the rank correlation
    # of an even effect is 0, and no flight-to-flight gust noise can hide it.
    extra = (
        '[vary."fins.tail.cant_deg"]\nnormal = [0.0, 0.2]\n'
        '[vary."environment.seed"]\nchoice = [7]\n'
    )
    out = tmp_path / "out"
    s = _run(capsys, _campaign(tmp_path, HIGHPOWER, 12, "apogee", extra), "--out", out)
    flights = {int(r["flight"]): r for r in _csv(out / "outputs.csv")}
    assert s["ok"] + len(s["failed"]) == 12
    reasons = {x["flight"]: x["reasons"] for x in s["suspect"]}
    assert all(reasons.values())  # every suspect flight says why
    ok = [i for i, r in flights.items() if r["status"] == "ok"]
    alpha = {i: float(flights[i]["max_alpha_deg"]) for i in ok}
    tumbled = {i for i in ok if alpha[i] > 45.0}
    clean = [i for i in ok if i not in tumbled]
    far = set()
    for key in ("apogee_m", "t_apogee_s"):
        v = {i: float(flights[i][key]) for i in ok}
        ref = np.array([v[i] for i in clean])
        med = float(np.median(ref))
        sigma = 1.4826 * float(np.median(np.abs(ref - med)))
        for i in ok:
            z = abs(v[i] - med) / sigma
            named = any(w.startswith(f"outlier: {key} ") for w in reasons.get(i, []))
            assert named == (len(clean) >= 12 and z > 8.0), (i, key, z)
            far |= {i} if named else set()
    assert set(reasons) == tumbled | far
    for i in tumbled:
        assert f"tumbled: max alpha {alpha[i]:.1f} deg > 45 deg" in reasons[i]
    assert s["stats_flights"] == len(ok) - len(reasons)
    cant = s["sensitivity"]["fins.tail.cant_deg"]["first_order_index_apogee"]
    assert cant is not None and cant > 0.0


def test_a_campaign_flight_carries_its_own_energy_audit(tmp_path):
    # flight 0 of a campaign is the same flight as its rocket flown alone with the drawn
    # inputs: the audit's rise and tolerance the campaign keeps per flight are that
    # flight's own (the step control leaves it passing)
    from dynamics.offline import fly
    from dynamics.summary import FlightStats
    from hil.campaign.runner import fly_flight
    from hil.campaign.sampling import SEED_KEY, flight_inputs, flight_rocket
    from hil.campaign.spec import load_campaign
    from hil.config.flight_setup import build_simulation

    campaign = load_campaign(_campaign(tmp_path, SUBSONIC, 2, "apogee"))
    got = fly_flight(campaign, 0)
    inputs = flight_inputs(campaign, 0)
    rocket = flight_rocket(campaign, 0, inputs)
    sim = build_simulation(rocket, seed=int(inputs.get(SEED_KEY, rocket.environment.seed)))
    stats = FlightStats(sim)
    fly(sim, until="apogee", record=False, on_step=stats.update)
    audit = stats.result()["energy_audit"]
    assert got["energy_audit"] == "passed" and audit["within_tolerance"]
    assert got["energy_rise_j_per_kg"] == audit["max_rise_j_per_kg"]
    assert got["energy_tolerance_j_per_kg"] == audit["tolerance"]
