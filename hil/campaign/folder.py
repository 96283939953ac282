"""The campaign folder: ``campaign.json`` (what campaign it holds), ``inputs.csv`` and
``outputs.csv`` (one row per flight), ``summary.json``.

Outputs are appended (and flushed) as flights finish, so an interrupted campaign keeps
every finished flight; run again with the same ``--out``, only the missing flights fly.
Floats are written with ``repr`` (they read back bit for bit), so a resumed campaign's
statistics are those of an uninterrupted one. At the end both files are rewritten in
flight order.
"""

from __future__ import annotations

import csv
import hashlib
import json
from pathlib import Path

from hil.campaign.result import AUDIT_KEYS, OUTPUT_KEYS, Result
from hil.campaign.spec import Campaign
from hil.errors import UserError

OUTPUT_COLUMNS = (
    "flight",
    "status",
    "error",
    *OUTPUT_KEYS,
    "warnings",
    "expectations",
    "energy_audit",
    *AUDIT_KEYS,
    "suspect",  # the reasons, " | "-joined (outlier reasons once the campaign is judged)
    "outcomes",  # a flight-computer flight's outcomes (JSON: key -> value)
)
# the columns earlier versions wrote, read too (finish rewrites them as OUTPUT_COLUMNS):
# before the energy audit and suspect columns, and before "expectations" as well
_AUDIT_AT = OUTPUT_COLUMNS.index("energy_audit")
READABLE_COLUMNS = (
    OUTPUT_COLUMNS,
    OUTPUT_COLUMNS[:-1],  # before flight-computer campaigns
    OUTPUT_COLUMNS[:_AUDIT_AT],
    OUTPUT_COLUMNS[: _AUDIT_AT - 1],
)
FORMAT = 1
# what a campaign writes into its folder (and flights/: a mission campaign's run folders)
WRITTEN = ("inputs.csv", "outputs.csv", "outputs.csv.tmp", "summary.json", "flights")


def fingerprint(campaign: Campaign) -> str:
    """What makes flight i the same flight: the rocket data, distributions, seed, until."""
    spec = {
        "format": FORMAT,
        "rocket": campaign.rocket_data,
        "vary": [[v.key, v.kind, list(v.params)] for v in campaign.vary],
        "seed": campaign.seed,
        "until": campaign.until,
        **({"mission": campaign.mission_path} if campaign.mission_path else {}),
        **(_fc_print(campaign) if campaign.fc is not None else {}),
    }
    return hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()


def _fc_print(campaign: Campaign) -> dict:
    """The flight computer, faults and expectations of a flight-computer campaign (not
    its slots, which change no flight)."""
    from dataclasses import asdict

    fc = asdict(campaign.fc)
    fc.pop("slots")
    return {
        "fc": fc,
        "faults": [repr(f) for f in campaign.faults],
        "expect": [repr(e) for e in campaign.expect],
    }


def _cell(v: object) -> str:
    if v is None:
        return ""
    if isinstance(v, dict):  # a mission flight's expectations (name -> passed), outcomes
        return json.dumps(v, sort_keys=True) if v else ""
    if isinstance(v, list):  # a flight's suspect reasons
        return " | ".join(v)
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _cells(row: Result, suspect: list[str] | None) -> list[str]:
    return [_cell(suspect or []) if c == "suspect" else _cell(row.get(c)) for c in OUTPUT_COLUMNS]


def _number(text: str) -> float | None:
    return float(text) if text != "" else None


