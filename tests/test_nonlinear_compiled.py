"""The nonlinear plant compiled by default (issue 16 item 4): agreement with SX, the library cache.

Trajectory agreement: the compiled and the SX right-hand side are the same ODE (equal to rounding,
``test_compiled_right_hand_side_agrees_with_the_sx_one``), integrated by the same CVODES method at
the same tolerances, so each trajectory is within the integrator's global error of the exact
solution and the two within twice that. The global error is bounded a priori by
``ERROR_PER_INTERVAL * N * (rtol * |x|_max + atol)`` per state component over ``N`` restarted
intervals (each restart starts CVODES afresh and the error of a neutrally stable motion adds up
linearly; the energy drift of docs/nonlinear.md grows that way: 16 rtol after 200 intervals, 152
rtol after 1,000), and the test checks that bound on the SX path against an independent tighter
integration (rtol 1e-11) before using it for the compiled one.

The cache tests use a one-degree-of-freedom plant (a compile of well under a second) in a cache
directory of their own.
"""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest
import sympy as sp

from flexred.codegen import compiler, library_cache
from flexred.models.errors import CacheError, FlexredTypeError
from flexred.models.nonlinear import DEFAULT_ATOL, DEFAULT_RTOL, nonlinear_plant, nonlinear_plant_from_energies

needs_compiler = pytest.mark.skipif(compiler.find_c_compiler() is None, reason="no C compiler on PATH")

#: a priori bound of the global error per restarted interval, in units of rtol |x| + atol (see the module docstring)
ERROR_PER_INTERVAL = 10.0


def _states(ds) -> np.ndarray:
    return np.hstack([ds.position.values, ds.velocity.values])


def _check_agreement(run, compiled, sx, intervals: int) -> None:
    """``run(plant, **tolerances)``: compiled and SX within the rtol-derived bound of a tight reference."""
    reference = _states(run(sx, rtol=1e-11, atol=1e-13))
    bound = ERROR_PER_INTERVAL * intervals * (DEFAULT_RTOL * np.abs(reference).max(axis=0) + DEFAULT_ATOL)
    x_sx, x_c = _states(run(sx)), _states(run(compiled))
    assert (np.abs(x_sx - reference).max(axis=0) <= bound).all(), "the a-priori bound does not hold for SX"
    assert (np.abs(x_c - reference).max(axis=0) <= bound).all()
    assert (np.abs(x_c - x_sx).max(axis=0) <= 2 * bound).all()


@pytest.fixture(scope="module")
def plants():
    if compiler.find_c_compiler() is None:
        pytest.skip("no C compiler on PATH")
    compiled, sx = nonlinear_plant(), nonlinear_plant(compile=False)
    assert compiled.compiled_ode is not None and compiled.right_hand_side.startswith("compiled C")
    assert sx.compiled_ode is None and sx.right_hand_side == "casadi SX"
    return compiled, sx


def _moving_state(plant) -> np.ndarray:
    """The free-vibration start of benchmarks/plant.py: deflected and moving."""
    n = plant.n
    x0 = plant.rest_state(np.radians([10.0, 60.0, 60.0]))
    x0[n + plant.coordinates.index("theta1")] = 0.2
    x0[n + plant.coordinates.index("theta3")] = 0.3
    x0[plant.coordinates.index("vbar_y3")] = 0.01
    return x0


def test_compiled_right_hand_side_agrees_with_the_sx_one(plants):
    compiled, sx = plants
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = sx.rest_state(rng.uniform(-3, 3, 3)) + 1e-2 * rng.standard_normal(2 * sx.n)
        u = rng.standard_normal(3)
        ref = sx.ode(x, u)
        assert np.abs(compiled.ode(x, u) - ref).max() < 1e-12 * (1 + np.abs(ref).max())


def test_free_vibration_compiled_agrees_with_sx(plants):
    """The report's manipulator, deflected and moving, 5 τ of free motion (50 intervals of 0.1 τ)."""
    compiled, sx = plants
    t = np.arange(0.0, 5.0 + 0.05, 0.1)
    x0 = _moving_state(sx)
    ds = compiled.simulate(t, np.zeros(3), x0=x0)
    assert ds.attrs["right_hand_side"] == compiled.right_hand_side
    _check_agreement(lambda p, **tol: p.simulate(t, np.zeros(3), x0=x0, **tol), compiled, sx, t.size - 1)


