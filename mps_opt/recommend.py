"""`python -m mps_opt.recommend SCENE --target X`: the cheapest method / resolution / dimension that met an
accuracy target in a speed-accuracy study ("model no more than a scene needs").

Reads a speed_accuracy.csv (written by `python -m mps_opt.sweep --study speed-accuracy` into
DIR/report/); by default the one measured for this release, shipped as package data. SCENE is a scene name
(still_water, rotating_cylinder) or a study group (still_water_2d, rotating_3d, ...); the target is in the
units of the group's error metric (still water: gradient error %, rotating: surface RMS error / h0).
Exit status 0 with a recommendation, 1 if no measured run meets the target (the best one is named), 2 on bad
input."""
from __future__ import annotations

import argparse
import sys
from importlib import resources
from pathlib import Path

import pandas as pd

SHIPPED = "speed_accuracy.csv"
SHIPPED_STUDY = "speed-accuracy"   # the case study that measured the shipped table


def load_cases(path: str | None):
    """The case study behind a table (its methods' overrides and groups' settings), or None if unknown:
    the shipped study for the shipped table, ``DIR/config.toml`` for a study directory."""
    from mps_opt.sweep.campaign import load_campaign
    from mps_opt.study.definition import StudyError

    if path is None:
        ref = SHIPPED_STUDY
    else:
        p = Path(path)
        ref = p / "config.toml" if p.is_dir() else p.parent.parent / "config.toml"
        if not Path(ref).is_file():
            return None
    try:
        return load_campaign(ref)
    except (StudyError, OSError, ValueError):
        return None


def _value(v) -> str:
    return str(v).lower() if isinstance(v, bool) else f"{v:g}" if isinstance(v, float) else str(v)


def how_to_run(r, cases) -> tuple[str, str] | None:
    """(the method's parameters, the command that runs this measured case) from the case study, or None."""
    if cases is None or r["method"] not in cases.methods:
        return None
    group = next((g for g in cases.groups if g.name == r["group"]), None)
    if group is None:
        return None
    method = dict(cases.methods[r["method"]])
    res_key = "scene.dD" if "scene.dD" in group.axes else "scene.dh"
    fixed = {k: v for k, v in group.set.items() if k != "scene.dim"}
    cmd = [f"python -m mps_opt.run {group.scene} --dim {int(r['dim'])}", f"--set {res_key}={_value(r['resolution'])}"]
    cmd += [f"--set {k}={_value(v)}" for k, v in {**fixed, **method}.items()]
    return ", ".join(f"{k} = {_value(v)}" for k, v in method.items()), " ".join(cmd)


def load_table(path: str | None) -> pd.DataFrame:
    """The speed-accuracy table: a CSV, a study directory (its report/speed_accuracy.csv) or the shipped one."""
    if path is None:
        with resources.files("mps_opt.data").joinpath(SHIPPED).open() as fh:
            return pd.read_csv(fh)
    p = Path(path)
    if p.is_dir():
        p = p / "report" / "speed_accuracy.csv"
    if not p.is_file():
        raise FileNotFoundError(f"--table {path}: no speed_accuracy.csv there")
    return pd.read_csv(p)


def recommend(table: pd.DataFrame, scene: str, target: float, dims: tuple[int, ...] | None = None):
    """(best row or None, candidate rows sorted by cost, best-error row) for `scene` (scene or group name)."""
    rows = table[(table["scene"] == scene) | (table["group"] == scene)]
    if dims:
        rows = rows[rows["dim"].isin(dims)]
    rows = rows[rows["status"] == "ok"].dropna(subset=["error", "cpu_s_per_simulated_s"])
    meets = rows[rows["error"] <= target].sort_values("cpu_s_per_simulated_s")
    best_error = rows.sort_values("error").head(1)
    return (meets.iloc[0] if len(meets) else None), meets, (best_error.iloc[0] if len(best_error) else None)


def _describe(r) -> str:
    res = "d/D" if str(r["scene"]).startswith("rotating") else "d/h"
    return (f"{r['method']} at {res} = {r['resolution']:g}, {int(r['dim'])}D ({r['group']}): {r['error_metric']} = "
            f"{r['error']:.3g}, {r['cpu_s_per_simulated_s']:.3g} CPU s per simulated s")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mps_opt.recommend", description=__doc__.split("\n\n")[0])
    p.add_argument("scene", help="scene (still_water, rotating_cylinder) or study group (still_water_2d, ...)")
    p.add_argument("--target", type=float, required=True, help="largest acceptable error, in the metric's units")
    p.add_argument("--dim", type=int, action="append", choices=(2, 3), help="restrict to this dimension")
    p.add_argument("--table", help="speed_accuracy.csv or a study directory (default: the shipped measurements)")
    p.add_argument("--top", type=int, default=3, help="also list this many runner-ups")
    args = p.parse_args(argv)
    try:
        table = load_table(args.table)
    except (FileNotFoundError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    known = sorted(set(table["scene"]) | set(table["group"]))
    if args.scene not in known:
        print(f"error: scene {args.scene!r} is not in the table; allowed one of: {', '.join(known)}", file=sys.stderr)
        return 2
    if not args.target > 0:
        print(f"error: --target {args.target!r}: must be > 0", file=sys.stderr)
        return 2
    best, meets, best_error = recommend(table, args.scene, args.target, tuple(args.dim or ()))
    if best is None:
        msg = f"no measured run meets {args.target:g}"
        if best_error is not None:
            msg += f"; the most accurate was {_describe(best_error)}"
        print(msg)
        return 1
    print(f"cheapest meeting {best['error_metric']} <= {args.target:g}: {_describe(best)}")
    how = how_to_run(best, load_cases(args.table))
    if how is not None:
        print(f"  parameters: {how[0]}\n  run it: {how[1]}")
    for _, r in meets.iloc[1:1 + args.top].iterrows():
        print(f"  then: {_describe(r)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
