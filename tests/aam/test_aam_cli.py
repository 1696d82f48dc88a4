import numpy as np

from conftest import GRID
from talkinghead.aam import AAM
from talkinghead.cli import main
from talkinghead.video import read_image


def test_build_show_project_commands(tmp_path, capsys):
    model = tmp_path / "aam.npz"
    rc = main(["aam", "build", "--frames", str(GRID / "bbaf2n.mpg"), "--landmarks", str(GRID / "bbaf2n"),
               "--frames", str(GRID / "lbax4n.mpg"), "--landmarks", str(GRID / "lbax4n"),
               "-o", str(model), "--sample", "100", "--n-texture", "0.9", "--photometric", "channel"])
    assert rc == 0
    aam = AAM.load(model)
    assert aam.n_frames_ == 100 and aam.photometric == "channel"
    assert aam.texture_variances_.sum() >= 0.9 * aam.texture_total_variance_
    assert main(["aam", "show", str(model), "-o", str(tmp_path / "modes.png"), "--modes", "3"]) == 0
    img = read_image(tmp_path / "modes.png")
    h, w = aam.reference_size_
    assert img.shape == (3 * (h + 4) + 4, 3 * (w + 4) + 4, 3)
    assert img.std() > 10  # not blank
    out = tmp_path / "V.npy"
    assert main(["aam", "project", str(model), "--frames", str(GRID / "id2_vcd_swwp2s.mpg"),
                 "--landmarks", str(GRID / "id2_vcd_swwp2s"), "-o", str(out)]) == 0
    assert np.load(out).shape == (75, aam.n_appearance_)
    capsys.readouterr()
    # mismatched clip and landmarks: a readable error, exit status 2
    rc = main(["aam", "build", "--frames", str(GRID / "bbaf2n.mpg"), "--landmarks", str(tmp_path / "V.npy"),
               "-o", str(tmp_path / "x.npz")])
    assert rc == 2
    assert "talkinghead: error:" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()


def test_build_with_a_shape_weight(tmp_path, capsys):
    import pytest

    model = tmp_path / "aam.npz"
    assert main(["aam", "build", "--frames", str(GRID / "bbaf2n.mpg"), "--landmarks", str(GRID / "bbaf2n"),
                 "-o", str(model), "--sample", "20", "--n-shape", "4", "--n-texture", "4", "--n-appearance", "4",
                 "--shape-weight", "2.5"]) == 0
    aam = AAM.load(model)
    assert aam.shape_weight == 2.5 and aam.shape_weight_ == 2.5
    capsys.readouterr()
    with pytest.raises(SystemExit):
        main(["aam", "build", "--frames", "x", "--landmarks", "y", "-o", "z.npz", "--shape-weight", "heavy"])
    assert "expected 'cootes', 'none' or a positive number, got 'heavy'" in capsys.readouterr().err


def test_project_clips_parameters_far_beyond_the_modes_with_a_warning_naming_the_frames(
        grid_aam_full, tmp_path, monkeypatch, caplog):
    model = tmp_path / "aam.npz"
    grid_aam_full.save(model)
    n_a = grid_aam_full.n_appearance_
    far = np.zeros((75, n_a))
    far[3, 0], far[7, -1] = 1e12, -1e9   # as a frame of another face would project
    monkeypatch.setattr(AAM, "project_sequence", lambda self, frames, lm: far.copy())
    out = tmp_path / "V.npy"
    with caplog.at_level("WARNING"):
        assert main(["aam", "project", str(model), "--frames", str(GRID / "id2_vcd_swwp2s.mpg"),
                     "--landmarks", str(GRID / "id2_vcd_swwp2s"), "-o", str(out)]) == 0
    assert "2 frame(s) (3, 7)" in caplog.text and "clipped to +/-10 sd" in caplog.text
    assert "id2_vcd_swwp2s.mpg" in caplog.text
    V = np.load(out)
    sd = np.sqrt(grid_aam_full.appearance_variances_)
    assert np.isclose(V[3, 0], 10 * sd[0]) and V[7, -1] == -10 * max(sd[-1], 1e-3 * sd.max())
    untouched = np.ones_like(far, bool)
    untouched[3, 0] = untouched[7, -1] = False
    assert (V[untouched] == 0).all()
