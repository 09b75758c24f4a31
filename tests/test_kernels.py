"""The compiled kernels (``pip install ./kernels``): the Python kernels' results bit for bit, and the choice.

The C++ loops call the ABA that ``pin.aba`` calls (``libpinocchio_default``'s instantiation) on the
observer's own ``pin.Model`` and do the elementwise operations in numpy's order without FMA
contraction, so every comparison here is exact (``assert_array_equal``), not to a tolerance: a
reordered sum, a fused multiply-add or another model would move the last bits and fail them.

The tests of the compiled results skip, with the reason, when the kernels are not usable here; the
tests of the choice (fallback, errors) run always, with the kernels' probe replaced.
"""

from __future__ import annotations

import importlib

import numpy as np
import pinocchio as pin
import pytest
from _backends import by_updates, in_blocks, needs_compiled

import nldob
from nldob.apps import bench, cli
from nldob.exceptions import BackendWarning, InvalidParameterError, MissingExtraError
from nldob.io.log import JointLog
from nldob.observers import backends
from nldob.streaming import stream_estimate
from nldob.typing import Backend, Discretization

DT = 1e-3
DISCRETIZATIONS: tuple[Discretization, ...] = ("backward_euler", "euler")


def _variants() -> dict[str, nldob.RobotModel]:
    """Robots with what changes their model: URDF friction, a payload, a locked joint, a removed subtree.

    ``slider``: URDF friction. ``ur5``: a locked wrist joint and friction set afterwards. ``panda``: its
    locked fingers, URDF damping and a payload at the flange. ``panda_no_hand``: the hand's subtree removed.
    """
    ur5 = nldob.load_robot("ur5", lock_joints={"wrist_3_joint": 0.3})
    ur5.set_friction(viscous=0.2, coulomb=0.05)
    panda = nldob.load_robot("panda").with_payload("panda_link8", 1.2, [0.01, -0.02, 0.05])
    return {
        "slider": nldob.load_robot("slider"),
        "ur5": ur5,
        "panda": panda,
        "panda_no_hand": nldob.load_robot("panda", remove_subtrees=["panda_hand"]),
    }


@pytest.fixture(scope="module")
def variants() -> dict[str, nldob.RobotModel]:
    """The robots of :func:`_variants`, loaded once."""
    return _variants()


def _log(robot: nldob.RobotModel, samples: int, jitter: bool, seed: int) -> tuple[np.ndarray, ...]:
    """The benchmark's smooth random log and its times: every step ``DT``, or 1 ms +- 20 us uniform."""
    Q, V, TAU = bench.sample_log(robot, samples, seed=seed, dt=DT)
    rng = np.random.default_rng(seed)
    t = DT * np.arange(samples) + (rng.uniform(-2e-5, 2e-5, samples) if jitter else 0.0)
    return Q, V, 3.0 * TAU, t


def _observer(
    robot: nldob.RobotModel, discretization: Discretization, backend: Backend
) -> nldob.NonlinearDisturbanceObserver:
    """An NDOB whose gain puts alpha / lambda_min at 0.5 (stable for forward Euler, not a limit for either)."""
    smallest = nldob.inertia_eigenvalue_range(robot, samples=20)[0]
    return nldob.NonlinearDisturbanceObserver(
        robot, DT, gain=0.5 * smallest / DT, discretization=discretization, backend=backend, on_unstable="warn"
    )


