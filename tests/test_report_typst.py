"""Tests of the typst document builder and figure export."""

from __future__ import annotations

import io
import re
import warnings

import numpy as np
import pypdf
import pytest

from kkv_analysis.errors import ReportError
from kkv_analysis.report import Document, escape, figure_svg, fmt

SPECIALS = "back\\slash #hash $100 a_b 5 * 3 `tick` <lt> @at [br] ~tilde"
LINE_START = "= not-heading\n- not-bullet\n+ not-enum\n/ not-term: x\n1. not-list"
SHORTHANDS = "a -- b --- c ... 'single' \"double\" // not a comment /* nor this */"


def _figure():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4, 3))
    t = np.linspace(0.0, 1.0, 50)
    ax.plot(t, np.sin(2 * np.pi * t), label="x_d")
    ax.set_xlabel("t [s]")
    ax.legend()
    return fig


def _document() -> Document:
    doc = Document("KKV report #1: x_d $100", subtitle="subtitle * with _specials_")
    doc.heading("Overview")
    doc.paragraph(SPECIALS)
    doc.paragraph(LINE_START)
    doc.paragraph(SHORTHANDS)
    doc.table(
        ["case", "rms", "count"],
        [
            ["nominal", 0.0123456, 3],
            ["faulty", float("nan"), np.int64(-2)],
            ["diverged", float("inf"), 0],
        ],
        caption="Tracking error",
    )
    doc.heading("Results for x_d #2", level=2)
    doc.markup("Inline `raw_code()` in monospace.")
    doc.figure(figure_svg(_figure()), "Reference x_d(t)", width="80%")
    doc.bullets(["first item", "second #item", 2.5])
    doc.key_values({"config": "study_a.toml", "gain": 1.5e-3})
    doc.page_break()
    doc.heading("Appendix")
    doc.paragraph("last page")
    return doc


def _pages_text(pdf: bytes) -> list[str]:
    reader = pypdf.PdfReader(io.BytesIO(pdf))
    return [page.extract_text() for page in reader.pages]


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    base = tmp_path_factory.mktemp("pdf")
    first = _document().write_pdf(base / "a" / "report.pdf")
    second = _document().write_pdf(base / "b" / "other.pdf")
    return first, second


def test_pdf_is_byte_deterministic(written):
    first, second = written
    a, b = first.read_bytes(), second.read_bytes()
    assert a.startswith(b"%PDF-")
    assert a == b
    # Neither the temporary compile directory nor a date reaches the file.
    assert b"kkv-typst-" not in a
    assert b"/CreationDate" not in a and b"/ModDate" not in a


def test_pdf_text_is_literal(written):
    pages = _pages_text(written[0].read_bytes())
    assert len(pages) == 2  # one forced page break
    text = "\n".join(pages)
    flat = " ".join(text.split())
    assert "KKV report #1: x_d $100" in flat
    assert "subtitle * with _specials_" in flat
    assert " ".join(SPECIALS.split()) in flat
    for piece in ("#hash", "$100", "a_b", "5 * 3", "[br]", "~tilde", "<lt>", "@at"):
        assert piece in flat
    # Line-start markers stay text and lines are kept.
    for line in LINE_START.splitlines():
        assert line in text.splitlines()
    # Shorthands are not applied: no dashes, ellipsis or curly quotes.
    assert " ".join(SHORTHANDS.split()) in flat
    shorthand_line = next(line for line in text.splitlines() if line.startswith("a "))
    assert not set("\u2013\u2014\u2026\u2018\u2019\u201c\u201d") & set(shorthand_line)
    assert not set("\u2013\u2026\u2018\u2019\u201c\u201d") & set(text)  # the em dash is the NaN cell's only
    # Table cells: float with 4 significant digits, NaN as an em dash (no number), inf as the symbol, ints, bullets.
    assert "nominal 0.01235 3" in flat
    assert "faulty \u2014 -2" in flat
    assert "diverged \u221e 0" in flat
    assert "second #item" in flat
    assert "1.1 Results for x_d #2" in flat
    assert "raw_code()" in flat
    assert "gain 0.0015" in flat
    assert "Appendix" in pages[1] and "last page" in pages[1]
    assert "Appendix" not in pages[0]
    assert pages[0].rstrip().endswith("1 / 2")


def test_pdf_metadata_title(written):
    reader = pypdf.PdfReader(str(written[0]))
    assert reader.metadata.title == "KKV report #1: x_d $100"


