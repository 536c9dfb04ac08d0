"""``stridemap solve MODEL --touchdown-deg ... --pin energy=... --scan``: every fixed point on the level."""
import json

from stridemap.cli.app import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_scan_lists_every_fixed_point_with_its_stability(capsys):
    code, out, _ = run(capsys, "solve", "slip", "--touchdown-deg", "22", "--pin", "energy=1784.8", "--scan")
    assert code == 0
    lines = out.splitlines()
    assert "2 fixed point(s)" in lines[0] and lines[1].startswith("  [1] y = 0.94026")
    assert lines[1].endswith(": stable") and lines[2].endswith(": unstable")


def test_scan_json(capsys):
    code, out, _ = run(capsys, "solve", "slip", "--touchdown-deg", "22", "--apex-height", "1", "--speed", "5",
                       "--scan", "--json")
    d = json.loads(out)
    assert code == 0 and d["scheme"] == "scan" and d["count"] == 2 == len(d["fixed_points"])
    assert abs(d["pin"]["energy"] - 1784.8) < 1e-9
    assert [p["verdict"] for p in d["fixed_points"]] == ["stable", "unstable"]
    assert set(d["fixed_points"][0]["state"]) == {"y", "xdot"}


def test_scan_without_a_fixed_point_and_refusals(capsys):
    code, out, _ = run(capsys, "solve", "slip", "--touchdown-deg", "26", "--pin", "energy=1784.8", "--scan")
    assert code == 0 and "0 fixed point(s)" in out
    code, _, err = run(capsys, "solve", "slip", "--speed", "5", "--scan")
    assert code == 2 and "--scan lists the fixed points at fixed touchdown angles" in err


def test_scan_json_follows_the_schema(capsys):
    """The scan's object is valid in the JSON Schema the package ships (jsonschema: the test extra)."""
    import jsonschema
    from stridemap.cli import output
    for argv in (["--pin", "energy=1784.8"], ["--apex-height", "1", "--speed", "5"]):
        for deg in ("22", "26"):
            code, out, _ = run(capsys, "solve", "slip", "--touchdown-deg", deg, *argv, "--scan", "--json")
            assert code == 0
            jsonschema.Draft202012Validator(output.load_schema()).validate(json.loads(out))