@needs_compiled
@pytest.mark.parametrize("jitter", [False, True])
@pytest.mark.parametrize("discretization", DISCRETIZATIONS)
@pytest.mark.parametrize("key", ["slider", "ur5", "panda", "panda_no_hand"])
def test_compiled_is_python_bit_for_bit(variants, key, discretization, jitter):
    """estimate, update_block in uneven blocks and the update loop: compiled equals Python to the last bit.

    On the folded path (every step dt) and the unfolded one (jittered stamps: every step other than dt),
    on models with friction, a payload, locked joints and a removed subtree: the kernel reads the
    observer's own model, so any difference in the numbers it uses would show in the last bits.
    """
    robot = variants[key]
    Q, V, TAU, t = _log(robot, 300, jitter, seed=5)
    python, compiled = _observer(robot, discretization, "python"), _observer(robot, discretization, "compiled")
    assert (python.backend, compiled.backend) == ("python", "compiled")
    expected = python.estimate(Q, V, TAU, t=t)
    assert np.abs(expected).max() > 0.0
    np.testing.assert_array_equal(compiled.estimate(Q, V, TAU, t=t), expected)
    steps = np.diff(t, prepend=t[0] - DT)
    np.testing.assert_array_equal(in_blocks(compiled, Q, V, TAU, steps, (1, 40)), expected)
    np.testing.assert_array_equal(by_updates(compiled, Q, V, TAU, steps), expected)


@needs_compiled
@pytest.mark.parametrize("velocity", ["backward_difference", "central_difference"])
@pytest.mark.parametrize("discretization", DISCRETIZATIONS)
def test_derived_velocities_match_python(variants, discretization, velocity):
    """With derived velocities (each step paired with its matched torque) compiled equals Python, block and updates."""
    robot = variants["panda"]
    Q, V, TAU, t = _log(robot, 200, True, seed=7)
    smallest = nldob.inertia_eigenvalue_range(robot, samples=20)[0]

    def make(backend: Backend) -> nldob.NonlinearDisturbanceObserver:
        return nldob.NonlinearDisturbanceObserver(
            robot, DT, gain=0.5 * smallest / DT, discretization=discretization, velocity=velocity, backend=backend
        )

    expected = make("python").estimate(Q, V, TAU, t=t)
    compiled = make("compiled")
    np.testing.assert_array_equal(compiled.estimate(Q, V, TAU, t=t), expected)
    steps = np.diff(t, prepend=t[0] - DT)
    np.testing.assert_array_equal(in_blocks(compiled, Q, V, TAU, steps, (7, 8)), expected)


@needs_compiled
@pytest.mark.parametrize("discretization", DISCRETIZATIONS)
def test_rejected_update_leaves_the_compiled_state(variants, discretization):
    """A rejected update (a NaN) between updates changes nothing: the next updates are those of a run without it."""
    robot = variants["panda"]
    Q, V, TAU, _ = _log(robot, 30, False, seed=6)
    clean, probed = _observer(robot, discretization, "compiled"), _observer(robot, discretization, "compiled")
    expected = [clean.update(q, v, tau) for q, v, tau in zip(Q, V, TAU, strict=True)]
    got = []
    for k, (q, v, tau) in enumerate(zip(Q, V, TAU, strict=True)):
        if k == 15:
            with pytest.raises(nldob.NonFiniteError):
                probed.update(q, np.full_like(v, np.nan), tau)
        got.append(probed.update(q, v, tau))
    np.testing.assert_array_equal(np.array(got), np.array(expected))


@needs_compiled
def test_auto_picks_the_compiled_kernels():
    """backend="auto" (the default) uses the compiled kernels when they are usable, for every discretization."""
    robot = nldob.load_robot("ur5")
    assert nldob.NonlinearDisturbanceObserver(robot, DT, gain=5.0).backend == "compiled"
    exact = nldob.NonlinearDisturbanceObserver(robot, DT, gain=5.0, discretization="exact")
    assert exact.backend == "compiled"


