"""Equations of motion of shank and foot+pedal with the thigh's motion prescribed.

Derived with sympy.physics.mechanics (Kane's method) and written out as Python source
(`model/skeleton_equations.py`, committed; `python -m pipelines.refit.skeleton_derivation`
writes it again from `symbolic_equations` after an edit of the derivation) whose functions build Pyomo expressions (or evaluate numbers) through `model.backend`:

    M(q) du/dt = f(q, u, tau, thigh motion, gravity, F_ext)

q = (q_k, q_a): knee flexion and ankle dorsiflexion (rad); u = dq/dt (rad/s); tau = (tau_k,
tau_a): generalised forces along them (N m: muscles plus the knee's ideal actuator). The thigh's
prescribed motion enters through its angular velocity w and angular acceleration alpha, the knee
centre's velocity v and the rate b = dv/dt as seen in the thigh, gravity g and the pedal's force
on the foot F (applied at the spindle centre), all as components along the thigh's axes, so the
equations hold for any 6-d.o.f. hip motion. Frames and signs are those of `model.leg`.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np

from model.leg import Leg, forward_kinematics, joint_axes

INPUTS = ("w", "alpha", "v", "b", "g", "F")  # each a 3-vector in thigh components


ARGS = ("q_k", "q_a", "u_k", "u_a", "tau_k", "tau_a", "w1", "w2", "w3", "alpha1", "alpha2",
        "alpha3", "v1", "v2", "v3", "b1", "b2", "b3", "g1", "g2", "g3", "F1", "F2", "F3")
PARAMS = ("ankle_x", "ankle_y", "ankle_z", "cs_x", "cs_y", "cs_z", "cf_x", "cf_y", "cf_z",
          "spindle_x", "spindle_y", "spindle_z", "m_s", "m_f", "Is_x", "Is_y", "Is_z",
          "If_x", "If_y", "If_z")
#: The derivation's result as Python source. Committed deliberately, so that no run needs sympy
#: (it costs 1.6 s per process); written only by `python -m pipelines.refit.skeleton_derivation`,
#: never by importing a module; `tests/test_skeleton_equations.py` checks that it equals the derivation.
GENERATED = Path(__file__).resolve().parent / "skeleton_equations.py"


@dataclass(frozen=True)
class SkeletonEquations:
    """M and f from (q_k, q_a, u_k, u_a, tau_k, tau_a, *inputs(18), *params), through sympy's
    common subexpressions x0, x1, ...: each of `subexpressions`, `mass_matrix_terms` (M row-major,
    4 entries) and `forcing_terms` (f, 2) is a function of the arguments and earlier
    subexpressions it names (`evaluate`), so one entry can be built alone (the model declares each
    subexpression at a node as a named Expression, by a rule: model.ocp.add_skeleton_dynamics).

    `terms(*args, sub=None)` returns both (M as 4 entries, f as 2); `sub(k, e)`, if given, is
    applied to the k-th common subexpression e (of `n_subexpressions`) and returns what later uses
    see."""

    subexpressions: tuple[Callable, ...]
    mass_matrix_terms: tuple[Callable, ...]
    forcing_terms: tuple[Callable, ...]
    params: tuple[str, ...] = PARAMS

    @property
    def n_subexpressions(self) -> int:
        return len(self.subexpressions)

    def terms(self, *args, sub=None):
        s = sub or (lambda k, e: e)
        names = dict(zip(ARGS + self.params, args))
        for k, fn in enumerate(self.subexpressions):
            names[f"x{k}"] = s(k, evaluate(fn, names.__getitem__))
        return ([evaluate(fn, names.__getitem__) for fn in self.mass_matrix_terms],
                [evaluate(fn, names.__getitem__) for fn in self.forcing_terms])

    def mass_matrix(self, *args):
        return self.terms(*args)[0]

    def forcing(self, *args):
        return self.terms(*args)[1]


def evaluate(fn: Callable, value: Callable[[str], object]):
    """`fn` (a generated term) of the values `value(name)` of the names it takes."""
    code = fn.__code__
    return fn(*(value(n) for n in code.co_varnames[:code.co_argcount]))


def param_values(leg: Leg) -> list[float]:
    """The leg's values for `SkeletonEquations.params`, in that order."""
    return [*leg.ankle, *leg.shank.com, *leg.foot.com, *leg.spindle, leg.shank.mass,
            leg.foot.mass, *leg.shank.inertia, *leg.foot.inertia]