def test_closed_loop_compiled_agrees_with_sx(plants):
    """A sampled PD law on θ3 (a controller in the loop, one integrator call per sample): 30° -> 60°."""
    compiled, sx = plants
    n, j = sx.n, sx.coordinates.index("theta3")
    t = np.arange(0.0, 5.0 + 0.05, 0.1)

    def controller(tk, x):
        return np.array([0.0, 0.0, -0.05 * (x[j] - np.radians(60.0)) - 0.1 * x[n + j]])

    start = np.radians([0.0, 60.0, 30.0])
    ds = sx.simulate(t, controller, start)
    assert ds.theta3.values[-1] > np.radians(35.0)  # it moves
    _check_agreement(lambda p, **tol: p.simulate(t, controller, start, **tol), compiled, sx, t.size - 1)


def test_bdf_with_finite_difference_jacobian_agrees_with_sx(plants):
    """method="bdf" asks for the Jacobian: casadi's finite differences of the library vs SX's AD."""
    compiled, sx = plants
    t = np.arange(0.0, 1.0 + 0.05, 0.1)
    x0 = _moving_state(sx)
    reference = _states(sx.simulate(t, np.zeros(3), x0=x0, rtol=1e-11, atol=1e-13))
    bound = ERROR_PER_INTERVAL * (t.size - 1) * (DEFAULT_RTOL * np.abs(reference).max(axis=0) + DEFAULT_ATOL)
    for plant in (sx, compiled):
        x = _states(plant.simulate(t, np.zeros(3), x0=x0, method="bdf"))
        assert (np.abs(x - reference).max(axis=0) <= bound).all()


def test_controller_in_the_loop_failure_names_its_sample_and_prints_nothing(plants, capfd):
    """The loop calls the integrator through a casadi buffer: a failure is still an
    IntegrationError at the failing sample, with the state at its start, and nothing printed."""
    from flexred.models.errors import IntegrationError

    compiled, _ = plants
    t = np.linspace(0.0, 1.0, 6)
    start = np.radians([0.0, 60.0, 60.0])
    calm = compiled.simulate(t, np.zeros(3), start)

    def controller(tk, x):
        return np.array([0.0, 1e9, 1e9]) if tk > 0.5 else np.zeros(3)

    with pytest.raises(IntegrationError, match="t = 0.6 s") as info:
        compiled.simulate(t, controller, start)
    assert info.value.time == pytest.approx(0.6)
    assert info.value.state == pytest.approx(np.r_[calm.position.values[3], calm.velocity.values[3]], abs=1e-12)
    assert capfd.readouterr().err == ""


# ------------------------------------------------------------------------- held inputs without restarts
def test_held_input_segments_restart_only_where_the_input_changes():
    from flexred.models.nonlinear import held_input_segments

    t = np.arange(0.0, 1.0 + 0.05, 0.1)  # arange: interval lengths equal to rounding only
    assert held_input_segments(t, np.zeros((10, 2))) == [(True, 0, 10)]
    ramp = np.arange(20.0).reshape(10, 2)
    assert held_input_segments(t, ramp) == [(False, 0, 10)]
    ramp[5:] = 0.0
    ramp[9] = 1.0
    assert held_input_segments(t, ramp) == [(False, 0, 5), (True, 5, 9), (False, 9, 10)]
    geometric = np.cumsum(np.r_[0.0, 1.001 ** np.arange(10)])  # unequal intervals: no common dt
    assert held_input_segments(geometric, np.zeros((10, 1))) == [(False, 0, 10)]


