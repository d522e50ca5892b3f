"""How much does one decision of agent i move a neighbour's SA 5 s later? (NePO diagnostic)

NePO's MINE estimates I(a_i(t); SA_j(t+H) | o_i(t)) with H = 50 decisions (5 s) and j a
neighbour of i within 40 m at t; in training the estimate stays near 0 nats. This script
tests the hypothesis that the true conditional MI is tiny because a single 0.1 s action
of i barely changes any neighbour's SA H decisions later.

Method (counterfactual branches in SUMO, SUMO's own drivers on every vehicle):

1. ``DrivingEnv("t-intersection", driver="sumo")`` with the env options of a NePO training
   run (`algos.drive.train.env_options_for`: horizon 1000, end_factor 5, emotion off,
   central nbr_sa; 30 agents, the scenario default), stepped with ``env.step({})``.
2. Warm-up of ``--warmup`` decisions, then ``--samples`` sample points ``--gap`` decisions
   apart. At each, a random agent i (seeded) with at least one driving neighbour in
   ``infos[i]["neighbours"]`` (the env's 40 m neighbourhood, exactly what
   `algos.drive.workers.Collector._queue_pairs` pairs with) is picked.
3. The SUMO state is saved (``libsumo.simulation.saveState``; SUMO is started with
   ``--save-state.rng`` and full precision so a reload is exact) together with a deep copy
   of the env's Python state (agent records with their SA/emotion `Mood`, numpy RNG,
   counters). Each branch restores both (SUMO restarted with the same arguments, then
   ``loadState``, every vehicle re-subscribed; see the note at `_exact_start`), then
   runs H env steps: in the first one i gets ``setAcceleration(i, ±accel, 0.1 s)``
   (SUMO's speed mode 31 stays on, so the car-following model may cap the +accel branch),
   after which ``setSpeed(i, -1)`` hands i back to SUMO. Branches: A = +accel, B = −accel,
   A2 = A again (determinism check: SA_j(A) − SA_j(A2) must be 0).
4. SA_j(t+H) is the env's own SA (``infos[j]["sa"]``, eq. 6.3: SA ← γ·SA + (1−γ)·r_speed,
   γ = 0.98) after the H-th step, as the training worker reads it; a neighbour that ends
   (success/crash) before t+H gives its SA at its end, as in training.

With ``--push K`` the ±accel lasts K decisions (an action sequence a_i(t..t+K−1), the input
of Klyubin's K-step empowerment, not eq. 6.4's single action); H still counts from t, and the
column ``ego_dv_after_decision`` holds the ego's speed difference after the K-th decision.

Output: one CSV row per (sample point, neighbour) and a printed summary of |ΔSA_j| = |SA_j(A)
− SA_j(B)| against the spread of SA(t+H) over all agents, plus the ego's own |ΔSA_i|.

    nice -n 19 python docs/results/nepo_sensitivity.py --out docs/results/nepo-sensitivity.csv
    nice -n 19 python docs/results/nepo_sensitivity.py --push 10 \
        --out docs/results/nepo-sensitivity-push10.csv
"""

from __future__ import annotations

import argparse
import copy
import csv
import math
import os
import tempfile

import libsumo
import numpy as np

from sumo_nets import sim
from sumo_nets.env import DrivingEnv

# Exact reloads. SUMO's state files round to 2 decimals and leave the RNGs (Krauss' sigma)
# out by default, so SUMO gets --save-state.rng and full precision. And loadState into a
# *running* simulation only discards the saved number of draws from the RNGs' current
# state (utils/common/RandHelper::loadState), it does not rewind them: every branch
# therefore restarts SUMO with the env's own arguments (same seed) and loads the state into
# the fresh simulation, which reproduces the RNG streams exactly. sim.start calls
# libsumo.start, so wrapping it here is enough (no file of the package is changed).
_start = libsumo.start
_args: list[str] = []


