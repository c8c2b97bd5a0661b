"""Independent float64 references for every shape and method: scipy for the DCTs, numpy for
sequential, the atoms' own formulas for MP/OMP/RBF, and a naive MP over the same dictionary."""
import json  # the tool's report
import math  # inf
import os  # PINARRAY_PLAN
import subprocess  # run pinarray-plan
import time  # waiting for LCM

import numpy as np  # references
import pytest  # parametrize
import scipy.fft  # the paper's DCT

import naive_mp  # planners/scripts/naive_mp.py

PLAN = os.environ.get("PINARRAY_PLAN", "pinarray-plan")
SHAPES = ["identity", "plane", "parabola", "checkers", "peak", "random"]
METHODS = ["sequential", "dct1d", "dct2d", "mp", "mp2d", "omp", "rbf"]


def run(*args, check=True):
    p = subprocess.run([PLAN, *args], capture_output=True, text=True, timeout=120)
    if check:
        assert p.returncode == 0, p.stderr
    return p


def report(shape, size, methods, *extra):
    p = run("--shape", shape, "--size", size, "--method", ",".join(methods), "--report", "json", *extra)
    return json.loads(p.stdout)


def num(v):
    return math.inf if v == "inf" else float(v)


def paper_shape(name, R, C):
    y, x = np.divmod(np.arange(R * C), C)
    z = {"identity": (x == y) * 1.0, "plane": x + 2.0 * y, "parabola": 2.0 * x**2 + 3.0 * y**2 - 3.0 * x * y,
         "checkers": ((x + y) % 2) * 1.0, "peak": ((x == 1) & (y == 2)) * 1.0}[name]
    return (z - z.min()) / (z.max() - z.min()) - 0.5


def curve(f, parts):
    """errors after each cumulative part."""
    nf = np.linalg.norm(f)
    acc = np.zeros_like(f)
    out = [1.0]
    for p in parts:
        acc = acc + p
        out.append(np.linalg.norm(f - acc) / nf)
    return np.array(out)


def atom(t, R, C):
    N = R * C
    n = np.arange(N)
    y, x = np.divmod(n, C)
    k = t["kind"]
    if k == "T_GABOR1D":
        s = num(t["s"])
        return t["a"] * naive_mp.env1d(s, t["p"], n, N) * np.cos(2 * np.pi * (t["xi"] * n + t["phi"]))
    if k == "T_GABOR2D":
        s = num(t["s"])
        return (t["a"] * naive_mp.gauss_pi(x - t["px"], s) * naive_mp.gauss_pi(y - t["py"], s)
                * np.cos(2 * np.pi * (t["kx"] * x + t["ky"] * y + t["phi"])))
    if k == "T_RBF":
        sg = num(t["sigma"])
        if math.isinf(sg):
            return t["a"] * np.ones(N)
        g = lambda d: np.where(np.abs(d) / sg >= 4, 0.0, np.exp(-(d / sg) ** 2))  # noqa: E731
        return t["a"] * g(x - t["dx"]) * g(y - t["dy"])
    raise AssertionError(k)


@pytest.mark.parametrize("size", ["4x4", "8x8"])
@pytest.mark.parametrize("shape", SHAPES)
def test_float_curves_match_independent_references(shape, size):
    R, C = map(int, size.split("x"))
    rep = report(shape, size, METHODS)
    f = np.array(rep["shape"]["target"])
    if shape != "random":
        np.testing.assert_allclose(f, paper_shape(shape, R, C), atol=1e-15)
    N = R * C
    n = np.arange(N)
    y, x = np.divmod(n, C)
    for name, m in rep["methods"].items():
        e = np.array(m["errors"])
        K = len(e) - 1
        assert e[0] == 1.0 and len(m["errors_quantized"]) == K + 1
        if name == "sequential":
            order = np.argsort(-np.abs(f), kind="stable")
            parts = []
            for i in order[:K]:
                p = np.zeros(N)
                p[i] = f[i]
                parts.append(p)
            ref = curve(f, parts)
        elif name == "dct1d":
            a = scipy.fft.dct(f, type=2) / (2 * N)
            order = [i for i in np.argsort(-np.abs(a), kind="stable") if abs(a[i]) > 1e-12 * np.abs(a).max()]
            w = np.where(np.arange(N) > 0, 2.0, 1.0)
            ref = curve(f, [w[t] * a[t] * np.cos(np.pi * t * (2 * n + 1) / (2 * N)) for t in order[:K]])
            got = [(int(t["t"]), t["a"]) for t in m["float_terms"]]
            assert [g[0] for g in got] == list(order[:K])
            np.testing.assert_allclose([g[1] for g in got], a[order[:K]], atol=1e-12)
        elif name == "dct2d":
            a = (scipy.fft.dctn(f.reshape(R, C), type=2) / (4 * N)).ravel()  # index v*C + u
            order = [i for i in np.argsort(-np.abs(a), kind="stable") if abs(a[i]) > 1e-12 * np.abs(a).max()]
            parts = []
            for i in order[:K]:
                v, u = divmod(int(i), C)
                w = (2.0 if u else 1.0) * (2.0 if v else 1.0)
                parts.append(w * a[i] * np.cos(np.pi * u * (2 * x + 1) / (2 * C)) * np.cos(np.pi * v * (2 * y + 1) / (2 * R)))
            ref = curve(f, parts)
        else:
            # MP, MP2D, OMP, RBF: rebuild the float64 approximation from the reported atoms with
            # this file's own formulas.
            ref = curve(f, [atom(t, R, C) for t in m["float_terms"][:K]])
        # The curve is as long as the displayed one; the float run may have stopped earlier.
        ref = np.concatenate([ref, np.full(K + 1 - len(ref), ref[-1])]) if len(ref) < K + 1 else ref[: K + 1]
        np.testing.assert_allclose(e, ref, atol=1e-9, err_msg=f"{shape} {size} {name}")
        # The displayed error follows the float one down to the fixed-point floor.
        q = np.array(m["errors_quantized"])
        assert q[-1] < max(3e-2, 2 * e[-1] + 3e-2) or name == "rbf", f"{shape} {size} {name}"


