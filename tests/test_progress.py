"""The progress line: rewritten in place on a terminal, plain lines into a file or a pipe."""
import io

from mission.progress import PLAIN_EVERY, progress_printer


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_into_a_pipe_progress_is_plain_lines_now_and_then():
    out = io.StringIO()
    show, finish = progress_printer(out)
    for second in range(2 * PLAIN_EVERY):
        show(f"t={second} s")
    finish()
    assert "\r" not in out.getvalue()
    assert out.getvalue().splitlines() == ["t=0 s", f"t={PLAIN_EVERY} s"]


def test_on_a_terminal_the_line_is_rewritten_in_place():
    out = _Terminal()
    show, finish = progress_printer(out)
    show("t=0 s")
    show("t=1 s")
    finish()
    assert out.getvalue() == "\rt=0 s\rt=1 s\n"
