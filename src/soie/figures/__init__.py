"""The paper's figures (and the beyond-the-paper ones) drawn from result objects.

One module per figure family: :mod:`soie.figures.fig2_robot_robot`,
:mod:`soie.figures.fig3_human_human`, :mod:`soie.figures.fig4_human_robot` and
:mod:`soie.figures.beyond`. The experiments compute; these modules only draw, so a result can
be re-plotted without re-running it. matplotlib is imported on first use.
"""
