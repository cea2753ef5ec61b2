"""Reproduces the `standard` row pair of the README's Table II (point mass, Δc = 0.1,
25 runs, seed 1) from Python: the same seeds as

    sim worlds/standard.toml --plant point-mass --planner milp,two-stage --runs 25 --seed 1

so the same SR, ET and scans (CT is wall time and differs by machine)."""

import sys

import bliss


def main(world: str = "standard") -> None:
    res = bliss.evaluate([world], planners=["milp", "two-stage"], plant="point-mass", runs=25, seed=1)
    print(f"{'world':<12} {'planner':<10} {'SR %':>6} {'ET [s]':>16} {'CT [s]':>15} {'scans':>12}")
    for s in res["summaries"]:
        et, ct, sc = s["execution_time"], s["compute_time"], s["scans"]
        print(
            f"{s['world']:<12} {s['planner']:<10} {s['success_rate']:>6.1f} "
            f"{et['mean']:>7.2f} ± {et['sd']:>6.2f} {ct['mean']:>6.3f} ± {ct['sd']:>5.3f} "
            f"{sc['mean']:>5.2f} ± {sc['sd']:>4.2f}"
        )
    try:
        df = bliss.to_dataframe(res)
        print(df.groupby("planner")[["execution_time", "scans", "max_drift"]].mean())
    except ImportError:
        pass


if __name__ == "__main__":
    main(*sys.argv[1:])
