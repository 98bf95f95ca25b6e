"""A fingerprint of a results folder: one SHA-256 per result table and population file.

Tables are hashed as CSV with every float written in full (17 significant
digits), sorted by their key columns, so the fingerprint changes exactly when
a result changes and not when a Parquet writer changes its file layout.
Regenerate a stored fingerprint with ``python -m tests.experiment.fingerprint
TOML OUT [PRESET]`` only when results are meant to change (and say so in the
commit).
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import pandas as pd

DATA = Path(__file__).resolve().parents[1] / "data"


def _table(path: Path) -> str:
    df = pd.read_parquet(path)
    df = df.sort_values(list(df.columns[:4]), kind="stable").reset_index(drop=True)
    return hashlib.sha256(df.to_csv(index=False, float_format="%.17g").encode()).hexdigest()


def digest(out: Path) -> dict[str, str]:
    """Hashes of the windows, evaluations and final populations of ``out`` and of
    its embedded ``preparation/``, plus the preparation's selection."""
    res: dict[str, str] = {}
    for sub in ("preparation", "."):
        d = out / sub
        if not d.is_dir():
            continue
        for name in ("windows", "evaluations"):
            res[f"{sub}/{name}"] = _table(d / f"{name}.parquet")
        for p in sorted((d / "populations").rglob("*.json")):
            data = json.loads(p.read_text("utf-8"))
            data.pop("metadata", None)
            blob = json.dumps(data, sort_keys=True).encode()
            res[f"{sub}/{p.relative_to(d).as_posix()}"] = hashlib.sha256(blob).hexdigest()
    sel = out / "preparation" / "prepared" / "selection.json"
    if sel.is_file():
        chosen = json.loads(sel.read_text("utf-8"))
        res["selection"] = ",".join(
            f"{net}={chosen[net]['treatment']}/{chosen[net]['replicate']}"
            for net in sorted(chosen) if net in ("P", "H"))
    return res


def main() -> None:  # pragma: no cover - a maintenance tool
    from swarmevo.experiment.registry import load_experiment
    from swarmevo.experiment.runner import run_experiment

    toml, out = sys.argv[1], Path(sys.argv[2])
    preset = sys.argv[3] if len(sys.argv) > 3 else None
    run_experiment(load_experiment(toml, defaults=preset), out, workers=1, quiet=True)
    print(json.dumps(digest(out), indent=1, sort_keys=True))


if __name__ == "__main__":  # pragma: no cover
    main()
