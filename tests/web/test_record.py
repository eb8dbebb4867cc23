"""``pignav-demo record``: a short episode -> one self-contained HTML file with meshcat's animation."""

from __future__ import annotations

import base64
import json
import re

import pytest

pytest.importorskip("meshcat")
pytest.importorskip("pybullet")


def _commands(page: str) -> list[dict]:
    import umsgpack

    block = re.search(r"const PIGNAV_COMMANDS = \[(.*?)\];", page, re.S)
    assert block, "no inline drawing commands"
    return [umsgpack.unpackb(base64.b64decode(s)) for s in re.findall(r'"([A-Za-z0-9+/=]+)"', block.group(1))]


def test_record_writes_a_self_contained_animated_replay(tmp_path, capsys):
    from pignav_demo.cli import main

    out = tmp_path / "replay" / "episode.html"
    rc = main(["record", "--model", "oracle", "--scene", "0", "--level", "easy", "--episode", "0",
               "--out", str(out)])
    assert rc == 0
    assert "wrote" in capsys.readouterr().out
    page = out.read_text(encoding="utf-8")
    # self-contained: no external scripts, styles, images or frames; meshcat's viewer is inline
    assert not re.search(r"<(script|link|img|iframe)\b[^>]*\b(src|href)\s*=", page, re.I)
    assert "MeshCat.Viewer" in page and len(page) > 500_000
    summary = json.loads(re.search(r'<script id="pignav-summary" type="application/json">(.*?)</script>',
                                   page).group(1))
    assert summary["success"] is True and summary["spl"] > 0.9 and summary["level"] == "easy"
    cmds = _commands(page)
    assert cmds[-1]["type"] == "set_animation"  # after the objects it animates
    clips = {a["path"]: a["clip"] for a in cmds[-1]["animations"]}
    robot = clips["/meshcat/episode/robot"]
    tracks = {t["name"]: t for t in robot["tracks"]}
    assert set(tracks) == {".position", ".quaternion"}
    assert len(tracks[".position"]["keys"]) == summary["steps"] + 1  # one keyframe per step, start included
    first, last = tracks[".position"]["keys"][0]["value"], tracks[".position"]["keys"][-1]["value"]
    assert first != last
    # every step's prediction is drawn and shown during its own step
    preds = [p for p in clips if p.startswith("/meshcat/episode/predictions/")]
    assert len(preds) == summary["steps"]
    drawn = {c["path"] for c in cmds if c["type"] == "set_object"}
    assert "/meshcat/episode/predictions/step000/waypoints/points" in drawn
    assert any(p.startswith("/meshcat/episode/apartment/") for p in drawn)
    assert "/meshcat/episode/trail" in drawn and "/meshcat/episode/shortest_path" in drawn


def test_record_user_errors(tmp_path, capsys):
    from pignav_demo.cli import main

    assert main(["record", "--model", "nope", "--out", str(tmp_path / "x.html")]) == 2
    assert "oracle, random" in capsys.readouterr().err
    assert main(["record", "--scene", "-3", "--out", str(tmp_path / "x.html")]) == 2
    assert "non-negative integer" in capsys.readouterr().err