def test_source_preamble_and_figure_reference():
    doc = _document()
    src = doc.source()
    assert src.startswith('#set document(title: "KKV report #1: x_d $100", date: none)')
    assert 'paper: "a4"' in src and "numbering:" in src
    assert 'image("fig-001.svg", width: 80%)' in src
    assert list(doc._files) == ["fig-001.svg"]


def test_broken_markup_raises_and_leaves_no_file(tmp_path):
    doc = Document("broken")
    doc.paragraph("fine")
    doc.markup("#nonexistent_function()")
    target = tmp_path / "out" / "broken.pdf"
    with pytest.raises(ReportError) as info:
        doc.write_pdf(target)
    message = str(info.value)
    assert str(target) in message
    assert "nonexistent_function" in message
    assert not target.exists()
    with pytest.raises(ReportError, match="nonexistent_function"):
        doc.to_pdf_bytes()


def test_broken_markup_keeps_existing_target(tmp_path):
    target = tmp_path / "report.pdf"
    target.write_bytes(b"previous report")
    doc = Document("broken")
    doc.markup("#nonexistent_function()")
    with pytest.raises(ReportError):
        doc.write_pdf(target)
    assert target.read_bytes() == b"previous report"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.pdf"]


def test_raw_markup_and_no_typst_warnings():
    doc = Document("math")
    doc.markup("The reference is $x_d(t)$.")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pdf = doc.to_pdf_bytes()
    assert "The reference is" in _pages_text(pdf)[0]


def test_embedded_fonts_only():
    reader = pypdf.PdfReader(io.BytesIO(_document().to_pdf_bytes()))
    fonts = set()
    for page in reader.pages:
        for font in page["/Resources"]["/Font"].values():
            fonts.add(str(font.get_object()["/BaseFont"]).split("+", 1)[-1])
    assert fonts
    assert all(name.startswith(("LibertinusSerif", "NewCM", "DejaVuSansMono")) for name in fonts), fonts


@pytest.mark.parametrize(
    "text",
    ["x_d", "5 * 3", "#hash", "$100", "a\\b", "[x]", "<label>", "@ref", "~", "`raw`",
     "= h", "- b", "+ e", "/ t: d", "1. e", "//c", "--", "..."],
)
def test_escape_every_punctuation_is_escaped(text):
    escaped = escape(text)
    # Removing the escapes gives back the text.
    assert re.sub(r"\\(.)", r"\1", escaped, flags=re.S) == text
    # No unescaped ASCII punctuation remains.
    stripped = re.sub(r"\\.", "", escaped, flags=re.S)
    assert not re.search(r"[!-/:-@\[-`{-~]", stripped)


def test_escape_newlines_and_controls():
    assert escape("a\r\nb\nc") == "a\\\nb\\\nc"
    assert escape("a\x00b\tc") == "a\ufffdb c"
    assert escape(3) == "3"


def test_fmt():
    assert fmt(1.23456789) == "1.235"
    assert fmt(1.23456789, digits=2) == "1.2"
    assert fmt(123456.0) == "1.235e+05"
    assert fmt(float("nan")) == "\u2014"  # no number: an em dash, never "nan"
    assert fmt(float("inf")) == "\u221e"
    assert fmt(-np.inf) == "\u2212\u221e"
    # the project's JSON stores non-finite numbers as these strings: shown as the numbers they are
    assert (fmt("nan"), fmt("inf"), fmt("-inf")) == ("\u2014", "\u221e", "\u2212\u221e")
    assert fmt("nanny") == "nanny" and fmt("Inf") == "Inf"
    assert fmt(np.float32(0.5)) == "0.5"
    assert fmt(7) == "7" and fmt(np.int64(-3)) == "-3"
    assert fmt(10**20) == "100000000000000000000"
    assert fmt(True) == "True" and fmt(np.bool_(False)) == "False"
    assert fmt(None) == "" and fmt("x_d") == "x_d"
    with pytest.raises(ValueError):
        fmt(1.0, digits=0)


def test_table_validation():
    doc = Document("t")
    with pytest.raises(ValueError, match="row 1"):
        doc.table(["a", "b"], [[1, 2], [3]])
    with pytest.raises(ValueError, match="align"):
        doc.table(["a"], [[1]], align=["middle"])
    with pytest.raises(ValueError):
        doc.heading("h", level=7)
    with pytest.raises(ValueError):
        doc.figure(b"<svg/>", "c", width="100%); #evil(")