@needs_compiled
def test_the_kernels_check_their_arguments():
    """Wrong shapes are a ValueError and a foreign object a TypeError, one line each; nothing is written then."""
    kernels = importlib.import_module(backends.MODULE)
    model = pin.buildSampleModelManipulator()
    data = model.createData()
    nq, nv = model.nq, model.nv
    out = np.zeros((3, nv))
    ok = (np.zeros(nv), np.zeros((3, nq)), np.zeros((3, nv)), np.zeros((3, nv)))
    with pytest.raises(ValueError, match=r"^Q must hold 3 rows of 6 numbers$"):
        kernels.backward(model, data, ok[0], np.zeros((3, nq + 1)), *ok[2:], None, None, out)
    with pytest.raises(ValueError, match="alpha and armature go together"):
        kernels.backward(model, data, *ok, np.ones(3), None, out)
    with pytest.raises(TypeError, match=r"not a pinocchio\.Model"):
        kernels.backward(data, data, *ok, None, None, out)
    with pytest.raises(TypeError):  # a strided output would be a silent copy: refused
        kernels.backward(model, data, *ok, None, None, np.zeros((3, 2 * nv))[:, ::2])
    np.testing.assert_array_equal(out, 0.0)
    kernels.backward(model, data, *ok, None, None, out)  # the same arguments, well formed, run
    assert kernels.nv(model) == nv


@needs_compiled
@pytest.mark.filterwarnings("ignore::nldob.LogWarning")  # the jittered stamps' note
def test_the_pipeline_uses_the_chosen_kernels(variants, tmp_path):
    """estimate_log and the streamed estimate with ObserverOptions(backend=...): the same bits from either backend.

    The log is long enough (5000 samples, jittered stamps) to span several of the pipeline's blocks and
    the stream's chunks (``rows=1700``), so the carry crosses block and chunk boundaries in C++.
    """
    robot = variants["ur5"]
    Q, V, TAU, t = _log(robot, 5000, True, seed=8)
    log = JointLog(t, Q, V, TAU, tuple(robot.dof_names), "kernels")
    path = tmp_path / "log.npz"
    nldob.write_log(path, log)
    results = {}
    chosen: tuple[Backend, ...] = ("python", "compiled")
    for backend in chosen:
        options = nldob.ObserverOptions(backend=backend)
        results[backend] = nldob.estimate_log(log, robot, 20.0, options=options).external_effort
        stream_estimate(path, tmp_path / f"{backend}.npz", robot, 20.0, rows=1700, options=options)
    np.testing.assert_array_equal(results["compiled"], results["python"])
    streamed = {b: np.load(tmp_path / f"{b}.npz")["external_effort"] for b in ("python", "compiled")}
    np.testing.assert_array_equal(streamed["compiled"], streamed["python"])
    assert np.abs(streamed["python"]).max() > 0.0


@needs_compiled
@pytest.mark.slow
def test_nldob_batch_runs_the_chosen_kernels_on_its_workers(tmp_path, capsys):
    """``nldob batch --backend compiled`` on Dask worker processes: ``nldob estimate --backend compiled``'s bits.

    The momentum observer's compiled terms round differently from Python's (``test_kernels_momentum.py``
    bounds the difference), so a batch equal to the compiled estimate and not to the Python one shows
    that the workers, separate processes, ran the compiled kernels and not the Python fallback.
    """
    from _batch import corpus, read_estimate

    from nldob.batch.runner import local_cluster

    distributed = pytest.importorskip("distributed", reason="nldob batch needs the batch extra (dask)")
    log = corpus(tmp_path / "logs")["site2__run3.npz"]
    figures = ["--robot", "ur5", "--observer", "momentum", "--bandwidth", "10", "--quiet"]
    estimates = {}
    for backend in ("python", "compiled"):
        out = tmp_path / f"{backend}.parquet"
        assert cli.main(["estimate", str(log), *figures, "--backend", backend, "-o", str(out)]) == 0
        estimates[backend] = read_estimate(out)[1]
    assert not np.array_equal(estimates["compiled"], estimates["python"])
    cluster = local_cluster(1)
    try:
        with distributed.Client(cluster) as client:
            arguments = [str(log), *figures, "--backend", "compiled", "--out-dir", str(tmp_path / "out")]
            assert cli.main(["batch", *arguments, "--scheduler", client.scheduler.address]) == 0
    finally:
        cluster.close()
    batch = read_estimate(tmp_path / "out" / "estimates" / "run3.npz.parquet")[1]
    np.testing.assert_array_equal(batch, estimates["compiled"])


