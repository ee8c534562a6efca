"""BP-HMM benchmark: sampler cost per iteration and segmentation recovery on data drawn from the model.

Data: ``lfdpipe.segmenters.bphmm.simulate`` (behaviours well separated: Gaussian means 3σ_total
apart with Σ = 0.3² I, or AR(1) rotations in different planes with Σ = 0.05² I), the given
number of series, samples per series T and dimension d; series i uses ``SUBSETS[i mod 5]`` of 4
behaviours (3 in the recovery section, as in the tests), mean segment length 50–60 samples.

Cost: one ``BPHMM.fit`` per configuration (one process, after an untimed warm-up fit), OpenBLAS
limited to one thread inside the fit (``threadpool_limits(1)``, as ``fit`` does itself). Reported:
wall seconds, seconds per iteration (fit time / (n_iter · n_chains)), the number of features at
the end, and the share of the sweep spent in each move (``BPHMM.move_seconds_``). The forward
pass, the inner loop of every move, is timed alone (best of 5) per step of T.

Recovery: V-measure (``sklearn.metrics.v_measure_score``, concatenated labels) against the true
behaviours, per seed (seed = simulation seed = sampler seed); also on noisier behaviours with
either covariance prior (``covariance_prior="huang_wand"`` or ``"iw"``).

Run: ``python -m bench.bphmm_bench --out reports/bench/bphmm.md`` (≈ 10 min on one idle core);
``--quick`` runs the 5 × 500 × 7 cost row and 3 recovery seeds.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from sklearn.metrics import v_measure_score

from bench.common import best_of, load_average, machine, table, write_report
from lfdpipe.segmenters.bphmm import BPHMM, simulate
from lfdpipe.segmenters.bphmm_messages import forward, masked_log_params

SUBSETS = ((0, 1, 2), (1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2, 3))
TEST_SUBSETS = ((0, 1), (1, 2), (0, 2), (0, 1, 2))


def cost_row(emission: str, N: int, T: int, d: int, n_iter: int, n_chains: int, seed: int = 0) -> list:
    subsets = tuple(SUBSETS[i % len(SUBSETS)] for i in range(N))
    ys, zs = simulate(emission, subsets=subsets, n_samples=T, dim=d, mean_duration=60.0, seed=seed)
    m = BPHMM(emission=emission, n_iter=n_iter, n_chains=n_chains, random_state=seed).fit(ys)
    v = v_measure_score(np.concatenate(zs), np.concatenate(m.labels_))
    total = sum(m.move_seconds_.values())
    share = ", ".join(f"{k} {100 * s / total:.0f}%" for k, s in sorted(m.move_seconds_.items(), key=lambda x: -x[1]))
    return [emission, N, T, d, n_iter, n_chains, f"{m.fit_time_:.1f}", f"{m.sec_per_iter_ * 1000:.0f}",
            m.features_.shape[1], m.n_states_, f"{v:.3f}", share]


def forward_cost(T: int = 500, K: int = 8, B: int = 5) -> list[list]:
    rng = np.random.default_rng(0)
    rows = []
    for b in (1, B):
        ll = rng.normal(size=(b, T, K))
        li, lt = masked_log_params(rng.gamma(1.0, size=(b, K, K)) + 50 * np.eye(K), np.ones((b, K), bool))
        best, _ = best_of(lambda: forward(ll, li, lt), repeat=5)
        rows.append([b, T, K, f"{best * 1000:.2f}", f"{best / T * 1e6:.1f}"])
    return rows


_NUMBA_SRC = """
import numpy as np
from numba import njit

@njit(cache=False)
def forward_scaled(lik, P, init):
    B, T, K = lik.shape
    out = np.zeros(B)
    for b in range(B):
        a = init[b] * lik[b, 0]
        c = a.sum()
        out[b] += np.log(c)
        a /= c
        for t in range(1, T):
            a2 = np.zeros(K)
            for j in range(K):
                for k in range(K):
                    a2[k] += a[j] * P[b, j, k]
            a = a2 * lik[b, t]
            c = a.sum()
            out[b] += np.log(c)
            a /= c
    return out
"""


def numba_forward_cost(T: int = 500, K: int = 8, B: int = 5) -> list | None:
    """The same scaled forward recursion compiled by numba (not used by lfdpipe): compile and run time."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return None
    ns: dict = {}
    exec(_NUMBA_SRC, ns)
    rng = np.random.default_rng(0)
    lik = np.exp(rng.normal(size=(B, T, K)))
    P = rng.dirichlet(np.ones(K), size=(B, K))
    init = np.full((B, K), 1.0 / K)
    start = time.perf_counter()
    ns["forward_scaled"](lik, P, init)
    compile_s = time.perf_counter() - start
    best, _ = best_of(lambda: ns["forward_scaled"](lik, P, init), repeat=5)
    return [B, T, K, f"{compile_s:.2f}", f"{best * 1000:.3f}", f"{best / T * 1e6:.2f}"]


