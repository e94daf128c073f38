"""The C export: compiled with the system's C compiler, checked against Python on a grid."""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import numpy as np
import pytest

import twocars
from agents.export import export_c, fixed_point_error_bound
from agents.facl import FACL, ImprovedFACL

CC = shutil.which("cc") or shutil.which("gcc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler")


def compile_shared(tmp_path, source, name):
    c = tmp_path / f"{name}.c"
    c.write_text(source)
    lib = tmp_path / f"lib{name}.so"
    subprocess.run(
        [CC, "-std=c99", "-Wall", "-Werror", "-O2", "-shared", "-fPIC", "-o", str(lib), str(c)],
        check=True,
    )
    return ctypes.CDLL(str(lib))


@pytest.fixture
def trained():
    agent = FACL(twocars.make_config(), seed=0)
    rng = np.random.default_rng(0)
    agent.chi = (np.array(agent.chi) + rng.normal(0, 0.5, 25)).tolist()  # a table unlike Table 3
    return agent


@pytest.mark.parametrize("cls", [FACL, ImprovedFACL])
def test_float_export_matches_python(tmp_path, trained, cls):
    agent = trained if cls is FACL else ImprovedFACL(twocars.make_config())
    lib = compile_shared(tmp_path, export_c(agent, "ctrl"), "ctrl")
    lib.ctrl.restype = ctypes.c_float
    lib.ctrl.argtypes = [ctypes.POINTER(ctypes.c_float * 2)]
    system = agent.actor_system()
    (lo0, hi0), (lo1, hi1) = [(p.low * 1.4, p.high * 1.4) for p in system.partitions]
    worst = 0.0
    for a in np.linspace(lo0, hi0, 37):
        for b in np.linspace(lo1, hi1, 37):
            want = float(np.clip(system(np.array([a, b])), -1, 1))
            got = lib.ctrl(ctypes.byref((ctypes.c_float * 2)(a, b)))
            worst = max(worst, abs(got - want))
    assert worst < 1e-5


def test_fixed_point_export_within_its_bound(tmp_path, trained):
    lib = compile_shared(tmp_path, export_c(trained, "ctrl_q", fixed_point=True), "ctrl_q")
    lib.ctrl_q.restype = ctypes.c_int32
    lib.ctrl_q.argtypes = [ctypes.POINTER(ctypes.c_int32 * 2)]
    system = trained.actor_system()
    bound = fixed_point_error_bound(trained)
    worst = 0.0
    for a in np.linspace(-3.0, 3.0, 41):
        for b in np.linspace(-2.0, 2.0, 41):
            want = float(np.clip(system(np.array([a, b])), -1, 1))
            q = (ctypes.c_int32 * 2)(round(a * 65536), round(b * 65536))
            worst = max(worst, abs(lib.ctrl_q(ctypes.byref(q)) / 65536 - want))
    assert worst <= bound < 5e-3


def test_export_rejects_bad_names(trained):
    with pytest.raises(ValueError, match="C identifier"):
        export_c(trained, "2bad name")
    with pytest.raises(TypeError, match="cannot export"):
        export_c(object())