def test_a_table_with_a_constant_stretch_agrees_with_restarting_every_sample(plants):
    """Torque for 1 τ, then 4 τ at zero torque (one CVODES run): against the controller-in-the-loop
    form of the same torques (a restart at every sample), within the rtol-derived bound."""
    compiled, sx = plants
    t = np.arange(0.0, 5.0 + 0.05, 0.1)
    table = np.zeros((t.size, 3))
    table[:10, 2] = 0.02 * np.arange(1, 11) / 10
    start = np.radians([0.0, 60.0, 30.0])

    def as_controller(tk, x):
        return table[int(round(tk / 0.1))]

    reference = _states(sx.simulate(t, table, start, rtol=1e-11, atol=1e-13))
    bound = ERROR_PER_INTERVAL * (t.size - 1) * (DEFAULT_RTOL * np.abs(reference).max(axis=0) + DEFAULT_ATOL)
    for plant in (compiled, sx):
        for u in (table, as_controller):
            assert (np.abs(_states(plant.simulate(t, u, start)) - reference).max(axis=0) <= bound).all()


# ------------------------------------------------------------------------- the library cache
def _spring_energies(k: float = 3.0):
    """A rotor on a torsion spring: T = J θ̇²/2, U = k θ²/2 (one coordinate, no condensation)."""
    th, thd, J, kk, tau = sp.symbols("th th_dot J k tau", real=True)
    return dict(T=J * thd**2 / 2, U=kk * th**2 / 2, coordinates=(th,), velocities=(thd,), parameters=(J, kk),
                parameter_values=[2.0, k], inputs=(tau,), generalized_forces=(tau,), angles=("th",))  # fmt: skip


def _spring(**kw):
    e = _spring_energies()
    return nonlinear_plant_from_energies(e.pop("T"), e.pop("U"), e.pop("coordinates"), e.pop("velocities"),
                                         e.pop("parameters"), e.pop("parameter_values"), e.pop("inputs"),
                                         e.pop("generalized_forces"), **e, **kw)  # fmt: skip


@pytest.fixture
def counted_compiler(monkeypatch, tmp_path):
    """A private cache directory, and a count of the compiler runs."""
    monkeypatch.setenv("FLEXRED_CACHE_DIR", str(tmp_path / "cache"))
    calls = []
    real = compiler.compile_shared_library

    def counting(function, target, **kw):
        calls.append(target)
        return real(function, target, **kw)

    monkeypatch.setattr(compiler, "compile_shared_library", counting)
    return calls


def _free_swing(plant) -> np.ndarray:
    t = np.linspace(0.0, 2.0, 21)
    return plant.simulate(t, np.zeros(1), x0=[0.1, 0.0]).position.values[:, 0]


@needs_compiler
def test_second_construction_loads_the_cached_library_without_compiling(counted_compiler):
    first = _spring()
    assert first.compiled_ode.status == "new" and len(counted_compiler) == 1
    second = _spring()
    assert second.compiled_ode.status == "unchanged" and len(counted_compiler) == 1
    assert second.compiled_ode.path == first.compiled_ode.path
    w = np.sqrt(3.0 / 2.0)
    assert np.abs(_free_swing(second) - 0.1 * np.cos(w * np.linspace(0.0, 2.0, 21))).max() < 1e-7


@needs_compiler
def test_a_changed_function_gets_its_own_entry(counted_compiler):
    e = _spring_energies()
    a = _spring()
    # another stiffness *value* is a parameter: the same function and library
    b = nonlinear_plant_from_energies(e["T"], e["U"], e["coordinates"], e["velocities"], e["parameters"], [2.0, 5.0],
                                      e["inputs"], e["generalized_forces"], angles=e["angles"])  # fmt: skip
    assert b.compiled_ode.key == a.compiled_ode.key and len(counted_compiler) == 1
    # another energy is another function: another key, compiled
    c = nonlinear_plant_from_energies(e["T"], 2 * e["U"], e["coordinates"], e["velocities"], e["parameters"],
                                      [2.0, 3.0], e["inputs"], e["generalized_forces"], angles=e["angles"])  # fmt: skip
    assert c.compiled_ode.key != a.compiled_ode.key and len(counted_compiler) == 2


