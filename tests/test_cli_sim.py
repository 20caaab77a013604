from click.testing import CliRunner

from egonav.cli import main
from egonav.topomap import load_topomap


def test_sim_families_lists_five():
    result = CliRunner().invoke(main, ["sim", "families"])
    assert result.exit_code == 0
    assert len(result.output.strip().splitlines()) >= 5 and "apartment" in result.output


def test_sim_preview_writes_topdown_and_views(tmp_path):
    result = CliRunner().invoke(main, ["sim", "preview", "--family", "bedroom", "--seed", "2", "--out", str(tmp_path),
                                       "--views", "2"])
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in tmp_path.iterdir())
    assert "topdown.png" in names and "view1_labels.png" in names and "view0_depth.png" in names


def test_map_collect_writes_a_loadable_map(tmp_path):
    result = CliRunner().invoke(main, ["map", "collect", "--family", "playroom", "--seed", "1", "--out",
                                       str(tmp_path / "m"), "--lighting", "shifted"])
    assert result.exit_code == 0, result.output
    assert load_topomap(tmp_path / "m").num_nodes > 20


def test_unknown_family_is_refused():
    result = CliRunner().invoke(main, ["map", "collect", "--family", "castle", "--out", "x"])
    assert result.exit_code == 2 and "castle" in result.output
