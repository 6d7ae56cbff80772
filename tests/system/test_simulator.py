"""The batched simulator against independent references: hand-written numpy (robots), plain
Python loops (a discrete hybrid thermostat), closed forms (exp decay, a located switch) and the
ARCH-COMP chasing-cars reference robustness values (arch_cc.json, within 1 %)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from stlc.commands._common import load_checked
from stlc.diagnostics import StlcError
from stlc.falsify.problem import Settings, make_problem
from stlc.system.initial import InitialSet
from stlc.system.inputs import InputParameterisation
from stlc.system.simulate import Simulator

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).parent / "data"
VECTORS = ROOT.parent / "shared" / "vectors" / "arch_cc.json"


def _program(path: Path) -> Any:
    return load_checked(str(path), "concise")


def _problem(path: Path, spec: str) -> Any:
    prog = _program(path)
    return make_problem(prog, spec, Settings.resolve(prog, prog.specs[spec], {}), 0, None)


# ---------------------------------------------------------------- robots vs hand-written numpy


def _sat(x: np.ndarray, r: float) -> np.ndarray:
    n = np.sqrt(np.sum(x * x, axis=-1, keepdims=True))
    return x * np.minimum(1.0, r / np.maximum(n, 1e-300))


def _robots_reference(p1: Any, p2: Any, pT: Any, v2: Any, vT: Any) -> dict[str, np.ndarray]:
    """systems/robots.stl written out by hand, one member at a time."""
    steps = v2.shape[1]
    out = {k: np.zeros((p1.shape[0], steps, 2)) for k in ("p1", "p2", "pT", "v1")}
    for b in range(p1.shape[0]):
        a, c, t = p1[b].copy(), p2[b].copy(), pT[b].copy()
        for k in range(steps):
            w2, wT = _sat(v2[b, k], 2.0), _sat(vT[b, k], 2.0)
            v1 = _sat(2.0 * _sat(t - a, 5.0) + 8.0 * _sat(c - a, 5.0), 2.0)
            out["p1"][b, k], out["p2"][b, k], out["pT"][b, k], out["v1"][b, k] = a, c, t, v1
            a = np.clip(a + 0.1 * v1, -5, 5)
            c = np.clip(c + 0.1 * _sat(w2, 2.0), -5, 5)
            t = np.clip(t + 0.1 * wT, -5, 5)
    return out


def test_robots_matches_hand_written_reference() -> None:
    prog = _program(ROOT / "specs/robots.stl")
    sim = Simulator(prog.systems["robots"])
    rng = np.random.default_rng(3)
    b, steps = 7, 40
    init = {k: rng.uniform(-4, 4, (b, 2)) for k in ("p1", "p2", "pT")}
    inputs = {k: rng.uniform(-3, 3, (b, steps, 2)) for k in ("v2", "vT")}
    got = sim.simulate(init, inputs, steps)
    want = _robots_reference(init["p1"], init["p2"], init["pT"], inputs["v2"], inputs["vT"])
    for k, v in want.items():
        np.testing.assert_allclose(got[k], v, rtol=0, atol=1e-12)
    # inputs are reported as applied: saturated into ball(vmax)
    assert np.all(np.linalg.norm(got["v2"], axis=-1) <= 2.0 + 1e-12)
    # a subset of the signals is the same subset
    some = sim.simulate(init, inputs, steps, signals={"p1", "v1"})
    assert set(some) == {"p1", "v1"}
    np.testing.assert_array_equal(some["v1"], got["v1"])


# ---------------------------------------------------------------- discrete modes


def test_discrete_modes_match_python_loop() -> None:
    prog = _program(DATA / "modes.stl")
    sim = Simulator(prog.systems["thermostat"])
    rng = np.random.default_rng(0)
    b, steps = 5, 60
    x0 = rng.uniform(0, 4, b)
    d = rng.uniform(-1, 1, (b, steps))  # outside [-0.5, 0.5]: saturated
    got = sim.simulate({"x": x0, "m": np.zeros(b)}, {"d": d}, steps)
    for i in range(b):
        x, m = x0[i], 0.0
        for k in range(steps):
            dk = min(max(d[i, k], -0.5), 0.5)
            assert got["x"][i, k] == pytest.approx(x, abs=1e-12)
            assert got["m"][i, k] == m
            assert got["heat"][i, k] == (2.0 if m == 1.0 else -1.0)
            heat = 2.0 if m == 1.0 else -1.0
            m_next = 1.0 if (m == 0.0 and x <= 1) else 0.0 if (m == 1.0 and x >= 3) else m
            x = min(max(x + 0.1 * (heat + dk), -10.0), 10.0)
            m = m_next


def test_a_lookup_table_in_the_dynamics(tmp_path: Path) -> None:
    """interp2 in a discrete update is the bilinear table lookup, row by row (against a
    Python loop)."""
    spec = tmp_path / "lut.stl"
    spec.write_text(
        "system lut {\n  param dt = 0.1 s\n  input u: real in [0, 2]\n  state x: real\n"
        "  dynamics discrete(dt) {\n"
        "    x' = 0.5 * x + interp2(u, x, [0, 2], [-1, 0, 4], [[0, 1, 2], [4, -3, 6]])\n  }\n"
        "  init { x in [-2, 5] }\n}\n"
    )
    sim = Simulator(_program(spec).systems["lut"])
    rng = np.random.default_rng(1)
    x0, u = rng.uniform(-2, 5, 6), rng.uniform(0, 2, (6, 12))
    got = sim.simulate({"x": x0}, {"u": u}, 12)["x"]

    def table(a: float, b: float) -> float:
        b = min(max(b, -1.0), 4.0)
        col = (0.0, 4.0, 1, 2) if b > 0.0 else (-1.0, 0.0, 0, 1)
        ty = (b - col[0]) / (col[1] - col[0])
        grid = [[0, 1, 2], [4, -3, 6]]
        lo = grid[0][col[2]] + a / 2 * (grid[1][col[2]] - grid[0][col[2]])
        hi = grid[0][col[3]] + a / 2 * (grid[1][col[3]] - grid[0][col[3]])
        return lo + ty * (hi - lo)

    for i in range(6):
        x = x0[i]
        for k in range(12):
            assert got[i, k] == pytest.approx(x, abs=1e-12)
            x = 0.5 * x + table(u[i, k], x)


# ---------------------------------------------------------------- continuous


def test_rk4_substeps_and_euler_against_exp() -> None:
    prog = _program(DATA / "decay.stl")
    t = np.arange(9) * 0.5
    a = np.array([0.3, 1.0, 2.0])
    x0 = np.array([1.0, 1.5, 2.0])
    exact = x0[:, None] * np.exp(-a[:, None] * t[None, :])
    u = {"a": np.repeat(a[:, None], 9, axis=1)}
    rk4 = Simulator(prog.systems["decay"]).simulate({"x": x0}, u, 9)["x"]
    assert np.max(np.abs(rk4 - exact)) < 1e-4  # h = 0.125: RK4 global error ~ (a h)^4
    euler = Simulator(prog.systems["decay_euler"]).simulate({"x": x0}, u, 9)["x"]
    err = np.max(np.abs(euler - exact))
    assert 1e-4 < err < 2e-2  # first order in h = 0.01


def _one_run(tmp_path: Path, system: str, init: dict[str, float], steps: int) -> Any:
    """The run of ``system`` (source text of a system `s` without inputs) from ``init``."""
    path = tmp_path / "one.stl"
    path.write_text(system)
    sim = Simulator(_program(path).systems["s"])
    return sim.simulate({k: np.array([v]) for k, v in init.items()}, {}, steps)


def test_an_update_among_substeps_reads_the_sample_it_is_clocked_at(tmp_path: Path) -> None:
    """`c' = x` beside `der(x) = 1` gave c = 0, 1, 2 with `substeps = 2` (x after the
    period's integration) and 0, 0, 1 with one substep: it is m[k+1] = e(signals[k])."""
    for substeps in (1, 2, 5):
        got = _one_run(
            tmp_path,
            f"system s {{\n  state x: real\n  state c: real\n  dynamics continuous(1 s,"
            f" substeps = {substeps}) {{\n    der(x) = 1\n    c' = x\n  }}\n}}\n",
            {"x": 0.0, "c": 0.0},
            4,
        )
        np.testing.assert_allclose(got["c"][0], [0, 0, 1, 2])


def test_a_state_limit_holds_after_every_substep_whatever_the_events(tmp_path: Path) -> None:
    """x in [0, 1] thrown up from 0.5 (v = 4, g = 10): with `events = sampled` x was clipped
    at the samples only, so it rose to 1.875 inside the period and ended at 0.75, while
    `events = located` clipped every substep and ended at 0."""
    runs = []
    for events in ("sampled", "located"):
        got = _one_run(
            tmp_path,
            "system s {\n  state x: real in [0, 1]\n  state v: real\n"
            f"  dynamics continuous(1 s, substeps = 4, events = {events}) {{\n"
            "    der(x) = v\n    der(v) = -10\n  }\n}\n",
            {"x": 0.5, "v": 4.0},
            2,
        )
        runs.append(got["x"][0])
    np.testing.assert_allclose(runs[0], runs[1])
    assert runs[0][1] == 0.0


@pytest.mark.parametrize("centre", ["", ", [1, 1]"])
def test_a_ball_of_radius_zero_is_its_centre(tmp_path: Path, centre: str) -> None:
    """`input w: vec2 in ball(0, [1, 1])` compiled, and its saturation computed 0 / 0: every
    run was NaN (numpy's RuntimeWarning, then undefined-robustness blaming the equations)."""
    path = tmp_path / "p.stl"
    path.write_text(
        f"system s {{\n  state x: vec2 in ball(0{centre})\n  input w: vec2 in ball(0{centre})\n"
        "  dynamics discrete(0.1 s) { x' = x + w }\n}\n"
    )
    sim = Simulator(_program(path).systems["s"])
    want = [1.0, 1.0] if centre else [0.0, 0.0]
    w = np.array([[want, [7.0, 7.0], want]])  # at the centre (0 / 0) and away from it
    got = sim.simulate({"x": np.array([[0.5, 0.5]])}, {"w": w}, 3)
    np.testing.assert_array_equal(got["w"][0], [want] * 3)
    np.testing.assert_array_equal(got["x"][0, 1:], [want] * 2)


def test_located_switch_between_samples() -> None:
    prog = _program(DATA / "decay.stl")
    x0 = np.array([0.0, 0.05, 0.03])
    u = {"w": np.zeros((3, 21))}
    t = np.arange(21) * 0.1
    exact = np.where(t[None, :] <= 1 - x0[:, None], x0[:, None] + t, 2 - x0[:, None] - t)
    sim = Simulator(prog.systems["zigzag"])
    got = sim.simulate({"x": x0, "m": np.zeros(3)}, u, 21)
    assert np.max(np.abs(got["x"] - exact)) < 2 * 0.1 / 64 + 1e-9  # located to h / 64
    assert sim.stats.events == 3
    sampled = Simulator(prog.systems["zigzag_sampled"]).simulate({"x": x0, "m": np.zeros(3)}, u, 21)
    assert np.max(np.abs(sampled["x"] - exact)) > 0.05  # switches a sample late


@pytest.mark.skipif(not VECTORS.exists(), reason="arch_cc.json not available")
def test_chasing_cars_reproduces_reference_robustness() -> None:
    prog = _program(ROOT / "specs/arch/chasing_cars.stl")
    vectors = json.loads(VECTORS.read_text())["vectors"]
    pb = make_problem(prog, "CC1", Settings.resolve(prog, prog.specs["CC1"], {}), 0, None)
    t = pb.time()
    thr = np.zeros((len(vectors), pb.steps))
    brk = np.zeros_like(thr)
    for i, v in enumerate(vectors):
        for start, throttle, brake in v["inputs"]:
            on = t >= start - 1e-9
            thr[i, on], brk[i, on] = throttle, brake
    x0 = pb.initial.decode(np.zeros((len(vectors), pb.initial.size)))
    signals = pb.simulator.simulate(x0, {"throttle": thr, "brake": brk}, pb.steps)
    for i, v in enumerate(vectors):
        other = make_problem(
            prog,
            v["requirement"],
            Settings.resolve(prog, prog.specs[v["requirement"]], {}),
            0,
            None,
        )
        rho = float(other.robustness.at_zero({k: s[i : i + 1] for k, s in signals.items()})[0])
        assert rho == pytest.approx(v["robustness"], rel=0.01), v


def test_chasing_cars_cc4_counterexample() -> None:
    """CC4 is violated when car 1 moves about 7 m and stops (throttle 0.4 for 5 s, then the
    brake): the chain ahead of car 5 starts to oscillate in place, car 5 never moves, and the
    gap y5 - y4 dips below 8 in every 5 s. Checked against CC4's semantics written out on
    the samples: some t in [0, 65] such that every [s, s + 5], s in [t, t + 30], has a sample
    below 8."""
    pb = _problem(ROOT / "specs/arch/chasing_cars.stl", "CC4")
    t = pb.time()
    thr = np.where(t < 5.0 - 1e-9, 0.4, 0.0)[None]
    brk = np.where(t < 5.0 - 1e-9, 0.0, 1.0)[None]
    x0 = pb.initial.decode(np.zeros((1, pb.initial.size)))
    signals = pb.simulator.simulate(x0, {"throttle": thr, "brake": brk}, pb.steps)
    rho = float(pb.robustness.at_zero(signals)[0])
    gap = signals["gap5"][0]
    low = gap < 8.0
    dips = np.array([low[s : s + 51].any() for s in range(len(gap) - 50)])  # [s, s + 5 s]
    violated = [bool(dips[k : k + 301].all()) for k in range(0, 651)]  # s in [t, t + 30 s]
    assert rho < 0 and any(violated)
    assert np.all(signals["v5"][0] == 0.0)  # car 5 never moves


# ---------------------------------------------------------------- initial sets and inputs


def test_coupled_initial_set_is_sampled_exactly() -> None:
    prog = _program(ROOT / "specs/robots.stl")
    init = InitialSet(prog.systems["robots"])
    u = np.random.default_rng(1).random((4000, init.size))
    states = init.decode(u)
    d = np.linalg.norm(states["p1"] - states["p2"], axis=1)
    assert d.max() <= 1.2 + 1e-12 and d.max() > 1.15  # the whole ball, nothing outside
    assert np.abs(states["p2"]).max() <= 3.5
    ok = init.feasible(states)
    assert ok.mean() > 0.9  # only the box([-5, 5]) of p1 can cut it


@pytest.mark.parametrize(
    ("init", "centre"),
    [("p in ball(0.1)", (0.0, 0.0)), ("norm(p) <= 0.1", (0.0, 0.0)),
     ("norm(p - [3, 3]) <= 0.1", (3.0, 3.0))],
)  # fmt: skip
def test_a_ball_around_a_constant_is_sampled_exactly(
    tmp_path: Path, init: str, centre: tuple[float, float]
) -> None:
    """A disc of radius 0.1 in a box of 10 x 10 was sampled by rejection (0.03 % hit, so
    init-too-thin); it is a ball around a constant, drawn as c + r * ball(u)."""
    path = tmp_path / "b.stl"
    path.write_text(
        "system b {\n  state p: vec2 in box([-5, 5])\n  input u: real in [-1, 1]\n"
        "  dynamics discrete(0.1 s) { p' = p + 0.1 * u }\n  init {\n    " + init + "\n  }\n}\n"
        "spec s = always[0, 1 s] (p.x < 5)\n"
    )
    init_set = InitialSet(_program(path).systems["b"])
    assert init_set.check_not_thin(np.random.default_rng(0)) == 1.0
    # the corners' initial state is the centre of the set (0.5 was off it on a disc)
    np.testing.assert_allclose(init_set.decode(init_set.centre()[None])["p"][0], centre)
    states = init_set.decode(np.random.default_rng(1).random((4000, init_set.size)))
    d = np.linalg.norm(states["p"] - np.array(centre), axis=1)
    assert d.max() <= 0.1 + 1e-12 and d.max() > 0.099


def test_a_let_of_states_in_init_is_its_definition(tmp_path: Path) -> None:
    """`init { y <= 1 }` with `let y = 2 * x` was a KeyError at falsify time."""
    path = tmp_path / "l.stl"
    path.write_text(
        "system s {\n  state x: real in [0, 1]\n  input u: real in [-1, 1]\n  let y = 2 * x\n"
        "  dynamics discrete(0.1 s) { x' = x + 0.1 * u }\n  init {\n    x in [0, 1]\n"
        "    y <= 1\n  }\n}\n"
    )
    init = InitialSet(_program(path).systems["s"])
    states = init.decode(np.random.default_rng(0).random((500, init.size)))
    ok = init.feasible(states)
    np.testing.assert_array_equal(ok, states["x"] <= 0.5)
    # a let of a let (`z = y + 1`) was init-reads-input: `y` is not a state
    path.write_text(
        path.read_text().replace("let y = 2 * x\n", "let y = 2 * x\n  let z = y + 1\n")
        .replace("y <= 1", "z <= 2")
    )  # fmt: skip
    init = InitialSet(_program(path).systems["s"])
    states = init.decode(np.random.default_rng(0).random((500, init.size)))
    np.testing.assert_array_equal(init.feasible(states), states["x"] <= 0.5)


@pytest.mark.parametrize(("init", "value"), [("b", 1.0), ("not b", 0.0)])
def test_a_bool_state_starts_as_init_says(tmp_path: Path, init: str, value: float) -> None:
    """`b` and `not b` in init were constraints only, so a bool state stayed init-unbounded
    (and `b == false` or `b in [0, 1]` are type errors): no bool state could be simulated."""
    path = tmp_path / "b.stl"
    path.write_text(
        "system s {\n  state x: real\n  state b: bool\n  input u: real in [0, 1]\n"
        "  dynamics discrete(0.1 s) {\n    x' = x + 0.1 * u\n    b' = x > 0.5\n  }\n"
        f"  init {{\n    x in [0, 1]\n    {init}\n  }}\n}}\n"
    )
    init_set = InitialSet(_program(path).systems["s"])
    states = init_set.decode(np.random.default_rng(0).random((50, init_set.size)))
    assert np.all(states["b"] == value) and init_set.feasible(states).all()


def test_bool_and_enum_states_without_init_get_a_hint_they_can_follow(tmp_path: Path) -> None:
    path = tmp_path / "h.stl"
    path.write_text(
        "system s {\n  type M = enum { off, on }\n  state x: real\n  state b: bool\n"
        "  state m: M\n  input u: real in [0, 1]\n  dynamics discrete(0.1 s) {\n"
        "    x' = x + 0.1 * u\n    b' = b\n    m' = m\n  }\n  init {\n    x in [0, 1]\n"
        "  }\n}\n"
    )
    with pytest.raises(StlcError) as err:
        InitialSet(_program(path).systems["s"])
    assert err.value.diagnostics[0].help == "add `b` (true) or `not b` (false) to `init`"
    path.write_text(path.read_text().replace("x in [0, 1]", "x in [0, 1]\n    b"))
    with pytest.raises(StlcError) as err:
        InitialSet(_program(path).systems["s"])
    assert err.value.diagnostics[0].help == "add `m == off` (a member) to `init`"


def test_a_state_in_a_ball_that_init_does_not_mention_starts_in_its_ball(tmp_path: Path) -> None:
    """`state p: vec2 in ball(0.5)` with no init entry was init-unbounded, while a box set
    is the initial range; it is drawn uniformly in its ball now."""
    path = tmp_path / "p.stl"
    path.write_text(
        "system s {\n  state p: vec2 in ball(0.5, [1, 0])\n  input w: vec2 in ball(1)\n"
        "  dynamics discrete(0.1 s) { p' = p + 0.1 * w }\n}\n"
    )
    init_set = InitialSet(_program(path).systems["s"])
    states = init_set.decode(np.random.default_rng(0).random((2000, init_set.size)))
    d = np.linalg.norm(states["p"] - np.array([1.0, 0.0]), axis=1)
    assert d.max() <= 0.5 + 1e-12 and d.max() > 0.49 and init_set.feasible(states).all()


def _init_of(tmp_path: Path, states: str, init: str) -> InitialSet:
    """The initial set of a system with ``states`` (declarations) and ``init`` lines; its
    dynamics hold every state still."""
    names = [line.split(":")[0].split()[-1] for line in states.strip().splitlines()]
    eqs = "".join(f"    {n}' = {n}\n" for n in names)
    path = tmp_path / "i.stl"
    path.write_text(
        f"system s {{\n{states}\n  input u: real in [0, 1]\n  dynamics discrete(0.1 s) {{\n"
        f"{eqs}  }}\n  init {{\n{init}\n  }}\n}}\n"
    )
    return InitialSet(_program(path).systems["s"])


def test_a_state_in_a_ball_that_init_boxes_starts_in_both(tmp_path: Path) -> None:
    """`state p: vec2 in ball(1)` with `init { p in box([0.5, 2]) }` started at norms up to
    2.8: only box limits were applied, and the spec `norm(p) <= 1` was falsified at t = 0."""
    init_set = _init_of(tmp_path, "  state p: vec2 in ball(1)", "    p in box([0.5, 2])")
    states = init_set.decode(np.random.default_rng(0).random((4000, init_set.size)))
    ok = init_set.feasible(states)
    assert ok.mean() > 0.2  # the box shrank to the ball's bounding box: [0.5, 1]^2
    p = states["p"][ok]
    assert np.linalg.norm(p, axis=1).max() <= 1 + 1e-9 and p.min() >= 0.5
    assert not init_set.feasible({"p": np.array([[1.0, 1.0]])})[0]


def test_a_ball_with_a_bound_on_one_component_is_bounded(tmp_path: Path) -> None:
    """`norm(p - [3, 0]) <= 1` with `p.x >= 2.5` was init-unbounded (p.y had no bound, the
    ball being no coupling once p.x is boxed); the ball bounds the box now."""
    init_set = _init_of(tmp_path, "  state p: vec2", "    norm(p - [3, 0]) <= 1\n    p.x >= 2.5")
    states = init_set.decode(np.random.default_rng(0).random((4000, init_set.size)))
    p = states["p"][init_set.feasible(states)]
    assert p[:, 0].min() >= 2.5 and np.linalg.norm(p - [3, 0], axis=1).max() <= 1 + 1e-9
    assert p[:, 1].min() < -0.8 and p[:, 1].max() > 0.8


def test_couplings_that_anchor_each_other_leave_the_states_unbounded(tmp_path: Path) -> None:
    """`norm(a - b) <= 0.1` and `norm(b - a) <= 3` made a anchored at b and b at a, and both
    were drawn around the origin, a bounded set the user never wrote."""
    with pytest.raises(StlcError) as err:
        _init_of(
            tmp_path, "  state a: vec2\n  state b: vec2",
            "    norm(a - b) <= 0.1\n    norm(b - a) <= 3",
        )  # fmt: skip
    assert err.value.diagnostics[0].code == "init-unbounded"


def test_a_ball_in_three_dimensions_is_sampled_uniformly(tmp_path: Path) -> None:
    """Above two dimensions the cube was projected radially onto the ball, which put 47 % of
    the draws on its surface; the radius of a uniform point has P(r <= q) = q^3."""
    init_set = _init_of(tmp_path, "  state q: vec3", "    q in ball(2, [0, 0, 5])")
    states = init_set.decode(np.random.default_rng(0).random((20000, init_set.size)))
    r = np.linalg.norm(states["q"] - [0, 0, 5], axis=1) / 2
    assert r.max() <= 1 + 1e-12
    for q in (0.5, 0.8, 0.99):
        assert abs(np.mean(r <= q) - q**3) < 0.01
    # directions: every octant about equally often
    octant = (states["q"] - [0, 0, 5] > 0) @ np.array([1, 2, 4])
    assert np.bincount(octant, minlength=8).min() > 20000 / 8 * 0.9
    np.testing.assert_allclose(init_set.decode(init_set.centre()[None])["q"][0], [0, 0, 5])


def test_an_int_state_whose_range_holds_no_integer_is_an_empty_initial_set(
    tmp_path: Path,
) -> None:
    """`n in [0.2, 0.8]` for an int state was sampled as a real (0.5 at the centre)."""
    path = tmp_path / "n.stl"
    path.write_text(
        "system s {\n  state n: int\n  input u: real in [0, 1]\n"
        "  dynamics discrete(0.1 s) { n' = n + u }\n  init { n in [0.2, 0.8] }\n}\n"
    )
    with pytest.raises(StlcError) as err:
        InitialSet(_program(path).systems["s"])
    assert err.value.diagnostics[0].code == "init-empty"
    assert "holds no integer" in err.value.diagnostics[0].message


def _linear_init(tmp_path: Path, init: str) -> InitialSet:
    path = tmp_path / "lin.stl"
    path.write_text(
        "system s {\n  state x: real\n  state v: real\n  state p: vec2\n"
        "  input u: real in [-1, 1]\n  dynamics discrete(0.1 s) {\n    x' = x + 0.1 * v\n"
        "    v' = v + 0.1 * u\n    p' = p\n  }\n  init {\n    p in box([0, 1])\n"
        f"    {init}\n  }}\n}}\n"
    )
    return InitialSet(_program(path).systems["s"])


def test_linear_init_constraints_bound_the_box_they_are_sampled_from(tmp_path: Path) -> None:
    """`v >= 0` and `v <= x / 2` left `v` init-unbounded, and `x + v <= 0.02` over a unit
    box was init-too-thin (0.02 % of draws): linear constraints now tighten the box (by
    linear programs) and stay constraints, so every state decoded from it that satisfies
    them is a state of the set and the whole set is reached."""
    init = _linear_init(tmp_path, "x in [10, 20]\n    v >= 0\n    v <= x / 2")
    assert init.lo["v"][0] == pytest.approx(0.0) and init.hi["v"][0] == pytest.approx(10.0)
    states = init.decode(np.random.default_rng(0).random((4000, init.size)))
    ok = init.feasible(states)
    np.testing.assert_array_equal(ok, (states["v"] >= 0) & (states["v"] <= states["x"] / 2))
    assert 0.6 < ok.mean() < 0.9 and states["v"][ok].max() > 9.5  # 3/4 of the box, all of it
    init = _linear_init(tmp_path, "x in [0, 1]\n    v in [0, 1]\n    x + v <= 0.02")
    assert init.check_not_thin(np.random.default_rng(0)) > 0.4
    assert init.hi["x"][0] == pytest.approx(0.02) and init.hi["v"][0] == pytest.approx(0.02)
    # vector components, and a constraint over the vector and a scalar
    init = _linear_init(tmp_path, "x in [0, 1]\n    v in [0, 1]\n    p[0] - p[1] >= 0.9 + x")
    assert init.hi["x"][0] == pytest.approx(0.1) and init.hi["p"][1] == pytest.approx(0.1)
    assert init.lo["p"][0] == pytest.approx(0.9)


@pytest.mark.parametrize("init", ["x * v <= 0.01", "x <= 0.5 or v <= 0.5", "max(x, v) <= 0.3"])
def test_nonlinear_init_constraints_leave_the_box_alone(tmp_path: Path, init: str) -> None:
    init_set = _linear_init(tmp_path, f"x in [0, 1]\n    v in [0, 1]\n    {init}")
    assert init_set.lo["x"][0] == 0.0 and init_set.hi["x"][0] == 1.0
    assert init_set.hi["v"][0] == 1.0


def test_a_scalar_ball_on_a_boxed_state_narrows_its_box(tmp_path: Path) -> None:
    """`abs(x - 0.5) <= 0.001` on `x in [0, 1]` is the interval [0.499, 0.501]: sampled from
    it, not rejected 999 times in 1000."""
    init_set = _linear_init(tmp_path, "x in [0, 1]\n    v in [0, 1]\n    abs(x - 0.5) <= 0.001")
    assert init_set.lo["x"][0] == pytest.approx(0.499) and init_set.hi["x"][0] == 0.501
    assert init_set.check_not_thin(np.random.default_rng(0)) == 1.0


def test_linear_init_constraints_that_exclude_one_another_are_init_empty(
    tmp_path: Path,
) -> None:
    """The set was reported as thin (`only 0.00 % ... satisfy`), as if widening might help."""
    with pytest.raises(StlcError) as err:
        _linear_init(tmp_path, "x in [0, 1]\n    v in [0, 1]\n    x + v >= 2.5")
    (diag,) = err.value.diagnostics
    assert diag.code == "init-empty" and "linear init constraints" in diag.message


def test_empty_initial_set_is_a_diagnostic() -> None:
    prog = _program(ROOT / "tests/falsify_cli/data/empty_init.stl")
    with pytest.raises(StlcError) as err:
        InitialSet(prog.systems["empty"])
    assert err.value.diagnostics[0].code == "init-empty"


def test_piecewise_constant_dwell_and_interpolations() -> None:
    prog = _program(DATA / "modes.stl")
    inputs = prog.systems["thermostat"].inputs
    steps, dt = 101, 0.1
    rng = np.random.default_rng(2)
    pc = InputParameterisation(
        inputs, steps, dt, points=4, interpolation="piecewise_constant", dwell=2.0
    )
    params = pc.lo + rng.random((50, pc.size)) * (pc.hi - pc.lo)
    sig = pc.decode(params)["d"]
    for row in sig:
        change = np.flatnonzero(np.diff(row) != 0) + 1
        bounds = np.concatenate([[0], change, [steps]])
        assert np.all(np.diff(bounds)[:-1] * dt >= 2.0 - 1e-9)
    lin = InputParameterisation(inputs, steps, dt, points=5, interpolation="piecewise_linear")
    p = lin.lo + rng.random((3, lin.size)) * (lin.hi - lin.lo)
    knots = np.linspace(0, 10, 5)
    t = np.arange(steps) * dt
    want = np.stack([np.interp(t, knots, row) for row in p])
    np.testing.assert_allclose(lin.decode(p)["d"], want, atol=1e-12)
    from scipy.interpolate import PchipInterpolator

    pch = InputParameterisation(inputs, steps, dt, points=5, interpolation="pchip")
    want = np.stack([PchipInterpolator(knots, row)(t) for row in p])
    np.testing.assert_allclose(pch.decode(p)["d"], np.clip(want, -0.5, 0.5), atol=1e-12)
    with pytest.raises(StlcError) as err:
        InputParameterisation(
            inputs, steps, dt, points=6, interpolation="piecewise_constant", dwell=2.0
        )
    assert err.value.diagnostics[0].code == "bad-parameterisation"


@pytest.mark.parametrize("interpolation", ["piecewise_constant", "piecewise_linear", "pchip"])
def test_one_control_point_is_a_constant_input(interpolation: str) -> None:
    """One point per input is a constant whatever the interpolation (linear and pchip made
    it two points, a ramp); more points than samples is bad-parameterisation."""
    prog = _program(DATA / "modes.stl")
    inputs = prog.systems["thermostat"].inputs
    one = InputParameterisation(inputs, 101, 0.1, points=1, interpolation=interpolation)
    assert one.size == 1
    sig = one.decode(np.array([[0.3], [-0.2]]))["d"]
    np.testing.assert_array_equal(sig, np.array([[0.3] * 101, [-0.2] * 101]))
    with pytest.raises(StlcError) as err:
        InputParameterisation(inputs, 101, 0.1, points=102, interpolation=interpolation)
    assert err.value.diagnostics[0].code == "bad-parameterisation"
    assert "at most 101 control points" in (err.value.diagnostics[0].help or "")


def test_a_dwell_between_samples_is_kept_on_the_sample_grid() -> None:
    """dwell = 0.45 s at dt = 0.1 s: switches take effect at samples, and rounding each one
    up could leave two of them 0.4 s apart; every switch is at least 5 samples after the
    one before (and the first after the start)."""
    prog = _program(DATA / "modes.stl")
    inputs = prog.systems["thermostat"].inputs
    pc = InputParameterisation(
        inputs, 101, 0.1, points=6, interpolation="piecewise_constant", dwell=0.45
    )
    rng = np.random.default_rng(5)
    params = pc.lo + rng.random((400, pc.size)) * (pc.hi - pc.lo)
    for row in pc.decode(params)["d"]:
        starts = np.concatenate([[0], np.flatnonzero(np.diff(row) != 0) + 1])
        assert np.all(np.diff(starts) >= 5), starts
        # the last segment, which ends at H = 10 s, lasts the dwell too: it could start at
        # 9.7 s, pushed there by the switches before it
        assert starts[-1] * 0.1 <= 10 - 0.45 + 1e-9, starts
    # 21 segments fit 10 s in seconds (9.45 s), not on the grid: 20 x 5 samples + 0.45 s
    with pytest.raises(StlcError) as err:
        InputParameterisation(
            inputs, 101, 0.1, points=21, interpolation="piecewise_constant", dwell=0.45
        )
    assert "on the 0.1 s sample grid" in err.value.diagnostics[0].message
    assert "at most 20 control points" in (err.value.diagnostics[0].help or "")


def test_dwell_without_slack_has_no_weights_to_search() -> None:
    """5 segments of 2 s over a 10 s horizon are fixed: no dwell weights in the search box,
    and the signal equals the equal-length segments of the undwelled parameterisation."""
    prog = _program(DATA / "modes.stl")
    inputs = prog.systems["thermostat"].inputs
    tight = InputParameterisation(
        inputs, 101, 0.1, points=5, interpolation="piecewise_constant", dwell=2.0
    )
    free = InputParameterisation(inputs, 101, 0.1, points=5, interpolation="piecewise_constant")
    loose = InputParameterisation(
        inputs, 101, 0.1, points=4, interpolation="piecewise_constant", dwell=2.0
    )
    assert tight.size == free.size == 5 and loose.size == 8
    p = tight.lo + np.random.default_rng(1).random((4, tight.size)) * (tight.hi - tight.lo)
    np.testing.assert_array_equal(tight.decode(p)["d"], free.decode(p)["d"])


def test_corners_hold_each_input_at_an_extreme() -> None:
    """Row r of `corners` holds component j of the inputs at its upper end iff bit j of r is
    set, constant over the horizon (dwell weights equal)."""
    prog = _program(DATA / "modes.stl")
    inputs = prog.systems["thermostat"].inputs
    par = InputParameterisation(
        inputs, 101, 0.1, points=4, interpolation="piecewise_constant", dwell=2.0
    )
    rows = par.corners()
    n = sum(b.dim for b in par.blocks)
    assert rows is not None and rows.shape == (2**n, par.size)
    signals = par.decode(par.lo + rows * (par.hi - par.lo))
    col = 0
    for blk in par.blocks:
        sig = signals[blk.name].reshape(2**n, 101, blk.dim)
        for j in range(blk.dim):
            up = (np.arange(2**n) >> col) & 1 == 1
            want = np.where(up, blk.hi[j], blk.lo[j])
            np.testing.assert_array_equal(sig[:, :, j], np.repeat(want[:, None], 101, axis=1))
            col += 1
    assert InputParameterisation(inputs, 101, 0.1).corners(max_components=0) is None


def test_horizon_covers_the_spec() -> None:
    pb = _problem(ROOT / "specs/arch/chasing_cars.stl", "CC2")
    assert pb.steps == 1001  # always[0, 70] eventually[0, 30] at dt = 0.1
    assert math.isclose(pb.time()[-1], 100.0)
