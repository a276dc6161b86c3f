import pytest

from radarflow.schemas.manifest import ManifestError, load_manifest, parse_manifest


def _good():
    return {
        "experiment": "ttw-1",
        "kind": "uwb",
        "radars": [{"name": "uwb", "model": "xethru-x4m03", "poses": [{"x": i * 0.5, "y": 0, "yaw_deg": 90} for i in range(5)]}],
        "captures": [
            {"radar": "uwb", "pose": i, "orientation_deg": 0.0, "trial": "t000", "format": "xethru-datafloat", "path": f"raw/p{i}.dat", "options": {"fps": 17}}
            for i in range(5)
        ],
        "truth": [{"trial": "t000", "objects": [{"id": "h1", "kind": "human", "x": 0.0, "y": 2.0}]}],
    }


def test_good_manifest_parses(tmp_path):
    m = parse_manifest(_good(), base=tmp_path)
    assert m.trials == ["t000"] and m.radar("uwb").model == "xethru-x4m03"


def test_pose_out_of_range_message():
    d = _good()
    d["captures"][3]["pose"] = 7
    with pytest.raises(ManifestError) as e:
        parse_manifest(d)
    assert "captures[3].pose: 7 is out of range, radar 'uwb' has 5 poses" in e.value.errors


def test_many_errors_all_reported_with_paths(tmp_path):
    d = _good()
    d["captures"][0]["pose"] = 9
    d["captures"][1]["radar"] = "ghost"
    d["captures"][2]["path"] = "../../etc/passwd"
    d["captures"][4]["pose"] = 3  # duplicates captures[3]
    d["truth"][0]["trial"] = "t999"
    d["truth"].append({"trial": "t000", "objects": [{"id": "b", "kind": "plane", "points": [[0, 0]]}]})
    with pytest.raises(ManifestError) as e:
        parse_manifest(d, base=tmp_path)
    errs = e.value.errors
    assert any(x.startswith("captures[0].pose: 9 is out of range") for x in errs)
    assert any(x.startswith("captures[1].radar: unknown radar 'ghost'") for x in errs)
    assert any(x.startswith("captures[2].path:") and "escapes" in x for x in errs)
    assert any(x.startswith("captures[4]: duplicate capture cell") for x in errs)
    assert any(x.startswith("truth[0].trial: 't999' has no capture") for x in errs)
    assert any(x.startswith("truth[1].objects[0].points") for x in errs)
    assert len(errs) == 6


def test_type_errors_name_field_paths():
    d = _good()
    d["experiment"] = "Bad Name"
    d["radars"][0]["poses"][1]["yaw_deg"] = "north"
    d["captures"][2]["format"] = "wav"
    d["captures"][3]["colour"] = "red"
    with pytest.raises(ManifestError) as e:
        parse_manifest(d)
    joined = " | ".join(e.value.errors)
    for path in ("experiment:", "radars[0].poses[1].yaw_deg:", "captures[2].format:", "captures[3].colour:"):
        assert path in joined


def test_wrong_kind_and_model():
    d = _good()
    d["radars"][0]["model"] = "ti-awr2243-cascade"
    with pytest.raises(ManifestError, match=r"radars\[0\].model: 'ti-awr2243-cascade' is not a uwb radar"):
        parse_manifest(d)


def test_symlink_escape(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    base = tmp_path / "exp"
    base.mkdir()
    (base / "link").symlink_to(outside)
    d = _good()
    d["captures"][0]["path"] = "link/p0.dat"
    with pytest.raises(ManifestError, match="escapes the manifest folder"):
        parse_manifest(d, base=base)


def test_yaml_is_safe_and_errors_are_one_line(tmp_path):
    p = tmp_path / "experiment.yaml"
    p.write_text("experiment: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(ManifestError, match="not valid YAML"):
        load_manifest(p)
    p.write_text("experiment: [unclosed\n")
    with pytest.raises(ManifestError) as e:
        load_manifest(p)
    assert "\n" not in str(e.value)


def test_native_capture_takes_no_cell_fields():
    d = {"experiment": "x", "kind": "fmcw", "captures": [{"format": "native", "path": "a.zarr", "trial": "t0"}]}
    with pytest.raises(ManifestError, match="native capture imports every cell"):
        parse_manifest(d)
