import os
import subprocess
import sys

import pytest

from lfsim import _llvm


def test_chosen_library_is_recent_enough():
    path = os.environ.get("DRJIT_LIBLLVM_PATH")
    assert path and os.path.isfile(path)
    major = _llvm.llvm_major(path)
    assert major is None or major >= _llvm.MIN_LLVM_MAJOR


def test_drjit_runs_on_chosen_llvm_in_clean_process():
    # A fresh interpreter without DRJIT_LIBLLVM_PATH: lfsim must pick a working LLVM by itself.
    env = {k: v for k, v in os.environ.items() if k != "DRJIT_LIBLLVM_PATH"}
    code = ("import lfsim, drjit as dr; from drjit.llvm import Float; "
            "x = dr.minimum(dr.arange(Float, 4), 2.0); print(list(x))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[0.0, 1.0, 2.0, 2.0]"


def test_version_from_file_names():
    assert _llvm._major_from_name("/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1") == 15
    assert _llvm._major_from_name("/usr/lib/llvm-19/lib/libLLVM.so.19.1") == 19


def test_old_system_llvm_is_never_chosen(monkeypatch):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    monkeypatch.delitem(sys.modules, "drjit", raising=False)
    monkeypatch.setattr(_llvm, "candidates", lambda: ["/usr/lib/x86_64-linux-gnu/libLLVM-15.so"])
    with pytest.raises(_llvm.LLVMNotFoundError, match="karellen-llvm-core"):
        _llvm.ensure_llvm()


def test_missing_user_path_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", "/nonexistent/libLLVM.so")
    with pytest.raises(_llvm.LLVMNotFoundError, match="does not exist"):
        _llvm.ensure_llvm()


def test_user_path_is_honoured(monkeypatch):
    path = os.environ["DRJIT_LIBLLVM_PATH"]
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", path)
    assert _llvm.ensure_llvm() == path