def check_matching(rep, R, C, name, D, best):
    # At every step, the C++ matching step (windowed FFTs, local updates) removes exactly the
    # largest energy any atom of the same dictionary removes from the same residual, found here
    # by brute force. (Equal energies can be different atoms: ties are compared by energy.)
    f = np.array(rep["shape"]["target"])
    r = f.copy()
    for t in rep["methods"][name]["float_terms"]:
        g = atom(t, R, C)
        got = r @ r - (r - g) @ (r - g)
        ref, _ = best(r, D)
        # rel 1e-6: for the narrowest atoms e cos and e sin are nearly collinear and the two
        # Gram computations (FFT vs direct) sit on either side of the degeneracy threshold.
        assert got == pytest.approx(ref, rel=1e-6, abs=1e-12), f"{name} step energy"
        r = r - g


# 7x9: N = 63 is odd, so no FFT length divides it and the frames across the raster's end take
# the direct path with their own Gram class.
@pytest.mark.parametrize("size", ["4x4", "8x12", "7x9"])
@pytest.mark.parametrize("shape", SHAPES)
def test_matching_step_is_the_dictionary_maximum(shape, size):
    R, C = map(int, size.split("x"))
    rep = report(shape, size, ["mp", "mp2d"], "--no-pursuit", "--terms", "8")
    check_matching(rep, R, C, "mp", naive_mp.dict1d(R * C), naive_mp.best1d)
    check_matching(rep, R, C, "mp2d", naive_mp.dict2d(R, C), lambda r, D: naive_mp.best2d(r, R, C, D))


def test_pursuit_step_never_removes_less_than_the_matching_step():
    for shape in SHAPES:
        rep = report(shape, "4x4", ["mp"], "--terms", "1")
        ref, _ = naive_mp.mp1d(np.array(rep["shape"]["target"]), 1)
        assert rep["methods"]["mp"]["errors"][1] <= ref[1] + 1e-12


def test_csv_and_image_inputs(tmp_path):
    z = np.arange(12.0).reshape(3, 4) ** 2
    path = tmp_path / "h.csv"
    np.savetxt(path, z, delimiter=",")
    rep = json.loads(run("--shape", str(path), "--method", "dct2d", "--report", "json").stdout)
    assert rep["shape"]["rows"] == 3 and rep["shape"]["cols"] == 4
    np.testing.assert_allclose(rep["shape"]["target"], (z.ravel() - z.min()) / (z.max() - z.min()) - 0.5)
    # A PGM written by hand (no imaging library needed here): OpenCV resamples it to --size.
    img = tmp_path / "g.pgm"
    px = (np.add.outer(np.arange(8), np.arange(8)) * 16).astype(np.uint8)
    img.write_bytes(b"P5 8 8 255\n" + px.tobytes())
    rep = json.loads(run("--shape", str(img), "--size", "4x4", "--method", "mp", "--report", "json",
                         "--normalization", "above").stdout)
    t = np.array(rep["shape"]["target"])
    assert t.min() == 0.0 and t.max() == 0.5 and t[0] == 0.0 and t[-1] == 0.5


@pytest.mark.parametrize("args,msg", [
    (["--shape", "donut"], "neither a shape name"),
    (["--method", "fft"], "unknown method"),
    (["--size", "4x"], "--size"),
    (["--shape", "/nonexistent.png"], "neither a shape name"),
])
def test_bad_input_fails_clearly(args, msg):
    p = run(*args, "--report", "json", check=False)
    assert p.returncode != 0 and msg in p.stderr and p.stdout == ""