def test_table_default_alignment():
    doc = Document("t")
    doc.table(["name", "value"], [["a", 1.0], ["b", 2]])
    doc.table(["name", "value"], [["a", 1.0]], align="c")
    src = doc.source()
    assert "align: (left, right,)" in src
    assert "align: (center, center,)" in src


def _identical_figure():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1, 2], [0, 1, 4], label="x_d")
    ax.fill_between([0, 1, 2], [0, 0.5, 2], [0, 1.5, 6], alpha=0.3)
    ax.set_title("deterministic")
    ax.legend()
    return fig


def test_figure_svg_is_deterministic_and_closes():
    import matplotlib.pyplot as plt

    before = len(plt.get_fignums())
    a = figure_svg(_identical_figure())
    b = figure_svg(_identical_figure())
    assert a == b
    assert a.lstrip().startswith(b"<?xml") and b"<svg" in a
    assert b"<dc:date>" not in a
    assert len(plt.get_fignums()) == before
    with pytest.raises(TypeError):
        figure_svg("not a figure")


def test_backend_is_non_interactive():
    import matplotlib

    assert matplotlib.get_backend().lower() == "agg"


def test_rich_text_sets_math_and_keeps_plain_text_literal():
    from kkv_analysis.report.typst_doc import Math, rich

    doc = Document("math")
    doc.callout(rich("gain margin ", Math('2.15 "dB"'), " with $5 and x_d kept literal"))
    doc.paragraph(rich("the loop ", Math("L_i = K P"), " at ", Math('omega = 10 "rad/s"')))
    doc.table([Math("sigma"), "alpha"], [[rich("skew ", Math("sigma = 0")), float("inf")]],
              caption=rich("Disk margin ", Math("alpha")))
    doc.bullets([Math("xi_d plus.minus 2 degree")])
    doc.outline()
    src = doc.source()
    assert "$L_i = K P$" in src and "\\$5" in src and "x\\_d" in src  # math raw, plain text escaped
    flat = " ".join(_pages_text(doc.to_pdf_bytes())[0].split())
    assert "Bottom line" in flat and "gain margin 2.15 dB with $5 and x_d kept literal" in flat
    assert "\U0001d43f\U0001d456 = \U0001d43e\U0001d443" in flat  # L_i = K P as math italics
    assert "\U0001d714 = 10 rad/s" in flat and "Contents" in flat
    assert "\U0001d70e \u00b1 2" not in flat and "\U0001d709\U0001d451 \u00b1 2\u00b0" in flat


def test_importing_the_package_and_drawing_leaves_the_backend_and_pyplot_alone():
    # a notebook user's backend is theirs: importing the studies and rendering a study figure must not switch it
    # (python-control imports pyplot itself, so pyplot's presence is not ours to test)
    import subprocess
    import sys

    code = (
        "import sys, matplotlib; before = matplotlib.get_backend()\n"
        "import kkv_analysis.report, kkv_analysis.studies.margins.study, kkv_analysis.studies.monte_carlo.study\n"
        "import kkv_analysis.studies.paper_reproduction.study, kkv_analysis.studies.method_comparison.study\n"
        "from kkv_analysis.report import figure_svg\n"
        "from kkv_analysis.studies.margins.figures import disk_region\n"
        "from matplotlib.figure import Figure\n"
        "fig = Figure(); fig.subplots().plot([0, 1]); fig.tight_layout(); svg = figure_svg(fig)\n"
        "assert svg.startswith(b'<?xml'), svg[:20]\n"
        "assert matplotlib.get_backend() == before, (before, matplotlib.get_backend())\n"
        "print('ok', before)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={
        **__import__("os").environ, "MPLBACKEND": "svg"}, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok svg")


@pytest.mark.parametrize(("rows", "kept"), [(18, True), (19, False)])
def test_short_tables_stay_whole_with_their_caption_and_long_ones_may_break(rows, kept):
    """Tables of up to SHORT_TABLE_ROWS (18) rows are wrapped in an unbreakable block; a 19-row one is not;
    keep_together overrides the default either way."""
    from kkv_analysis.report.typst_doc import SHORT_TABLE_ROWS, Document

    assert SHORT_TABLE_ROWS == 18
    doc = Document("t")
    doc.table(["a"], [[i] for i in range(rows)], caption="c")
    assert ("#block(breakable: false)[#figure(" in doc.source()) is kept
    doc = Document("t")
    doc.table(["a"], [[i] for i in range(rows)], caption="c", keep_together=not kept)
    assert ("#block(breakable: false)[#figure(" in doc.source()) is (not kept)
