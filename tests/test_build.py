"""The build stage (hapticgen.build): compiler errors quote the command, files are written atomically."""

import pytest

from hapticgen.build import BuildError, compile_shared, write_files


def test_compile_error_quotes_command(tmp_path):
    (tmp_path / "bad.c").write_text("int f(void) { return undefined_symbol; }\n")
    with pytest.raises(BuildError, match="undefined_symbol") as exc:
        compile_shared([str(tmp_path / "bad.c")], str(tmp_path / "bad.so"))
    assert "-Werror" in str(exc.value)


def test_write_files_is_atomic(tmp_path):
    out = tmp_path / "out"
    write_files({"a.txt": "one"}, str(out))

    class Boom(str):
        def __str__(self):
            raise RuntimeError("boom")

    with pytest.raises(TypeError):
        write_files({"a.txt": "two", "b.txt": 3}, str(out))  # the second file cannot be written
    assert (out / "a.txt").read_text() == "one" and not (out / "b.txt").exists()


def test_write_files_rolls_back_a_failure_between_moves(tmp_path, monkeypatch):
    """A failure while the files are moved into place (a full disk on the third file) restores the old files and
    removes the new ones: out_dir is left as it was, and nothing is left beside it."""
    import os

    out = tmp_path / "out"
    write_files({"a.txt": "old a", "b.txt": "old b"}, str(out))
    real_replace = os.replace
    calls = {"n": 0}

    def failing_replace(src, dst):
        if os.path.basename(str(dst)) == "c.txt":
            raise OSError(28, "No space left on device")
        calls["n"] += 1
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError, match="No space"):
        write_files({"a.txt": "new a", "b.txt": "new b", "c.txt": "new c"}, str(out))
    monkeypatch.setattr(os, "replace", real_replace)
    assert calls["n"] >= 4   # a and b were replaced before c failed
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", "b.txt"]
    assert (out / "a.txt").read_text() == "old a" and (out / "b.txt").read_text() == "old b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_write_files_into_a_new_directory_leaves_nothing_on_failure(tmp_path, monkeypatch):
    import os

    real_replace = os.replace

    def failing_replace(src, dst):
        if os.path.basename(str(dst)) == "b.txt":
            raise OSError(30, "Read-only file system")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError):
        write_files({"a.txt": "a", "b.txt": "b"}, str(tmp_path / "new"))
    monkeypatch.setattr(os, "replace", real_replace)
    assert list(tmp_path.iterdir()) == []


def test_build_without_out_dir_leaves_no_temporary_directory(tmp_path, monkeypatch):
    """A controller built for the tests or the simulator (no out_dir) is loaded and still callable after its
    temporary directory is gone; neither a success nor a compile error leaves a directory behind (the suite used
    to leave one per build: thousands in /tmp)."""
    import tempfile

    import numpy as np

    from hapticgen.build import build
    from hapticgen.pipeline import generate

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    import hapticgen

    files, ctx, _ = generate(hapticgen.derive("hapkit"))
    ctrl = build(files, ctx)
    assert list(tmp_path.iterdir()) == [] and ctrl.workdir is None
    assert ctrl.init() == 0
    rc, tau = ctrl.step([0.01], [0.0], [0.0])
    assert rc == 0 and np.isfinite(tau).all()
    with pytest.raises(BuildError):
        build({**files, f"{ctx['prefix']}.c": files[f"{ctx['prefix']}.c"] + "\nint broken(void) { return x; }\n"}, ctx)
    assert list(tmp_path.iterdir()) == []
