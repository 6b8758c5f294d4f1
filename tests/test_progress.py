"""Console progress: decile lines off a terminal, tqdm bars with an ETA on one; nothing printed twice or glued."""

from __future__ import annotations

import io

from kkv_analysis.progress import ConsoleProgress

LONG = "C3 strong disturbance and unmodelled dynamics, with a name longer than forty characters"


def test_log_form_prints_each_decile_once_and_the_full_run_name():
    buf = io.StringIO()
    p = ConsoleProgress(buf)  # a StringIO is no terminal
    for k in range(0, 21):
        p(LONG, 0, 2, 0.1 * k, 2.0)
    p(LONG, 0, 2, 2.0, 2.0)  # the end of the run reported again
    lines = buf.getvalue().splitlines()
    assert len(lines) == 11 and all(line.startswith(f"[1/2] {LONG}: t = ") for line in lines)
    assert lines[-1] == f"[1/2] {LONG}: t = 2.00 / 2 s"
    assert "\r" not in buf.getvalue()


def test_terminal_form_has_an_eta_and_closes_a_run_that_stops_early():
    buf = io.StringIO()
    p = ConsoleProgress(buf, tty=True)
    p("V1 literal", 0, 2, 0.0, 2.0)
    p("V1 literal", 0, 2, 0.0006, 2.0)  # stops early: the next run starts
    p(LONG, 1, 2, 1.0, 2.0)
    p(LONG, 1, 2, 2.0, 2.0)
    p(LONG, 1, 2, 2.0, 2.0)  # reported twice at its end: one final line
    p.close()
    out = buf.getvalue()
    assert LONG in out  # not cut to 40 characters
    assert "<" in out  # tqdm's [elapsed<remaining]
    # on a terminal a bar redraws its line with carriage returns: one finished line per run, each ended by a
    # newline, so no run's final line is printed twice and nothing is glued onto the last bar
    lines = out.split("\n")
    assert len(lines) == 3 and lines[-1] == ""
    assert lines[0].split("\r")[-1].startswith("[1/2] V1 literal:")
    assert lines[1].split("\r")[-1].startswith(f"[2/2] {LONG}: 100%")


def test_counts_and_notes():
    buf = io.StringIO()
    p = ConsoleProgress(buf)
    for k in range(1, 5):
        p.items(f"eq{k}", k, 4)
    p.samples(10, 10, 1, 5.0)
    p.note("kkv: compiling the engine (first use)")
    lines = buf.getvalue().splitlines()
    assert lines[-3] == "[100 %] items 4/4, last: eq4"
    assert lines[-2] == "[100 %] samples 10/10, 5.00/s, 1 not completed"
    assert lines[-1] == "kkv: compiling the engine (first use)"
    tty = io.StringIO()
    q = ConsoleProgress(tty, tty=True)
    q.points("pitch = 10", 3, 4, 2.0)
    q.close()
    assert "3/4" in tty.getvalue() and "last: pitch = 10" in tty.getvalue()
