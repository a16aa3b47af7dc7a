"""A controller step whose new adaptive state would not be finite (dt = 1e308) fails and
leaves the state as it was, for every kind, through nnadapt.Controller and the C ABI; the
next ordinary step then succeeds (the header's promise; docs/reliability.md)."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

import nnadapt

KINDS = nnadapt.CONTROLLER_KINDS


def scenario(kind):
    sc = nnadapt.load_scenario("3b")
    return sc if kind == "nn_adaptive" else sc.with_controller(kind)


ARGS = (0.0, np.array([0.3, -0.2]), np.array([0.5, 0.1]), np.array([0.4, 0.0]), np.zeros(2), np.zeros(2))


# Whose state a step of 1e308 s sends past the largest float: slotine_li's and lewis_nn's rates are
# O(1); nn_adaptive's put-back brings any finite overshoot back onto its bounded set, so its state
# stays finite either way (and that is what must hold for every kind).
OVERFLOWS = {"slotine_li", "lewis_nn"}


@pytest.mark.parametrize("kind", KINDS)
def test_a_huge_step_leaves_the_python_controllers_state_as_it_was(kind):
    ctl = nnadapt.Controller.from_scenario(scenario(kind))
    before = ctl.state.copy()
    if kind not in OVERFLOWS:
        try:
            ctl.step(*ARGS, 1e308)
        except nnadapt.StepError:
            assert np.array_equal(ctl.state, before)
        assert np.all(np.isfinite(ctl.state))
        return
    with pytest.raises(nnadapt.StepError):
        ctl.step(*ARGS, 1e308)
    assert np.array_equal(ctl.state, before) and np.all(np.isfinite(ctl.state))
    tau = ctl.step(*ARGS, 1e-3)  # not poisoned: the next step works
    assert np.all(np.isfinite(tau)) and not np.array_equal(ctl.state, before)


@pytest.fixture(scope="module")
def lib(capi_dir):
    return ctypes.CDLL(str(capi_dir / "libnnadapt.so"))


@pytest.mark.parametrize("kind", KINDS)
def test_a_huge_step_leaves_the_c_controllers_state_as_it_was(lib, kind):
    lib.nnadapt_controller_state_len.restype = ctypes.c_size_t
    handle, err = ctypes.c_void_p(), ctypes.create_string_buffer(512)
    assert lib.nnadapt_controller_from_toml(scenario(kind).to_toml().encode(), ctypes.byref(handle), err, 512) == 0, err.value
    try:
        n = lib.nnadapt_controller_state_len(handle)
        dbl = ctypes.POINTER(ctypes.c_double)
        state = lambda: (lambda b: (lib.nnadapt_controller_get_state(handle, b.ctypes.data_as(dbl), ctypes.c_size_t(n)), b)[1])(np.zeros(n))  # noqa: E731
        before = state()
        args = [x.ctypes.data_as(dbl) for x in ARGS[1:]]
        tau = np.zeros(2)
        status = lib.nnadapt_controller_step(handle, ctypes.c_double(0.0), *args, ctypes.c_double(1e308), tau.ctypes.data_as(dbl))
        after = state()
        assert np.all(np.isfinite(after))
        if kind not in OVERFLOWS:
            assert status == 0 or np.array_equal(after, before)
            return
        assert status != 0
        assert np.array_equal(after, before)
        assert lib.nnadapt_controller_step(handle, ctypes.c_double(0.0), *args, ctypes.c_double(1e-3), tau.ctypes.data_as(dbl)) == 0
        assert np.all(np.isfinite(tau))
    finally:
        lib.nnadapt_controller_free(handle)
