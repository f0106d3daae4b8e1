"""Belief-engine benchmark: pgmpy exact, pyAgrum loopy BP (when installed) and geoplan's engine.

Run:  python benchmarks/bench_belief.py [--quick]

Everything is measured in one run on the same networks, and compared as ratios:

1. The comparison network (benchmarks/grid_bench.yaml): an R x R grid of L with one observed
   B per cell, P(B | L) mixed over the radius-1 window (sigma 1).  All L marginals.
   - pgmpy VariableElimination at R = 5;
   - pyAgrum LoopyBeliefPropagation at R = 6 (optional: pip install pyagrum);
   - geoplan loopy BP (compact engine) at R = 5, 6 and 40; geoplan online (one pass) likewise.
2. 40 x 40 loopy BP on the Mars pack with 4 observed rocks per cell and a UV reading per cell.
3. Rock readings per second through the public batch API (``update_handles``) on the 40 x 40
   Mars belief.
4. The public API: ``new_belief`` on 40 x 40 (both engines) and ``converge()`` after each
   camera view of a seeded Random-planner mission on the 40 x 40 Mars mission, wall and cpu.

The last line is the headline figure.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
warnings.filterwarnings("ignore")

import knowledge  # noqa: E402
from knowledge.inference import Belief, BPResult  # noqa: E402


def best_of(fn, repeat: int = 5) -> float:
    """Smallest wall time of ``repeat`` runs (seconds)."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def grid_evidence(rows: int, seed: int = 0) -> np.ndarray:
    """Observed B states of every cell: a random patchy L map, B drawn through the kernel."""
    rng = np.random.default_rng(seed)
    return rng.integers(0, 3, size=(rows, rows))


def geoplan_grid(model, rows: int, b: np.ndarray, refine: bool) -> Belief:
    belief = Belief(model, rows, rows, capacity=rows * rows)
    cells = [(r, c) for r in range(rows) for c in range(rows)]
    belief.update_many("B", cells, b.reshape(-1))
    if refine:
        res = belief.refine(tol=1e-6)
        assert res.converged, res
    return belief


def pgmpy_exact(model, rows: int, b: np.ndarray) -> np.ndarray:
    from pgmpy.inference import VariableElimination

    tiled = model.tile(rows, rows)
    net = tiled.to_pgmpy()
    states = model.variables["B"].states
    ev = {knowledge.node_name("B", (r, c)): states[b[r, c]] for r in range(rows) for c in range(rows)}
    ve = VariableElimination(net)
    names = [knowledge.node_name("L", cell) for cell in tiled.cells]
    out = [ve.query([n], evidence=ev, show_progress=False).values for n in names]
    return np.array(out).reshape(rows, rows, 3)


def pyagrum_loopy(model, rows: int, b: np.ndarray):
    try:
        import pyagrum as gum  # type: ignore
    except ImportError:
        try:
            import pyAgrum as gum  # type: ignore
        except ImportError:
            return None
    from pgmpy.readwrite import BIFWriter

    net = model.tile(rows, rows).to_pgmpy()
    mapping = {n: n.replace("[", "_").replace(",", "_").replace("]", "") for n in net.nodes()}
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "grid.bif")
        from pgmpy.models import DiscreteBayesianNetwork
        from pgmpy.factors.discrete import TabularCPD

        ren = DiscreteBayesianNetwork([(mapping[u], mapping[v]) for u, v in net.edges()])
        ren.add_nodes_from(mapping.values())
        for cpd in net.get_cpds():
            ev = [mapping[e] for e in cpd.variables[1:]]
            ren.add_cpds(TabularCPD(mapping[cpd.variable], cpd.variable_card, cpd.get_values(),
                                    evidence=ev or None, evidence_card=list(cpd.cardinality[1:]) or None,
                                    state_names={mapping[k]: v for k, v in cpd.state_names.items()}))
        BIFWriter(ren).write_bif(path)
        bn = gum.loadBN(path)
    states = model.variables["B"].states
    ev = {mapping[knowledge.node_name("B", (r, c))]: states[b[r, c]] for r in range(rows) for c in range(rows)}
    names = [mapping[knowledge.node_name("L", (r, c))] for r in range(rows) for c in range(rows)]

    def run():
        ie = gum.LoopyBeliefPropagation(bn)
        ie.setEvidence(ev)
        ie.setEpsilon(1e-6)
        ie.makeInference()
        return np.array([ie.posterior(n).toarray() for n in names]).reshape(rows, rows, 3)

    return run


def mars_world(model, rows: int, rocks: int, seed: int) -> Belief:
    """A 40 x 40 Mars belief with ``rocks`` observed rocks and one UV reading per cell.

    Readings are drawn from the prior predictive with the engine's own sampler (not timed).
    """
    rng = np.random.default_rng(seed)
    belief = Belief(model, rows, rows, capacity=rows * rows * (rocks + 1))
    sampler = Belief(model, rows, rows, capacity=rows * rows * (rocks + 1))
    feats = ["Z_circularity", "Z_size", "Z_colour"]
    readings = []
    for r in range(rows):
        for c in range(rows):
            for _ in range(rocks):
                i = sampler.add_instance("rock", (r, c))
                belief.add_instance("rock", (r, c))
                readings.append(((r, c), i, sampler.sample_readings((r, c), feats, rng, instance=i)))
            readings.append(((r, c), None, sampler.sample_readings((r, c), ["U"], rng)))
    for cell, i, z in readings:
        belief.update_view(cell, z, instance=i)
    return belief


