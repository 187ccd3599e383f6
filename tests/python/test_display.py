"""The result tables in notebooks (``_repr_html_``) and rispa.plot without matplotlib."""

import builtins
import dataclasses
import html.parser
import sys

import pytest

import rispa


class _Cells(html.parser.HTMLParser):
    """The table's rows, as lists of cell texts (the parser also checks the markup)."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[list[str]] = []
        self.caption = ""
        self._in = None

    def handle_starttag(self, tag, attrs):
        if tag == "tr":
            self.rows.append([])
        elif tag in ("td", "th", "caption"):
            self._in = tag
            if tag != "caption":
                self.rows[-1].append("")

    def handle_endtag(self, tag):
        self._in = None

    def handle_data(self, data):
        if self._in == "caption":
            self.caption += data
        elif self._in:
            self.rows[-1][-1] += data


def cells(page: str) -> _Cells:
    parser = _Cells()
    parser.feed(page)
    return parser


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    d = tmp_path_factory.mktemp("display")
    trajectory = str(d / "sym60.mcap")
    rispa.generate_symmetric(0.6, duration_secs=3).write(trajectory)
    calibration = rispa.calibrate(str(d / "cal.json"), seed=1)
    recording = str(d / "open60.mcap")
    rispa.replay(trajectory, recording, repeats=2, seed=1, calibration=str(d / "cal.json"))
    return rispa.analyze(recording), calibration


def test_the_analysis_shows_as_the_papers_table(results):
    analysis, _ = results
    assert isinstance(analysis, rispa.AnalysisResult) and analysis.repeats == 2
    table = cells(analysis._repr_html_())
    head, *rows = table.rows
    assert head[:5] == ["SPA", "target", "final (median ± std)", "error", "settling / tracking"]
    assert [r[0] for r in rows] == ["0", "1", "2", "3", "4"]
    assert all(r[1] == "60.00 %" for r in rows)
    assert "open60.mcap: 2 repeats" in table.caption and "median |error|" in table.caption


def test_the_calibration_shows_its_fits(results):
    _, calibration = results
    assert isinstance(calibration, rispa.CalibrationResult)
    head, *rows = cells(calibration._repr_html_()).rows
    assert head[0] == "SPA" and len(rows) == 5
    assert all(r[-1].endswith(" %") for r in rows)
    # The JSON form shows the same.
    from rispa._display import calibration_html

    assert calibration_html(calibration.to_dict()) == calibration._repr_html_()


def test_markup_in_a_file_name_is_escaped(results):
    analysis, _ = results
    page = dataclasses.replace(analysis, file="run<b>.mcap")._repr_html_()
    assert "<b>" not in page and "&lt;b&gt;" in page


def test_plot_without_matplotlib_names_the_extra(monkeypatch):
    real_import = builtins.__import__

    def no_matplotlib(name, *args, **kwargs):
        if name.startswith("matplotlib"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    for name in [m for m in sys.modules if m.startswith("matplotlib")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    import rispa.plot

    with pytest.raises(ImportError, match=r'pip install "rispa\[plot\]"') as e:
        rispa.generate_symmetric(0.4, duration_secs=1).plot()
    assert "\n" not in str(e.value)