def symbolic_equations():
    """Kane's method (sympy.physics.mechanics): (M, f) as sympy matrices in the symbols named by
    ARGS and PARAMS."""
    import sympy
    import sympy.physics.mechanics as mechanics
    qk, qa, uk, ua, tk, ta = mechanics.dynamicsymbols("q_k q_a u_k u_a tau_k tau_a")
    w, v, g, F = (mechanics.dynamicsymbols(f"{n}1:4") for n in ("w", "v", "g", "F"))
    N, T = mechanics.ReferenceFrame("N"), mechanics.ReferenceFrame("T")
    T.set_ang_vel(N, w[0] * T.x + w[1] * T.y + w[2] * T.z)
    S = T.orientnew("S", "Axis", [-qk, T.z])
    Fo = S.orientnew("F", "Axis", [qa, S.z])
    S.set_ang_vel(T, -uk * T.z)
    Fo.set_ang_vel(S, ua * S.z)
    ankle, cs, cf, spd = (sympy.symbols(f"{n}_x {n}_y {n}_z") for n in ("ankle", "cs", "cf", "spindle"))
    ms, mf = sympy.symbols("m_s m_f")
    Is, If = sympy.symbols("Is_x Is_y Is_z"), sympy.symbols("If_x If_y If_z")
    K = mechanics.Point("K")
    K.set_vel(N, v[0] * T.x + v[1] * T.y + v[2] * T.z)
    vec = lambda frame, c: c[0] * frame.x + c[1] * frame.y + c[2] * frame.z  # noqa: E731
    A = K.locatenew("A", vec(S, ankle))
    Cs = K.locatenew("Cs", vec(S, cs))
    Cf = A.locatenew("Cf", vec(Fo, cf))
    P = A.locatenew("P", vec(Fo, spd))
    for pt, base, frame in ((A, K, S), (Cs, K, S), (Cf, A, Fo), (P, A, Fo)):
        pt.v2pt_theory(base, N, frame)
    shank = mechanics.RigidBody("shank", Cs, S, ms, (mechanics.inertia(S, *Is), Cs))
    foot = mechanics.RigidBody("foot", Cf, Fo, mf, (mechanics.inertia(Fo, *If), Cf))
    gT, FT = vec(T, g), vec(T, F)
    loads = [(Cs, ms * gT), (Cf, mf * gT), (P, FT),
             (S, -tk * T.z), (Fo, ta * S.z), (S, -ta * S.z)]
    kane = mechanics.KanesMethod(N, q_ind=[qk, qa], u_ind=[uk, ua],
                          kd_eqs=[qk.diff() - uk, qa.diff() - ua])
    kane.kanes_equations([shank, foot], loads)
    M, f = kane.mass_matrix, kane.forcing
    # the prescribed functions and their rates become plain symbols
    al, bb = sympy.symbols("alpha1:4"), sympy.symbols("b1:4")
    plain = {x: sympy.Symbol(str(x.func)) for x in (qk, qa, uk, ua, tk, ta, *w, *v, *g, *F)}
    rates = {wi.diff(): a for wi, a in zip(w, al)} | {vi.diff(): b for vi, b in zip(v, bb)}
    return M.subs(rates).subs(plain), f.subs(rates).subs(plain)


