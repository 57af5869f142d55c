"""User mistakes with `mono3d replay` / `mono3d record`: exit status 2, exactly one stderr line, no traceback."""
from __future__ import annotations

import pytest

pytestmark = pytest.mark.timeout(60)


@pytest.fixture
def bad_inputs(bag_factory, sample_messages, tmp_path):
    bag = bag_factory(sample_messages)
    data = next(bag.glob("*.mcap")).read_bytes()
    (tmp_path / "half.mcap").write_bytes(data[: len(data) // 2])
    (tmp_path / "notes.txt").write_text("not a bag")
    return {"bag": bag, "half": tmp_path / "half.mcap", "notes": tmp_path / "notes.txt",
            "missing": tmp_path / "missing", "out": tmp_path / "out"}


CASES = {
    "bad bag path": (["replay", "{missing}"], "does not exist"),
    "not a bag": (["replay", "{notes}"], "not a bag"),
    "truncated MCAP": (["replay", "{half}", "--rate", "0"], "truncated MCAP"),
    "unknown topic on replay": (["replay", "{bag}", "--topics", "/nope"], "/nope not in bag"),
    "unknown remap source": (["replay", "{bag}", "--remap", "/nope:=/x"], "/nope not in bag"),
    "bad remap": (["replay", "{bag}", "--remap", "/status"], "bad remap"),
    "negative rate": (["replay", "{bag}", "--rate", "-1"], "--rate"),
    "unknown topic on record": (["record", "-o", "{out}", "/no_such_topic", "--discovery-timeout", "0.5"],
                                "not found on the ROS graph"),
    "existing output": (["record", "-o", "{bag}", "/status", "--discovery-timeout", "0.5"], "already exists"),
    "nothing to record": (["record", "-o", "{out}"], "at least one topic"),
    "bad regex": (["record", "-o", "{out}", "--regex", "("], "bad --regex"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_one_clear_line(case, bad_inputs, run_mono3d):
    args, expected = CASES[case]
    result = run_mono3d(*[a.format(**bad_inputs) for a in args], timeout=30)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mono3d: error: ") and expected in lines[0], result.stderr
