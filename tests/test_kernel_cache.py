"""The per-user kernel cache (vanet.kernels.cache): where it is, its key, its store across processes.

The store's locking and atomic writes are exercised with cheap artefacts (a few bytes written by a
Python callback); one slow test compiles a real kernel and loads it in a second process.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import torch
from cache_cases import TRIVIAL, axpy
from conftest import ROOT

from vanet.errors import VanetError
from vanet.kernels import cache
from vanet.kernels.cache import KernelKey

F64 = torch.float64


def run_python(code: str) -> subprocess.Popen:
    """A second Python process running ``code`` with this checkout first on its path."""
    path = os.pathsep.join((str(ROOT), str(ROOT / "tests"), os.environ.get("PYTHONPATH", "")))
    env = {**os.environ, "PYTHONPATH": path}
    return subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(code)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def finished(proc: subprocess.Popen) -> str:
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    return out


def test_the_cache_directory_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(cache.ENV, str(tmp_path / "mine"))
    assert cache.cache_dir() == tmp_path / "mine"
    monkeypatch.delenv(cache.ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.cache_dir() == tmp_path / "xdg" / "vanet" / "kernels"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache.cache_dir() == tmp_path / "home" / ".cache" / "vanet" / "kernels"


def test_the_tests_use_a_temporary_cache(kernel_cache, tmp_path_factory):
    assert cache.cache_dir() == kernel_cache
    assert kernel_cache.is_relative_to(tmp_path_factory.getbasetemp())


KEY = KernelKey("test.kernel", {"links": 3, "axes": ["z", "z", "z"]}, F64, batch=4)


def test_the_key_changes_with_everything_it_stands_for():
    same = KernelKey("test.kernel", {"axes": ["z", "z", "z"], "links": 3}, F64, batch=4)
    assert same.digest() == KEY.digest()  # the structure's key order does not matter
    others = [
        KernelKey("test.other", KEY.structure, F64, batch=4),
        KernelKey("test.kernel", {"links": 4, "axes": ["z", "z", "z"]}, F64, batch=4),
        KernelKey("test.kernel", KEY.structure, torch.float32, batch=4),
        KernelKey("test.kernel", KEY.structure, F64, device="cuda", batch=4),
        KernelKey("test.kernel", KEY.structure, F64, batch=8),
        KernelKey("test.kernel", KEY.structure, F64, batch=None),
        KernelKey("test.kernel", KEY.structure, F64, batch=4, options={"cpp_wrapper": True}),
        KernelKey("test.kernel", KEY.structure, F64, batch=4, modules=("vanet.kernels.cache",)),
    ]
    digests = {k.digest() for k in others} | {KEY.digest((True,))}
    assert KEY.digest() not in digests and len(digests) == len(others) + 1
    assert KEY.description()["torch"] == torch.__version__


def test_a_source_edited_while_a_process_runs_keeps_that_process_key(tmp_path, monkeypatch):
    # the process runs the code it read: a package compiled from it must not be stored under
    # the edited file's digest (a later process would load the old code as the new)
    module = tmp_path / "kernel_source_held.py"
    module.write_text("def f(x):\n    return x + 1.0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    key = KernelKey("test.kernel", {}, F64, modules=("kernel_source_held",))
    before = key.digest()
    module.write_text("def f(x):\n    return x + 2.0\n")
    assert key.digest() == before


@pytest.mark.slow
def test_a_changed_source_changes_the_key_in_a_new_process(tmp_path, monkeypatch):
    module = tmp_path / "kernel_source_probe.py"
    module.write_text("def f(x):\n    return x + 1.0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    before = KernelKey("test.kernel", {}, F64, modules=("kernel_source_probe",)).digest()
    module.write_text("def f(x):\n    return x + 2.0\n")
    probe = (
        "import torch; from vanet.kernels.cache import KernelKey; "
        "print(KernelKey('test.kernel', {}, torch.float64, modules=('kernel_source_probe',)).digest())"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path])}
    fresh = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True)
    assert fresh.returncode == 0, fresh.stderr
    assert fresh.stdout.strip() not in ("", before)
    module.write_text("def f(x):\n    return x + 1.0\n")
    again = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True)
    assert again.stdout.strip() == before  # the same source, the same key


def test_a_module_without_a_source_file_is_refused():
    with pytest.raises(VanetError, match="no Python source"):
        KernelKey("t", {}, F64, modules=("no_such_module_here",)).digest()


def test_batch_buckets_are_powers_of_two():
    assert [cache.bucket(b) for b in (1, 2, 3, 4, 5, 1000, 1024, 1025)] == [
        1, 2, 4, 4, 8, 1024, 1024, 2048
    ]  # fmt: skip
    with pytest.raises(VanetError):
        cache.bucket(0)


def test_one_row_on_the_cpu_gets_the_single_row_key():
    one = cache.for_rows(TRIVIAL, 1)
    assert one.batch == 1 and one.options == {**TRIVIAL.options, **cache.STACK}
    assert one.digest() != TRIVIAL.digest()
    assert cache.for_rows(TRIVIAL, 2) is TRIVIAL  # a batch: the dynamic kernel
    cuda = KernelKey("test.axpy", {"columns": 3}, F64, device="cuda", modules=TRIVIAL.modules)
    assert cache.for_rows(cuda, 1) is cuda  # inductor stack-allocates CPU buffers only
    bucketed = KernelKey("test.axpy", {"columns": 3}, F64, batch=4, modules=TRIVIAL.modules)
    assert cache.for_rows(bucketed, 1) is bucketed  # a fixed bucket stays what it is


def write_text(text: str):
    def produce(path: Path) -> dict:
        path.write_text(text)
        return {"cpu_seconds": 0.5}

    return produce


def test_an_artefact_is_produced_once_and_then_loaded(own_cache):
    calls = []

    def produce(path: Path) -> dict:
        calls.append(path)
        path.write_text("first")
        return {"cpu_seconds": 1.5}

    desc = KEY.description()
    assert cache.artefact(KEY.digest(), produce, Path.read_text, desc) == "first"
    assert cache.artefact(KEY.digest(), write_text("second"), Path.read_text, desc) == "first"
    assert len(calls) == 1 and calls[0].parent == own_cache and calls[0].name.startswith(".tmp-")
    (entry,) = cache.entries()
    assert entry.path == own_cache / f"{KEY.digest()}.pt2"
    assert entry.key["structure"] == {"axes": ["z", "z", "z"], "links": 3}
    assert entry.cpu_seconds == 1.5
    names = sorted(p.name for p in own_cache.iterdir())
    assert names == sorted(f"{KEY.digest()}{s}" for s in (".json", ".lock", ".pt2"))


def test_a_failed_produce_leaves_nothing_behind(own_cache):
    def produce(path: Path) -> dict:
        path.write_text("half")
        raise RuntimeError("the compiler died")

    with pytest.raises(RuntimeError, match="compiler died"):
        cache.artefact(KEY.digest(), produce, Path.read_text, KEY.description())
    assert sorted(p.name for p in own_cache.iterdir()) == [f"{KEY.digest()}.lock"]
    assert cache.entries() == []


def test_clear_removes_only_what_the_cache_wrote(own_cache):
    cache.artefact(KEY.digest(), write_text("x"), Path.read_text, KEY.description())
    (own_cache / "notes.txt").write_text("mine")
    (own_cache / "model.pt2").write_text("mine too")
    (own_cache / ".tmp-abc.pt2").write_text("a compile that was killed")
    assert cache.clear() == 4  # the package, its sidecar, its lock and the killed temporary
    assert sorted(p.name for p in own_cache.iterdir()) == ["model.pt2", "notes.txt"]
    assert cache.entries() == []


PRODUCER = """
    import json, os, sys, time
    from pathlib import Path
    from vanet.kernels import cache

    def produce(path):
        time.sleep(1.0)  # long enough for the other process to ask meanwhile
        path.write_text(str(os.getpid()))
        return {{"cpu_seconds": 1.0}}

    got = cache.artefact({digest!r}, produce, Path.read_text, {{}})
    print(json.dumps({{"pid": os.getpid(), "got": got}}))
