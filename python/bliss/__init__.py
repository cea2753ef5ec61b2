"""bliss: risk-aware task and motion planning for snake robots (BLISS-TAMP), checked
against full-body physics.

The Python face of the Rust crates: load and validate worlds, plan (the paper's MILP and
its two baselines), run closed-loop episodes on the point mass or the full-body snake in
rapier3d, and evaluate batches. Results are plain dicts and lists (the JSON ``sim``
writes); :func:`to_dataframe` turns batch runs into a pandas DataFrame when pandas is
installed. Long work runs with the GIL released. Units SI, frame Z-up (x east, y north).

    >>> import bliss
    >>> w = bliss.load_world("standard")
    >>> r = bliss.plan(w)
    >>> r["status"], r["scans"]
    ('optimal', 1)
"""

import json
import math
from typing import Any, Dict, Iterable, List, Optional, Sequence, Union

from . import _native
from ._native import BlissError, PlannerError, RobotError, World, WorldError

__all__ = [
    "BlissError",
    "PlannerError",
    "RobotError",
    "World",
    "WorldError",
    "bundled_worlds",
    "evaluate",
    "load_world",
    "plan",
    "run_episode",
    "to_dataframe",
    "world_from_toml",
]

PLANNERS = ("milp", "two-stage", "pomdp")
PLANTS = ("point-mass", "full-body")


def _loads(text: str) -> Any:
    # The Rust side writes NaN and ±∞ as strings ("NaN", "inf", "-inf") where JSON has no
    # number for them; turn those back into floats.
    def fix(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: fix(x) for k, x in v.items()}
        if isinstance(v, list):
            return [fix(x) for x in v]
        if v in ("NaN", "nan"):
            return math.nan
        if v in ("inf", "Infinity"):
            return math.inf
        if v in ("-inf", "-Infinity"):
            return -math.inf
        return v

    return fix(json.loads(text))


def load_world(path: str) -> World:
    """A world file (validated), or the built-in copy of a shipped world by name
    (``"standard"``, ``"narrow"``, ``"worlds/random-01.toml"``, …) when there is no such
    file. Raises :class:`WorldError` with ``sim``'s message on a bad world."""
    return _native.load_world(str(path))


def world_from_toml(text: str, name: str = "<string>") -> World:
    """A world from world-file text (validated)."""
    return _native.world_from_toml(text, name)


def bundled_worlds() -> List[str]:
    """Names of the shipped worlds built into the package."""
    return list(_native.bundled_worlds())


def _world(w: Union[World, str]) -> World:
    return w if isinstance(w, World) else load_world(w)


def plan(
    world: Union[World, str],
    planner: str = "milp",
    start: Optional[Sequence[float]] = None,
    robot: Optional[str] = None,
    robot_planner: bool = False,
    risk: Optional[float] = None,
) -> Dict[str, Any]:
    """One planning call from ``start`` (default: the world's start, just scanned).

    Returns ``{"status", "gap", "steps", "objective", "execution_time", "moves",
    "scans", "horizon", "stats"}``; ``steps`` is a list of ``{"kind": "move", "to": [x, y],
    "sigma": σ}`` and ``{"kind": "scan"}``. An infeasible or timed-out call is a status
    (``"infeasible"``, ``"time-limit"``, …) with ``steps`` None, not an exception.
    ``robot_planner=True`` plans with the robot's settings (``robot``: its file; default
    the built-in EELS), as the full body does."""
    out = _loads(
        _native.plan(
            _world(world),
            planner,
            None if start is None else (float(start[0]), float(start[1])),
            robot,
            robot_planner,
            risk,
        )
    )
    report = out["report"]
    p = report.get("plan")
    steps = None
    if p is not None:
        steps = []
        for s in p["steps"]:
            if s["kind"] == "move":
                steps.append({"kind": "move", "to": [s["to"]["x"], s["to"]["y"]], "sigma": s["sigma"]})
            else:
                steps.append({"kind": s["kind"]})
    status = report["status"]
    return {
        "status": status["status"],
        "gap": status.get("gap"),
        "steps": steps,
        "objective": None if p is None else p["objective"],
        "execution_time": out["execution_time"],
        "moves": None if steps is None else sum(s["kind"] == "move" for s in steps),
        "scans": None if steps is None else sum(s["kind"] == "scan" for s in steps),
        "horizon": None if p is None else p["horizon"],
        "stats": report["stats"],
    }


