"""Newmark time integration with Newton-Raphson, condensed onto the nonlinear DOFs.

The system is  M ẍ + C ẋ + K x + P f_S(Pᵀx, Pᵀẋ, t) = F(t),  with M, C, K the
(sparse, constant) linear structure and f_S the forces of the few nonlinear
DOFs selected by P (mesh body nodes, bearing nodes). With Newmark's (β, γ) and
the predictors  x̃ = x_n + Δt v_n + (½ − β)Δt² a_n,  ṽ = v_n + (1 − γ)Δt a_n,
the unknown x = x_{n+1} gives a = (x − x̃)/(βΔt²), v = ṽ + γ/(βΔt)(x − x̃), and

    A x + P f_S = b,   A = M/(βΔt²) + γC/(βΔt) + K,
    b = F(t_{n+1}) + M x̃/(βΔt²) + C (γ x̃/(βΔt) − ṽ).

A is factorised once per time step size; with Z = A⁻¹P and Y = PᵀZ,
x = A⁻¹b − Z f_S, and Newton solves the s-dimensional problem
g(x_S) = x_S − PᵀA⁻¹b + Y f_S(x_S) = 0 with the Jacobian I + Y (J_x + γ/(βΔt) J_v)
(docs/architecture.md §7). A unilateral contact inside f_S is handled by evaluating the
forces and tangent of the current active set at every iterate (semi-smooth
Newton: the active set is updated at each iteration until it is stable).

The first iterate solves the step's equation with the forces linearised at the
previous step's solution (its force, tangent and factorised Newton matrix; no
force evaluation): it starts Newton ~100 times closer than the Newmark predictor
x̃_S, so that most steps converge on the second evaluation.

Reference: N. M. Newmark, "A method of computation for structural dynamics",
J. Eng. Mech. Div. ASCE 85 (1959); the average-acceleration rule β = 1/4,
γ = 1/2 is unconditionally stable and second-order accurate.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg.lapack import dgetrf as _getrf, dgetrs as _getrs

__all__ = ["CondensedNewmark", "NewtonFailure", "StepInfo"]

# f_S(x_S, v_S, t) -> (force (s,), J_x (s, s), J_v (s, s) or None), or
# (force, tangent) with tangent() -> (J_x, J_v): the tangents built only when
# Newton factorises (the solver's forces, tgear.dynamics.forces.SpeedForces)
NonlinearForce = Callable[[np.ndarray, np.ndarray, float], tuple]


def _lu_factor(a):
    """LU factors (LAPACK getrf) of a small dense matrix, called directly: the
    SciPy wrappers' own overhead is a sizeable share of a time step at these
    sizes. A singular matrix gives inf/NaN iterates, which Newton rejects."""
    lu, piv, _ = _getrf(a)
    return lu, piv


def _lu_solve(lu, b):
    """Solve with the factors of :func:`_lu_factor` (LAPACK getrs)."""
    x, _ = _getrs(lu[0], lu[1], b)
    return x


class NewtonFailure(RuntimeError):
    """Newton did not converge within a step; carries where and how badly."""

    def __init__(self, t, residual, worst, iterations):
        self.t, self.residual, self.worst, self.iterations = t, residual, worst, iterations
        super().__init__(f"Newton did not converge at t = {t:.6e} s after {iterations} "
                         f"iterations: residual {residual:.3e}, worst nonlinear DOF {worst}")


class StepInfo(NamedTuple):
    iterations: int   # force evaluations of the step
    residual: float


class _Linearisation(NamedTuple):
    """f_S about a step's solution: x (the state returned, a token for the next
    step), Y f_S there, and of the last factorised Newton iteration
    (J = J_x + c1 J_v) the LU factors of the Newton matrix and the products
    YJ = Y U D and YJv = Y U D_v with the reduced tangents (with a basis U: the
    Woodbury form; without one, Y J and Y J_v)."""

    x: np.ndarray | None
    yf: np.ndarray | None
    lu: tuple
    YJ: np.ndarray
    YJv: np.ndarray | None


class CondensedNewmark:
    """Newmark + Newton on ``M ẍ + C ẋ + K x + P f_S = F`` (see the module docstring).

    Parameters
    ----------
    M, C, K : sparse or dense (n, n)
    nl_dofs : int array (s,), the DOFs where f_S acts
    dt : time step (s)
    beta, gamma : Newmark parameters (average acceleration by default)
    tol : Newton converges when the increment of x_S is below ``tol`` times
        ``scale`` (a length, m) and the residual of g below the same bound.
    basis : (s, r) U or None. With a basis, f_S returns its tangents reduced,
        (f, D_x, D_v) — or (f, tangent) with tangent() -> (D_x, D_v), built only
        when Newton factorises — with J_x = U D_x Uᵀ and J_v = U D_v Uᵀ (r × r), and the
        Newton matrix is solved by Woodbury:
        (I + Y U D Uᵀ)⁻¹ = I − Y U D (I_r + G D)⁻¹ Uᵀ, G = Uᵀ Y U, one r × r LU
        instead of the s × s one (W. W. Hager, "Updating the inverse of a
        matrix", SIAM Review 31 (1989), eq. (1.1)). The mesh tangent has rank
        19 of 60 for the spur mesh (GearMesh.tangent_basis), so r = 27 for s = 68.
    """

    def __init__(self, M, C, K, nl_dofs, dt, *, beta=0.25, gamma=0.5, tol=1e-10,
                 scale=1e-6, max_iter=30, basis=None):
        n = M.shape[0]
        nnz = sum(X.nnz if sp.issparse(X) else np.count_nonzero(X) for X in (M, C, K))
        # modal damping makes C dense: then dense LU and matvecs beat the sparse ones
        self.dense = nnz > 0.1 * n * n
        conv = (lambda X: X.toarray() if sp.issparse(X) else np.asarray(X, float)) if self.dense \
            else sp.csc_matrix
        self.M, self.C, self.K = (conv(X) for X in (M, C, K))
        self.nl = np.asarray(nl_dofs, dtype=int)
        self.beta, self.gamma, self.tol, self.scale, self.max_iter = beta, gamma, tol, scale, max_iter
        self.dt = float(dt)
        self.n = self.M.shape[0]
        self._last = None  # the last step's _Linearisation (first iterate of the next)
        self.evaluations = 0   # force evaluations of the Newton iterations so far
        self.U = None if basis is None else np.asarray(basis, float)
        self._F_ref = None
        self._load_dofs = None
        self._factor(self.dt)

    def _factor(self, dt):
        b, g = self.beta, self.gamma
        self.c0, self.c1 = 1.0 / (b * dt * dt), g / (b * dt)
        A = self.c0 * self.M + self.c1 * self.C + self.K
        if self.dense:
            # A is dominated by M/(βΔt²) and well conditioned: its explicit inverse
            # turns the per-step solve into one matrix-vector product (several times
            # cheaper than the two triangular solves at n ≈ 400)
            Ainv = sla.inv(A, check_finite=False)
            self.solve = lambda b: Ainv @ b
            # x_lin = A⁻¹(F + M c0 x̃ + C (c1 x̃ − ṽ)) = P x̃ + Q ṽ + A⁻¹F with
            # P = A⁻¹(c0 M + c1 C), Q = −A⁻¹C: two n × n products a step instead of
            # three (M, C, A⁻¹); A⁻¹F from the reference load's A⁻¹F_ref plus the
            # columns where F differs from it (set_reference_load)
            self._Ainv = Ainv
            n = self.n
            self._PQ = np.empty((n, 2 * n))
            self._PQ[:, :n] = Ainv @ (self.c0 * self.M + self.c1 * self.C)
            self._PQ[:, n:] = -(Ainv @ self.C)
            self._xv = np.empty(2 * n)
            self._set_load_columns()
        else:
            self.solve = spla.splu(sp.csc_matrix(A)).solve
        P = np.zeros((self.n, len(self.nl)))
        P[self.nl, np.arange(len(self.nl))] = 1.0
        self.Z = self.solve(P) if len(self.nl) else P
        self.Y = self.Z[self.nl, :]
        if self.U is not None:
            self.YU = self.Y @ self.U
            self.G = self.U.T @ self.YU
            self._Ut = np.ascontiguousarray(self.U.T)
        # the Newton system's matrix is I + YJ (s × s), or I_r + GD with a basis
        self._eye = np.eye(len(self.nl) if self.U is None else self.U.shape[1])

    def set_reference_load(self, F_ref, dofs=None):
        """Declare the load that most of F(t) is (the constant loads; the imbalance
        then changes a few DOFs): the dense step computes A⁻¹F as A⁻¹F_ref plus
        the columns of A⁻¹ where F differs from F_ref. ``dofs``: the only DOFs
        where the caller's F(t) can differ from F_ref (their columns are kept);
        None: found at each step. Results equal the plain product to rounding."""
        self._F_ref = np.array(F_ref, float)
        self._load_dofs = None if dofs is None else np.asarray(dofs, int)
        if self.dense:
            self._set_load_columns()

    def _set_load_columns(self):
        if self._F_ref is None:
            self._AF_ref = None
            return
        self._AF_ref = self._Ainv @ self._F_ref
        if self._load_dofs is not None:
            self._A_load = np.ascontiguousarray(self._Ainv[:, self._load_dofs])
            self._F_ref_load = self._F_ref[self._load_dofs]

    def _x_lin(self, F_new, xt, vt):
        """x_lin = A⁻¹(F + M c0 x̃ + C (c1 x̃ − ṽ)), the step's linear solution."""
        if not self.dense:
            return self.solve(F_new + self.M @ (self.c0 * xt) + self.C @ (self.c1 * xt - vt))
        n, xv = self.n, self._xv
        xv[:n] = xt
        xv[n:] = vt
        x = self._PQ @ xv
        if self._AF_ref is None:
            return x + self._Ainv @ F_new
        if self._load_dofs is not None:
            x += self._AF_ref
            x += self._A_load @ (F_new[self._load_dofs] - self._F_ref_load)
            return x
        d = F_new - self._F_ref
        nz = np.flatnonzero(d)
        if len(nz) > 16:
            return x + self._Ainv @ F_new
        return x + self._AF_ref + self._Ainv[:, nz] @ d[nz]

    def initial_acceleration(self, x0, v0, F0, f_nl):
        """a_0 from the equation of motion at t = 0 (M must be invertible)."""
        rhs = F0 - self.C @ v0 - self.K @ x0
        if len(self.nl):
            rhs[self.nl] -= f_nl
        if self.dense:
            return np.linalg.solve(self.M, rhs)
        return spla.spsolve(sp.csc_matrix(self.M), rhs)

    def step(self, x, v, a, t_new, F_new, f_S: NonlinearForce | None):
        """One step to t_new; returns (x, v, a, StepInfo) or raises NewtonFailure.

        When x is the x this integrator returned last, Newton starts from the
        solution linearised at that step (:meth:`_predict`); otherwise (first
        step, another step size in between, a restarted state) from x̃_S."""
        dt, b, g = self.dt, self.beta, self.gamma
        xt = x + dt * v + (0.5 - b) * dt * dt * a
        vt = v + (1.0 - g) * dt * a
        x_lin = self._x_lin(F_new, xt, vt)
        if f_S is None or not len(self.nl):
            xn = x_lin
            it, res = 0, 0.0
        else:
            nl = self.nl
            xs_lin, xt_s, vt_s = x_lin[nl], xt[nl], vt[nl]
            last, self._last = self._last, None
            if last is not None and x is last.x:
                start = self._predict(last, xs_lin, xt_s, vt_s, x[nl], v[nl])
                try:
                    xs, fs, yf, it, res, lin = self._newton(xs_lin, xt_s, vt_s, t_new, f_S, start)
                except Exception:
                    # a prediction never fails a step that the Newmark start solves
                    xs, fs, yf, it, res, lin = self._newton(xs_lin, xt_s, vt_s, t_new, f_S, xt_s)
            else:
                xs, fs, yf, it, res, lin = self._newton(xs_lin, xt_s, vt_s, t_new, f_S, xt_s)
            xn = x_lin - self.Z @ fs
            xn[nl] = xs
            lin = lin or last
            if lin is not None:
                self._last = _Linearisation(xn, yf, lin.lu, lin.YJ, lin.YJv)
        an = self.c0 * (xn - xt)
        vn = vt + g * dt * an
        self.evaluations += it
        return xn, vn, an, StepInfo(it, res)

    def _predict(self, last, xs_lin, xt_s, vt_s, x_s, v_s):
        """The first Newton iterate: g = 0 with f_S linearised at the last solution
        (x_n, v_n, f_n):  f ≈ f_n + J_x (x − x_n) + J_v (v − v_n),  v = ṽ + c1 (x − x̃),
        i.e. (I + Y J) x = x_S,lin − Y f_n + Y J x_n − Y J_v (ṽ − c1 x̃ + c1 x_n − v_n),
        J = J_x + c1 J_v (the last factorised Newton tangent)."""
        r = xs_lin - last.yf
        r += self._apply(last.YJ, x_s)
        if last.YJv is not None:
            r -= self._apply(last.YJv, vt_s - v_s + self.c1 * (x_s - xt_s))
        return self._newton_solve(last, r)

    def _apply(self, yj, x):
        """Y J x from the product Y U D (r columns) or Y J (no basis)."""
        return yj @ x if self.U is None else yj @ (self._Ut @ x)

    def _newton_solve(self, lin, v):
        """(I + Y J)⁻¹ v with the factors of ``lin``: the LU of I + Y J, or with a
        basis Woodbury, v − Y U D (I_r + G D)⁻¹ Uᵀ v."""
        if self.U is None:
            return _lu_solve(lin.lu, v)
        return v - lin.YJ @ _lu_solve(lin.lu, self._Ut @ v)

    def _factorise(self, jx, jv):
        """The _Linearisation of the tangent (J_x, J_v), J = J_x + c1 J_v: the LU of
        I + Y J, or with a basis (J = U D Uᵀ) of I_r + G D (one r × r LU:
        Woodbury), and Y U D, Y U D_v (or Y J, Y J_v)."""
        jac = jx if jv is None else jx + self.c1 * jv
        Y = self.Y if self.U is None else self.YU
        lu = _lu_factor(self._eye + (self.Y if self.U is None else self.G) @ jac)
        return _Linearisation(None, None, lu, Y @ jac, None if jv is None else Y @ jv)

    def _newton(self, xs_lin, xt_s, vt_s, t, f_S, start):
        """Newton on g(x_S) = x_S − x_S,lin + Y f_S = 0 from ``start``; g is in
        metres, so the convergence bound is ``tol * scale`` on max |g| (the
        increment follows). Returns (x_S, f_S, Y f_S, evaluations, residual, the
        _Linearisation of the last factorised iteration or None)."""
        xs = start
        bound = self.tol * self.scale
        res = None
        best = (np.inf, None, None, None)
        lin = None
        for it in range(1, self.max_iter + 1):
            vs = vt_s + self.c1 * (xs - xt_s)
            fs, *tangent = f_S(xs, vs, t)
            yf = self.Y @ fs
            res = xs - xs_lin
            res += yf
            err = float(np.abs(res).max())
            if err < bound:
                return xs, fs, yf, it, err, lin
            if not np.isfinite(err):
                break
            if err < best[0]:
                best = (err, xs.copy(), fs.copy(), yf)
            lin = self._factorise(*(tangent[0]() if len(tangent) == 1 else tangent))
            xs = xs - self._newton_solve(lin, res)
        # A contact point sitting at Δ ≈ 0 can make the semi-smooth iteration cycle
        # between two active sets whose residuals are both tiny: accept the best
        # iterate when it is within 1e3 of the bound (1e-4 of the scale by default).
        if best[0] < 1e3 * bound:
            return best[1], best[2], best[3], self.max_iter, best[0], lin
        worst = -1
        if res is not None and np.any(np.isfinite(res)):
            worst = int(self.nl[int(np.nanargmax(np.abs(res)))])
        err = float(np.max(np.abs(res))) if res is not None else float("nan")
        raise NewtonFailure(t, err, worst, self.max_iter)
