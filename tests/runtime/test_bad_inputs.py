"""Bad input to LabelPlacer raises PlacerInputError (an RLLabelError) or is handled as documented."""

from __future__ import annotations

import re

import numpy as np
import pytest

from rllabel.envs.config import env_config
from rllabel.errors import RLLabelError
from rllabel.runtime import LabelPlacer, PlacerInputError, PolicyFileError

CFG = env_config("nba")


def still(own, neigh, mask):
    return np.zeros((own.shape[0], 2))


@pytest.fixture
def placer():
    return LabelPlacer(still, config=CFG)


IDS = [1, 2, 3]
POS = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
VEL = np.zeros((3, 2))


def test_error_class():
    assert issubclass(PlacerInputError, RLLabelError) and issubclass(PolicyFileError, RLLabelError)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_positions_raise(placer, bad):
    pos = POS.copy()
    pos[1, 0] = bad
    with pytest.raises(PlacerInputError, match=r"non-finite .* ids \[2\]"):
        placer.update(IDS, pos, VEL)


def test_non_finite_velocities_raise(placer):
    vel = VEL.copy()
    vel[2, 1] = np.nan
    with pytest.raises(PlacerInputError, match="non-finite"):
        placer.update(IDS, POS, vel)


def test_non_finite_dropped_when_asked():
    placer = LabelPlacer(still, config=CFG, invalid="drop")
    pos = POS.copy()
    pos[1] = np.nan
    out = placer.update(IDS, pos, VEL)
    assert out.ids == [1, 3] and out.dropped == [2] and np.isfinite(out.label_pos).all()


@pytest.mark.parametrize("positions,velocities,match", [
    (np.zeros((3, 4)), None, r"positions must have shape \(3, 2\) or \(3, 3\)"),
    (np.zeros((2, 2)), None, "for 3 ids"),
    (np.zeros(6), None, "positions must have shape"),
    (POS, np.zeros((3, 1)), "velocities must have shape"),
    (POS, np.zeros((4, 2)), "velocities must have shape"),
    ([["a", "b"]] * 3, None, "numeric"),
])
def test_wrong_shapes(placer, positions, velocities, match):
    with pytest.raises(PlacerInputError, match=match):
        placer.update(IDS, positions, velocities)


def test_duplicate_and_unhashable_ids(placer):
    with pytest.raises(PlacerInputError, match="unique"):
        placer.update([1, 1, 2], POS, VEL)
    with pytest.raises(PlacerInputError, match="hashable"):
        placer.update([[1], [2], [3]], POS, VEL)
    with pytest.raises(PlacerInputError, match="sequence"):
        placer.update(7, POS, VEL)


def test_zero_objects_is_fine(placer):
    out = placer.update([], np.zeros((0, 2)), np.zeros((0, 2)), dt=0.02)
    assert len(out) == 0


@pytest.mark.parametrize("dt", [-0.01, np.nan, np.inf, "fast", True])
def test_bad_time_step(placer, dt):
    with pytest.raises(PlacerInputError, match="dt must be"):
        placer.update(IDS, POS, VEL, dt=dt)


def _pose(rot, pos=(0.0, -12.0, 11.0)):
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = pos
    return m


@pytest.mark.parametrize("camera,match", [
    (_pose(np.zeros((3, 3))), "not invertible"),
    (_pose(np.array([[1.0, 0, 0], [0, 1.0, 0], [1.0, 1.0, 0]])), "not invertible"),
    (_pose(np.diag([1.0, -1.0, 1.0])), "reflection"),
    (_pose(np.full((3, 3), np.nan)), "non-finite"),
    (np.ones((4, 4)), "not a rigid pose"),
    (np.eye(3), "4 x 4"),
    ((np.zeros(2), np.eye(3)), r"position must have shape \(3,\)"),
])
def test_bad_camera(placer, camera, match):
    with pytest.raises(PlacerInputError, match=match):
        placer.update(IDS, POS, VEL, camera=camera)


@pytest.mark.parametrize("intr,match", [((0.0, 1920, 1080), "field of view"), ((200.0, 1920, 1080), "field of view"),
                                        ((60.0, 0, 1080), "image size"), ((60.0,), "intrinsics"),
                                        ((60.0, 1.5, 1080), "whole pixels"), ((True, 1920, 1080), "booleans")])
def test_bad_intrinsics(placer, intr, match):
    with pytest.raises(PlacerInputError, match=match):
        placer.update(IDS, POS, VEL, intrinsics=intr)
    if len(intr) == 3:
        with pytest.raises(PlacerInputError, match=match):
            LabelPlacer(still, config=CFG, fovy=intr[0], width=intr[1], height=intr[2])


@pytest.mark.parametrize("value", [1e300, -1e30])
def test_absurd_coordinates_raise_without_numpy_warnings(placer, value):
    import warnings

    pos = POS.copy()
    pos[2, 1] = value
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow warning leaking from numpy would fail here
        with pytest.raises(PlacerInputError, match=r"implausible .* ids \[3\]"):
            placer.update(IDS, pos, VEL)
        with pytest.raises(PlacerInputError, match=r"implausible .* ids \[3\]"):
            placer.update(IDS, POS, np.where(np.arange(3)[:, None] == 2, value, VEL))


@pytest.mark.parametrize("threads", [-1, 0, 1.5, True])
def test_bad_thread_counts(threads):
    with pytest.raises(PlacerInputError, match="threads"):
        LabelPlacer(still, config=CFG, threads=threads)


