"""A vectorised pymoo Problem over speed and cost of transport: NSGA-II
evaluates each whole population in one pamsnake.evaluate call, maximising
the forward speed mean_vt and minimising the cost of transport, with
h2 = (lm0 + ls0)/2 derived and h2 ≤ h1/2 as an inequality constraint.

    pip install ./python pymoo
    python examples/python/pymoo_pareto.py [--generations 20] [--population 40] [--duration-s 10]
"""

import argparse
import time

import numpy as np
import pamsnake
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.core.problem import Problem
from pymoo.optimize import minimize

NAMES = ["h1_mm", "w_mm", "lm0_mm", "ls0_mm", "k_n_per_mm", "m_kg"]
LOWER = np.array([75.0, 15.0, 30.0, 7.9, 0.04, 0.06])
UPPER = np.array([150.0, 30.0, 80.0, 25.0, 1.0, 0.12])


class SnakeModule(Problem):
    """x: the six design variables; F: (−mean_vt, cost_of_transport); G: h2 − h1/2 ≤ 0."""

    def __init__(self, base, backend):
        super().__init__(n_var=len(NAMES), n_obj=2, n_ieq_constr=1, xl=LOWER, xu=UPPER)
        self.base, self.backend, self.calls, self.designs = base, backend, 0, 0

    def _evaluate(self, x, out, *args, **kwargs):
        designs = {name: x[:, j] for j, name in enumerate(NAMES)}
        r = pamsnake.evaluate(designs, self.base, backend=self.backend, derive_h2=True, invalid="skip")
        self.calls += 1
        self.designs += len(x)
        ok = r["status"] == "ok"
        # Skipped (h2 > h1/2) or diverged designs get the worst objectives;
        # the constraint keeps them out of the front.
        speed = np.where(ok, r["mean_vt_mm_s"], -1e3)
        cot = np.where(ok & np.isfinite(r["cost_of_transport"]), r["cost_of_transport"], 1e6)
        out["F"] = np.column_stack([-speed, cot])
        out["G"] = (r["h2_mm"] - x[:, 0] / 2.0)[:, None]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=20)
    ap.add_argument("--population", type=int, default=40)
    ap.add_argument("--duration-s", type=float, default=10.0)
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()

    base = pamsnake.Scenario.from_toml("sweeps/paper-module.toml", **{"sim.duration_s": args.duration_s})
    problem = SnakeModule(base, args.backend)
    print(f"backend: {pamsnake.describe_backend(args.backend)}")
    t0 = time.perf_counter()
    res = minimize(problem, NSGA2(pop_size=args.population), ("n_gen", args.generations), seed=args.seed, verbose=False)
    wall = time.perf_counter() - t0
    print(f"{problem.designs} designs in {problem.calls} evaluate calls, {wall:.2f} s ({problem.designs / wall:.0f} designs/s)")
    order = np.argsort(res.F[:, 1])
    print(f"Pareto front: {len(order)} designs (speed mm/s, cost of transport; fastest and cheapest at the ends)")
    print("  " + "  ".join(f"{n:>10}" for n in ["mean_vt", "CoT", *NAMES]))
    for i in order:
        print("  " + "  ".join(f"{v:10.4f}" for v in [-res.F[i, 0], res.F[i, 1], *res.X[i]]))


if __name__ == "__main__":
    main()
