"""Optuna's ask/tell interface with batches: each round asks for a batch of
trials, evaluates them all in one pamsnake.evaluate call, and tells Optuna
the results. The paper's equality 2·h2 = lm0 + ls0 holds in every design
because h2 is derived from lm0 and ls0 (derive_h2=True), as
`pamsnake optimize` does; designs with h2 > h1/2 are skipped by pamsnake and
reported to Optuna as failed trials.

    pip install ./python optuna
    python examples/python/optuna_batch.py [--rounds 10] [--batch 32] [--duration-s 10]
"""

import argparse
import time

import numpy as np
import optuna
import pamsnake

# The paper's bounds (Table I), in the files' units.
BOUNDS = {
    "h1_mm": (75.0, 150.0),
    "w_mm": (15.0, 30.0),
    "lm0_mm": (30.0, 80.0),
    "ls0_mm": (7.9, 25.0),
    "k_n_per_mm": (0.04, 1.0),
    "m_kg": (0.06, 0.12),
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--duration-s", type=float, default=10.0)
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()

    base = pamsnake.Scenario.from_toml("sweeps/paper-module.toml", **{"sim.duration_s": args.duration_s})
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=args.seed))
    print(f"backend: {pamsnake.describe_backend(args.backend)}")
    t0 = time.perf_counter()
    simulated = 0
    for _ in range(args.rounds):
        trials = [study.ask() for _ in range(args.batch)]
        designs = {k: np.array([t.suggest_float(k, lo, hi) for t in trials]) for k, (lo, hi) in BOUNDS.items()}
        out = pamsnake.evaluate(designs, base, backend=args.backend, derive_h2=True, invalid="skip")
        for i, t in enumerate(trials):
            if out["status"][i] == "ok":
                t.set_user_attr("h2_mm", float(out["h2_mm"][i]))
                t.set_user_attr("cost_of_transport", float(out["cost_of_transport"][i]))
                study.tell(t, float(out["mean_vt_mm_s"][i]))
                simulated += 1
            else:  # skipped (h2 > h1/2) or diverged
                study.tell(t, state=optuna.trial.TrialState.FAIL)
    wall = time.perf_counter() - t0
    best = study.best_trial
    print(f"{len(study.trials)} trials ({simulated} simulated) in {wall:.2f} s, {args.batch} per evaluate call")
    print(f"best mean_vt = {best.value:.4f} mm/s (trial {best.number}):")
    for k, v in best.params.items():
        print(f"  {k:<11} {v:10.4f}")
    h2 = best.user_attrs["h2_mm"]
    print(f"  h2_mm       {h2:10.4f}  (= (lm0 + ls0)/2; 2·h2 − lm0 − ls0 = {2 * h2 - best.params['lm0_mm'] - best.params['ls0_mm']:.1e} mm)")
    print(f"  cost_of_transport {best.user_attrs['cost_of_transport']:.4f}")


if __name__ == "__main__":
    main()
