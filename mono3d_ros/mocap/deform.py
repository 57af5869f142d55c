"""As-rigid-as-possible deformation (Sorkine & Alexa 2007) with cotangent weights, on scipy sparse solves.

Only a region moves: the ``free`` vertices are solved for; every other vertex keeps a given position (handles at
their targets, the rest of the mesh static).  The system is built on the sub-mesh of the faces touching free
vertices, so its size is the region's, and the free-free block of the cotangent Laplacian is factorised once per
(region, constraint set) and reused by every local/global iteration.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import factorized


def cotangent_weights(vertices: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    """Symmetric (N, N) matrix of w_ij = (cot a_ij + cot b_ij) / 2 over the edges (one angle on boundary edges)."""
    n = len(vertices)
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, o = faces[:, (k + 1) % 3], faces[:, (k + 2) % 3], faces[:, k]  # edge (i, j) opposite vertex o
        u, v = vertices[i] - vertices[o], vertices[j] - vertices[o]
        cot = np.einsum("ij,ij->i", u, v) / np.maximum(np.linalg.norm(np.cross(u, v), axis=1), 1e-12)
        rows += [i, j]
        cols += [j, i]
        vals += [0.5 * cot, 0.5 * cot]
    return sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()


def _det3(S: np.ndarray) -> np.ndarray:
    return (S[:, 0, 0] * (S[:, 1, 1] * S[:, 2, 2] - S[:, 1, 2] * S[:, 2, 1])
            - S[:, 0, 1] * (S[:, 1, 0] * S[:, 2, 2] - S[:, 1, 2] * S[:, 2, 0])
            + S[:, 0, 2] * (S[:, 1, 0] * S[:, 2, 1] - S[:, 1, 1] * S[:, 2, 0]))


def _best_rotations(cov: np.ndarray, max_iter: int = 60) -> np.ndarray:
    """Rotations R (N, 3, 3) maximising tr(R S) for covariances S (N, 3, 3): Kabsch's rotation (reflection fixed),
    found as Horn's quaternion, the top eigenvector of the symmetric 4x4 K(S), instead of N 3x3 SVDs (measured
    2.6 vs 4.0 ms for 2,400 vertices; same rotations to 1e-13).  The top eigenvalue is the largest root of
    det(K - l I) = l^4 - 2 |S|^2 l^2 - 8 det(S) l + det(K) (Theobald's QCP), by Newton's method from the upper
    bound sqrt(3) |S| (monotone: every root is real); the eigenvector is the largest column of (K - l' I)^-2 with
    l' just above it (negative definite, so always invertible; rank-2 covariances of flat rings are fine, only
    a degenerate top eigenvalue, where the rotation is not unique anyway, gives one of the optimal rotations)."""
    n = len(cov)
    (xx, xy, xz), (yx, yy, yz), (zx, zy, zz) = (cov[:, a].T for a in range(3))
    K = np.stack([xx + yy + zz, yz - zy, zx - xz, xy - yx,
                  yz - zy, xx - yy - zz, xy + yx, zx + xz,
                  zx - xz, xy + yx, yy - xx - zz, yz + zy,
                  xy - yx, zx + xz, yz + zy, zz - xx - yy], 1).reshape(n, 4, 4)
    F2 = np.einsum("nab,nab->n", cov, cov)
    c2, c1, c0 = -2.0 * F2, -8.0 * _det3(cov), np.linalg.det(K)
    lam = np.sqrt(3.0 * F2)
    for _ in range(max_iter):
        f = ((lam * lam + c2) * lam + c1) * lam + c0
        df = (4.0 * lam * lam + 2.0 * c2) * lam + c1
        step = np.divide(f, df, out=np.zeros(n), where=df > 0)
        lam -= step
        if np.all(np.abs(step) <= 1e-14 * lam):
            break
    X = np.linalg.inv(K - (lam + 1e-9 * np.sqrt(F2) + 1e-30)[:, None, None] * np.eye(4))
    X = X @ X
    q = X[np.arange(n), :, np.argmax(np.einsum("nij,nij->nj", X, X), axis=1)]
    w, x, y, z = (q / np.linalg.norm(q, axis=1, keepdims=True)).T
    return np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                     2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                     2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], 1).reshape(n, 3, 3)


class ArapRegion:
    """ARAP solver for one region: ``free`` (N,) bool vertices of a mesh (``vertices`` rest, ``faces``)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, free: np.ndarray) -> None:
        free = np.asarray(free, dtype=bool)
        sub_faces = faces[free[faces].any(1)]
        self.ids = np.unique(sub_faces)  # sub-mesh vertices: free ones and their constrained neighbours
        local = np.full(len(vertices), -1)
        local[self.ids] = np.arange(len(self.ids))
        self.faces = local[sub_faces]
        self.rest = np.asarray(vertices, np.float64)[self.ids]
        W = cotangent_weights(self.rest, self.faces)
        self.W = W.tocoo()
        L = (sp.diags(np.asarray(W.sum(1)).ravel()) - W).tocsr()
        self.free = free[self.ids]
        f, c = np.flatnonzero(self.free), np.flatnonzero(~self.free)
        self.f, self.c = f, c
        self.L_fc = L[f][:, c]
        self.solve_ff = factorized(L[f][:, f].tocsc()) if len(f) else None
        self._local_step_operators()

    def _local_step_operators(self) -> None:
        """Both halves of the local step as sparse products on the sub-mesh, built once per region (per-edge outer
        products and sums over the edges were most of an iteration's time besides the SVDs).  Over the directed
        edges e = (i, j) with weight w_e and rest vector r_e = rest_i - rest_j:
        covariance  S_i = sum_e w_e r_e (p_i - p_j)^T: S[:, a, :] = rows a n .. (a + 1) n of ``cov_op`` @ p;
        right side  b_i = sum_e w_e / 2 (R_i + R_j) r_e = sum_c h_ic R_i[:, c] + sum_e w_e / 2 R_j r_e, the second
        sum as ``rhs_op`` @ (R[:, :, c] stacked over c)."""
        n, (w, i, j) = len(self.rest), (self.W.data, self.W.row, self.W.col)
        wr = w[:, None] * (self.rest[i] - self.rest[j])  # (m, 3)
        a = np.repeat(np.arange(3), len(w))
        rows, cols, vals = a * n + np.tile(i, 3), np.tile(i, 3), wr.T.ravel()
        self.cov_op = sp.csr_matrix((np.r_[vals, -vals], (np.r_[rows, rows], np.r_[cols, np.tile(j, 3)])),
                                    shape=(3 * n, n))
        self.rhs_self = np.column_stack([np.bincount(i, 0.5 * wr[:, c], minlength=n) for c in range(3)])
        self.rhs_op = sp.csr_matrix((0.5 * vals, (np.tile(i, 3), a * n + np.tile(j, 3))), shape=(n, 3 * n))

    def solve(self, positions: np.ndarray, iterations: int = 10) -> np.ndarray:
        """Deformed copy of the full mesh ``positions`` (N, 3): the constrained vertices of the region are read
        from ``positions``; the free ones are solved for, starting from ``positions``."""
        out = np.array(positions, dtype=np.float64)
        if self.solve_ff is None:
            return out
        p, n = out[self.ids], len(self.rest)
        for _ in range(iterations):
            R = _best_rotations((self.cov_op @ p).reshape(3, n, 3).transpose(1, 0, 2))
            b = np.einsum("ic,iac->ia", self.rhs_self, R) + self.rhs_op @ R.transpose(2, 0, 1).reshape(3 * n, 3)
            b_f = b[self.f] - self.L_fc @ p[self.c]
            p[self.f] = np.column_stack([self.solve_ff(b_f[:, k]) for k in range(3)])
        out[self.ids] = p
        return out
