"""Every snippet of the README and of docs/ runs: each ```python block, and each ``mimopi ...`` command line parses.

The Python blocks of one file run in order in one namespace (a later block may use an earlier
one's names), in a temporary directory; a block that imports python-control is skipped when the
``control`` extra is absent. Command lines are parsed by the CLI's own parser (no command is
run): an unknown option, a literal ``[--option]`` or a malformed value is caught here.
"""

import importlib.util
import pathlib
import re
import shlex

import pytest

from mimopi.cli import UsageError, _attach_negative_values, build_parser

ROOT = pathlib.Path(__file__).resolve().parent.parent
FILES = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))
HAS_CONTROL = importlib.util.find_spec("control") is not None


def python_blocks(path):
    return re.findall(r"```python\n(.*?)```", path.read_text(encoding="utf-8"), re.S)


def command_lines(path):
    """``mimopi ...`` lines of the code blocks (``$ `` prompts and ``\\`` continuations joined, comments cut)."""
    out = []
    for block in re.findall(r"```[a-z]*\n(.*?)```", path.read_text(encoding="utf-8"), re.S):
        text = re.sub(r"\\\n\s*", " ", block)
        for line in text.splitlines():
            line = line.strip().removeprefix("$ ")
            if line.startswith("mimopi ") or line == "mimopi":
                out.append(shlex.split(line, comments=True))
    return out


@pytest.mark.parametrize("path", [pytest.param(p, id=p.name) for p in FILES if python_blocks(p)])
def test_python_snippets_run(path, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    names = {"__name__": "__snippet__"}
    blocks = python_blocks(path)
    first = 1 if path.name == "README.md" else 0  # the README's first block: tests/test_readme.py runs it
    for i, block in enumerate(blocks[first:], start=first):
        if "import control" in block and not HAS_CONTROL:
            continue
        exec(compile(block, f"{path.name} block {i + 1}", "exec"), names)
    import matplotlib.pyplot as plt

    plt.close("all")
    out = capsys.readouterr().out
    for expected in PRINTED.get(path.name, ()):
        assert expected in out, f"{path.name}: the snippet's comment says {expected!r}; printed:\n{out}"


#: What the snippets' comments say they print (a snippet whose numbers drift fails here).
PRINTED = {
    "README.md": ("paper False None", "lyapunov True 1.561", "lmi True 1.017", "[False  True] True"),
    "falsify.md": ("True",),
    "control.md": ("0.01105 0.20027", "weights: gamma bounds the gain from W_w dw/dt to diag(I, W_z) s"),
    "levels.md": ("optimal",),
}


@pytest.mark.parametrize("path", [pytest.param(p, id=p.name) for p in FILES if command_lines(p)])
def test_command_lines_parse(path):
    parser = build_parser()
    for argv in command_lines(path):
        try:
            args = parser.parse_args(_attach_negative_values(argv[1:]))
        except UsageError as exc:
            pytest.fail(f"{path.name}: `{shlex.join(argv)}` does not parse: {exc}")
        assert argv[1:] == [] or getattr(args, "func", None), shlex.join(argv)


def test_the_command_line_check_catches_literal_brackets(tmp_path):
    bad = tmp_path / "bad.md"
    bad.write_text("```\nmimopi certify --level lmi [--partition 3]\n```\n")
    (argv,) = command_lines(bad)
    with pytest.raises(UsageError):
        build_parser().parse_args(_attach_negative_values(argv[1:]))


def test_help_shows_no_object_reprs_and_no_rst_literals(capsys):
    """``help(mimopi.simulate)`` shows its defaults readably; ``mimopi CMD --help`` shows no RST markup."""
    import inspect

    import mimopi
    from mimopi.cli import COMMANDS, main

    for name in mimopi.__all__:
        obj = getattr(mimopi, name)
        if callable(obj) and not inspect.isclass(obj):
            assert not re.search(r"object at 0x", str(inspect.signature(obj))), name
    for command in [None, *COMMANDS]:
        with pytest.raises(SystemExit):
            main(([command] if command else []) + ["--help"])
        out = capsys.readouterr().out
        assert "usage: mimopi" in out and "``" not in out, command
