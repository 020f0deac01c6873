"""The Hungarian assignment TrackEval uses (scipy's linear_sum_assignment), with scipy.optimize imported on
first use: importing it takes about 0.8 s, which every command (`--help` included) would otherwise pay at
start-up through the metrics. The same function, so ties resolve exactly as in TrackEval."""

from __future__ import annotations

import numpy as np


def linear_sum_assignment(cost: np.ndarray, maximize: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """scipy.optimize.linear_sum_assignment(cost, maximize): (rows, cols) of an optimal assignment."""
    from scipy.optimize import linear_sum_assignment as solve

    return solve(cost, maximize=maximize)