def _exact_start(args, *rest, **kw):
    _args[:] = list(args) + ["--save-state.rng", "true", "--save-state.precision", "17"]
    return _start(_args, *rest, **kw)


libsumo.start = _exact_start


def snapshot(env: DrivingEnv, path: str) -> dict:
    """SUMO state to `path`; returns a deep copy of the env's Python state (records, SA,
    RNG, counters; not the static geometry)."""
    libsumo.simulation.saveState(path)
    return copy.deepcopy({k: v for k, v in vars(env).items() if k != "geo"})


def restore(env: DrivingEnv, path: str, py_state: dict) -> None:
    libsumo.close()
    _start(_args)  # fresh RNGs, seeded as the env seeded them
    libsumo.simulation.loadState(path)  # vehicle types and routes come with the state
    vars(env).update(copy.deepcopy(py_state))
    sim.subscribe(libsumo.vehicle.getIDList())


def branch(env, path, py_state, ego, accel, horizon, push=1):
    """Restore, push ego with `accel` for `push` decisions, let SUMO drive H decisions in
    all; returns ({agent: SA at t+H or at its end}, {agent: (x, y)}, ego speed after the
    push)."""
    restore(env, path, py_state)
    libsumo.vehicle.setAcceleration(ego, accel, push * env.decision_dt)
    sa, xy, v1, ended = {}, {}, float("nan"), set()
    for h in range(horizon):
        _, _, term, _, infos = env.step({})
        if h == push - 1:
            v1 = infos[ego]["speed"] if ego in infos else float("nan")
            if ego in libsumo.vehicle.getIDList():
                libsumo.vehicle.setSpeed(ego, -1)
        for a, info in infos.items():
            if a in ended:
                continue
            sa[a], xy[a] = info["sa"], (info["x"], info["y"])
            if info["outcome"] is not None:  # ended: its SA at its end, as in training;
                ended.add(a)                 # a timeout is dropped there (never resolved)
                if not term.get(a):
                    sa[a] = float("nan")
    return sa, xy, v1


def run(args) -> list[dict]:
    # respawns at any free slot: the rule of the runs nepo-sensitivity.csv was measured for
    env = DrivingEnv("t-intersection", driver="sumo", horizon=1000, end_factor=5,
                     emotion="off", central="nbr_sa", respawn_slots="any")
    rng = np.random.default_rng(args.seed)
    _, infos = env.reset(seed=args.seed)
    for _ in range(args.warmup):
        _, _, _, _, infos = env.step({})
    rows, all_sa_a = [], []
    tmp = tempfile.mkdtemp(prefix="nepo_sens_")
    path = os.path.join(tmp, "state.xml")
    for k in range(args.samples):
        if k:
            for _ in range(args.gap):
                _, _, _, _, infos = env.step({})
        driving = set(env.agents)
        cands = [a for a in env.agents
                 if any(j != a and j in driving for j in infos[a]["neighbours"])]
        if not cands:
            continue
        ego = cands[int(rng.integers(len(cands)))]
        nbrs = [j for j in infos[ego]["neighbours"] if j != ego and j in driving]
        t = env._t
        ex, ey = infos[ego]["x"], infos[ego]["y"]
        dist = {j: math.hypot(infos[j]["x"] - ex, infos[j]["y"] - ey) for j in nbrs}
        v0 = infos[ego]["speed"]
        py_state = snapshot(env, path)
        sa_a, xy_a, v_a = branch(env, path, py_state, ego, +args.accel, args.horizon,
                                 args.push)
        sa_b, xy_b, v_b = branch(env, path, py_state, ego, -args.accel, args.horizon,
                                 args.push)
        sa_a2, _, _ = branch(env, path, py_state, ego, +args.accel, args.horizon, args.push)
        all_sa_a += [v for v in sa_a.values() if not math.isnan(v)]
        for j in [ego] + nbrs:
            rows.append({
                "t": t, "i": ego, "j": j, "role": "ego" if j == ego else "neighbour",
                "dist_t": round(dist.get(j, 0.0), 3), "ego_speed_t": round(v0, 4),
                "ego_dv_after_decision": round(v_a - v_b, 5),
                "sa_A": sa_a.get(j, float("nan")), "sa_B": sa_b.get(j, float("nan")),
                "abs_dsa": abs(sa_a.get(j, float("nan")) - sa_b.get(j, float("nan"))),
                "det_dsa": abs(sa_a.get(j, float("nan")) - sa_a2.get(j, float("nan"))),
                "dpos_m": math.dist(xy_a[j], xy_b[j]) if j in xy_a and j in xy_b
                else float("nan")})
        restore(env, path, py_state)  # the main line goes on unperturbed
    env.close()
    return rows, np.array(all_sa_a)