def generated_source() -> str:
    """Python source of the equations from the symbolic result: sympy's common subexpressions
    x0, x1, ... in order, then M and f, each a lambda of the names it uses (in ARGS, PARAMS, x0,
    x1, ... order), its body as sympy prints it."""
    import sympy
    M, f = symbolic_equations()
    exprs = [M[i, j] for i in range(2) for j in range(2)] + [f[0], f[1]]
    replacements, reduced = sympy.cse(exprs, symbols=sympy.numbered_symbols("x"))
    order = {n: k for k, n in enumerate(ARGS + PARAMS + tuple(str(x) for x, _ in replacements))}

    def term(e) -> str:
        names = sorted((str(s) for s in e.free_symbols), key=order.__getitem__)
        return f"    lambda {', '.join(names)}: {sympy.sstr(e)},"

    lines = ['"""Generated from model/skeleton.py\'s derivation by `python -m pipelines.refit.skeleton_derivation`:',
             'do not edit."""',
             "from model.backend import cos, sin", "",
             "#: the common subexpressions x0, x1, ... in order",
             "SUBEXPRESSIONS = (", *(term(e) for _, e in replacements), ")",
             "#: M, row-major", "MASS_MATRIX = (", *(term(e) for e in reduced[:4]), ")",
             "FORCING = (", *(term(e) for e in reduced[4:]), ")"]
    return "\n".join(lines) + "\n"


@lru_cache(maxsize=None)
def derive() -> SkeletonEquations:
    """The equations from the committed generated module (model/skeleton_equations.py)."""
    try:
        import model.skeleton_equations as gen
    except ImportError as exc:
        raise ImportError(f"{GENERATED} is missing or broken ({exc}): write it with "
                          "`python -m pipelines.refit.skeleton_derivation`") from exc
    return SkeletonEquations(gen.SUBEXPRESSIONS, gen.MASS_MATRIX, gen.FORCING)


def thigh_inputs(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, leg: Leg,
                 force_on_foot: np.ndarray) -> np.ndarray:
    """The 18 prescribed inputs (w, alpha, v, b, g, F in thigh components) per frame (n, 18),
    from the hip's coordinates and rates (only the 6 hip columns of q, qd, qdd are used)."""
    from model.leg import GRAVITY
    poses = forward_kinematics(q, leg)
    axes = joint_axes(q, poses)
    w1 = axes[3][1] * qd[:, 3:4]
    w2 = w1 + axes[4][1] * qd[:, 4:5]
    omega = w2 + axes[5][1] * qd[:, 5:6]
    alpha = (axes[3][1] * qdd[:, 3:4] + axes[4][1] * qdd[:, 4:5] + np.cross(w1, axes[4][1]) * qd[:, 4:5]
             + axes[5][1] * qdd[:, 5:6] + np.cross(w2, axes[5][1]) * qd[:, 5:6])
    R = poses.R["thigh"]
    r_knee = np.einsum("nij,j->ni", R, leg.knee)
    v_knee = qd[:, :3] + np.cross(omega, r_knee)
    a_knee = qdd[:, :3] + np.cross(alpha, r_knee) + np.cross(omega, np.cross(omega, r_knee))
    to_T = lambda x: np.einsum("nji,nj->ni", R, x)  # noqa: E731 (R^T x)
    wT, vT = to_T(omega), to_T(v_knee)
    bT = to_T(a_knee) - np.cross(wT, vT)
    gT = to_T(np.broadcast_to(GRAVITY, omega.shape))
    return np.hstack([wT, to_T(alpha), vT, bT, gT, to_T(force_on_foot)])


def generalised_forces(q_free, u_free, udot_free, inputs, leg: Leg) -> np.ndarray:
    """tau (n, 2) that the equations need for this motion: M udot - f(tau = 0) (f is linear in
    tau with unit coefficients). For checking the equations against inverse dynamics."""
    eq = derive()
    p = param_values(leg)
    out = []
    for k in range(len(q_free)):
        args = [*q_free[k], *u_free[k], 0.0, 0.0, *inputs[k], *p]
        M = np.array(eq.mass_matrix(*args), dtype=float).reshape(2, 2)
        f0 = np.array(eq.forcing(*args), dtype=float)
        out.append(M @ udot_free[k] - f0)
    return np.array(out)


