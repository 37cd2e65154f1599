"""The Taichi runtime wrapper: f64 check, fork guard (run in fresh interpreters)."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest


def run(code):
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=300)


def test_refuses_a_taichi_initialised_without_f64():
    r = run("""
        import taichi as ti
        ti.init(arch=ti.cpu, default_fp=ti.f32)
        from tgear.kernels.runtime import ensure_taichi, TaichiRuntimeError
        try:
            ensure_taichi()
        except TaichiRuntimeError as e:
            print("REFUSED", e)
    """)
    assert "REFUSED" in r.stdout and "default_fp=ti.f64" in r.stdout, r.stderr


def test_forked_child_gets_a_clear_error():
    r = run("""
        import os
        from tgear.kernels.runtime import ensure_taichi, TaichiRuntimeError
        ensure_taichi()
        pid = os.fork()
        if pid == 0:
            try:
                ensure_taichi()
                os._exit(3)
            except TaichiRuntimeError as e:
                os._exit(0 if "spawn" in str(e) else 4)
        _, status = os.waitpid(pid, 0)
        print("CHILD", os.WEXITSTATUS(status))
    """)
    assert "CHILD 0" in r.stdout, r.stdout + r.stderr


def test_initialises_once_in_f64():
    r = run("""
        from tgear.kernels.runtime import ensure_taichi, is_initialised
        ti = ensure_taichi(); ti2 = ensure_taichi()
        print(is_initialised(), ti is ti2, ti.lang.impl.get_runtime().default_fp == ti.f64)
    """)
    assert r.stdout.strip() == "True True True", r.stderr


def _spur_model():
    from tgear.config import default_config_path, load_config
    from tgear.model.assembly import build_model
    return build_model(load_config(default_config_path("paper_spur")))


def test_prepared_launch_equals_the_ordinary_call():
    """The launch context built once (prepared_launch) against Taichi's ordinary
    call, on the solver's two hot kernels with changing inputs in the same work
    array: bit-identical outputs, 20 states each (mesh: θ1 and q; bearings: the
    journal states)."""
    from tgear.elements.bearing import BearingBatch
    from tgear.kernels import bearing as kb
    from tgear.kernels import mesh as km
    model = _spur_model()
    rng = np.random.default_rng(7)
    ws = km.MeshWorkspace(model.mesh, need_K=True)
    plain = km._get_kernel()
    bb = BearingBatch([b.bearing for b in model.bearings], 3)
    bb.work[..., 4] = 520.0
    for _ in range(20):
        ws.X[0, 0] = rng.uniform(0, 1)
        ws.X[0, 1:] = rng.normal(size=model.mesh.n_dofs) * 1e-6
        ws.launch()
        fast = ws.out.copy()
        ws.out[:] = 0.0
        plain(ws.work, 1, ws.need_K, ws.serial)
        assert np.array_equal(fast, ws.out)
        bb.work[..., :4] = rng.normal(size=(4, 3, 4)) * [2e-5, 2e-5, 1e-3, 1e-3]
        bb.launch()
        fast = bb.work.copy()
        bb.work[..., 9:] = 0.0
        kb.force_packed(bb.work)
        assert np.array_equal(fast, bb.work)
    assert ws._launch.__name__ == "prepared" and bb._launch.prepared


def test_prepared_launch_falls_back_to_the_ordinary_call(monkeypatch):
    """TGEAR_PLAIN_LAUNCH=1, a non-contiguous array or an argument of another
    type give the ordinary call (same results); non-finite bearing inputs take
    force_packed's guarded path (status 2, zero outputs)."""
    from tgear.elements.bearing import BearingBatch
    from tgear.kernels import mesh as km
    from tgear.kernels.runtime import prepared_launch
    model = _spur_model()
    ws = km.MeshWorkspace(model.mesh, need_K=False)
    kern = km._get_kernel().kernel
    monkeypatch.setenv("TGEAR_PLAIN_LAUNCH", "1")
    serial = bool(ws.serial)
    assert prepared_launch(kern, ws.work, 1, 0, serial).__name__ == "plain"
    monkeypatch.delenv("TGEAR_PLAIN_LAUNCH")
    assert prepared_launch(kern, ws.work, 1, 0, serial).__name__ == "prepared"
    strided = np.zeros(2 * len(ws.work))[::2]
    assert prepared_launch(kern, strided, 1, 0, serial).__name__ == "plain"
    assert prepared_launch(kern, ws.work, "1", 0, serial).__name__ == "plain"
    assert prepared_launch(kern, ws.work, 1.5, 0, serial).__name__ == "plain"   # i32 argument
    assert prepared_launch(kern, ws.work, 1, 0).__name__ == "plain"             # one missing
    assert prepared_launch(kern, ws.work.astype(np.float32), 1, 0, serial).__name__ == "plain"
    bb = BearingBatch([b.bearing for b in model.bearings], 1)
    bb.work[..., 4] = 520.0
    bb.work[0, 0, 0] = np.nan
    bad = bb.launch()
    assert bad[0, 0] and not bad[1:].any()
    assert bb.work[0, 0, 19] == 2.0 and np.all(bb.work[0, 0, 9:19] == 0.0)


