"""Flight i's inputs, drawn from the campaign seed and i alone, and its rocket.

``numpy.random.default_rng([seed, i])`` draws the varied keys in the campaign file's
order, so flight i is the same flight whatever the number of workers, the order in which
flights run, or how many flights the campaign has. Unless ``environment.seed`` is varied,
each flight also gets its own turbulence seed, from a second stream of (seed, i).
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from hil.campaign.spec import Campaign, Variation
from hil.config.rocket_file import RocketFile, rocket_from_data
from hil.errors import ConfigError

SEED_KEY = "environment.seed"
_TURBULENCE_STREAM = 0x7475_7262  # the second stream's tag: flight seeds never collide with it


def draw(variation: Variation, rng: np.random.Generator) -> object:
    """One value of ``variation``: a Python float (or the chosen value)."""
    kind, p = variation.kind, variation.params
    if kind == "sigma":
        return float(rng.normal(float(variation.base), p[0]))
    if kind == "normal":
        return float(rng.normal(p[0], p[1]))
    if kind == "uniform":
        return float(rng.uniform(p[0], p[1]))
    return p[int(rng.integers(len(p)))]


def flight_inputs(campaign: Campaign, i: int) -> dict[str, object]:
    """The inputs of flight ``i``: each varied key (as written) -> its value, and the
    turbulence seed under ``environment.seed`` unless that key is varied."""
    rng = np.random.default_rng([campaign.seed, i])
    out = {v.key: draw(v, rng) for v in campaign.vary}
    if not any(v.loader_key == SEED_KEY for v in campaign.vary):
        stream = np.random.default_rng([campaign.seed, i, _TURBULENCE_STREAM])
        out[SEED_KEY] = int(stream.integers(0, 2**62))
    return out


def _place(data: dict, steps: tuple) -> dict:
    node = data
    for step in steps:
        if isinstance(step, str) and step not in node:
            node[step] = {}
        node = node[step]
    return node


def flight_data(campaign: Campaign, inputs: dict[str, object]) -> dict:
    """The rocket file's data with flight's inputs written in."""
    data = copy.deepcopy(campaign.rocket_data)
    by_key = {v.key: v for v in campaign.vary}
    for key, value in inputs.items():
        if key in by_key:
            steps, leaf = by_key[key].steps, by_key[key].loader_key.rsplit(".", 1)[-1]
        else:  # the turbulence seed
            steps, leaf = ("environment",), "seed"
        _place(data, steps)[leaf] = value
    return data


def flight_rocket(campaign: Campaign, i: int, inputs: dict[str, object]) -> RocketFile:
    """Flight ``i``'s rocket, validated by the rocket loader; a drawn value the rocket file
    refuses is a ConfigError naming the campaign key, the flight and the value."""
    try:
        return rocket_from_data(flight_data(campaign, inputs), campaign.rocket_path)
    except ConfigError as exc:
        raise _refused(campaign, i, inputs, exc) from None


def _refused(
    campaign: Campaign, i: int, inputs: dict[str, object], exc: ConfigError
) -> ConfigError:
    culprit = next((v for v in campaign.vary if v.loader_key == exc.key), None)
    reason = f"{exc.key}: {exc.problem}" + (f"; expected {exc.expected}" if exc.expected else "")
    if culprit is not None:
        return ConfigError(
            campaign.path,
            f'vary."{culprit.key}"',
            f"flight {i} draws {inputs[culprit.key]!r}, which {Path(campaign.rocket_path).name} "
            f"refuses ({reason})",
            None,
            "a distribution inside the key's range",
        )
    drawn = ", ".join(f"{k} = {v!r}" for k, v in inputs.items() if k != SEED_KEY)
    return ConfigError(
        campaign.path,
        "vary",
        f"flight {i}'s rocket is refused ({reason}) with {drawn}",
        None,
        "distributions that keep every flight a valid rocket",
    )
