"""Helpers shared by the CLI tests."""

from mimopi.cli import main


def run(capsys, *argv):
    """Exit code, stdout and stderr of ``mimopi ARGV``, run in this process."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_usage_error(code, err, needle):
    """A bad command line: exit 2 and one line on stderr, containing ``needle``, without a traceback."""
    assert code == 2, err
    assert needle in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
