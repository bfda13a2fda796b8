"""Batched fixed-step RK4 of the KV envelope equations (eq. kvx, kvy), compiled with numba.

    X'' = -kx(z) X + eps_x^2 / X^3 + K / (X + Y)            (eq. kvx, with kx = kappa = G/(B rho))
    Y'' = -ky(z) Y + eps_y^2 / Y^3 + K / (X + Y)            (eq. kvy, with ky = -kappa for quadrupoles)

The physics core (``integrate_envelopes``) takes generic arrays: a uniform grid ``z``, per-env element edges
``[q_start, q_end)`` with focusing ``kx``, ``ky`` (overlapping elements add, as in eq. G-map), emittances, K.
``solve_kv`` builds those from a ``Lattice`` and quad gradients (and per-quad shifts: the geometric drift).

Edges. kappa is piecewise constant with jumps at element edges that do not lie on the grid. Every RK4 step that
contains an edge is split at the edge(s) into sub-steps of constant kappa, so RK4 keeps 4th order (~1e-8 relative
error at N = 4000 on the nominal LEBT, below the float32 trajectory's 6e-8 rounding; sampling kappa at the stage
points would be first order: 15–67 % max relative envelope error at N = 4000).

Speed. Envs are integrated in chunks of ``CHUNK``; within a chunk the per-step loop runs over contiguous env
slots and LLVM vectorises it across envs (with the CPU's widest vector unit); chunks run on numba threads.
fastmath stays off, so NaN/inf propagate and are detected. The trajectory is env-major (``traj[b, c, i]``), so
storing each step's state directly scatters 4 floats per env over 4 rows (4 N floats apart per env), a large share
of a solve.
A chunk instead writes each step into a small buffer ``[point, c, slot]`` (contiguous across envs, vectorised)
and every ``TRAJ_BLOCK`` points copies it into ``traj``, 8 x 8 blocks transposed in registers; whole cache lines
of ``traj`` go out as streaming stores (no read of the line first, the main cost at batches beyond the cache).
Only data movement changes: the trajectory and diagnostics are bit-for-bit those of direct stores. A batch of
one env skips the chunk machinery (``_solve_one``, the same arithmetic).

Failure. RK4 on this problem fails without producing NaN, so each grid point of each env is checked; the first
failing grid point sets ``status`` and ``fail_z`` and the env stops being integrated. Precedence at one point:
NUMERICAL (non-finite, X <= 0 or Y <= 0) > UNDER_RESOLVED (a waist too tight for the step) > BEAM_LOST
(X or Y > r_max). ``traj`` holds the solution at grid points ``z < fail_z`` and NaN from ``fail_z`` on; the
diagnostics (means, exit) of a failed env are NaN. Other envs in the batch are unaffected.

Under-resolution criterion. Near a waist the emittance term dominates and the envelope varies on the length
``X^2 / eps`` (in a drift ``X^2 = X_w^2 + (eps/X_w)^2 (z - z_w)^2``). A grid point with ``X^2 <= c eps h``
(h = grid step, c = ``waist_resolution``) is flagged: the waist spans fewer than c steps. RK4's max relative
envelope error grows as ~c^-4 (scripts/kv_accuracy.py: ~1e-4 at c = 4, ~2e-5 at c = 6, ~3e-6 at c = 9; unstable
below c ~ 1). The default c = 6 puts the thresholds at X = 0.42 mm, Y = 0.46 mm on the LEBT grid (RK4 at this step
is under-resolved below X ~ 0.45 mm and unstable below ~0.15 mm); they scale as sqrt(h). c = 0 disables the check.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numba as nb
import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from esdrl.plants.lebt.lattice import Lattice, quad_focusing

DEFAULT_WAIST_RESOLUTION = 6.0
CHUNK = 128  # envs per chunk of the compiled loop (chosen by scripts/bench_kv.py over 64..512 and TRAJ_BLOCK 32..128)
TRAJ_BLOCK = 32  # grid points a chunk buffers before it copies them into traj (a multiple of 16)
BUFFER_MIN = 32  # chunks of fewer envs store into traj directly (below that the buffer gains nothing, bench_kv.py)

_JIT = dict(cache=True, error_model="numpy", fastmath=False, nogil=True)


class KVStatus(IntEnum):
    """Per-env outcome of a KV solve (precedence at one grid point: NUMERICAL > UNDER_RESOLVED > BEAM_LOST)."""

    OK = 0
    BEAM_LOST = 1  # X or Y > r_max
    UNDER_RESOLVED = 2  # X^2 <= c eps_x h or Y^2 <= c eps_y h: a waist tighter than the step resolves
    NUMERICAL = 3  # non-finite value, X <= 0 or Y <= 0
    NONFINITE_ACTION = 4  # set by the env, never by the solver: a NaN/inf action, the setting kept


@dataclass
class KVResult:
    """Output of a batched KV solve (B envs, N grid points).

    ``traj`` (B, 4, N) float32, rows X, Y, X', Y' (m, rad), or None when solved with ``store=False``;
    ``x_mean``, ``y_mean``, ``xp2_mean``, ``yp2_mean`` (B,) are grid means of X, Y, X'^2, Y'^2 over all N points
    (eq. avg); ``exit`` (B, 4) is (X, Y, X', Y') at z_max; ``status`` (B,) int8 ``KVStatus`` codes; ``fail_z`` (B,)
    the first failing grid point (NaN when OK). Diagnostics of failed envs are NaN.
    """

    traj: np.ndarray | None
    x_mean: np.ndarray
    y_mean: np.ndarray
    xp2_mean: np.ndarray
    yp2_mean: np.ndarray
    exit: np.ndarray
    status: np.ndarray
    fail_z: np.ndarray

    @classmethod
    def empty(cls, batch: int, n_points: int, store: bool = True) -> KVResult:
        """Uninitialised buffers, reusable as ``out`` for repeated solves of the same shape and ``store``."""
        traj = np.empty((batch, 4, n_points), dtype=np.float32) if store else None
        x_mean, y_mean, xp2_mean, yp2_mean, fail_z = np.empty((5, batch))
        return cls(traj, x_mean, y_mean, xp2_mean, yp2_mean, np.empty((batch, 4)), np.empty(batch, np.int8), fail_z)

    @property
    def ok(self) -> np.ndarray:
        """Boolean mask of envs that solved without failure."""
        return self.status == KVStatus.OK


# --------------------------------------------------------------------------------------------------- compiled core
_F32 = ir.FloatType()
_I64 = ir.IntType(64)
# the three shuffle stages of an 8 x 8 float transpose: interleave 32-bit, then 64-bit pairs, then 128-bit halves
_SHUFFLES = tuple(
    ir.Constant(ir.VectorType(ir.IntType(32), 8), m)
    for m in (
        [0, 8, 1, 9, 4, 12, 5, 13],
        [2, 10, 3, 11, 6, 14, 7, 15],
        [0, 1, 8, 9, 4, 5, 12, 13],
        [2, 3, 10, 11, 6, 7, 14, 15],
        [0, 1, 2, 3, 8, 9, 10, 11],
        [4, 5, 6, 7, 12, 13, 14, 15],
    )
)
_CONCAT = ir.Constant(ir.VectorType(ir.IntType(32), 16), list(range(16)))


def _transpose_codegen(n_t, nontemporal):
    """Codegen of ``dst[d_offs[k] + d_add + t] = src[s_off + t * s_stride + k]`` for k < 8, t < n_t (8 or 16):
    8-float rows loaded, transposed in registers 8 x 8 at a time (24 shuffles), stored as n_t-float vectors;
    with ``nontemporal`` the stores are streaming (no read of the destination line) and need 4 n_t-byte alignment.
    """
    vec8 = ir.VectorType(_F32, 8)
    vec_out = ir.VectorType(_F32, n_t)

    def codegen(context, builder, signature, args):
        src_v, s_off_v, s_stride_v, dst_v, d_offs_v, d_add_v = args
        sa = context.make_array(signature.args[0])(context, builder, src_v)
        da = context.make_array(signature.args[3])(context, builder, dst_v)
        oa = context.make_array(signature.args[4])(context, builder, d_offs_v)
        lo32, hi32, lo64, hi64, lo128, hi128 = _SHUFFLES
        cols = []  # cols[m][k]: points 8m..8m+7 of row k
        for m in range(n_t // 8):
            r = []
            for t in range(8 * m, 8 * m + 8):
                off = builder.add(s_off_v, builder.mul(s_stride_v, ir.Constant(_I64, t)))
                ptr = builder.gep(sa.data, [off], inbounds=True, source_etype=_F32)
                r.append(builder.load(builder.bitcast(ptr, vec8.as_pointer()), align=4, typ=vec8))
            a = []
            for k in range(0, 8, 2):
                a += [builder.shuffle_vector(r[k], r[k + 1], lo32), builder.shuffle_vector(r[k], r[k + 1], hi32)]
            b = []
            for i in (0, 4):
                b += [
                    builder.shuffle_vector(a[i], a[i + 2], lo64),
                    builder.shuffle_vector(a[i], a[i + 2], hi64),
                    builder.shuffle_vector(a[i + 1], a[i + 3], lo64),
                    builder.shuffle_vector(a[i + 1], a[i + 3], hi64),
                ]
            cols.append([builder.shuffle_vector(b[k % 4], b[k % 4 + 4], lo128 if k < 4 else hi128) for k in range(8)])
        nt = builder.module.add_metadata([ir.Constant(ir.IntType(32), 1)]) if nontemporal else None
        for k in range(8):
            v = cols[0][k] if n_t == 8 else builder.shuffle_vector(cols[0][k], cols[1][k], _CONCAT)
            o = builder.load(builder.gep(oa.data, [ir.Constant(_I64, k)], inbounds=True, source_etype=_I64), typ=_I64)
            ptr = builder.gep(da.data, [builder.add(o, d_add_v)], inbounds=True, source_etype=_F32)
            st = builder.store(v, builder.bitcast(ptr, vec_out.as_pointer()), align=4 * n_t if nontemporal else 4)
            if nontemporal:
                st.set_metadata("nontemporal", nt)
        return context.get_dummy_value()

    return codegen


@intrinsic
def _transpose8(typingctx, src, s_off, s_stride, dst, d_offs, d_add):
    """``dst[d_offs[k] + d_add + t] = src[s_off + t * s_stride + k]`` for t, k < 8: an 8 x 8 float32 block
    transposed in registers (8 vector loads, 24 shuffles, 8 vector stores). ``src``, ``dst`` 1-D C float32, ``d_offs``
    1-D C int64; no bounds checks (the caller keeps every index in range)."""
    return types.none(src, s_off, s_stride, dst, d_offs, d_add), _transpose_codegen(8, False)


@intrinsic
def _stream16(typingctx, src, s_off, s_stride, dst, d_offs, d_add):
    """``_transpose8`` for t < 16, each destination row written as one streaming 64-byte store: every
    ``dst[d_offs[k] + d_add]`` must be 64-byte aligned (a whole cache line, written without reading it first).
    Streaming stores are weakly ordered: ``_store_fence`` before the results are read elsewhere."""
    return types.none(src, s_off, s_stride, dst, d_offs, d_add), _transpose_codegen(16, True)


@intrinsic
def _store_fence(typingctx):
    """x86 ``sfence``: the streaming stores issued so far become visible before any later store."""

    def codegen(context, builder, signature, args):
        sfence = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), []), "llvm.x86.sse.sfence"
        )
        builder.call(sfence, [])
        return context.get_dummy_value()

    return types.none(), codegen


@nb.njit(inline="always", **_JIT)
def _accel(x, y, kx, ky, ex2, ey2, k):
    """Right-hand sides of eq. kvx, kvy."""
    sc = k / (x + y)
    return -kx * x + ex2 / (x * x * x) + sc, -ky * y + ey2 / (y * y * y) + sc


@nb.njit(inline="always", **_JIT)
def _rk4(x, y, p, q, kx, ky, ex2, ey2, k, h):
    """One classical RK4 step of length h with constant focusing (state X, Y, X', Y')."""
    a1, b1 = _accel(x, y, kx, ky, ex2, ey2, k)
    hh = 0.5 * h
    x2, y2, p2, q2 = x + hh * p, y + hh * q, p + hh * a1, q + hh * b1
    a2, b2 = _accel(x2, y2, kx, ky, ex2, ey2, k)
    x3, y3, p3, q3 = x + hh * p2, y + hh * q2, p + hh * a2, q + hh * b2
    a3, b3 = _accel(x3, y3, kx, ky, ex2, ey2, k)
    x4, y4, p4, q4 = x + h * p3, y + h * q3, p + h * a3, q + h * b3
    a4, b4 = _accel(x4, y4, kx, ky, ex2, ey2, k)
    s = h * (1.0 / 6.0)
    return (
        x + s * (p + 2.0 * (p2 + p3) + p4),
        y + s * (q + 2.0 * (q2 + q3) + q4),
        p + s * (a1 + 2.0 * (a2 + a3) + a4),
        q + s * (b1 + 2.0 * (b2 + b3) + b4),
    )


@nb.njit(**_JIT)
def _failure(x, y, p, q, thr_x, thr_y, r_max):
    """KVStatus code of one state (0 when valid); precedence NUMERICAL > UNDER_RESOLVED > BEAM_LOST."""
    if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(p) and np.isfinite(q)) or x <= 0.0 or y <= 0.0:
        return 3
    if x <= thr_x or y <= thr_y:
        return 2
    if x > r_max or y > r_max:
        return 1
    return 0


@nb.njit(**_JIT)
def _rejected_at_start(b, x, y, p, q, z0, thr_x, thr_y, r_max, store, traj, status, fail_z):
    """Whether env b's initial state (x, y, p, q) already fails; if so, its status and failure position (z0) are
    set and its trajectory (when stored) is NaN."""
    code = _failure(x, y, p, q, thr_x, thr_y, r_max)
    if code == 0:
        return False
    status[b] = code
    fail_z[b] = z0
    if store:
        traj[b, :, :] = np.nan
    return True


@nb.njit(**_JIT)
def _is_uniform(z, h, rtol):
    """Whether every step of z is h to within rtol * h."""
    for i in range(z.size - 1):
        if not abs(z[i + 1] - z[i] - h) <= rtol * h:
            return False
    return True


@nb.njit(**_JIT)
def _step_of(z, e):
    """Index s of the grid step with z[s] < e <= z[s+1] (-1 if e <= z[0]; >= N-1 if beyond the grid)."""
    return np.searchsorted(z, e) - 1


@nb.njit(**_JIT)
def _intervals(starts, ends, kxs, kys, edges, kx_after, ky_after):
    """Sorted element edges and the focusing on the interval after each edge (eq. G-map: overlaps add).

    A running sum over the sorted edges: exact for separated elements (+k then -k gives 0); where elements touch
    or overlap the sum may differ from the exact one by an ulp."""
    m = starts.size
    pos = np.concatenate((starts, ends))
    order = np.argsort(pos)
    kx = 0.0
    ky = 0.0
    for i in range(2 * m):
        o = order[i]
        edges[i] = pos[o]
        if o < m:
            kx += kxs[o]
            ky += kys[o]
        else:
            kx -= kxs[o - m]
            ky -= kys[o - m]
        kx_after[i] = kx
        ky_after[i] = ky


@nb.njit(**_JIT)
def _flush(traj, buf, env, n_live, p0, cnt, phase, d_offs):
    """Copy the buffered grid points p0..p0+cnt-1 of live slots 0..n_live-1 (``buf[t, c, j]``, point p0 + t) into
    ``traj[env[j], c, p0:p0 + cnt]``, 8 slots at a time: whole cache lines (16 points from a point ``phase``
    mod 16 on; ``phase`` < 0: none) by streaming stores, the rest by 8 x 8 transposes and element by element."""
    nn = buf.shape[2]
    n_pts = traj.shape[2]
    src = buf.reshape(buf.size)
    dst = traj.reshape(traj.size)
    j8 = n_live - n_live % 8
    t_line = (phase - p0) % 16 if phase >= 0 else cnt
    if t_line + 16 > cnt:
        t_line = cnt
    n_lines = (cnt - t_line) // 16
    for c in range(4):
        for j0 in range(0, j8, 8):
            for i in range(8):
                d_offs[i] = (env[j0 + i] * 4 + c) * n_pts + p0
            # points before the first whole line, the whole lines, the rest
            for part in range(2):
                t_from, t_to = (0, t_line) if part == 0 else (t_line + 16 * n_lines, cnt)
                t = t_from
                while t + 8 <= t_to:
                    _transpose8(src, t * 4 * nn + c * nn + j0, 4 * nn, dst, d_offs, t)
                    t += 8
                for j in range(j0, j0 + 8):
                    for u in range(t, t_to):
                        traj[env[j], c, p0 + u] = buf[u, c, j]
                if part == 0:
                    for m in range(n_lines):
                        t = t_line + 16 * m
                        _stream16(src, t * 4 * nn + c * nn + j0, 4 * nn, dst, d_offs, t)
        for j in range(j8, n_live):
            for t in range(cnt):
                traj[env[j], c, p0 + t] = buf[t, c, j]


@nb.njit(**_JIT)
def _solve_range(
    b0,
    b1,
    z,
    h,
    q_start,
    q_end,
    kx_q,
    ky_q,
    ex2,
    ey2,
    k,
    init,
    r_max,
    thr_x,
    thr_y,
    store,
    traj,
    sums,
    exit_,
    status,
    fail_z,
):
    """Integrate envs b0..b1-1. ``sums`` (B, 4) receives the grid means of X, Y, X'^2, Y'^2 (NaN if failed).

    Live envs occupy slots 0..n-1 of the chunk's state arrays; a failed env is swapped out with the last slot, so
    the per-step loop runs over contiguous slots without branches (vectorised across envs). A step containing
    edges is integrated in sub-steps: those up to the last interior edge here (scalar, rare), the last one in the
    common loop, with that env's step length ``H[j]`` shortened.
    """
    n = b1 - b0
    n_pts = z.size
    n_edges = 2 * q_start.shape[1]
    big = n_pts + 1
    X = np.empty(n)
    Y = np.empty(n)
    P = np.empty(n)
    Q = np.empty(n)
    KX = np.empty(n)
    KY = np.empty(n)
    KXP = np.empty(n)
    KYP = np.empty(n)
    H = np.full(n, h)
    SX = np.empty(n)
    SY = np.empty(n)
    SP = np.empty(n)
    SQ = np.empty(n)
    env = np.empty(n, np.int64)
    ptr = np.empty(n, np.int64)
    nxt = np.empty(n, np.int64)
    pend = np.zeros(n, np.bool_)
    edges = np.empty((n, n_edges))
    kx_after = np.empty((n, n_edges))
    ky_after = np.empty((n, n_edges))
    ev = np.empty(n, np.int64)
    kill = np.empty(n, np.int64)
    # trajectory buffer buf[t, c, j]: point p0 + t of slot j, flushed into traj every TRAJ_BLOCK points. Rows of
    # nn = 4 * odd >= n floats make a point's 4 rows an odd number of cache lines (no cache-set conflicts).
    buffered = store and n >= BUFFER_MIN
    # rows of traj start a cache line at points = phase mod 16 (all rows alike when N % 16 == 0; else no phase)
    line_off = np.int64(traj.ctypes.data % 64)
    phase = (64 - line_off) % 64 // 4 if line_off % 4 == 0 and n_pts % 16 == 0 else -1
    nn = 4 * (((n + 3) // 4) | 1)
    buf = np.empty((TRAJ_BLOCK if buffered else 0, 4, nn), np.float32)
    d_offs = np.empty(8, np.int64)
    p0 = 0

    n_live = 0
    for b in range(b0, b1):
        status[b] = 0
        fail_z[b] = np.nan
        x, y, p, q = init[b, 0], init[b, 1], init[b, 2], init[b, 3]
        if _rejected_at_start(b, x, y, p, q, z[0], thr_x, thr_y, r_max, store, traj, status, fail_z):
            continue
        j = n_live
        n_live += 1
        env[j] = b
        if buffered:
            buf[0, 0, j], buf[0, 1, j], buf[0, 2, j], buf[0, 3, j] = x, y, p, q
        elif store:
            traj[b, 0, 0], traj[b, 1, 0], traj[b, 2, 0], traj[b, 3, 0] = x, y, p, q
        X[j], Y[j], P[j], Q[j] = x, y, p, q
        SX[j], SY[j], SP[j], SQ[j] = x, y, p * p, q * q
        _intervals(q_start[b], q_end[b], kx_q[b], ky_q[b], edges[j], kx_after[j], ky_after[j])
        i = 0
        while i < n_edges and edges[j, i] <= z[0]:
            i += 1
        ptr[j] = i
        KX[j], KY[j] = (kx_after[j, i - 1], ky_after[j, i - 1]) if i > 0 else (0.0, 0.0)
        nxt[j] = _step_of(z, edges[j, i]) if i < n_edges else big
    chunk_next = big
    for j in range(n_live):
        chunk_next = min(chunk_next, nxt[j])

    for s in range(n_pts - 1):
        if n_live == 0:
            break
        za = z[s]
        zb = z[s + 1]
        # envs with edges in this step: sub-steps up to the last interior edge; the rest of the step below
        n_ev = 0
        if s == chunk_next:
            chunk_next = big
            for j in range(n_live):
                if nxt[j] == s:
                    ev[n_ev] = j
                    n_ev += 1
                    e = edges[j]
                    i = ptr[j]
                    x, y, p, q = X[j], Y[j], P[j], Q[j]
                    a = za
                    while i < n_edges and e[i] < zb:
                        if e[i] > a:
                            x, y, p, q = _rk4(x, y, p, q, KX[j], KY[j], ex2, ey2, k, e[i] - a)
                            a = e[i]
                        KX[j], KY[j] = kx_after[j, i], ky_after[j, i]
                        i += 1
                    X[j], Y[j], P[j], Q[j] = x, y, p, q
                    H[j] = zb - a
                    while i < n_edges and e[i] <= zb:
                        KXP[j], KYP[j] = kx_after[j, i], ky_after[j, i]
                        pend[j] = True
                        i += 1
                    ptr[j] = i
                    nxt[j] = _step_of(z, e[i]) if i < n_edges else big
                chunk_next = min(chunk_next, nxt[j])
        # the step (vectorised across envs): RK4, grid means, failure test
        n_bad = 0
        sb = s + 1 - p0
        for j in range(n_live):
            x, y, p, q = _rk4(X[j], Y[j], P[j], Q[j], KX[j], KY[j], ex2, ey2, k, H[j])
            X[j] = x
            Y[j] = y
            P[j] = p
            Q[j] = q
            SX[j] += x
            SY[j] += y
            SP[j] += p * p
            SQ[j] += q * q
            # the negation of _failure(...) != 0 (thr >= 0, so x > thr_x implies x > 0; NaN fails every test)
            n_bad += not (
                (x > thr_x) & (y > thr_y) & (x <= r_max) & (y <= r_max) & (np.abs(p) < np.inf) & (np.abs(q) < np.inf)
            )
        for m in range(n_ev):
            j = ev[m]
            H[j] = h
            if pend[j]:
                KX[j], KY[j] = KXP[j], KYP[j]
                pend[j] = False
        if buffered:
            for j in range(n_live):
                buf[sb, 0, j] = X[j]
                buf[sb, 1, j] = Y[j]
                buf[sb, 2, j] = P[j]
                buf[sb, 3, j] = Q[j]
            # a block ends when full, where lines align to TRAJ_BLOCK, before slots change, and at the end
            if sb == TRAJ_BLOCK - 1 or (s + 2 - phase) % TRAJ_BLOCK == 0 or n_bad != 0 or s == n_pts - 2:
                _flush(traj, buf, env, n_live, p0, sb + 1, phase, d_offs)
                p0 = s + 2
        elif store:
            for j in range(n_live):
                b = env[j]
                traj[b, 0, s + 1], traj[b, 1, s + 1], traj[b, 2, s + 1], traj[b, 3, s + 1] = X[j], Y[j], P[j], Q[j]
        if n_bad == 0:
            continue
        # retire failed envs (descending slots, so the slot swapped in is always live)
        n_kill = 0
        for j in range(n_live):
            if _failure(X[j], Y[j], P[j], Q[j], thr_x, thr_y, r_max) != 0:
                kill[n_kill] = j
                n_kill += 1
        for m in range(n_kill - 1, -1, -1):
            j = kill[m]
            b = env[j]
            status[b] = _failure(X[j], Y[j], P[j], Q[j], thr_x, thr_y, r_max)
            fail_z[b] = zb
            if store:
                if buffered:
                    _store_fence()
                traj[b, :, s + 1 :] = np.nan
            last = n_live - 1
            env[j], ptr[j], nxt[j] = env[last], ptr[last], nxt[last]
            X[j], Y[j], P[j], Q[j], KX[j], KY[j] = X[last], Y[last], P[last], Q[last], KX[last], KY[last]
            SX[j], SY[j], SP[j], SQ[j] = SX[last], SY[last], SP[last], SQ[last]
            edges[j, :] = edges[last, :]
            kx_after[j, :] = kx_after[last, :]
            ky_after[j, :] = ky_after[last, :]
            n_live = last

    if buffered:
        _store_fence()
    for b in range(b0, b1):
        sums[b, :] = np.nan
        exit_[b, :] = np.nan
    for j in range(n_live):
        b = env[j]
        sums[b, 0], sums[b, 1], sums[b, 2], sums[b, 3] = SX[j] / n_pts, SY[j] / n_pts, SP[j] / n_pts, SQ[j] / n_pts
        exit_[b, 0], exit_[b, 1], exit_[b, 2], exit_[b, 3] = X[j], Y[j], P[j], Q[j]


@nb.njit(**_JIT)
def _solve_one(
    b,
    z,
    h,
    q_start,
    q_end,
    kx_q,
    ky_q,
    ex2,
    ey2,
    k,
    init,
    r_max,
    thr_x,
    thr_y,
    store,
    traj,
    sums,
    exit_,
    status,
    fail_z,
):
    """Integrate env b alone: ``_solve_range`` for one env (the same arithmetic, so the same bits) without the
    chunk machinery, the state in registers; for small batches, where nothing vectorises across envs."""
    n_pts = z.size
    n_edges = 2 * q_start.shape[1]
    status[b] = 0
    fail_z[b] = np.nan
    sums[b, :] = np.nan
    exit_[b, :] = np.nan
    x, y, p, q = init[b, 0], init[b, 1], init[b, 2], init[b, 3]
    if _rejected_at_start(b, x, y, p, q, z[0], thr_x, thr_y, r_max, store, traj, status, fail_z):
        return
    if store:
        traj[b, 0, 0], traj[b, 1, 0], traj[b, 2, 0], traj[b, 3, 0] = x, y, p, q
    sx, sy, sp, sq = x, y, p * p, q * q
    edges = np.empty(n_edges)
    kx_after = np.empty(n_edges)
    ky_after = np.empty(n_edges)
    _intervals(q_start[b], q_end[b], kx_q[b], ky_q[b], edges, kx_after, ky_after)
    i = 0
    while i < n_edges and edges[i] <= z[0]:
        i += 1
    kx, ky = (kx_after[i - 1], ky_after[i - 1]) if i > 0 else (0.0, 0.0)
    nxt = _step_of(z, edges[i]) if i < n_edges else n_pts + 1
    for s in range(n_pts - 1):
        zb = z[s + 1]
        if s == nxt:
            # edges in this step: sub-steps up to the last interior edge, then the rest of the step
            a = z[s]
            while i < n_edges and edges[i] < zb:
                if edges[i] > a:
                    x, y, p, q = _rk4(x, y, p, q, kx, ky, ex2, ey2, k, edges[i] - a)
                    a = edges[i]
                kx, ky = kx_after[i], ky_after[i]
                i += 1
            kx_next, ky_next = kx, ky
            while i < n_edges and edges[i] <= zb:
                kx_next, ky_next = kx_after[i], ky_after[i]
                i += 1
            nxt = _step_of(z, edges[i]) if i < n_edges else n_pts + 1
            x, y, p, q = _rk4(x, y, p, q, kx, ky, ex2, ey2, k, zb - a)
            kx, ky = kx_next, ky_next
        else:
            x, y, p, q = _rk4(x, y, p, q, kx, ky, ex2, ey2, k, h)
        sx += x
        sy += y
        sp += p * p
        sq += q * q
        if store:
            traj[b, 0, s + 1], traj[b, 1, s + 1], traj[b, 2, s + 1], traj[b, 3, s + 1] = x, y, p, q
        code = _failure(x, y, p, q, thr_x, thr_y, r_max)
        if code != 0:
            status[b] = code
            fail_z[b] = zb
            if store:
                traj[b, :, s + 1 :] = np.nan
            return
    sums[b, 0], sums[b, 1], sums[b, 2], sums[b, 3] = sx / n_pts, sy / n_pts, sp / n_pts, sq / n_pts
    exit_[b, 0], exit_[b, 1], exit_[b, 2], exit_[b, 3] = x, y, p, q


@nb.njit(parallel=True, **_JIT)
def _solve_chunks(
    n_chunks,
    z,
    h,
    q_start,
    q_end,
    kx_q,
    ky_q,
    ex2,
    ey2,
    k,
    init,
    r_max,
    thr_x,
    thr_y,
    store,
    traj,
    sums,
    exit_,
    status,
    fail_z,
):
    """``_solve_range`` over ``n_chunks`` equal chunks of the batch, in parallel (numba threads)."""
    n_env = init.shape[0]
    for c in nb.prange(n_chunks):
        _solve_range(
            c * n_env // n_chunks,
            (c + 1) * n_env // n_chunks,
            z,
            h,
            q_start,
            q_end,
            kx_q,
            ky_q,
            ex2,
            ey2,
            k,
            init,
            r_max,
            thr_x,
            thr_y,
            store,
            traj,
            sums,
            exit_,
            status,
            fail_z,
        )


# ------------------------------------------------------------------------------------------------------ Python API
def _check_out(out: KVResult, batch: int, n_points: int, store: bool) -> None:
    traj_ok = (
        (
            out.traj is not None
            and out.traj.shape == (batch, 4, n_points)
            and out.traj.dtype == np.float32
            and out.traj.flags.c_contiguous
        )
        if store
        else out.traj is None
    )
    if not traj_ok or out.status.shape != (batch,) or out.exit.shape != (batch, 4):
        raise ValueError(
            f"out: buffers must match batch {batch}, {n_points} points and store={store}; "
            "make them with KVResult.empty(batch, n_points, store)"
        )


def integrate_envelopes(
    z,
    q_start,
    q_end,
    kx,
    ky,
    eps_x,
    eps_y,
    K,
    init,
    r_max,
    *,
    waist_resolution=DEFAULT_WAIST_RESOLUTION,
    out=None,
    store=True,
    parallel=None,
) -> KVResult:
    """Solve eq. kvx, kvy for B envs on the grid ``z`` (N,) with fixed-step RK4, edges handled exactly.

    Element ``i`` of env ``b`` covers ``[q_start[b, i], q_end[b, i])`` and adds ``kx[b, i]``, ``ky[b, i]`` to the
    focusing of X and Y (all (B, M) float64; elements may overlap or reach outside the grid). ``init`` (B, 4) is
    (X, Y, X', Y') at ``z[0]``. ``waist_resolution`` is c of the under-resolution check (module docstring; 0 turns
    it off). ``out`` is an optional ``KVResult.empty(B, N, store)`` to fill in place. ``store=False`` skips the
    trajectory (``traj`` None), which is faster. ``parallel`` None uses numba threads when the batch has more than
    one chunk of ``CHUNK`` envs.
    """
    z = np.ascontiguousarray(z, dtype=np.float64)
    if z.ndim != 1 or z.size < 2:
        raise ValueError("z: must be a 1-D grid of at least 2 points")
    h = (z[-1] - z[0]) / (z.size - 1)
    if not (h > 0 and _is_uniform(z, h, 1e-9)):
        raise ValueError("z: must be uniform and increasing (e.g. np.linspace(0, z_max, n_points))")
    arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (q_start, q_end, kx, ky)]
    init = np.ascontiguousarray(init, dtype=np.float64)
    if init.ndim != 2 or init.shape[1] != 4:
        raise ValueError(f"init: must have shape (B, 4) [X, Y, X', Y'], got {init.shape}")
    batch = init.shape[0]
    for name, a in zip(("q_start", "q_end", "kx", "ky"), arrays):
        if a.ndim != 2 or a.shape[0] != batch or a.shape[1] != arrays[0].shape[1]:
            raise ValueError(f"{name}: must have shape (B, M) = ({batch}, {arrays[0].shape[1]}), got {a.shape}")
    if not (np.isfinite(waist_resolution) and waist_resolution >= 0.0):
        raise ValueError(f"waist_resolution: must be finite and >= 0, got {waist_resolution}")
    out = KVResult.empty(batch, z.size, store) if out is None else out
    _check_out(out, batch, z.size, store)
    traj = out.traj if store else np.empty((1, 4, 1), np.float32)
    sums = np.empty((batch, 4))
    n_chunks = max(1, -(-batch // CHUNK))
    parallel = n_chunks > 1 if parallel is None else parallel
    thr_x, thr_y = (np.sqrt(waist_resolution * eps * h) for eps in (eps_x, eps_y))
    args = (
        z,
        h,
        *arrays,
        float(eps_x) ** 2,
        float(eps_y) ** 2,
        float(K),
        init,
        float(r_max),
        thr_x,
        thr_y,
        store,
        traj,
        sums,
        out.exit,
        out.status,
        out.fail_z,
    )
    if batch == 1 and not parallel:
        _solve_one(0, *args)
    elif parallel:
        _solve_chunks(n_chunks, *args)
    else:
        for c in range(n_chunks):
            _solve_range(c * batch // n_chunks, (c + 1) * batch // n_chunks, *args)
    out.x_mean[:], out.y_mean[:], out.xp2_mean[:], out.yp2_mean[:] = sums.T
    return out


def solve_kv(
    lattice: Lattice,
    gradients,
    init=None,
    quad_shift=None,
    *,
    out: KVResult | None = None,
    store: bool = True,
    waist_resolution: float = DEFAULT_WAIST_RESOLUTION,
    parallel: bool | None = None,
) -> KVResult:
    """Solve the LEBT KV equations (eq. kvx, kvy with the G-map) for B settings.

    ``gradients`` (B, 22) or (22,): quad gradient magnitudes in T/m (polarity from the lattice's sigma).
    ``init`` (B, 4) or (4,): (X, Y, X', Y') at z = 0 in m and rad; default the lattice's nominal.
    ``quad_shift`` (B, 22) or (22,): longitudinal shift of each quad's start in m (geometric drift); default 0.
    Other arguments as in ``integrate_envelopes``.
    """
    q_start, q_end, kx, ky = quad_focusing(lattice, gradients, quad_shift)
    batch = q_start.shape[0]
    init = lattice.init_nominal if init is None else init
    init = np.asarray(init, dtype=np.float64)
    if init.ndim == 1:
        init = np.broadcast_to(init, (batch, init.shape[0]))
    if init.shape != (batch, 4):
        raise ValueError(f"init: must have shape ({batch}, 4) or (4,) [X, Y, X', Y'], got {init.shape}")
    return integrate_envelopes(
        lattice.z,
        q_start,
        q_end,
        kx,
        ky,
        lattice.eps_x,
        lattice.eps_y,
        lattice.K,
        init,
        lattice.r_max,
        waist_resolution=waist_resolution,
        out=out,
        store=store,
        parallel=parallel,
    )