def recovery(emission: str, seeds, **params) -> tuple[list[float], float]:
    scores, secs = [], []
    for seed in seeds:
        ys, zs = simulate(emission, subsets=TEST_SUBSETS, seed=seed)
        m = BPHMM(emission=emission, random_state=seed, **params).fit(ys)
        scores.append(v_measure_score(np.concatenate(zs), np.concatenate(m.labels_)))
        secs.append(m.fit_time_)
    return scores, float(np.mean(secs))


def hard_rows(seeds) -> list[list]:
    """Noisier behaviours (5 × 500 × 7, 4 behaviours), both covariance priors, 30 iterations × 1 chain."""
    rows = []
    for emission, noise in (("gaussian", 1.2), ("ar1", 1.0)):
        for cp in ("huang_wand", "iw"):
            scores, states = [], []
            for seed in seeds:
                ys, zs = simulate(emission, subsets=SUBSETS, n_samples=500, dim=7, mean_duration=60.0, seed=seed,
                                  noise=noise)
                m = BPHMM(emission=emission, n_iter=30, n_chains=1, covariance_prior=cp, random_state=seed).fit(ys)
                scores.append(v_measure_score(np.concatenate(zs), np.concatenate(m.labels_)))
                states.append(m.n_states_)
            rows.append([emission, noise, cp, " ".join(f"{v:.3f}" for v in scores), " ".join(map(str, states)),
                         f"{min(scores):.3f}"])
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="reports/bench/bphmm.md")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    load0 = load_average()
    BPHMM(emission="gaussian", n_iter=2, n_chains=1).fit(simulate("gaussian", n_samples=50)[0])   # warm-up
    defaults = BPHMM()
    configs = [("ar1", 5, 500, 7), ("gaussian", 5, 500, 7)]
    if not args.quick:
        configs += [("ar1", 5, 250, 7), ("ar1", 10, 500, 7), ("ar1", 5, 500, 3), ("gaussian", 10, 500, 7)]
    cost = [cost_row(e, N, T, d, defaults.n_iter, defaults.n_chains) for e, N, T, d in configs]
    seeds = range(3) if args.quick else range(10)
    rec_rows = []
    for emission in ("gaussian", "ar1"):
        for params in ({"n_iter": 30, "n_chains": 1}, {"n_iter": defaults.n_iter, "n_chains": defaults.n_chains}):
            scores, sec = recovery(emission, seeds, **params)
            rec_rows.append([emission, params["n_iter"], params["n_chains"], len(scores),
                             " ".join(f"{s:.3f}" for s in scores), sum(s >= 0.9 for s in scores),
                             f"{min(scores):.3f}", f"{sec:.1f}"])
    hard = hard_rows(range(2) if args.quick else range(5))
    text = f"""# BP-HMM segmenter benchmark

{machine(["numpy", "scipy", "scikit-learn"])} Load average before: {load0[0]:.2f}; after: {load_average()[0]:.2f}
(the machine is shared: other processes' work inflates the times). Generated by `python -m bench.bphmm_bench`
in {time.perf_counter() - t0:.0f} s. See the module docstring of `bench/bphmm_bench.py` for the protocol.

## Cost per iteration (default settings: n_iter = {defaults.n_iter}, n_chains = {defaults.n_chains}, \
n_split_merge = {defaults.n_split_merge})

K = features at the end of the kept chain's best sample (columns of F), states = labels used; V = V-measure
against the truth (4 behaviours).

{table(["emission", "N", "T", "d", "n_iter", "n_chains", "fit s", "ms / iter", "K", "states", "V", "time by move"],
       cost)}

## Forward pass alone (the inner loop of every move)

{table(["batch", "T", "K", "ms per pass", "µs per step"], forward_cost())}

The same recursion compiled by numba (bench only, `cache=False`; first call = compilation):

{table(["batch", "T", "K", "first call s", "ms per pass", "µs per step"], [numba_forward_cost() or ["n/a"] * 6])}

## Recovery over seeds (4 series × 300 samples × 3-D, 3 behaviours shared in overlapping subsets)

{table(["emission", "n_iter", "n_chains", "seeds", "V-measure per seed", "≥ 0.9", "min", "mean fit s"], rec_rows)}

## Noisier behaviours, Huang–Wand against the plain inverse-Wishart prior

5 series × 500 × 7-D, 4 behaviours, noise standard deviation raised from 0.3 to 1.2 (Gaussian, means 3 apart)
and from 0.05 to 1.0 (AR(1)); 30 iterations, 1 chain; 4 true states.

{table(["emission", "noise sd", "covariance prior", "V-measure per seed", "states per seed", "min"], hard)}
"""
    write_report(args.out, text)


if __name__ == "__main__":
    main()