@pytest.mark.slow
def test_kernels_compile_with_i64_literals_and_no_taichi_warning(tmp_path):
    """``default_ip=ti.i64`` (kernels/runtime.py: much shorter first launches):
    a fresh process with an empty offline cache compiles the start-up path's
    kernels (mesh, bearings, forces), the compiled batch's kernel and a
    literal-bound loop of its own without a Taichi warning — neither "may lose
    precision" from the C++ type check (an i64 value stored in an i32) nor the
    range-for cast warning, which ensure_taichi filters — and its static solution
    matches the NumPy twins' (1e-9)."""
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=str(tmp_path / "ticache"))
    script = tmp_path / "compile.py"   # a file: Taichi reads a kernel's source
    script.write_text(textwrap.dedent("""
        import numpy as np
        from tgear.kernels.runtime import ensure_taichi
        ti = ensure_taichi()
        print("IP", ti.lang.impl.current_cfg().default_ip == ti.i64)

        @ti.kernel
        def count(a: ti.types.ndarray(dtype=ti.i32, ndim=1)):
            for i in range(4):
                a[i] = ti.i32(i)

        a = np.zeros(4, dtype=np.int32)
        count(a)
        print("LOOP", a.tolist())
        import tgear
        from tgear.dynamics.setup import setup_dynamics
        from tgear.dynamics.run import run_dynamics
        model = tgear.build_model(tgear.load_config("paper_spur"))
        s = setup_dynamics(model, 3000.0)
        run_dynamics(s, record_revolutions=0.02, max_transient_revolutions=0.0)
        from tgear.dynamics.run import run_batch
        run_batch([s], max_transient_revolutions=0.01, record_revolutions=0.01)
        twin = setup_dynamics(model, 3000.0, backend="numpy")
        print("STATIC", float(np.max(np.abs(s.static.displacement - twin.static.displacement))
                              / np.max(np.abs(twin.static.displacement))))
    """))
    r = subprocess.run([sys.executable, "-W", "default", str(script)], capture_output=True,
                       text=True, timeout=600, env=env)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    assert "IP True" in r.stdout and "LOOP [0, 1, 2, 3]" in r.stdout, out[-3000:]
    assert "may lose precision" not in out, out[-3000:]
    assert "Casting range_for" not in out, out[-3000:]
    rel = float(r.stdout.split("STATIC")[1].split()[0])
    assert rel < 1e-9, rel


def _wrap_cases():
    """Every line of tgear's kernel sources and caret lines of Taichi's kind (short,
    long, all blank), plus the awkward cases of :mod:`textwrap`."""
    import glob
    lines = []
    for path in sorted(glob.glob(os.path.join(os.path.dirname(__file__), "..", "kernels", "*.py"))):
        with open(path, encoding="utf-8") as f:
            lines += f.read().splitlines()
    carets = [" " * a + "^" * b + " " * c for a in (0, 4, 37, 79) for b in (1, 12, 90)
              for c in (0, 3, 60)]
    odd = ["", " ", " " * 120, "\tx = 1\t", "a-b-c " * 30, "x" * 200, "  y = f(a,\n b)",
           "µ² ε — ∂F/∂θ " * 9, "word " * 16, "word " * 16 + "w"]
    return lines + carets + odd


