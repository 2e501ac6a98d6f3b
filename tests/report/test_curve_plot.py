import json

from fallsafe.report.curve_plot import curve_metrics, plot_curve, write_curve


def test_every_measured_figure_gets_a_panel_and_counts_do_not(tmp_path):
    curve = [
        {"iteration": 0, "steps": 0, "episodes": 3, "mean_return": 1.0, "label": "a"},
        {"iteration": 1, "steps": 10, "episodes": 5, "mean_return": 2.0, "success_rate": 0.5},
        {
            "iteration": 2,
            "steps": 20,
            "episodes": 9,
            "mean_return": 4.0,
            "success_rate": 0.7,
            "done": True,
            "region_area_N2": 12.0,
        },
    ]
    drawn = ["mean_return", "success_rate", "region_area_N2"]
    assert curve_metrics(curve) == drawn
    assert plot_curve(curve, tmp_path / "c.png", "a run") == drawn
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_curve_with_nothing_to_draw_writes_its_json_only(tmp_path):
    write_curve(tmp_path, [{"iteration": 0}], "empty")
    assert json.loads((tmp_path / "curve.json").read_text()) == [{"iteration": 0}]
    assert not (tmp_path / "curve.png").exists()