def summary(rows, all_sa) -> None:
    std = float(np.std(all_sa))
    print(f"std of SA(t+H) over all agents x sample points (branch A, n={len(all_sa)}): "
          f"{std:.4f}")
    for role in ("neighbour", "ego"):
        d = np.array([r["abs_dsa"] for r in rows if r["role"] == role], float)
        pos = np.array([r["dpos_m"] for r in rows if r["role"] == role], float)
        det = np.array([r["det_dsa"] for r in rows if r["role"] == role], float)
        ok = ~np.isnan(d)
        d, pos, det = d[ok], pos[ok], det[ok]
        sa_j = np.array([r["sa_A"] for r in rows if r["role"] == role], float)[ok]
        print(f"{role}: n={len(d)}  |dSA| median {np.median(d):.2e}  p90 "
              f"{np.percentile(d, 90):.2e}  max {d.max():.2e}  mean {d.mean():.2e}  "
              f"| std SA_{role}(t+H) {np.std(sa_j):.4f}  "
              f"| frac |dSA| > 0.1 std {np.mean(d > 0.1 * std):.3f}  "
              f"| frac |dSA| > 0 {np.mean(d > 0):.3f}  "
              f"| |dpos| median {np.median(pos):.3f} m p90 {np.percentile(pos, 90):.3f} m  "
              f"| determinism max |SA(A)-SA(A2)| {det.max():.1e}")
    dv = np.array([r["ego_dv_after_decision"] for r in rows if r["role"] == "ego"], float)
    pushed = {r["t"] for r in rows if r["role"] == "ego" and r["ego_dv_after_decision"] > 0.05}
    d = np.array([r["abs_dsa"] for r in rows if r["role"] == "neighbour" and r["t"] in pushed])
    d = d[~np.isnan(d)]
    if len(d):
        print(f"neighbours of egos whose speed A - B > 0.05 m/s ({len(pushed)} samples, "
              f"n={len(d)}): |dSA| median {np.median(d):.2e} p90 {np.percentile(d, 90):.2e}"
              f" frac > 0.1 std {np.mean(d > 0.1 * std):.3f}")
    print(f"ego speed A - B after the push: median {np.nanmedian(dv):.3f} m/s, "
          f"min {np.nanmin(dv):.3f}, max {np.nanmax(dv):.3f}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="CSV path")
    p.add_argument("--samples", type=int, default=40)
    p.add_argument("--warmup", type=int, default=300, help="decisions before the first sample")
    p.add_argument("--gap", type=int, default=15, help="decisions between sample points")
    p.add_argument("--horizon", type=int, default=50, help="H (decisions)")
    p.add_argument("--accel", type=float, default=3.0, help="|acceleration| of A / B (m/s^2)")
    p.add_argument("--push", type=int, default=1,
                   help="decisions the push lasts (1: one action, eq. 6.4's a_i(t); more: an "
                        "action sequence, n-step empowerment's input)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    if not 1 <= args.push <= args.horizon:
        p.error(f"--push must lie in 1..--horizon ({args.horizon}), got {args.push}")
    rows, all_sa = run(args)
    with open(args.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {len(rows)} rows to {args.out}")
    summary(rows, all_sa)


if __name__ == "__main__":
    main()
