"""The input classes of the adversarial suite (issue 19), part 1: kinematics, models, controllers.

Each :class:`Case` is one entry (or a family of entries) of r4pin's public API: a hypothesis strategy of
arguments, the call, and the check of a returned result against something independent of the call
(another algorithm, an invariant, a round trip, a twin that only saw the valid inputs). A case passes when
it returns a finite, consistent result or raises an :class:`r4pin.R4Error`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np
from adversarial_values import Garbage, Steps, finite, mostly, number, positions, shape, vector
from hypothesis import strategies as st

import r4pin
from r4pin.trajectories import TrajectorySample


@dataclass
class Case:
    """One input class: ``call(args)`` → result, ``check(args, result)`` raises Garbage if it is bad.

    ``examples``: hypothesis examples in the test suite (the harness takes its own count); ``deadline``:
    the per-example time bound [s] of the test suite; ``warm()``: compiles / builds what the class needs
    (run once before timing anything).
    """

    name: str
    strategy: st.SearchStrategy
    call: Callable
    check: Callable
    examples: int = 1000
    deadline: float = 5.0
    warm: Callable = lambda: None
    why: str = ""  # why fewer examples, if so


# ---------------------------------------------------------------------------------------------- robots
@cache
def robot() -> r4pin.R4Params:
    return r4pin.R4Params()


@cache
def simplified() -> r4pin.SimplifiedModel:
    return r4pin.SimplifiedModel(robot())


@cache
def closed_loop():
    return r4pin.ClosedLoopModel(robot())


@cache
def parallelogram():
    return r4pin.ParallelogramModel(robot())


def _rows(a: np.ndarray, width: int) -> np.ndarray:
    return np.asarray(a, dtype=float).reshape(-1, width)


# ---------------------------------------------------------------------------------------------- kinematics
#: FK(IK(x)) = x within this [m]: IK is closed form (rounding ~1e-16 rad per unit of the acos argument,
#: amplified by at most 1/sin ψ ≤ 1e3 where the serial test passes) and FK's Gauss–Newton stops after a step
#: below 1e-14 m; both errors map to x through H = Jm⁺, |H| ≤ 10 m/rad where Jm passes the rank test
#: at a conditioning this suite meets (checked per point below: the bound scales with |H|).
ROUND_TRIP = 1e-11


def fk_round_trip(x: np.ndarray, q: np.ndarray) -> None:
    """Garbage unless FK(q) = x for every row where Jm(x) is regular (the lower assembly's round trip)."""
    p = robot()
    for xi, qi in zip(_rows(x, 3), _rows(q, 4), strict=True):
        try:
            h = r4pin.pseudo_inverse(r4pin.inverse_jacobian(xi, p))
        except r4pin.SingularityError:
            continue  # no unique FK there
        bound = ROUND_TRIP * max(1.0, float(np.linalg.norm(h, 2)))
        back = r4pin.forward_kinematics(qi, p)
        if not np.max(np.abs(back - xi)) <= bound:
            raise Garbage(f"FK(IK(x)) = {back.tolist()} != x = {xi.tolist()} (|Δ| {np.max(np.abs(back - xi)):.3g} m, "
                          f"bound {bound:.3g})")


def _ik_check(args, q):
    (x,) = args
    x = np.asarray(x, dtype=float)
    shape(q, x.shape[:-1] + (4,))
    finite(q)
    fk_round_trip(x, q)


def _below_elbows(x: np.ndarray, q: np.ndarray) -> None:
    """Garbage if the plate attachment of a leg lies above its elbow (the mirrored assembly)."""
    p = robot()
    geo = r4pin.leg_geometry(p)
    for xi, qi in zip(_rows(x, 3), _rows(q, 4), strict=True):
        dz = (xi + geo.plate_offsets)[:, 2] - r4pin.elbow_positions(qi, p)[:, 2]
        if np.any(dz >= 0):
            raise Garbage(f"FK puts the plate above an elbow (forearm dz = {dz.tolist()} m) at x = {xi.tolist()}")


def _fk_call(args):
    q, x0, options = args
    return r4pin.solve_forward_kinematics(q, robot(), x0=x0, **options)


def _fk_check(args, sol):
    q = np.asarray(args[0], dtype=float)
    shape(sol.x, q.shape[:-1] + (3,))
    shape(sol.residual, q.shape[:-1] + (4,))
    finite(sol.x, sol.residual)
    _below_elbows(sol.x, q)
    if not (1 if q.size else 0) <= sol.iterations <= args[2].get("max_iterations", 50):  # (none for no rows)
        raise Garbage(f"{sol.iterations} iterations")


FK_OPTIONS = st.fixed_dictionaries({}, optional={"tol": number(1e-15, 1e-3),
                                                  "max_iterations": number(1, 100, whole=True)})


def _jacobian_call(args):
    which, x, xdot = args
    p = robot()
    if which == "jm":
        return r4pin.inverse_jacobian(x, p)
    return r4pin.inverse_jacobian_derivative_times_velocity(x, xdot, p)


def _jacobian_check(args, out):
    which, x, xdot = args
    x = np.asarray(x, dtype=float)
    shape(out, x.shape[:-1] + ((4, 3) if which == "jm" else (4,)))
    finite(out)
    if which == "jm":  # Jm's first column against a central difference of IK (skipped where IK fails nearby)
        for xi, jm in zip(_rows(x, 3), out.reshape(-1, 4, 3), strict=True):
            h = 1e-7
            try:
                dq = r4pin.inverse_kinematics(xi + [h, 0, 0], robot()) - r4pin.inverse_kinematics(xi - [h, 0, 0],
                                                                                                 robot())
            except r4pin.UnreachableError:
                continue
            if not np.allclose(dq / (2 * h), jm[:, 0], rtol=1e-4, atol=1e-4 * np.max(np.abs(jm))):
                raise Garbage(f"Jm's x column {jm[:, 0]} != central difference {dq / (2 * h)}")


def _jacobians():
    good = st.builds(lambda x, e: r4pin.inverse_jacobian(x, robot()) * (1 + e),
                     st.tuples(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(-0.6, -0.5)).map(np.array),
                     st.floats(-1e-3, 1e-3))
    scaled = st.builds(lambda j, k: j * 10.0**k, good, st.integers(-300, 300))
    return st.one_of(good, scaled, vector(12, -5, 5).map(_as_matrix),
                     st.lists(good, min_size=0, max_size=3).map(lambda v: np.array(v).reshape(-1, 4, 3)),
                     vector(3, -1, 1))


def _as_matrix(a):
    """A (4, 3) matrix of a 12-vector; anything else as it is."""
    return np.reshape(a, (4, 3)) if isinstance(a, np.ndarray) and a.size == 12 else a


def _pinv_call(args):
    which, jm = args
    return r4pin.pseudo_inverse(jm) if which == "H" else r4pin.null_space(jm)


def _pinv_check(args, out):
    which, jm = args
    jm = np.asarray(jm, dtype=float)
    shape(out, jm.shape[:-2] + ((3, 4) if which == "H" else (4,)))
    finite(out)
    for j, o in zip(jm.reshape(-1, 4, 3), out.reshape((-1, 3, 4) if which == "H" else (-1, 4)), strict=True):
        s = np.max(np.abs(j))
        u = j / s
        cond = np.linalg.cond(u.T @ u)  # numpy's SVD: a second algorithm
        if which == "H":
            err = np.max(np.abs(o @ j - np.eye(3)))
            if not err <= 1e-13 * cond + 1e-12:  # backward-stable 3×3 solve: error ∝ eps·cond
                raise Garbage(f"H·Jm − I = {err:.3g} (cond {cond:.3g})")
        else:
            if not (abs(np.linalg.norm(o) - 1) < 1e-12 and np.max(np.abs(u.T @ o)) <= 1e-13 * cond + 1e-12
                    and o[0] >= 0):
                raise Garbage(f"n = {o} is not a unit vector of null(Jmᵀ) with n0 ≥ 0")


# ---------------------------------------------------------------------------------------------- models
def _model_args(models: tuple[str, ...], methods=("fd", "id", "terms", "mass")):
    one = st.tuples(st.sampled_from(models), st.sampled_from(methods), positions(batch=False),
                    vector(3, -3, 3, batch=False), vector(4, -150, 150, batch=False),
                    vector(3, -300, 300, batch=False))
    batches = st.tuples(st.sampled_from(models), st.sampled_from(methods), positions(), vector(3, -3, 3),
                        vector(4, -150, 150), vector(3, -300, 300))
    return mostly(one, batches)


def _model(name):
    return {"simplified": simplified, "closed-loop": closed_loop, "parallelogram": parallelogram}[name]()


def _model_call(args):
    name, method, x, xdot, tau, xddot = args
    m = _model(name)
    if method == "fd":
        return m.forward_dynamics(x, xdot, tau)
    if method == "id":
        return m.inverse_dynamics(x, xdot, xddot)
    if method == "terms":
        return m.task_space_terms(x, xdot)
    return m.mass_matrix(x)


def _model_check(args, out):
    name, method, x, xdot, tau, xddot = args
    m = _model(name)
    x = np.asarray(x, dtype=float)
    lead = x.shape[:-1]
    if method == "terms":
        for f, s in (("mass", (3, 3)), ("bias", (3,)), ("gravity", (3,)), ("jm", (4, 3))):
            shape(getattr(out, f), lead + s, f)
            finite(getattr(out, f), what=f)
        return
    shape(out, lead + {"fd": (3,), "id": (4,), "mass": (3, 3)}[method])
    finite(out)
    if method == "mass":
        if not np.all(np.linalg.eigvalsh(out) > 0):
            raise Garbage("the mass matrix is not positive definite")
        return
    if lead or name == "parallelogram":
        return
    # round trip through the other direction of the same equation M·ẍ + c + g = Jmᵀ·τ
    terms = m.task_space_terms(x, xdot)
    jt = terms.jm.T
    if method == "fd":
        lhs, rhs = terms.mass @ out + terms.bias + terms.gravity, jt @ np.asarray(tau, dtype=float)
    else:
        lhs, rhs = jt @ out, terms.mass @ np.asarray(xddot, dtype=float) + terms.bias + terms.gravity
    scale = np.max(np.abs(jt)) * np.max(np.abs(np.asarray(tau if method == "fd" else out, dtype=float))) + np.max(
        np.abs(terms.mass)) * np.max(np.abs(out if method == "fd" else np.asarray(xddot, dtype=float))) + np.max(
        np.abs(terms.bias + terms.gravity)) + 1.0
    if not np.max(np.abs(lhs - rhs)) <= 1e-7 * scale:  # KKT / 3×3 solves: relative error far below 1e-7
        raise Garbage(f"M·ẍ + c + g = {lhs} != Jmᵀ·τ = {rhs}")


# ---------------------------------------------------------------------------------------------- controllers
CONTROLLERS = ("dual-space", "cartesian-pid", "joint-pid", "computed-torque", "computed-torque-closed-loop")


@cache
def controller(name: str, copy: int):
    """Two instances of each built-in controller (the case and its twin), reset before use."""
    p = robot()
    make = {"dual-space": lambda: r4pin.DualSpace(p), "cartesian-pid": lambda: r4pin.CartesianPID(p),
            "joint-pid": lambda: r4pin.JointPID(p), "computed-torque": lambda: r4pin.ComputedTorque(simplified()),
            "computed-torque-closed-loop": lambda: r4pin.ComputedTorque(closed_loop())}
    return make[name]()


@cache
def q_home() -> np.ndarray:
    return r4pin.inverse_kinematics(robot().home, robot())


def _valid_step():
    small = st.floats(-0.02, 0.02)
    return st.builds(lambda k, dq, dx, v, a: ("valid", 1e-4 * k, q_home() + np.array(dq),
                                             TrajectorySample(np.array(robot().home) + np.array(dx), np.array(v),
                                                              np.array(a))),
                     st.integers(0, 100), st.tuples(small, small, small, small), st.tuples(small, small, small),
                     st.tuples(*[st.floats(-2, 2)] * 3), st.tuples(*[st.floats(-400, 400)] * 3))


def _bad_step():
    ref = st.one_of(st.builds(TrajectorySample, positions(batch=False), vector(3, -2, 2, batch=False),
                              vector(3, -400, 400, batch=False)),
                    st.tuples(positions(batch=False), vector(3, -2, 2), vector(3, -400, 400)), st.none(), st.integers())
    return st.tuples(st.just("any"), number(0, 1), vector(4, 0.3, 0.6, batch=False), ref)


def _controller_call(args):
    name, steps = args
    c, twin = controller(name, 0), controller(name, 1)
    c.reset()
    twin.reset()
    out = Steps()
    for _kind, t, q, ref in steps:
        before = c.state.copy()
        try:
            tau = c.compute(t, q, ref)
        except r4pin.R4Error as exc:
            if not np.array_equal(before, c.state, equal_nan=True):
                raise Garbage(f"{name}: the error {exc!r} left the controller's state changed") from exc
            out.append(exc)
            continue
        # the same inputs, as plain float arrays, to a twin that never saw the refused ones
        expected = twin.compute(float(t), np.asarray(q, dtype=float), TrajectorySample(
            *(np.asarray(getattr(ref, f) if hasattr(ref, f) else ref[i], dtype=float)
              for i, f in enumerate(TrajectorySample._fields))))
        if not np.array_equal(tau, expected):
            raise Garbage(f"{name}: Γ = {tau} differs from a twin's {expected} that saw the valid inputs only")
        out.append(tau)
    return out


def _controller_check(args, out):
    for r in out:
        if not isinstance(r, r4pin.R4Error):
            shape(r, (4,))
            finite(r, what="Γ")


# ---------------------------------------------------------------------------------------------- the list
def _warm_models():
    # every method the cases call, so that no first-use compilation falls inside an example's deadline
    for m in (simplified(), closed_loop()):
        m.forward_dynamics(robot().home, np.zeros(3), np.zeros(4))
        m.inverse_dynamics(robot().home, np.zeros(3), np.zeros(3))
        m.task_space_terms(robot().home, np.zeros(3))
        m.mass_matrix(robot().home)
    parallelogram().forward_dynamics(robot().home, np.zeros(3), np.zeros(4))


def _warm_controllers():
    ref = TrajectorySample(np.array(robot().home), np.zeros(3), np.zeros(3))
    for name in CONTROLLERS:
        for k in (0, 1):
            controller(name, k).compute(0.0, q_home(), ref)


def _warm_kinematics():
    p = robot()
    x = np.array(p.home)
    r4pin.forward_kinematics(r4pin.inverse_kinematics(x, p), p)
    r4pin.null_space(r4pin.inverse_jacobian(x, p))
    r4pin.pseudo_inverse(r4pin.inverse_jacobian(x, p))
    r4pin.inverse_jacobian_derivative_times_velocity(x, np.ones(3), p)
    r4pin.elbow_positions(q_home(), p)
    r4pin.workspace_status(x, p)


#: why a case runs fewer than 1000 examples in the test suite (the harness runs thousands of each)
_WHY = ("hypothesis's generation of several hostile arguments and the independent check: ~{ms} ms an example on a "
        "busy core, beyond the suite's time budget at 1000")

CASES = [
    Case("inverse_kinematics", st.tuples(positions()), lambda a: r4pin.inverse_kinematics(a[0], robot()), _ik_check,
         warm=_warm_kinematics),
    Case("solve_forward_kinematics", st.tuples(vector(4, -0.5, 1.5), st.one_of(st.none(), positions(batch=False)),
                                                 FK_OPTIONS), _fk_call, _fk_check, warm=_warm_kinematics),
    Case("inverse_jacobian, J̇m·ẋ", st.tuples(st.sampled_from(("jm", "jdot")), positions(), vector(3, -5, 5)),
         _jacobian_call, _jacobian_check, warm=_warm_kinematics),
    Case("pseudo_inverse, null_space", st.tuples(st.sampled_from(("H", "n")), _jacobians()), _pinv_call, _pinv_check,
         warm=_warm_kinematics),
    Case("elbow_positions, workspace_status", st.tuples(st.sampled_from(("elbows", "status")), vector(4, -3, 3),
                                                        positions()),
         lambda a: (r4pin.elbow_positions(a[1], robot()) if a[0] == "elbows" else
                    r4pin.workspace_status(a[2], robot())),
         lambda a, out: (finite(out), shape(out, np.shape(np.asarray(a[1] if a[0] == "elbows" else a[2], dtype=float))[
             :-1] + ((4, 3) if a[0] == "elbows" else ()))), warm=_warm_kinematics),
    Case("SimplifiedModel dynamics", _model_args(("simplified",)), _model_call, _model_check, examples=500,
         warm=_warm_models, why=_WHY.format(ms=11)),
    Case("ClosedLoopModel dynamics", _model_args(("closed-loop",)), _model_call, _model_check, examples=300,
         warm=_warm_models, why="constraintDynamics and the KKT round trip: ~1 ms a case"),
    Case("ParallelogramModel dynamics", _model_args(("parallelogram",), ("fd",)), _model_call, _model_check,
         examples=150,
         warm=_warm_models, why="proximal solve of 8 redundant closures: a few ms a case"),
    Case("controllers' compute", st.tuples(st.sampled_from(CONTROLLERS),
                                           st.lists(st.one_of(_valid_step(), _bad_step()), min_size=1, max_size=4)),
         _controller_call, _controller_check, examples=500, warm=_warm_controllers,
         why="up to 4 calls of compute and of a twin's, and the steps' generation: ~17 ms an example"),
]
