"""3-D point distribution model (PDM) under weak perspective, learnt from 2-D annotations.

A shape is ``x_n = s * P R(rx, ry, rz) (X_n + Phi_n q) + t`` with ``P`` the orthographic
projection onto (x, y), ``R = Rz(rz) Ry(ry) Rx(rx)``, so the parameters are
``p = [s, rx, ry, rz, tx, ty, q_1 .. q_m]`` (scale in pixels per model unit, angles in radians,
translation in pixels, ``q`` in model units). Because ``Rz`` acts in the image plane,
``(s, rz, tx, ty)`` are exactly a 2-D similarity on top of the ``rz = 0`` projection; fitters
use this to work in a normalised reference frame.

Learning (non-rigid structure from motion in two steps): the 2-D training shapes are
Procrustes-aligned, a rank-3 factorisation (Tomasi & Kanade) with a metric upgrade gives the
rigid 3-D mean, rotated so that the average view is frontal with +z towards the camera (the
nose tip in front). Each shape's residual after its rigid fit is lifted to 3-D with the
minimum-norm back-projection ``R^T [r / s, 0]`` and the lifted residuals' principal components
(enough for ``variance`` of it) are the non-rigid modes.

The model is normalised so that the frontal projection of the mean has a landmark box whose
larger side is 1: ``s`` is then the face size in pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frogcli.errors import DataError

N_RIGID = 6

# Horizontal mirror of the 68-point iBUG markup: point i of a flipped face is point
# MIRROR_68[i] of the original.
MIRROR_68 = np.array(
    list(range(16, -1, -1))                      # jaw
    + list(range(26, 16, -1))                    # brows
    + [27, 28, 29, 30]                           # nose bridge
    + [35, 34, 33, 32, 31]                       # nostrils
    + [45, 44, 43, 42, 47, 46]                   # right eye <- left eye
    + [39, 38, 37, 36, 41, 40]                   # left eye <- right eye
    + [54, 53, 52, 51, 50, 49, 48]               # outer lip, top
    + [59, 58, 57, 56, 55]                       # outer lip, bottom
    + [64, 63, 62, 61, 60]                       # inner lip, top
    + [67, 66, 65],                              # inner lip, bottom
    dtype=np.int64,
)


def mirror_points(points: np.ndarray, width: int) -> np.ndarray:
    """Points of the horizontally flipped image, re-indexed so the markup stays iBUG.

    Parameters
    ----------
    points : (..., 68, 2) float
        (x, y) pixels, 0-based (one shape or a batch of them).
    width : int
        Image width in pixels (a pixel x maps to ``width - 1 - x``).
    """
    flipped = np.asarray(points, np.float64).copy()
    flipped[..., 0] = width - 1 - flipped[..., 0]
    return flipped[..., MIRROR_68, :]


def rotation_matrix(rx: float, ry: float, rz: float) -> np.ndarray:
    """``Rz(rz) @ Ry(ry) @ Rx(rx)`` (radians), (3, 3)."""
    return _rotations(rx, ry, rz)[0]


def _rotations(rx: float, ry: float, rz: float) -> tuple[np.ndarray, ...]:
    """R and its derivatives with respect to rx, ry, rz."""
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    dRx = np.array([[0, 0, 0], [0, -sx, -cx], [0, cx, -sx]])
    dRy = np.array([[-sy, 0, cy], [0, 0, 0], [-cy, 0, -sy]])
    dRz = np.array([[-sz, -cz, 0], [cz, -sz, 0], [0, 0, 0]])
    return Rz @ Ry @ Rx, Rz @ Ry @ dRx, Rz @ dRy @ Rx, dRz @ Ry @ Rx


def procrustes(source: np.ndarray, target: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares 2-D similarity taking ``source`` onto ``target``.

    Parameters
    ----------
    source, target : (N, 2) float
        Corresponding points.

    Returns
    -------
    scale : float
    rotation : (2, 2) float
        A proper rotation (no reflection).
    translation : (2,) float
        ``target ~ scale * source @ rotation.T + translation``.
    """
    src = np.asarray(source, np.float64)
    dst = np.asarray(target, np.float64)
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - mu_s, dst - mu_d
    u, sig, vt = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    rot = u @ np.diag([1.0, d]) @ vt
    denom = float(np.square(a).sum())
    scale = float((sig[0] + d * sig[1]) / denom) if denom > 0 else 1.0
    return scale, rot, mu_d - scale * mu_s @ rot.T


