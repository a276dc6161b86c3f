"""The pictures of flows/plots.py: what the markers and curves say (the PNG files are written by the
end-to-end tests in test_runs.py and by `make demo`)."""

import json

import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

from radarflow.flows.plots import _cdf_order, _colour_label, _draw_detections, _draw_truth_and_radars, _legend


def test_hydra_picture_marks_the_truth_visibly_and_says_what_each_marker_is():
    """The beyond-FoV human's marker has a black edge (so it shows on the light grey of cells a stage left out,
    where a white marker vanished), and the legend names every kind of marker drawn."""
    truth = [{"trial": "t", "objects": [
        {"id": "h", "kind": "human", "x": -2.0, "y": 0.5, "role": "target", "beyond_fov": True},
        {"id": "c", "kind": "trashcan", "x": 0.0, "y": 2.0, "role": "reflector"},
        {"id": "w", "kind": "wall", "points": [[-3, 4], [3, 4]], "role": "clutter"}]},
        {"trial": "other", "objects": [{"id": "h2", "kind": "human", "x": 1.0, "y": 1.0, "role": "target"}]}]
    ds = xr.Dataset({"pose_xy": (("radar", "pose", "xy"), np.zeros((1, 1, 2)))}, attrs={"truth": json.dumps(truth)})
    fig, ax = plt.subplots()
    _draw_truth_and_radars(ax, ds, "t")
    _draw_detections(ax, "hydra", "tcr_double_bounce", [("double-bounce", 2, -1.9, 0.5), ("triple-bounce", 3, 5.0, 5.0)])
    _legend(ax)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["target (beyond FoV)", "reflector", "clutter", "radar", "detections"]
    human = next(ln for ln in ax.get_lines() if ln.get_label() == "target (beyond FoV)")
    assert human.get_marker() == "*" and human.get_markeredgecolor() == "k" and human.get_markerfacecolor() == "w"
    (dets,) = [ln for ln in ax.get_lines() if ln.get_label() == "detections"]
    assert dets.get_xydata().tolist() == [[-1.9, 0.5]]  # orders <= the panel's only
    plt.close(fig)


def test_cdf_variants_in_the_papers_order():
    got = _cdf_order("hydra", {"triple-bounce", "single-bounce", "baseline", "double-bounce", "my-variant"})
    assert got == ["baseline", "single-bounce", "double-bounce", "triple-bounce", "my-variant"]
    assert _cdf_order("mpl", {"mpl", "sigma-superposition"}) == ["mpl", "sigma-superposition"]


def test_colour_bar_label_says_units_and_stretch():
    tcr = xr.DataArray(np.ones((2, 2)), name="tcr_double_bounce", attrs={"units": "1"})
    power = xr.DataArray(np.ones((2, 2)), name="power_1", attrs={"units": "V2"})
    assert _colour_label(tcr) == "linear, gamma-0.4 colours"
    assert _colour_label(power) == "V2, gamma-0.4 colours"


def test_the_title_names_the_parameters_that_differ_from_the_defaults():
    import json

    from radarflow.flows.plots import _changed_params
    from radarflow.flows.runs import resolve_params

    params = resolve_params("muldar", {"preset": "default", "lambda_mono": 3.0}).model_dump(mode="json")
    assert _changed_params("muldar", json.dumps(params)) == "\nlambda_mono=3.0"
    assert _changed_params("hydra", resolve_params("hydra", {}).model_dump(mode="json")) == ""
    many = resolve_params("hydra", {"cap": 3, "max_order": 2, "window": "none", "method": "exact", "leakage_factor": 0,
                                    "beam_maps": True, "triple_leakage_factor": 0}).model_dump(mode="json")
    assert _changed_params("hydra", many).endswith(", and 1 more") and _changed_params("hydra", "not json") == ""
