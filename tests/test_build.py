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
