"""The words of the text summaries: a run that ends in the air, who fired each chute,
and counts with their plurals."""

from hil.commands.fly import format_summary
from hil.commands.replay import _count

BASE = {
    "rocket": "Canard Controlled",
    "apogee_m": 2768.8,
    "t_apogee_s": 21.9,
    "t_landing_s": None,
    "landing_north_m": None,
    "landing_east_m": None,
}


def _line(text: str, head: str) -> str:
    return next(ln for ln in text.splitlines() if ln.strip().startswith(head))


def test_a_run_that_ends_in_the_air_says_it_did_not_land():
    run = {**BASE, "ended": "completed", "t_launch_s": 1.0, "t_end_s": 33.9}
    text = format_summary(run)
    assert (
        _line(text, "landing")
        == "  landing        did not land (the run ended at 33.9 s flight time)"
    )
    assert "n/a" not in _line(text, "landing")
    assert "flight ended at 12.0 s" in format_summary({**BASE, "t_end_s": 12.0})  # fly
    assert _line(format_summary({**run, "t_launch_s": None}), "landing").endswith("not launched")


def test_a_landing_reads_as_a_place():
    s = {**BASE, "t_landing_s": 160.4, "landing_north_m": -12.25, "landing_east_m": 301.0}
    assert _line(format_summary(s), "landing") == (
        "  landing        160.4 s, -12.2 m N 301.0 m E of the pad"
    )


def test_each_chute_says_who_fired_it():
    s = {
        **BASE,
        "chutes_deployed_s": {"drogue": 22.91, "main": 120.5},
        "chutes_fired_by": {"drogue": "flight computer", "main": "fallback"},
    }
    text = format_summary(s)
    assert _line(text, "drogue") == "  drogue         22.91 s, deployed by the flight computer"
    assert _line(text, "main").startswith(
        "  main           120.50 s, deployed by the simulator's fallback"
    )


def test_counts_take_their_plural():
    assert _count(0, "wind overlay") == "no wind overlays"
    assert _count(1, "chute command") == "1 chute command"
    assert _count(2, "chute command") == "2 chute commands"


def test_a_flight_to_apogee_does_not_say_it_failed_to_land():
    text = format_summary({**BASE, "t_end_s": 21.9}, until="apogee")
    assert _line(text, "landing") == "  landing        not flown (--until apogee)"


def test_the_summary_says_its_times_are_flight_time():
    assert format_summary(BASE).splitlines()[0] == (
        "Canard Controlled (times: flight time from the launch)"
    )