class Folder:
    """A campaign folder, opened for one run (created, or resumed when it matches)."""

    def __init__(self, path: str | Path, campaign: Campaign) -> None:
        self.path = Path(path)
        self.campaign = campaign
        self.print = fingerprint(campaign)
        self.outputs_path = self.path / "outputs.csv"
        self._out = None
        # everything is checked before a byte is written: a folder of someone else's
        # files is left as it was
        self._rows = self._check() if self.path.exists() else {}
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"--out {path}: cannot create the folder ({exc.strerror})") from None
        (self.path / "campaign.json").write_text(
            json.dumps(
                {
                    "fingerprint": self.print,
                    "campaign": campaign.path,
                    "rocket": campaign.rocket_path,
                    "seed": campaign.seed,
                    "until": campaign.until,
                    "vary": [v.key for v in campaign.vary],
                },
                indent=2,
            )
            + "\n"
        )

    def _check(self) -> dict[int, Result]:
        """An existing --out: this campaign's folder, or one holding none of the files a
        campaign writes; the flights it holds."""
        if not self.path.is_dir():
            raise UserError(f"--out {self.path}: not a folder")
        meta = self.path / "campaign.json"
        if meta.exists():
            try:
                old = json.loads(meta.read_text())["fingerprint"]
            except (OSError, ValueError, KeyError, TypeError):
                old = None
            if old != self.print:
                raise UserError(
                    f"--out {self.path}: the folder holds another campaign (a different rocket, "
                    "distributions, seed or until); give another folder or empty it"
                )
        else:
            theirs = [n for n in WRITTEN if (self.path / n).exists()]
            if theirs:
                raise UserError(
                    f"--out {self.path}: not a campaign folder (no campaign.json), and it holds "
                    f"{', '.join(theirs)}, which a campaign writes; give an empty or new folder"
                )
        return self._read_outputs()

    def done(self) -> dict[int, Result]:
        """The flights already in outputs.csv (a torn last line from an interruption is
        ignored: that flight flies again), as read when the folder was opened."""
        return dict(self._rows)

    def _read_outputs(self) -> dict[int, Result]:
        if not self.outputs_path.exists():
            return {}
        rows: dict[int, Result] = {}
        with self.outputs_path.open(newline="") as fh:
            reader = csv.DictReader(fh)
            if tuple(reader.fieldnames or ()) not in READABLE_COLUMNS:
                raise UserError(
                    f"--out {self.path}: outputs.csv has other columns than this version "
                    "writes; give another folder"
                )
            for rec in reader:
                if None in rec.values():  # a torn line: cells missing
                    continue
                try:
                    row: Result = {
                        "flight": int(rec["flight"]),
                        "status": rec["status"],
                        "error": rec["error"],
                        "warnings": rec["warnings"] or "",
                    }
                    for key in OUTPUT_KEYS:
                        row[key] = _number(rec[key])
                    text = rec.get("expectations") or ""
                    row["expectations"] = json.loads(text) if text else {}
                    # an older folder has no audit: its flights count as passing it
                    row["energy_audit"] = rec.get("energy_audit") or ""
                    for key in AUDIT_KEYS:
                        row[key] = _number(rec.get(key, ""))
                    text = rec.get("outcomes") or ""
                    if text:
                        row["outcomes"] = json.loads(text)
                except (TypeError, ValueError):
                    continue
                if row["status"] in ("ok", "failed"):
                    rows[row["flight"]] = row
        return rows

    def write_inputs(self, inputs: dict[int, dict]) -> None:
        """Write inputs.csv: every flight's drawn values."""
        keys = [v.key for v in self.campaign.vary]
        extra = sorted({k for x in inputs.values() for k in x} - set(keys))
        with (self.path / "inputs.csv").open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["flight", *keys, *extra])
            for i in sorted(inputs):
                w.writerow([i, *(_cell(inputs[i].get(k)) for k in [*keys, *extra])])

    def append(self, row: Result, suspect: list[str] | None = None) -> None:
        """Append one finished flight's row to outputs.csv (flushed), with the suspect
        reasons the flight gives alone (the outliers are known only at the end)."""
        if self._out is None:
            fresh = not self.outputs_path.exists() or self.outputs_path.stat().st_size == 0
            self._end_line()
            self._out = self.outputs_path.open("a", newline="")
            self._writer = csv.writer(self._out)
            if fresh:
                self._writer.writerow(OUTPUT_COLUMNS)
        self._writer.writerow(_cells(row, suspect))
        self._out.flush()

    def _end_line(self) -> None:
        """An interrupted write may leave a torn last line: end it so appends stay rows."""
        if self.outputs_path.exists() and self.outputs_path.stat().st_size:
            with self.outputs_path.open("rb+") as fh:
                fh.seek(-1, 2)
                if fh.read(1) != b"\n":
                    fh.write(b"\n")

    def finish(self, rows: dict[int, Result], summary: dict, suspect: dict[int, list[str]]) -> None:
        """Rewrite outputs.csv in flight order (``suspect``: flight -> reasons, for the
        suspect ones) and write summary.json."""
        if self._out is not None:
            self._out.close()
            self._out = None
        tmp = self.outputs_path.with_suffix(".csv.tmp")
        with tmp.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(OUTPUT_COLUMNS)
            for i in sorted(rows):
                w.writerow(_cells(rows[i], suspect.get(i)))
        tmp.replace(self.outputs_path)
        (self.path / "summary.json").write_text(
            json.dumps(summary, indent=2, allow_nan=False) + "\n"
        )

    def close(self) -> None:
        """Close outputs.csv."""
        if self._out is not None:
            self._out.close()
            self._out = None
