"""Tests for soie.figures.fig3_human_human: Fig. 3 drawn from the tables of a run."""

from __future__ import annotations

from soie._io import pyplot
from soie.data import read_dataset
from soie.experiments.human_data import validate_human_data
from soie.experiments.human_human import predict_human_human
from soie.figures.fig3_human_human import figure


def test_two_panels_over_the_data_conditions_labelled_synthetic() -> None:
    data = validate_human_data(read_dataset("synthetic_human_human"))
    pred = predict_human_human()
    fig = figure(data.iloc[1:], pred.iloc[1:], pred, synthetic=True)
    try:
        a, b = fig.axes
        assert [t.get_text() for t in a.get_xticklabels()] == ["SS", "NS", "NN"]
        assert a.get_title(loc="left").startswith("A") and b.get_title(loc="left").startswith("B")
        assert "SYNTHETIC" in fig._suptitle.get_text()
    finally:
        pyplot().close(fig)
