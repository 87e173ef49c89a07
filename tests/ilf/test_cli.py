"""``iblkit ilf``: folder round trip through the CLI, and bad input giving a message, an exit code, no output."""
import json
import shutil

import numpy as np

from iblkit.cli import main
from iblkit.ilf import read_ilf


def test_folder_and_assemble_round_trip(ilf_dev, tmp_path, capsys):
    assert main(["ilf", "folder", str(ilf_dev / "ilf.json"), str(tmp_path / "probes"), "--quiet"]) == 0
    (tmp_path / "out").mkdir()
    rc = main(["ilf", "assemble", "--positions", str(tmp_path / "probes" / "positions.csv"),
               "--out", str(tmp_path / "out" / "ilf.json"), "--json"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["grid"] == [20, 20]
    assert np.array_equal(read_ilf(tmp_path / "out" / "ilf.json").mosaic, read_ilf(ilf_dev / "ilf.json").mosaic)


def test_bad_positions_exit_2_without_output(ilf_dev, tmp_path, capsys):
    main(["ilf", "folder", str(ilf_dev / "ilf.json"), str(tmp_path / "probes"), "--quiet"])
    csv = tmp_path / "probes" / "positions.csv"
    lines = csv.read_text().splitlines()
    parts = lines[5].split(",")
    parts[2] = str(float(parts[2]) + 0.01)          # lift one probe off the plane
    lines[5] = ",".join(parts)
    csv.write_text("\n".join(lines) + "\n")
    (tmp_path / "o").mkdir()
    rc = main(["ilf", "assemble", "--positions", str(csv), "--out", str(tmp_path / "o" / "ilf.json")])
    err = capsys.readouterr().err
    assert rc == 2 and "positions.csv" in err and "plane" in err
    assert not any((tmp_path / "o").iterdir())


def test_bad_manifest_exit_2(ilf_dev, tmp_path, capsys):
    shutil.copy(ilf_dev / "ilf_mosaic.exr", tmp_path)
    doc = json.loads((ilf_dev / "ilf.json").read_text())
    doc["mosaic"]["tile_size_px"] = 41
    (tmp_path / "ilf.json").write_text(json.dumps(doc))
    rc = main(["ilf", "folder", str(tmp_path / "ilf.json"), str(tmp_path / "probes")])
    assert rc == 2 and "ilf.json" in capsys.readouterr().err
    assert not (tmp_path / "probes").exists()