def refine_times(world: Belief, repeat: int) -> tuple[float, float, BPResult]:
    """Best wall and cpu seconds of ``refine(tol=1e-6)`` over ``repeat`` copies of ``world``
    (each copy made before its timing starts: copying is not part of refine)."""
    walls, cpus = [], []
    for _ in range(repeat):
        work = world.copy()
        t, c = time.perf_counter(), time.process_time()
        res = work.refine(tol=1e-6)
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return min(walls), min(cpus), res


def online_rate(belief: Belief, n: int, seed: int) -> tuple[float, float]:
    """Rock readings per second through the public batch API (``instance_handles`` taken once,
    outside the timing; ``update_handles`` timed), three features per rock.  Returns (wall, cpu)
    rates in readings per second."""
    rng = np.random.default_rng(seed)
    members = belief.instances("rock")
    handles = belief.instance_handles("rock", [members[k] for k in rng.integers(0, len(members), n)])
    values = rng.integers(0, 3, size=(3, n))
    feats = ("Z_circularity", "Z_size", "Z_colour")
    warm = belief.copy()
    warm.update_handles("Z_colour", handles[:10], values[2, :10])  # compile
    work = belief.copy()
    t, c = time.perf_counter(), time.process_time()
    for f, v in zip(feats, values):
        work.update_handles(f, handles, v)
    dt, dc = time.perf_counter() - t, time.process_time() - c
    assert np.all(np.isfinite(work.marg))
    return 3 * n / dt, 3 * n / dc


def construction(model, engine: str, rep: int) -> tuple[float, float]:
    """Best wall and cpu time of ``new_belief(model, 40, 40)`` (the plan compiled once before)."""
    from knowledge.inference import new_belief

    new_belief(model, 40, 40, engine=engine)
    walls, cpus = [], []
    for _ in range(rep * 4):
        t, c = time.perf_counter(), time.process_time()
        new_belief(model, 40, 40, engine=engine)
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return min(walls), min(cpus)


