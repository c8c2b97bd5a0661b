"""Straightforward NumPy matching pursuit over the planners' discrete Gabor dictionaries.

The float64 reference for the tests and the NumPy side of the benchmarks: every atom of the
dictionary (same scales, positions and frequencies as planners/src/mp.cpp and mp2d.cpp) is
evaluated over the whole array and its energy (least squares on span{e cos, e sin}) computed
directly, every iteration; no windows, no FFT, no incremental updates.
"""
import math  # sqrt, pi

import numpy as np  # arrays

SQPI = math.sqrt(math.pi)


def gauss_pi(d, s):
    """exp(-pi d^2/s^2), 0 where sqrt(pi)|d|/s >= 4 (the modules' table end); 1 for s = inf."""
    if math.isinf(s):
        return np.ones_like(np.asarray(d, dtype=float))
    x = SQPI * np.abs(d) / s
    return np.where(x >= 4.0, 0.0, np.exp(-x * x))


def env1d(s, p, n, N):
    """The module's periodic envelope: min(1, G(d) + G(N - d)), d the wrapped distance."""
    if math.isinf(s):
        return np.ones(len(n))
    d = np.mod(np.abs(n - p), N)
    d = np.where(d > 0.5 * N, N - d, d)
    return np.minimum(1.0, gauss_pi(d, s) + gauss_pi(N - d, s))


def _lround(x):
    return int(math.floor(x + 0.5))


