"""Small dense linear algebra on lists of floats (the FMUs import no numpy)."""
from __future__ import annotations

Matrix = list[list[float]]


def matvec(a: Matrix, x: list[float]) -> list[float]:
    return [sum(aij * xj for aij, xj in zip(row, x)) for row in a]


def transpose(a: Matrix) -> Matrix:
    return [list(col) for col in zip(*a)]


def inverse(a: Matrix) -> Matrix:
    """Gauss-Jordan inverse with partial pivoting; raises ValueError when singular."""
    n = len(a)
    m = [list(map(float, row)) + [1.0 if i == j else 0.0 for j in range(n)] for i, row in enumerate(a)]
    for col in range(n):
        pivot = max(range(col, n), key=lambda r: abs(m[r][col]))
        if abs(m[pivot][col]) < 1e-12:
            raise ValueError("matrix is singular")
        m[col], m[pivot] = m[pivot], m[col]
        inv_p = 1.0 / m[col][col]
        m[col] = [v * inv_p for v in m[col]]
        for r in range(n):
            if r != col and m[r][col] != 0.0:
                f = m[r][col]
                m[r] = [vr - f * vc for vr, vc in zip(m[r], m[col])]
    return [row[n:] for row in m]


# --- what the OFC pilot's gains need, computed once when a model is built -------------------------
# Plain Python on purpose: the FMUs carry no numpy/scipy (README, "Hosts that are not Python
# programs"), and the matrices are small (at most 10 x 10 for a Van Loan block). tests/test_ofc_pilot.py
# checks every function here against scipy.


def zeros(n: int, m: int) -> Matrix:
    return [[0.0] * m for _ in range(n)]


def eye(n: int) -> Matrix:
    return [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]


def matmul(a: Matrix, b: Matrix) -> Matrix:
    bt = list(zip(*b))
    return [[sum(x * y for x, y in zip(row, col)) for col in bt] for row in a]


def madd(a: Matrix, b: Matrix, scale_b: float = 1.0) -> Matrix:
    return [[x + scale_b * y for x, y in zip(ra, rb)] for ra, rb in zip(a, b)]


def mscale(a: Matrix, s: float) -> Matrix:
    return [[s * x for x in row] for row in a]


def block(rows: list[list[Matrix]]) -> Matrix:
    """Assemble a block matrix from a grid of matrices (each row of blocks the same height)."""
    out: Matrix = []
    for brow in rows:
        for i in range(len(brow[0])):
            out.append([x for blk in brow for x in blk[i]])
    return out


def sub(a: Matrix, r0: int, r1: int, c0: int, c1: int) -> Matrix:
    return [row[c0:c1] for row in a[r0:r1]]


def solve(a: Matrix, b: Matrix) -> Matrix:
    """X with a X = b (Gauss-Jordan with partial pivoting)."""
    return matmul(inverse(a), b)


def _norm1(a: Matrix) -> float:
    return max(sum(abs(row[j]) for row in a) for j in range(len(a[0])))


def expm(a: Matrix) -> Matrix:
    """Matrix exponential: scaling and squaring with a degree-16 Taylor polynomial."""
    n = len(a)
    norm = _norm1(a)
    s = 0
    while norm > 0.25:
        norm *= 0.5
        s += 1
    a_s = mscale(a, 0.5 ** s)
    result, term = eye(n), eye(n)
    for k in range(1, 17):
        term = mscale(matmul(term, a_s), 1.0 / k)
        result = madd(result, term)
    for _ in range(s):
        result = matmul(result, result)
    return result


def c2d(a: Matrix, b: Matrix, dt: float) -> tuple[Matrix, Matrix]:
    """Zero-order-hold discretisation: (e^{A dt}, integral_0^dt e^{A s} ds B)."""
    n, m = len(a), len(b[0])
    big = block([[a, b], [zeros(m, n), zeros(m, m)]])
    e = expm(mscale(big, dt))
    return sub(e, 0, n, 0, n), sub(e, 0, n, n, n + m)


def van_loan(a: Matrix, w: Matrix, dt: float) -> Matrix:
    """Covariance over one step of dx = A x dt + dW with E[dW dW'] = W dt (Van Loan, 1978)."""
    n = len(a)
    big = block([[mscale(a, -1.0), w], [zeros(n, n), transpose(a)]])
    e = expm(mscale(big, dt))
    f22t = transpose(sub(e, n, 2 * n, n, 2 * n))
    q = matmul(f22t, sub(e, 0, n, n, 2 * n))
    return [[0.5 * (q[i][j] + q[j][i]) for j in range(n)] for i in range(n)]


def dare(a: Matrix, b: Matrix, q: Matrix, r: Matrix, n_cross: Matrix | None = None,
         tol: float = 1e-12, max_iter: int = 60) -> Matrix:
    """Stabilising solution X of X = A'XA - (A'XB + N)(R + B'XB)^-1(B'XA + N') + Q.

    Structure-preserving doubling (Chu, Fan, Lin 2005): quadratic convergence, a few
    dozen small products; the cross term N is removed by the usual change of input.
    """
    nx = len(a)
    if n_cross is not None:
        rinv_nt = solve(r, transpose(n_cross))
        a = madd(a, matmul(b, rinv_nt), -1.0)
        q = madd(q, matmul(n_cross, rinv_nt), -1.0)
    ak = a
    gk = matmul(matmul(b, inverse(r)), transpose(b))
    hk = q
    ident = eye(nx)
    for _ in range(max_iter):
        w = inverse(madd(ident, matmul(gk, hk)))
        a_w = matmul(ak, w)
        g_next = madd(gk, matmul(matmul(a_w, gk), transpose(ak)))
        h_next = madd(hk, matmul(matmul(transpose(ak), hk), matmul(w, ak)))
        ak = matmul(a_w, ak)
        change = max(abs(x - y) for rn, ro in zip(h_next, hk) for x, y in zip(rn, ro))
        scale = max(1.0, max(abs(x) for row in h_next for x in row))
        gk, hk = g_next, h_next
        if change <= tol * scale:
            break
    else:
        raise ValueError("the Riccati doubling did not converge (is the system stabilisable and detectable?)")
    return [[0.5 * (hk[i][j] + hk[j][i]) for j in range(nx)] for i in range(nx)]


def lqr_gain(a: Matrix, b: Matrix, q: Matrix, r: Matrix, n_cross: Matrix | None = None) -> Matrix:
    """Discrete LQR gain K (u = -K x) for cost sum x'Qx + u'Ru + 2 x'N u."""
    x = dare(a, b, q, r, n_cross)
    bt_x = matmul(transpose(b), x)
    rhs = matmul(bt_x, a)
    if n_cross is not None:
        rhs = madd(rhs, transpose(n_cross))
    return solve(madd(r, matmul(bt_x, b)), rhs)


def kalman_gain(a: Matrix, c: Matrix, q: Matrix, r: Matrix) -> tuple[Matrix, Matrix]:
    """Steady-state Kalman filter: gain L (x+ = x- + L (y - C x-)) and the prior covariance P."""
    p = dare(transpose(a), transpose(c), q, r)
    ct = transpose(c)
    s = madd(matmul(matmul(c, p), ct), r)
    return matmul(matmul(p, ct), inverse(s)), p