def test_bad_csv_and_image(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2,3\n4,nan,6\n")
    p = run("--shape", str(bad), check=False)
    assert p.returncode != 0 and "NaN" in p.stderr
    ragged = tmp_path / "ragged.csv"
    ragged.write_text("1,2,3\n4,5\n")
    p = run("--shape", str(ragged), check=False)
    assert p.returncode != 0 and "values" in p.stderr
    notimg = tmp_path / "x.png"
    notimg.write_text("not an image")
    p = run("--shape", str(notimg), check=False)
    assert p.returncode != 0 and "cannot load image" in p.stderr
    p = run("--shape", str(tmp_path / "h.csv"), "--size", "2x2", check=False)
    assert p.returncode != 0


def test_plot_is_written(tmp_path):
    out = tmp_path / "fig5.png"
    run("--shape", "parabola", "--report", "none", "--plot", str(out))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _lcm_url():
    return "udpm://239.255.76.67:7667?ttl=0"  # multicast that stays on this machine


def test_send_publishes_the_plan_over_lcm_and_bad_input_publishes_nothing():
    import threading  # the subscriber loop

    import lcm  # real LCM over UDP multicast (ttl=0)
    from pinarray import plan_t

    lc = lcm.LCM(_lcm_url())
    got = []
    lc.subscribe("PINARRAY_PLAN", lambda ch, data: got.append(plan_t.decode(data)))
    stop = threading.Event()

    def loop():
        while not stop.is_set():
            lc.handle_timeout(50)

    th = threading.Thread(target=loop)
    th.start()
    try:
        env = dict(os.environ, LCM_DEFAULT_URL=_lcm_url())
        ok = subprocess.run([PLAN, "--shape", "parabola", "--method", "dct1d", "--terms", "7", "--send",
                             "--plan-id", "77", "--report", "none"], env=env, capture_output=True, text=True)
        assert ok.returncode == 0, ok.stderr
        bad = subprocess.run([PLAN, "--shape", "parabola", "--method", "wobble", "--send", "--plan-id", "78"],
                             env=env, capture_output=True, text=True)
        assert bad.returncode != 0 and "unknown method" in bad.stderr
        two = subprocess.run([PLAN, "--shape", "parabola", "--method", "mp,dct1d", "--send", "--plan-id", "79"],
                             env=env, capture_output=True, text=True)
        assert two.returncode != 0 and "exactly one" in two.stderr
        t0 = time.time()
        while not got and time.time() - t0 < 3:
            time.sleep(0.05)
        time.sleep(0.3)
    finally:
        stop.set()
        th.join()
    assert [p.plan_id for p in got] == [77]
    p = got[0]
    assert p.num_items == 7 and p.rows == 4 and p.cols == 4 and p.clear_first
    assert all(it.kind == got[0].items[0].kind for it in p.items)
    assert not p.more and p.first_item == 0  # dct1d plans go whole


def test_send_streams_a_greedy_plan_in_parts_that_add_up_to_the_report():
    import threading  # the subscriber loop

    import lcm  # real LCM over UDP multicast (ttl=0)
    from pinarray import plan_t

    lc = lcm.LCM(_lcm_url())
    got = []
    lc.subscribe("PINARRAY_PLAN", lambda ch, data: got.append(plan_t.decode(data)))
    stop = threading.Event()

    def loop():
        while not stop.is_set():
            lc.handle_timeout(50)

    th = threading.Thread(target=loop)
    th.start()
    try:
        env = dict(os.environ, LCM_DEFAULT_URL=_lcm_url())
        ok = subprocess.run([PLAN, "--shape", "random", "--size", "48x48", "--method", "mp2d", "--terms", "120",
                             "--send", "--plan-id", "88", "--report", "json"], env=env, capture_output=True,
                            text=True)
        assert ok.returncode == 0, ok.stderr
        assert "streamed plan 88" in ok.stderr
        t0 = time.time()
        while not (got and not got[-1].more) and time.time() - t0 < 3:
            time.sleep(0.05)
        time.sleep(0.2)
    finally:
        stop.set()
        th.join()
    # No daemon answers here, so the streamer resends what no receipt covers (part 0, the last
    # part): repeats are exact copies, and the parts taken once each add up to the plan.
    parts, seen = [], {}
    for p in (p for p in got if p.plan_id == 88):
        key = (p.first_item, p.more)
        if key in seen:
            assert p.encode() == seen[key].encode(), "a resend differs from the part"
            continue
        seen[key] = p
        parts.append(p)
    parts.sort(key=lambda p: (p.first_item, not p.more))
    assert len(parts) >= 2 and parts[0].first_item == 0 and parts[0].num_items == 1
    assert [p.more for p in parts] == [True] * (len(parts) - 1) + [False]
    first = 0
    for p in parts:
        assert p.first_item == first and p.num_items == len(p.items)
        first += p.num_items
    # The frames sent are the plan the report describes.
    rep = json.loads(ok.stdout)
    assert first == len(rep["methods"]["mp2d"]["terms"]) == 120