def generalised_procrustes(shapes: np.ndarray, n_iter: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Align shapes to their common mean by similarities.

    Parameters
    ----------
    shapes : (F, N, 2) float

    Returns
    -------
    aligned : (F, N, 2) float
        Each shape moved onto the mean.
    mean : (N, 2) float
        Centred, RMS radius 1.
    """
    shapes = np.asarray(shapes, np.float64)
    mean = shapes[0] - shapes[0].mean(axis=0)
    mean /= np.sqrt(np.square(mean).sum(axis=1).mean())
    aligned = shapes.copy()
    for _ in range(n_iter):
        for f, shape in enumerate(shapes):
            scale, rot, t = procrustes(shape, mean)
            aligned[f] = scale * shape @ rot.T + t
        new = aligned.mean(axis=0)
        new -= new.mean(axis=0)
        new /= np.sqrt(np.square(new).sum(axis=1).mean())
        _, rot, _ = procrustes(new, mean)  # keep the orientation of the previous mean
        new = new @ rot.T
        done = np.abs(new - mean).max() < 1e-9
        mean = new
        if done:
            break
    return aligned, mean


def rigid_factorisation(aligned: np.ndarray) -> np.ndarray:
    """Rigid 3-D shape from many 2-D views by rank-3 factorisation and metric upgrade.

    Parameters
    ----------
    aligned : (F, N, 2) float
        Views of one (nearly rigid) object, roughly aligned in the image plane.

    Returns
    -------
    (N, 3) float
        The shape, centred, rotated so that the average view looks along z with +x right,
        +y down; the sign of z is left to the caller.
    """
    F, N, _ = aligned.shape
    W = aligned - aligned.mean(axis=1, keepdims=True)
    W = W.transpose(0, 2, 1).reshape(2 * F, N)
    u, sig, vt = np.linalg.svd(W, full_matrices=False)
    M = u[:, :3] * np.sqrt(sig[:3])
    S = np.sqrt(sig[:3])[:, None] * vt[:3]

    def g(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.stack([a[:, 0] * b[:, 0], a[:, 0] * b[:, 1] + a[:, 1] * b[:, 0],
                         a[:, 0] * b[:, 2] + a[:, 2] * b[:, 0], a[:, 1] * b[:, 1],
                         a[:, 1] * b[:, 2] + a[:, 2] * b[:, 1], a[:, 2] * b[:, 2]], axis=1)

    a, b = M[0::2], M[1::2]
    rows = np.vstack([g(a, a) - g(b, b), g(a, b),
                      1e3 * (g(a, a) + g(b, b)).mean(axis=0, keepdims=True)])
    rhs = np.zeros(len(rows))
    rhs[-1] = 2e3
    ell = np.linalg.lstsq(rows, rhs, rcond=None)[0]
    L = np.array([[ell[0], ell[1], ell[2]], [ell[1], ell[3], ell[4]], [ell[2], ell[4], ell[5]]])
    evals, evecs = np.linalg.eigh(L)
    evals = np.maximum(evals, 1e-6 * evals.max())
    Q = evecs * np.sqrt(evals)
    M = M @ Q
    S = np.linalg.solve(Q, S)
    # the average camera: the mean of the per-view rows, made orthonormal
    mean_rows = np.stack([M[0::2].mean(axis=0), M[1::2].mean(axis=0)])
    uu, _, vv = np.linalg.svd(mean_rows, full_matrices=False)
    r12 = uu @ vv
    R0 = np.vstack([r12, np.cross(r12[0], r12[1])])
    shape = (R0 @ S).T
    return shape - shape.mean(axis=0)


@dataclass(frozen=True)
class PDM:
    """A 3-D point distribution model.

    Attributes
    ----------
    mean : (N, 3) float
        Mean shape in model units (frontal projection's landmark box: larger side 1).
    modes : (N, 3, m) float
        Non-rigid modes, orthonormal as 3N-vectors.
    eigenvalues : (m,) float
        Variance of each mode (model units squared).
    """

    mean: np.ndarray
    modes: np.ndarray
    eigenvalues: np.ndarray

    @property
    def n_points(self) -> int:
        return int(self.mean.shape[0])

    @property
    def n_modes(self) -> int:
        return int(self.modes.shape[2])

    @property
    def n_params(self) -> int:
        return N_RIGID + self.n_modes

    def shape3d(self, q: np.ndarray) -> np.ndarray:
        """The 3-D shape ``mean + modes @ q``, (N, 3); ``q`` may be shorter than ``m``."""
        q = np.asarray(q, np.float64)
        return self.mean + self.modes[:, :, : len(q)] @ q

    def project(self, p: np.ndarray) -> np.ndarray:
        """2-D shape of parameters ``p`` (length ``6 + k``, ``k <= m``), (N, 2) pixels."""
        p = np.asarray(p, np.float64)
        R = rotation_matrix(p[1], p[2], p[3])
        return p[0] * self.shape3d(p[N_RIGID:]) @ R[:2].T + p[4:6]

    def jacobian(self, p: np.ndarray) -> np.ndarray:
        """Derivative of ``project(p).ravel()`` (x0, y0, x1, ...) by ``p``, (2N, len(p))."""
        p = np.asarray(p, np.float64)
        R, dRx, dRy, dRz = _rotations(p[1], p[2], p[3])
        k = len(p) - N_RIGID
        Y = self.shape3d(p[N_RIGID:])
        J = np.zeros((self.n_points, 2, len(p)))
        J[:, :, 0] = Y @ R[:2].T
        J[:, :, 1] = p[0] * Y @ dRx[:2].T
        J[:, :, 2] = p[0] * Y @ dRy[:2].T
        J[:, :, 3] = p[0] * Y @ dRz[:2].T
        J[:, 0, 4] = 1.0
        J[:, 1, 5] = 1.0
        if k:
            J[:, :, N_RIGID:] = p[0] * np.einsum("ij,njk->nik", R[:2], self.modes[:, :, :k])
        return J.reshape(2 * self.n_points, len(p))

    def similarity_init(self, points: np.ndarray, yaw: float = 0.0, pitch: float = 0.0,
                        n_modes: int | None = None, symmetric: bool = False) -> np.ndarray:
        """Parameters placing the mean (at ``yaw``, ``pitch`` radians) onto ``points``
        by a 2-D similarity, ``q = 0``; length ``6 + n_modes`` (default all modes).
        ``symmetric``: place :meth:`symmetric_frontal` instead (the parameters then give the
        frame of that similarity, not the mean's pose; ``yaw`` and ``pitch`` must be 0)."""
        if symmetric and (yaw or pitch):
            raise ValueError("similarity_init: the symmetric template is frontal (yaw and "
                             "pitch 0)")
        k = self.n_modes if n_modes is None else n_modes
        base = np.zeros(N_RIGID + k)
        base[[0, 1, 2]] = 1.0, pitch, yaw
        template = self.symmetric_frontal() if symmetric else self.project(base)
        scale, rot, t = procrustes(template, points)
        base[0] = scale
        base[3] = np.arctan2(rot[1, 0], rot[0, 0])
        base[4:6] = t
        return base

    def symmetric_frontal(self) -> np.ndarray:
        """The frontal mean's projection at unit scale averaged with its mirror image
        (x to -x, left and right re-indexed): ``(N, 2)``, mirror-symmetric about x = 0.

        The mean itself is symmetric only up to the frame the factorisation leaves it in (in
        the shipped model its chin is 1.2 % of the face off the axis, and the similarities
        that place it on a validation face and on the face's mirror differ by 2.6 degrees of
        roll beyond the mirror). A similarity fitted from this template to a face's mirror is
        exactly the mirror of the one fitted to the face."""
        if self.n_points != len(MIRROR_68):
            raise DataError(f"a symmetric template needs the 68-point markup, this PDM has "
                            f"{self.n_points} points")
        front = self.project(np.r_[1.0, np.zeros(N_RIGID - 1)])
        mirrored = front[MIRROR_68] * np.array([-1.0, 1.0])
        return 0.5 * (front + mirrored)

    def fit(self, points: np.ndarray, n_modes: int | None = None, reg: float = 1e-3,
            n_iter: int = 30, yaw_starts: tuple[float, ...] = (0.0,)) -> np.ndarray:
        """Parameters whose projection best matches ``points`` (Gauss-Newton).

        Minimises ``|project(p) - points|^2 + reg * s^2 * sum(q_k^2 / eigenvalue_k)``.

        Parameters
        ----------
        points : (N, 2) float
            Target shape, pixels.
        n_modes : int, optional
            Non-rigid modes to use (default all).
        reg : float
            Weight of the shape prior (0 = none).
        n_iter : int
            Gauss-Newton iterations per start.
        yaw_starts : tuple of float
            Initial yaws (radians); the best end point wins.

        Returns
        -------
        (6 + n_modes,) float
        """
        pts = np.asarray(points, np.float64)
        if pts.shape != (self.n_points, 2) or not np.isfinite(pts).all():
            raise DataError(f"PDM.fit: expected ({self.n_points}, 2) finite points, "
                            f"got {pts.shape}")
        k = self.n_modes if n_modes is None else n_modes
        inv_var = np.concatenate([np.zeros(N_RIGID), 1.0 / self.eigenvalues[:k]])
        target = pts.ravel()
        best, best_cost = None, np.inf
        for yaw in yaw_starts:
            p = self.similarity_init(pts, yaw=yaw, n_modes=k)
            cost = np.inf
            for _ in range(n_iter):
                r = target - self.project(p).ravel()
                J = self.jacobian(p)
                prior = reg * p[0] ** 2 * inv_var
                cost = float(r @ r + (prior * p * p).sum())
                H = J.T @ J + np.diag(prior) + 1e-9 * np.eye(len(p))
                step = np.linalg.solve(H, J.T @ r - prior * p)
                p = p + step
                if np.abs(step[N_RIGID:]).max(initial=0.0) < 1e-7 and abs(step[4]) < 1e-6:
                    break
            r = target - self.project(p).ravel()
            cost = float(r @ r + (reg * p[0] ** 2 * inv_var * p * p).sum())
            if cost < best_cost:
                best, best_cost = p, cost
        assert best is not None
        return best

    @classmethod
    def build(cls, shapes: np.ndarray, variance: float = 0.95, max_modes: int = 40,
              yaw_starts: tuple[float, ...] = (-0.6, 0.0, 0.6)) -> PDM:
        """Learn the PDM from 2-D shapes.

        Parameters
        ----------
        shapes : (F, N, 2) float
            Training shapes in pixels (any position, scale and in-plane rotation).
        variance : float
            Share of the lifted residual variance the modes keep.
        max_modes : int
            Upper bound on the number of modes.
        yaw_starts : tuple of float
            Initial yaws (radians) of the rigid fits.

        Returns
        -------
        PDM
        """
        shapes = np.asarray(shapes, np.float64)
        if shapes.ndim != 3 or shapes.shape[0] < 4 or shapes.shape[2] != 2:
            raise DataError(f"PDM.build needs (F >= 4, N, 2) shapes, got {shapes.shape}")
        aligned, _ = generalised_procrustes(shapes)
        mean = rigid_factorisation(aligned)
        if 30 < mean.shape[0] and mean[30, 2] < mean[:, 2].mean():  # nose tip towards camera
            mean[:, 2] *= -1.0
        box = mean[:, :2].max(axis=0) - mean[:, :2].min(axis=0)
        mean = mean / box.max()
        rigid = cls(mean=mean, modes=np.zeros((mean.shape[0], 3, 0)), eigenvalues=np.zeros(0))
        lifted = np.empty((len(shapes), mean.size))
        for f, shape in enumerate(shapes):
            p = rigid.fit(shape, yaw_starts=yaw_starts, n_iter=15)
            R = rotation_matrix(p[1], p[2], p[3])
            resid = (shape - rigid.project(p)) / p[0]
            lifted[f] = (resid @ R[:2]).ravel()
        lifted -= lifted.mean(axis=0)
        cov = lifted.T @ lifted / len(lifted)
        evals, evecs = np.linalg.eigh(cov)
        order = np.argsort(evals)[::-1]
        evals, evecs = np.maximum(evals[order], 0.0), evecs[:, order]
        share = np.cumsum(evals) / max(evals.sum(), 1e-12)
        m = int(min(max_modes, np.searchsorted(share, variance) + 1, len(shapes) - 1))
        modes = evecs[:, :m].reshape(mean.shape[0], 3, m)
        # a deterministic sign for each mode
        signs = np.sign(modes.reshape(-1, m)[np.abs(modes.reshape(-1, m)).argmax(axis=0),
                                             np.arange(m)])
        return cls(mean=mean, modes=modes * signs, eigenvalues=evals[:m])

    def to_arrays(self, prefix: str = "pdm/") -> dict[str, np.ndarray]:
        """The model as named arrays (for an artefact)."""
        return {f"{prefix}mean": self.mean, f"{prefix}modes": self.modes,
                f"{prefix}eigenvalues": self.eigenvalues}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], prefix: str = "pdm/") -> PDM:
        """Inverse of :meth:`to_arrays`."""
        return cls(mean=np.asarray(arrays[f"{prefix}mean"], np.float64),
                   modes=np.asarray(arrays[f"{prefix}modes"], np.float64),
                   eigenvalues=np.asarray(arrays[f"{prefix}eigenvalues"], np.float64))