def run_episode(
    world: Union[World, str],
    planner: str = "milp",
    plant: str = "point-mass",
    seed: int = 0,
    robot: Optional[str] = None,
    robot_planner: bool = False,
    risk: Optional[float] = None,
    refine: str = "auto",
    trace: bool = False,
) -> Dict[str, Any]:
    """One closed-loop episode (plan, refine, verify, execute, scan, re-plan) on the
    ``"point-mass"`` or the ``"full-body"`` plant; the outcome as a dict (``end``,
    ``success``, ``collisions``, ``execution_time``, ``compute_time``, ``scans``,
    ``max_drift``, ``min_clearance``, ``plan_log``, …; with ``trace=True`` also the
    per-step ``trace`` and the ``sent_plans``)."""
    return _loads(
        _native.run_single_episode(
            _world(world), planner, plant, int(seed), robot, robot_planner, risk, refine, trace
        )
    )


def evaluate(
    worlds: Union[World, str, Iterable[Union[World, str]]],
    planners: Union[str, Iterable[str]] = ("milp",),
    plant: str = "point-mass",
    runs: int = 25,
    seed: int = 0,
    robot: Optional[str] = None,
    robot_planner: bool = False,
    risk: Optional[float] = None,
    refine: str = "auto",
    threads: Optional[int] = None,
) -> Dict[str, List[Dict[str, Any]]]:
    """Monte Carlo evaluation, as ``sim W1.toml … --planner … --runs N --seed S``: the
    same seeds, so the same episodes. Returns ``{"summaries": [...], "runs": [...]}``:
    one summary per world × planner (SR, collision rate with its Wilson interval, ET,
    CT, scans, drift, … as ``sim --json`` writes them) and one row per episode (its
    ``world``, ``planner``, ``plant`` and the outcome's fields)."""
    if isinstance(worlds, (World, str)):
        worlds = [worlds]
    if isinstance(planners, str):
        planners = [planners]
    out = _loads(
        _native.evaluate(
            [_world(w) for w in worlds],
            list(planners),
            plant,
            int(runs),
            int(seed),
            robot,
            robot_planner,
            risk,
            refine,
            threads,
        )
    )
    rows = []
    for r in out["runs"]:
        row = {"world": r["world"], "planner": r["planner"], "plant": r["plant"]}
        row.update(r["outcome"])
        rows.append(row)
    return {"summaries": out["summaries"], "runs": rows}


_SCALARS = (int, float, str, bool, type(None))


def to_dataframe(rows: Union[Dict[str, Any], List[Dict[str, Any]]]):
    """A pandas DataFrame of batch runs (``evaluate(...)["runs"]``) or summaries: one row
    each, nested fields flattened with ``.`` (``collision_rate.upper``); lists (plan
    logs, collisions) are left out. Needs pandas (``pip install ./python[pandas]``)."""
    try:
        import pandas as pd
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("to_dataframe needs pandas: pip install pandas") from e
    if isinstance(rows, dict):
        rows = rows["runs"]

    def flat(d: Dict[str, Any], prefix: str = "") -> Dict[str, Any]:
        out: Dict[str, Any] = {}
        for k, v in d.items():
            key = prefix + k
            if isinstance(v, dict):
                out.update(flat(v, key + "."))
            elif isinstance(v, _SCALARS):
                out[key] = v
        return out

    return pd.DataFrame([flat(r) for r in rows])