def test_remembering_text_wrapper_wraps_as_textwrap():
    from tgear.kernels.runtime import _RememberingTextWrapper
    cases = _wrap_cases()
    assert len(cases) > 1000
    for width in (80, 70, 11):
        for text in cases + cases:          # the second pass answers from memory
            got = _RememberingTextWrapper(width=width).wrap(text)
            assert got == textwrap.TextWrapper(width=width).wrap(text), (width, text)
    first = _RememberingTextWrapper(width=80).wrap("a b c")
    first.append("changed")                 # a caller's list is its own
    assert _RememberingTextWrapper(width=80).wrap("a b c") == ["a b c"]
    # other options take textwrap's own path
    w = _RememberingTextWrapper(width=20, initial_indent="> ")
    assert w.wrap("some words " * 5) == textwrap.TextWrapper(
        width=20, initial_indent="> ").wrap("some words " * 5)


@pytest.mark.parametrize("change", ["version", "attribute"])
def test_excerpt_patch_falls_back_to_plain_taichi(monkeypatch, change):
    """On another Taichi release, or without the private attribute, Taichi's AST
    module is left as it is and one warning says so; on Taichi 1.7 with
    textwrap's wrapper the remembering one is installed (and kept when asked again)."""
    import taichi as ti
    from taichi.lang.ast import ast_transformer_utils as utils
    from tgear.kernels import runtime
    monkeypatch.setattr(utils, "TextWrapper", textwrap.TextWrapper)
    monkeypatch.setattr(ti, "__version__", runtime.EXCERPT_PATCH_TAICHI + (0,))
    assert runtime._remember_source_excerpts(ti)
    assert utils.TextWrapper is runtime._RememberingTextWrapper
    assert runtime._remember_source_excerpts(ti)           # already there: no warning
    monkeypatch.setattr(utils, "TextWrapper", textwrap.TextWrapper)
    if change == "version":
        monkeypatch.setattr(ti, "__version__", (1, 8, 0))
    else:
        monkeypatch.delattr(utils, "TextWrapper")
    with pytest.warns(RuntimeWarning, match="source excerpts not remembered") as caught:
        assert not runtime._remember_source_excerpts(ti)
    assert len(caught) == 1 and "\n" not in str(caught[0].message)
    assert getattr(utils, "TextWrapper", None) is (textwrap.TextWrapper if change == "version"
                                                   else None)


def test_taichi_compile_errors_keep_their_source_excerpt(tmp_path):
    """With the remembering wrapper installed (ensure_taichi), a kernel's compile
    error shows the same file, line, source line and carets as with textwrap's."""
    src = tmp_path / "faulty.py"
    src.write_text(textwrap.dedent("""
        import textwrap
        from tgear.kernels import runtime
        ti = runtime.ensure_taichi()
        from taichi.lang.ast import ast_transformer_utils as utils
        assert utils.TextWrapper is runtime._RememberingTextWrapper

        def faulty(x: ti.types.ndarray(ndim=1)):
            for i in range(x.shape[0]):
                x[i] = 2.0 * x[i] + an_undefined_name_that_is_long_enough_to_need_a_wrapped_line_here

        def message(kernel):
            try:
                kernel(__import__("numpy").zeros(3))
            except Exception as e:
                return str(e)
            return "NO ERROR"

        remembered = message(ti.kernel(faulty))
        utils.TextWrapper = textwrap.TextWrapper
        plain = message(ti.kernel(faulty))
        print("SAME" if remembered == plain else "DIFFERENT")
        print(remembered)
    """))
    r = subprocess.run([sys.executable, str(src)], capture_output=True, text=True, timeout=300)
    assert r.stdout.startswith("SAME"), r.stdout + r.stderr
    assert "faulty.py" in r.stdout and "an_undefined_name" in r.stdout and "^^^" in r.stdout, r.stdout