@needs_compiler
def test_an_ill_posed_plant_is_refused_before_anything_is_compiled(counted_compiler, tmp_path):
    from flexred.models.errors import FlexredValueError

    th, phi, thd, phid, J, k1, k2, tau = sp.symbols("th phi th_dot phi_dot J k1 k2 tau", real=True)
    with pytest.raises(FlexredValueError, match="not positive definite"):  # phi is massless, not condensed
        nonlinear_plant_from_energies(
            J * thd**2 / 2,
            k1 * phi**2 / 2 + k2 * (th - phi) ** 2 / 2,
            (th, phi),
            (thd, phid),
            (J, k1, k2),
            [2.0, 3.0, 6.0],
            (tau,),
            (tau, 0),
            angles=("th",),
        )
    assert counted_compiler == [] and not (tmp_path / "cache" / library_cache.LIBRARY_DIRECTORY).exists()


@needs_compiler
@pytest.mark.parametrize("damage", ["library", "manifest", "missing library"])
def test_damaged_cache_entry_is_refused_and_rebuilt(counted_compiler, damage):
    first = _spring()
    library = first.compiled_ode.path
    manifest = library.parent / "manifest.json"
    if damage == "library":  # a new file (the loaded one stays mapped): same size, other bytes
        data = bytearray(library.read_bytes())
        data[len(data) // 2] ^= 0xFF
        library.unlink()
        library.write_bytes(bytes(data))
        os.chmod(library, 0o755)
    elif damage == "manifest":
        manifest.write_text(manifest.read_text().replace('"format": 1', '"format": 1, "extra": 0'))
    else:
        library.unlink()
    second = _spring()
    assert second.compiled_ode.status == "repaired" and len(counted_compiler) == 2
    assert library.is_file()
    from flexred.output import sha256_file
    import json

    assert json.loads(manifest.read_text())["artefacts"]["library"]["sha256"] == sha256_file(library)
    assert _spring().compiled_ode.status == "unchanged" and len(counted_compiler) == 2


@needs_compiler
@pytest.mark.skipif(os.name != "posix", reason="POSIX permissions")
def test_library_writable_by_others_is_refused_not_loaded(counted_compiler):
    library = _spring().compiled_ode.path
    os.chmod(library, 0o777)
    with pytest.raises(CacheError, match="writable by group and others"):
        _spring()
    assert len(counted_compiler) == 1


@needs_compiler
def test_concurrent_builders_compile_once(counted_compiler):
    """Two builders at once (threads: the lock is a file lock, as between processes): one compiles."""
    import casadi

    x = casadi.SX.sym("x", 3)
    function = casadi.Function("concurrent_f", [x], [casadi.sin(x) * casadi.cos(x[0])])
    barrier = threading.Barrier(2)
    results, errors = [], []

    def build():
        barrier.wait()
        try:
            results.append(library_cache.compiled_function(function))
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=build) for _ in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors and len(counted_compiler) == 1
    assert sorted(r.status for r in results) == ["new", "unchanged"]
    assert float(results[1].function([0.3, 0.0, 0.0])[0]) == pytest.approx(np.sin(0.3) * np.cos(0.3), rel=1e-15)


def test_without_a_compiler_the_default_is_sx_and_compile_true_is_refused(monkeypatch, tmp_path):
    monkeypatch.setenv("FLEXRED_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("PATH", str(tmp_path))  # no gcc, no cc
    assert compiler.find_c_compiler() is None
    plant = _spring()
    assert plant.compiled_ode is None and plant.right_hand_side == "casadi SX"
    assert np.isfinite(_free_swing(plant)).all()
    with pytest.raises(compiler.CompilerUnavailableError, match="compile=True needs a C compiler") as info:
        _spring(compile=True)
    assert "\n" not in str(info.value)
    with pytest.raises(compiler.CompilerUnavailableError, match="compile=True needs a C compiler"):
        nonlinear_plant(compile=True)
    assert not (tmp_path / "cache" / library_cache.LIBRARY_DIRECTORY).exists()


def test_compile_argument_is_checked():
    with pytest.raises(FlexredTypeError, match="compile='yes'"):
        nonlinear_plant(compile="yes")
    with pytest.raises(FlexredTypeError, match="compile=1"):
        _spring(compile=1)