"""


@pytest.mark.slow
def test_two_processes_asking_at_once_produce_one_artefact(own_cache):
    code = PRODUCER.format(digest=KEY.digest())
    procs = [run_python(code) for _ in range(2)]
    results = [json.loads(finished(p)) for p in procs]
    producer = {r["got"] for r in results}
    assert len(producer) == 1  # both read the one artefact ...
    assert producer <= {str(r["pid"]) for r in results}  # ... that one of them produced
    assert (own_cache / f"{KEY.digest()}.pt2").read_text() == producer.pop()
    assert not [p for p in own_cache.iterdir() if p.name.startswith(".tmp-")]


SECOND = """
    import json, sys, torch
    from cache_cases import axpy, TRIVIAL
    from vanet.kernels import cache

    a, x = torch.tensor([2.0, 3.0], dtype=torch.float64), torch.ones(2, 3, dtype=torch.float64)
    got = cache.compiled(TRIVIAL, axpy, (a, x), batched=(True, True))(a[:1], x[:1])
    diff = max(float((g - w).abs().max()) for g, w in zip(got, axpy(a[:1], x[:1])))
    inductor = "torch._inductor" in sys.modules
    print(json.dumps({"stats": dict(cache.STATS), "diff": diff, "inductor": inductor}))
"""


@pytest.mark.slow
def test_a_second_process_loads_the_compiled_kernel_without_compiling():
    a = torch.tensor([0.5, -1.0, 2.0], dtype=F64)
    x = torch.linspace(0, 1, 9, dtype=F64).reshape(3, 3)
    before = cache.STATS["compiled"]
    kernel = cache.compiled(TRIVIAL, axpy, (a, x), batched=(True, True))
    assert cache.STATS["compiled"] == before + 1  # this session's cache started empty
    y, s = kernel(a, x)
    want_y, want_s = axpy(a, x)
    # the same operations in compiled C++: rounding differences only (a few ulp of O(1) values)
    torch.testing.assert_close(y, want_y, atol=1e-15, rtol=0)
    torch.testing.assert_close(s, want_s, atol=1e-15, rtol=0)
    assert cache.compiled(TRIVIAL, axpy, (a, x), batched=(True, True)) is kernel  # the memo
    other = run_python(SECOND)
    result = json.loads(finished(other))
    assert result["stats"].get("compiled", 0) == 0 and result["stats"]["loaded"] == 1
    assert result["diff"] <= 1e-15  # one row: another batch size on the dynamic batch axis
    assert not result["inductor"]  # loading needs no compiler: its import alone costs seconds
    changed = KernelKey("test.axpy", {"columns": 4}, F64, batch=None, modules=TRIVIAL.modules)
    assert cache.lookup(changed, (True, True)) is None  # a changed structure is compiled anew


@pytest.mark.slow
def test_a_single_row_kernel_keeps_its_temporaries_on_the_stack_after_another_compile(own_cache):
    # inductor picks its C++ wrapper once per process, at the first compile: the cache sets it
    # for each compile, so the order of the two kernels does not matter
    a = torch.tensor([0.5, -1.0, 2.0], dtype=F64)
    x = torch.linspace(0, 1, 9, dtype=F64).reshape(3, 3)
    batch = cache.compiled(TRIVIAL, axpy, (a, x), batched=(True, True))
    key, found = cache.find(TRIVIAL, 1, (True, True))
    assert found is batch  # only the batch's kernel is cached: it serves one row (auto)
    assert cache.find(TRIVIAL, 1, (True, True), exact=True) == (key, None)  # compiled: its own
    one = cache.compiled(key, axpy, (a[:1], x[:1]), batched=(True, True))
    assert one.reuses_outputs and not batch.reuses_outputs
    assert cache.find(TRIVIAL, 1, (True, True)) == (key, one)
    first, second = one(a[:1], x[:1]), one(a[2:], x[2:])
    assert all(f.data_ptr() == g.data_ptr() for f, g in zip(first, second))  # its own buffers
    # axpy of O(1) numbers: one rounding each, ~1e-16; 1e-15 leaves room for a fused multiply-add
    torch.testing.assert_close(second[0], axpy(a[2:], x[2:])[0], atol=1e-15, rtol=0)
    again = batch(a, x)
    assert again[0].data_ptr() != batch(a, x)[0].data_ptr()  # a batch's: fresh tensors


def test_vanet_cache_lists_and_clears(own_cache, capsys):
    from vanet.app.cli import main

    cache.artefact(KEY.digest(), write_text("x"), Path.read_text, KEY.description())
    assert main(["cache"]) == 0
    listing = capsys.readouterr().out
    assert f"{own_cache}: 1 compiled kernels" in listing
    assert "test.kernel [axes=['z', 'z', 'z'], links=3] float64 cpu batch 4" in listing
    assert main(["cache", "--clear"]) == 0
    assert f"removed 3 files from {own_cache}" in capsys.readouterr().out
    assert cache.entries() == []
