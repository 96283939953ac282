"""`rocket-hil bench` with the HIL measurements: the new keys are there (no timing asserts)."""

import json

import pytest

from tests.hil_helpers import cli

OLD_KEYS = (
    "machine",
    "config",
    "rk4_step_median_us",
    "rk4_step_dt_s",
    "realtime_core_fraction_at_1khz",
    "fly_apogee_wall_s",
    "fly_apogee_setup_s",
    "fly_apogee_m",
    "fly_apogee_converged_m",
    "fly_apogee_error_pct",
)


def test_bench_reports_hil_figures():
    p = cli(
        "bench",
        "--json",
        "--steps",
        "200",
        "--quick",
        "--hil-duration",
        "0.5",
        "--examples",
        "none",
        "--no-fc-campaign",
    )
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    d = json.loads(out)
    for k in OLD_KEYS:
        assert k in d
    for k in ("hil_realtime_lateness_us", "hil_lockstep_steps_per_s", "hil_round_trip_ms"):
        assert d[k] is not None, k
    assert {"p50", "p90", "p99", "max"} <= set(d["hil_realtime_lateness_us"])
    assert {"p50", "p99", "n"} <= set(d["hil_round_trip_ms"])
    assert d["hil_lockstep_tcp"]["ticks"] == 500
    # the bench case: the mock FC and four CAN servos in other processes (udp_multicast in
    # a network namespace), or where none can be made the servos in process, said so
    c = d["hil_realtime_can"]
    assert "error" not in c, c
    assert c["network_namespace"] == (c["transport"] == "udp_multicast")
    assert c["can"]["mock_servos_in_process"] == (not c["network_namespace"])
    assert bool(c["note"]) == (not c["network_namespace"])
    assert c["realtime"]["ticks"] > 0 and c["can"]["frames_received"] > 0
    assert c["tick_work"]["ticks"] == c["ticks"]
    stages = [s["stage"] for s in c["tick_work"]["stages"]]
    for name in ("CAN out", "CAN in", "servo health", "physics", "sensors", "sensors out", "log"):
        assert name in stages, stages
    for key in ("hil_can_tick_work_p99_us", "hil_can_overrun_pct", "hil_can_lateness_p99_us"):
        assert d[key] is not None and d["aims"][key]["aim"].startswith("<= "), key
        assert c["aims"][key]["value"] == d[key]
    assert d["hil_realtime_1khz"]["tick_work"]["ticks"] > 0  # today's run has the split too


def test_bench_text_puts_each_figure_once_beside_its_aim_with_progress_on_stderr(capsys):
    from hil.cli import main

    rc = main(
        ["bench", "--no-hil", "--no-can", "--no-fc-campaign", "--steps", "200", "--quick"]
        + ["--examples", "model"]
    )
    assert rc == 0
    cap = capsys.readouterr()
    lines = cap.out.splitlines()
    step = [ln for ln in lines if ln.startswith("RK4 step")]
    fly = [ln for ln in lines if ln.startswith("fly to apogee")]
    err = [ln for ln in lines if "against the converged run" in ln]
    assert len(step) == len(fly) == len(err) == 1
    assert "< 100 us" in step[0] and "< 0.1 s" in fly[0] and "< 0.05 %" in err[0]
    assert "(met)" in err[0]  # the converged-accuracy aim holds at the bench's step
    assert lines[-1].startswith(("every aim met", "aims not met"))
    # the model example: its default flight against the same flight at fixed 0.5 ms
    (model,) = [ln for ln in lines if ln.strip().startswith("model:")]
    apogee_err, t_err = (float(x.strip(" %")) for x in model.split("steps")[1].split(","))
    assert apogee_err < 0.05 and t_err < 0.05, model
    progress = cap.err.splitlines()
    assert len(progress) >= 2 and all(p.startswith("rocket-hil bench: ") for p in progress)


def test_bench_json_has_each_figure_once():
    p = cli(
        "bench", "--json", "--no-hil", "--no-can", "--no-fc-campaign", "--steps", "200", "--quick",
        "--examples", "none",
    )  # fmt: skip
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    d = json.loads(out)
    assert d["aims"]["fly_apogee_error_pct"] == {"aim": "< 0.05 %", "met": True}

    def leaves(x, prefix=""):
        if isinstance(x, dict):
            for k, v in x.items():
                yield from leaves(v, k)
        else:
            yield prefix

    # no figure under two names: the nested tables hold only what the top level does not
    names = [k for k in leaves({k: v for k, v in d.items() if k not in ("aims", "machine")})]
    assert len(names) == len(set(names))


def test_bench_check_exits_1_only_when_an_aim_is_missed(capsys):
    from hil.commands.bench import check_exit

    met = {"rk4_step_us": {"aim": "< 100 us", "met": True}}
    missed = {**met, "fly_apogee_s": {"aim": "< 0.1 s", "met": False}}
    assert check_exit(missed, check=False) == 0  # a measurement says, and exits 0
    assert check_exit(met, check=True) == 0
    assert capsys.readouterr().err == ""
    assert check_exit(missed, check=True) == 1
    assert capsys.readouterr().err.strip().endswith("aims not met: fly_apogee_s")


@pytest.mark.soak
def test_bench_flies_the_fc_campaign_and_reports_flights_per_minute_per_core():
    # two canard flights of configs/campaigns/canard-fc.toml against the loopback FC
    p = cli(
        "bench", "--json", "--no-hil", "--no-can", "--steps", "200", "--quick",
        "--examples", "none",
    )  # fmt: skip
    out, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    d = json.loads(out)
    fc = d["fc_campaign"]
    assert fc["flights"] == 2 and fc["slots"] == 2 and fc["ok"] == 2
    assert d["fc_campaign_flights_per_min_per_core"] > 0.0
    assert d["aims"]["fc_campaign_flights_per_min_per_core"]["aim"] == ">= 10 /min/core"
    assert fc["flight_s_mean"] > 20.0  # to apogee (about 22 s) + 5 s