def dict1d(N, min_scale=0.5, hop=0.5, fold=2, bins=2.0, min_bins=1):
    """[(s, p, xi array)] of the 1-D dictionary (planners/src/mp.cpp, MpDictionary's defaults)."""
    out = []
    smax = max(min_scale, min(N / 4.0, 64.0))
    scales = []
    s = min_scale
    while s <= smax * (1 + 1e-9):
        scales.append(s)
        s *= 2
    scales.append(math.inf)
    for s in scales:
        if math.isinf(s) or not (4.0 * s / SQPI <= 0.5 * N):
            Lf = N // fold if (not math.isinf(s) and N % fold == 0 and N // fold >= 16) else N
        else:
            Lf = 1
            while Lf < bins * s or Lf < min_bins:
                Lf *= 2
            Lf = min(Lf, N)
        h = max(1, _lround(hop * s)) if not math.isinf(s) else N
        xi = np.arange(Lf // 2 + 1) / Lf
        for p in range(0, N, h):
            out.append((s, float(p), xi))
    return out


def _axis(s, extent, hop, bins_2d, min_bins_2d):
    if math.isinf(s):
        Lf = 1
        while Lf < extent:
            Lf *= 2
        if Lf < 16:
            Lf *= 2
        return [0.0], Lf
    Lf = 1
    while (Lf < bins_2d * s or Lf < min_bins_2d) and Lf < 256:
        Lf *= 2
    step = max(1, _lround(hop * s))
    return [float(p) for p in range(0, extent, step)], Lf


def dict2d(R, C, min_scale=0.5, hop=1.0, bins_2d=2.0, min_bins_2d=1):
    """[(s, px, py, kx array, ky array)] of the 2-D dictionary (planners/src/mp2d.cpp, MpDictionary's
    2-D defaults: positions hop * s apart, bins 1 / Lf, Lf the power of two >= bins_2d * s)."""
    out = []
    smax = max(min_scale, min(max(R, C) / 4.0, 8.0))
    scales = []
    s = min_scale
    while s <= smax * (1 + 1e-9):
        scales.append(s)
        s *= 2
    scales.append(math.inf)
    for s in scales:
        px, Lfx = _axis(s, C, hop, bins_2d, min_bins_2d)
        py, Lfy = _axis(s, R, hop, bins_2d, min_bins_2d)
        kx = np.arange(Lfx // 2 + 1) / Lfx
        ky = np.arange(Lfy) / Lfy
        ky = np.where(ky >= 0.5, ky - 1.0, ky)
        for y in py:
            for x in px:
                out.append((s, x, y, kx, ky))
    return out


def pair_energy(r, e, theta):
    """Energy, amplitude and phase of the best a e cos(2 pi (theta + phi)) for every row of theta."""
    c, sn = np.cos(2 * np.pi * theta), np.sin(2 * np.pi * theta)
    u, v = e * c, e * sn
    qu, qv = u @ r, v @ r
    uu, vv, uv = (u * u).sum(1), (v * v).sum(1), (u * v).sum(1)
    det = uu * vv - uv * uv
    ok = det > 1e-12 * (uu + vv) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        al = np.where(ok, (vv * qu - uv * qv) / det, np.where(uu >= vv, qu / np.where(uu > 0, uu, 1), 0.0))
        be = np.where(ok, (uu * qv - uv * qu) / det, np.where(uu >= vv, 0.0, qv / np.where(vv > 0, vv, 1)))
    return al * qu + be * qv, np.hypot(al, be), np.mod(np.arctan2(-be, al) / (2 * np.pi), 1.0)


def best1d(r, D):
    """The largest energy any atom of D removes from r, and that atom (a, s, p, xi, phi)."""
    N = len(r)
    n = np.arange(N)
    best = (0.0, None)
    for s, p, xi in D:
        E, a, phi = pair_energy(r, env1d(s, p, n, N)[None, :], np.outer(xi, n))
        j = int(np.argmax(E))
        if E[j] > best[0]:
            best = (E[j], (a[j], s, p, xi[j], phi[j]))
    return best


def _support(p, s, n):
    """Indices of an axis where the envelope gauss_pi(i - p, s) is nonzero (all for s = inf)."""
    i = np.arange(n)
    return i if math.isinf(s) else i[gauss_pi(i - p, s) > 0]


def best2d(r, R, C, D):
    """The largest energy any atom of D removes from r (each atom summed over its nonzero
    support, the rectangle of its envelope), and that atom (a, s, px, py, kx, ky, phi)."""
    best = (0.0, None)
    r2 = np.asarray(r, dtype=float).reshape(R, C)
    for s, px, py, kx, ky in D:
        xs, ys = _support(px, s, C), _support(py, s, R)
        Y, X = np.meshgrid(ys, xs, indexing="ij")
        y, x = Y.ravel(), X.ravel()
        e = gauss_pi(x - px, s) * gauss_pi(y - py, s)
        KX, KY = np.meshgrid(kx, ky)
        KX, KY = KX.ravel(), KY.ravel()
        step = max(1, (1 << 22) // len(x))  # frequencies at a time: bounded temporaries
        for j0 in range(0, len(KX), step):
            kxs, kys = KX[j0 : j0 + step], KY[j0 : j0 + step]
            E, a, phi = pair_energy(r2[y, x], e[None, :], np.outer(kxs, x) + np.outer(kys, y))
            j = int(np.argmax(E))
            if E[j] > best[0]:
                best = (E[j], (a[j], s, px, py, kxs[j], kys[j], phi[j]))
    return best


def mp1d(f, terms, dictionary=None):
    """Plain MP (matching step only); returns errors[0..terms] and the atoms."""
    f = np.asarray(f, dtype=float)
    N = len(f)
    D = dictionary if dictionary is not None else dict1d(N)
    n = np.arange(N)
    r = f.copy()
    nf = np.linalg.norm(f)
    errors, atoms = [1.0], []
    for _ in range(terms):
        best = (0.0, None)
        for s, p, xi in D:
            e = env1d(s, p, n, N)
            E, a, phi = pair_energy(r, e[None, :], np.outer(xi, n))
            j = int(np.argmax(E))
            if E[j] > best[0]:
                best = (E[j], (a[j], s, p, xi[j], phi[j]))
        if best[1] is None:
            break
        a, s, p, xi, phi = best[1]
        r = r - a * env1d(s, p, n, N) * np.cos(2 * np.pi * (xi * n + phi))
        atoms.append(best[1])
        errors.append(np.linalg.norm(r) / nf)
    return errors, atoms


def mp2d(f, R, C, terms, dictionary=None):
    f = np.asarray(f, dtype=float)
    D = dictionary if dictionary is not None else dict2d(R, C)
    y, x = np.divmod(np.arange(R * C), C)
    r = f.copy()
    nf = np.linalg.norm(f)
    errors, atoms = [1.0], []
    for _ in range(terms):
        best = (0.0, None)
        for s, px, py, kx, ky in D:
            e = gauss_pi(x - px, s) * gauss_pi(y - py, s)
            KX, KY = np.meshgrid(kx, ky)
            th = np.outer(KX.ravel(), x) + np.outer(KY.ravel(), y)
            E, a, phi = pair_energy(r, e[None, :], th)
            j = int(np.argmax(E))
            if E[j] > best[0]:
                best = (E[j], (a[j], s, px, py, KX.ravel()[j], KY.ravel()[j], phi[j]))
        if best[1] is None:
            break
        a, s, px, py, kx, ky, phi = best[1]
        r = r - a * gauss_pi(x - px, s) * gauss_pi(y - py, s) * np.cos(2 * np.pi * (kx * x + ky * y + phi))
        atoms.append(best[1])
        errors.append(np.linalg.norm(r) / nf)
    return errors, atoms