def test_bad_constructor_arguments():
    with pytest.raises(PlacerInputError, match="invalid must be"):
        LabelPlacer(still, config=CFG, invalid="ignore")
    with pytest.raises(PlacerInputError, match="max_frame_dt"):
        LabelPlacer(still, config=CFG, max_frame_dt=0)
    with pytest.raises(PlacerInputError, match="callable"):
        LabelPlacer(42, config=CFG)


def test_policy_returning_wrong_shape():
    placer = LabelPlacer(lambda own, n, m: np.zeros((1, 2)), config=CFG)
    with pytest.raises(PlacerInputError, match="shape"):
        placer.update(IDS, POS, VEL)


def test_policy_nan_actions_mean_no_move():
    placer = LabelPlacer(lambda own, n, m: np.full((own.shape[0], 2), np.nan), config=CFG)
    for _ in range(10):
        out = placer.update(IDS, POS, VEL, dt=0.02)
    assert np.all(out.offsets == 0.0)


def test_bad_policy_files(tmp_path):
    with pytest.raises(PolicyFileError, match="does not exist"):
        LabelPlacer(tmp_path / "missing.onnx")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a model")
    with pytest.raises(PolicyFileError, match="cannot be loaded"):
        LabelPlacer(junk)


def test_onnx_without_rllabel_metadata(tmp_path):
    import onnx
    from onnx import TensorProto, helper

    node = helper.make_node("Identity", ["x"], ["y"])
    graph = helper.make_graph([node], "g", [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1])],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1])])
    path = tmp_path / "other.onnx"
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), str(path))
    with pytest.raises(PolicyFileError, match="not an rllabel policy export"):
        LabelPlacer(path)


NON_REAL = {
    "bool": np.array([[True, False], [False, True], [True, True]]),
    "complex": POS + 1j,
    "object": POS.astype(object),
    "string": POS.astype(str),
}


@pytest.mark.parametrize("argument", ["positions", "velocities"])
@pytest.mark.parametrize("kind", sorted(NON_REAL))
def test_non_real_dtypes_are_refused_by_name(placer, argument, kind):
    """Booleans would become 0/1 m and complex values would lose their imaginary part (with a numpy warning):
    the error names the argument and the dtype instead, and the placer's state is untouched."""
    import warnings

    bad = NON_REAL[kind]
    pos, vel = (bad, VEL) if argument == "positions" else (POS, bad)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's ComplexWarning must not leak
        with pytest.raises(PlacerInputError, match=rf"^{argument} must be numeric \(real .*dtype {re.escape(str(bad.dtype))}"):
            placer.update(IDS, pos, vel)
    assert placer.num_labels == 0


@pytest.mark.parametrize("dtype", [np.int32, np.uint8, np.float32, np.float64])
def test_real_dtypes_still_place(placer, dtype):
    out = placer.update(IDS, POS.astype(dtype), VEL.astype(dtype))
    assert out.ids == IDS and np.isfinite(out.label_pos).all()


def _non_real_arrays():
    from hypothesis import strategies as st
    from hypothesis.extra.numpy import arrays

    dtypes = st.sampled_from([np.bool_, np.complex64, np.complex128, object, "U4", "S4", "datetime64[s]",
                              "timedelta64[s]"])
    return st.tuples(dtypes, st.sampled_from([2, 3])).flatmap(
        lambda d: arrays(d[0], (3, d[1]), elements=st.just(np.zeros(1, d[0])[0])) if d[0] is object
        else arrays(d[0], (3, d[1])))


def test_any_non_real_dtype_for_either_argument_is_refused():
    """Property: every bool, complex, object, text, bytes or date array as positions or as velocities."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @settings(max_examples=150, deadline=None)
    @given(bad=_non_real_arrays(), argument=st.sampled_from(["positions", "velocities"]))
    def check(bad, argument):
        placer = LabelPlacer(still, config=CFG)
        pos, vel = (bad, VEL) if argument == "positions" else (POS, bad)
        with pytest.raises(PlacerInputError, match=rf"^{argument} must be numeric \(real .*dtype {re.escape(str(bad.dtype))}"):
            placer.update(IDS, pos, vel)

    check()


def test_bad_observation_frames():
    with pytest.raises(PlacerInputError, match="observation.frame must be one of"):
        LabelPlacer(still, config=CFG, frame="head")
    with pytest.raises(PlacerInputError, match="aim_point must be a world point"):
        LabelPlacer(still, config=CFG, frame="aim", aim_point=[[0.0, 0.0, 0.0]])
    with pytest.raises(PlacerInputError, match="three finite numbers"):
        LabelPlacer(still, config=CFG, frame="aim", aim_point=[0.0, np.inf, 0.0])
    with pytest.raises(PlacerInputError, match="numeric"):
        LabelPlacer(still, config=CFG, frame="aim", aim_point=["a", "b", "c"])
    # An aim point where the camera stands gives no direction: refused before the frame changes anything.
    with pytest.raises(PlacerInputError, match="where the camera is"):
        LabelPlacer(still, config=CFG, frame="aim", aim_point=(0.0, -12.0, 11.0))  # the authors' camera position
    placer = LabelPlacer(still, config=CFG, frame="aim", aim_point=(0.0, 0.0, 2.0))
    with pytest.raises(PlacerInputError, match="where the camera is"):
        placer.update(IDS, POS, VEL, camera=(np.array([0.0, 0.0, 2.0]), np.eye(3)), dt=0.1)
    assert placer.num_labels == 0 and len(placer.update(IDS, POS, VEL, dt=0.1)) == 3  # still usable
    ok = LabelPlacer(still, config=CFG, frame="aim", aim_point=(0.0, 5.0))  # a ground point (z = 0)
    assert ok.config.observation.aim_point == (0.0, 5.0, 0.0)
    assert len(ok.update(IDS, POS, VEL, dt=0.1)) == 3