# ------------------------------------------------------------ the choice, with or without the kernels
@pytest.fixture
def probe(monkeypatch):
    """Replace what the kernels' probe found: ``probe(module, reason)``; restored (and the caches cleared) after."""

    def replace(module: object, reason: str) -> None:
        monkeypatch.setattr(backends, "_probe", lambda: (module, reason))
        backends._note.cache_clear()

    yield replace
    backends._note.cache_clear()


def test_compiled_without_the_kernels_names_the_install_command(probe):
    """backend="compiled" without usable kernels is one line naming `pip install ./kernels` and the reason."""
    probe(None, "")
    robot = nldob.load_robot("slider")
    with pytest.raises(
        MissingExtraError, match=r"nldob_kernels is not installed; .*`pip install \./kernels`"
    ) as caught:
        nldob.NonlinearDisturbanceObserver(robot, DT, gain=1.0, backend="compiled")
    assert "\n" not in str(caught.value)
    probe(None, "nldob_kernels was built for pin 0.0.1, the installed pin is 9")
    with pytest.raises(MissingExtraError, match=r"built for pin 0\.0\.1"):
        nldob.NonlinearDisturbanceObserver(robot, DT, gain=1.0, backend="compiled")


def test_auto_falls_back_quietly_when_not_installed_and_with_one_note_when_unusable(probe, recwarn):
    """Not installed: Python without a word. Installed for another pin: Python, and one BackendWarning per process."""
    robot = nldob.load_robot("slider")
    probe(None, "")
    assert nldob.NonlinearDisturbanceObserver(robot, DT, gain=1.0).backend == "python"
    assert not [w for w in recwarn if issubclass(w.category, BackendWarning)]
    probe(None, "nldob_kernels was built for pin 0.0.1, the installed pin is 9")
    for _ in range(3):
        assert nldob.NonlinearDisturbanceObserver(robot, DT, gain=1.0).backend == "python"
    notes = [str(w.message) for w in recwarn if issubclass(w.category, BackendWarning)]
    assert notes == [
        "nldob_kernels was built for pin 0.0.1, the installed pin is 9: "
        "using the Python kernels (rebuild: `pip install ./kernels`)"
    ]


def test_python_is_always_python_and_bad_names_are_refused(probe):
    """backend="python" never uses the kernels; an unknown backend, or "compiled" where there is none, is refused."""
    probe(object(), "")  # a usable module that must not be touched
    robot = nldob.load_robot("slider")
    assert nldob.NonlinearDisturbanceObserver(robot, DT, gain=1.0, backend="python").backend == "python"
    with pytest.raises(InvalidParameterError, match=r"^backend 'fast' is not one of auto, python, compiled$"):
        nldob.NonlinearDisturbanceObserver(robot, DT, gain=1.0, backend="fast")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="no compiled kernel"):
        backends.resolve("compiled", compiled=False)


def test_a_mismatched_build_is_not_used(monkeypatch):
    """The probe refuses a module built for another pin version, naming both versions."""

    class Foreign:
        PINOCCHIO_VERSION = "0.0.1"

    real = importlib.import_module
    monkeypatch.setattr(importlib, "import_module", lambda name: Foreign if name == backends.MODULE else real(name))
    backends._probe.cache_clear()
    try:
        module, reason = backends._probe()
        assert module is None
        assert reason == f"nldob_kernels was built for pin 0.0.1, the installed pin is {pin.__version__}"
    finally:
        monkeypatch.undo()
        backends._probe.cache_clear()


def test_the_command_line_refuses_compiled_without_the_kernels_in_one_line(probe, capsys):
    """`nldob bench --backend compiled` without usable kernels exits 2 with one line naming the install command."""
    probe(None, "")
    code = cli.main(["bench", "--quick", "--robots", "slider", "--no-dof-table", "-q", "--backend", "compiled"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err == (
        "nldob bench: error: backend='compiled': nldob_kernels is not installed; "
        "install them with `pip install ./kernels` from nldob's repository"
    )