def view_convergence(engine: str, steps: int, seed: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Wall and cpu seconds of folding each camera view of a Random planner's mission in and
    converging (``assimilate`` then ``converge()``) on the 40 x 40 Mars mission (domains/mars),
    through the public mission API."""
    from geoplan.mission import load_mission
    from geoplan.planners import MissionState, make_planner
    from geoplan.rover import apply_motion
    from geoplan.sensors import RoverMap, assimilate, observe_world
    from geoplan.simulate import mission_rngs, start_pose
    from geoplan.world import generate_world
    from knowledge.inference import new_belief

    mission = load_mission(ROOT / "domains" / "mars")
    rngs = mission_rngs(seed)
    world = generate_world(mission.model, mission.rows, mission.cols, mission.subgrid, rngs["world"], mission.regions)
    pose = start_pose(mission, rngs["start"])
    belief = new_belief(mission.model, mission.rows, mission.cols, engine=engine)
    rmap = RoverMap(mission.rows, mission.cols, mission.subgrid)
    agent = make_planner("random", mission, rngs["planner"])
    budget = 10_000.0
    walls, cpus = [], []
    views = 0
    while views < steps:
        state = MissionState(mission, pose, budget, belief, rmap, views)
        action = agent.plan(state)
        pose = apply_motion(pose, action.motion)
        budget -= mission.cost(action)
        if action.sensor != "camera":
            continue
        obs = observe_world(world, mission.sensors["camera"], pose, rmap, rngs["sensors"])
        t, c = time.perf_counter(), time.process_time()
        assimilate(belief, rmap, obs)  # the general engine converges inside; the tree engine in converge()
        belief.converge()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
        views += 1
    return np.array(walls[1:]), np.array(cpus[1:]), sum(belief.n_instances("rock", (r, q))
                                                         for r in range(40) for q in range(40))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip pgmpy exact (slow) and use fewer repeats")
    args = ap.parse_args(argv)
    grid = knowledge.load(HERE / "grid_bench.yaml")
    mars = knowledge.load(ROOT / "domains" / "mars")
    rep = 3 if args.quick else 5
    print(f"machine: {os.cpu_count()} cores; numpy {np.__version__}")

    # warm up the compiled kernels
    geoplan_grid(grid, 3, grid_evidence(3), refine=True)

    rows = {}
    b5, b6, b40 = grid_evidence(5, 1), grid_evidence(6, 2), grid_evidence(40, 3)
    t_loopy5 = best_of(lambda: geoplan_grid(grid, 5, b5, True), rep)
    t_loopy6 = best_of(lambda: geoplan_grid(grid, 6, b6, True), rep)
    t_loopy40 = best_of(lambda: geoplan_grid(grid, 40, b40, True), rep)
    t_online40 = best_of(lambda: geoplan_grid(grid, 40, b40, False), rep)
    bel5 = geoplan_grid(grid, 5, b5, True)
    print("\n== comparison network (L grid, every B observed, radius-1 kernel, sigma 1) ==")
    if not args.quick:
        t = time.perf_counter()
        ex5 = pgmpy_exact(grid, 5, b5)
        t_exact5 = time.perf_counter() - t
        err = np.abs(bel5.target_marginals() - ex5).max()
        print(f"pgmpy VariableElimination   5x5 : {t_exact5 * 1e3:10.1f} ms")
        print(f"geoplan loopy BP            5x5 : {t_loopy5 * 1e3:10.3f} ms   ratio {t_exact5 / t_loopy5:,.0f}x  "
              f"(max |error| vs exact {err:.4f})")
        rows["exact5"] = t_exact5
    else:
        print(f"geoplan loopy BP            5x5 : {t_loopy5 * 1e3:10.3f} ms")
    run = pyagrum_loopy(grid, 6, b6)
    ratio_agrum = None
    if run is None:
        print("pyAgrum not installed (pip install pyagrum) -- its comparison is skipped")
    else:
        run()
        t_agrum6 = best_of(run, rep)
        agr = run()
        ours = geoplan_grid(grid, 6, b6, True).target_marginals()
        ratio_agrum = t_agrum6 / t_loopy6
        print(f"pyAgrum LoopyBeliefProp.    6x6 : {t_agrum6 * 1e3:10.3f} ms")
        print(f"geoplan loopy BP            6x6 : {t_loopy6 * 1e3:10.3f} ms   ratio {ratio_agrum:,.0f}x  "
              f"(max |difference| {np.abs(agr - ours).max():.2e})")
    print(f"geoplan loopy BP          40x40 : {t_loopy40 * 1e3:10.3f} ms   (1600 readings folded in, then BP "
          f"to a largest message change <= 1e-6; target <= 50 ms)")
    print(f"geoplan online, one pass  40x40 : {t_online40 * 1e3:10.3f} ms   (1600 readings folded in)")

    print("\n== Mars pack, 40x40, 4 observed rocks per cell + one UV reading per cell ==")
    world = mars_world(mars, 40, 4, seed=5)
    world.copy().refine(tol=1e-6)  # compile
    t_mars, c_mars, res = refine_times(world, rep)
    print(f"geoplan loopy BP          40x40 : {t_mars * 1e3:10.3f} ms   ({res.iterations} sweeps, converged "
          f"{res.converged}; {world.n_copies} unit copies; cpu {c_mars * 1e3:.3f} ms; best of {rep}, the copy "
          "of the belief made before the timing; target <= 30 ms)")
    n = 200_000 if args.quick else 1_000_000
    rate, rate_cpu = online_rate(world, n // 3, seed=7)
    print(f"public batch API (update_handles): {rate:,.0f} rock readings/s wall, {rate_cpu:,.0f} per cpu second "
          f"({n // 3:,} rocks x 3 features; target >= 1,000,000)")
    from knowledge.inference import ClusterBelief

    cw = ClusterBelief(mars, 40, 40, capacity=world.n_copies + 16)
    for cell, _ in world.instances("rock"):
        cw.add_instance("rock", cell)
    t_cl = best_of(lambda: cw.copy().refine(tol=1e-6), 1)
    print(f"general engine refine     40x40 : {t_cl * 1e3:10.3f} ms   (same instances, no readings: the "
          "prior's fixed point re-checked)")

    print("\n== public API: construction and convergence after one camera view (40x40 Mars mission) ==")
    for engine in ("tree", "cluster"):
        w, c = construction(mars, engine, rep)
        print(f"new_belief(mars, 40, 40, engine={engine!r:9}): wall {w * 1e3:7.3f} ms, cpu {c * 1e3:7.3f} ms "
              "(target <= 5 ms)")
    for engine in ("tree", "cluster"):
        walls, cpus, n_rocks = view_convergence(engine, 40 if not args.quick else 15, seed=1)
        print(f"view folded in + converged, {engine:7}: median wall {np.median(walls) * 1e3:6.2f} ms, "
              f"p90 {np.percentile(walls, 90) * 1e3:6.2f} ms, max {walls.max() * 1e3:6.2f} ms; median cpu "
              f"{np.median(cpus) * 1e3:6.2f} ms ({len(walls)} views, {n_rocks} rocks at the end; target <= 3 ms)")
    print(f"load average at the end: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    head = [f"40x40 loopy BP {t_loopy40 * 1e3:.1f} ms (Mars {t_mars * 1e3:.1f} ms)",
            f"{rate / 1e6:.2f} M rock readings/s (public batch API)"]
    if ratio_agrum is not None:
        head.insert(0, f"{ratio_agrum:,.0f}x pyAgrum loopy BP at 6x6")
    if "exact5" in rows:
        head.insert(0, f"{rows['exact5'] / t_loopy5:,.0f}x pgmpy exact at 5x5")
    print("\nheadline: " + "; ".join(head))


if __name__ == "__main__":
    main()
