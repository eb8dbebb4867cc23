"""The resume journal on its own (`pignav_demo.journal`): what it refuses, and what it repairs."""

import json
import shutil
import subprocess
import sys

import pytest
from pignav_demo import journal
from pignav_demo.journal import PROGRESS, ResumeError

GEN = "pignav_demo.test/1"


def traj(out, name="t", files=("0.jpg", "traj_data.pkl")):
    """A trajectory folder as a writer leaves it (non-empty files), so a journal entry naming it stands."""
    (out / name).mkdir(parents=True, exist_ok=True)
    for f in files:
        (out / name / f).write_bytes(b"x")


def test_a_new_folder_gets_its_options_and_a_lock_and_finish_removes_both(tmp_path):
    out = tmp_path / "ds"
    assert journal.start(out, {"seed": 1}, resume=False, generator=GEN) == {}
    assert json.loads((out / PROGRESS / "options.json").read_text()) == {"seed": 1, "generator": GEN}
    assert (out / PROGRESS / "lock").exists() and not (out / (PROGRESS + ".tmp")).exists()
    journal.record(out, "s0000_k00000", [{"name": "s0000_t00000"}])
    journal.finish(out)
    assert not (out / PROGRESS).exists()


def test_a_second_process_is_refused_while_a_run_holds_the_folder(tmp_path):
    out = tmp_path / "ds"
    journal.start(out, {"seed": 1}, resume=False, generator=GEN)
    probe = (f"from pignav_demo import journal\n"
             f"try:\n    journal.start({str(out)!r}, {{'seed': 1}}, resume=True, generator={GEN!r})\n"
             f"except journal.ResumeError as e:\n    print(e)\n")
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert "another run is writing" in r.stdout, r.stdout + r.stderr
    journal.finish(out)  # released: now another process may resume it
    (out / "x").write_text("keep")  # (still not empty, with no journal: refused for that reason instead)
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert "no interrupted run to resume" in r.stdout, r.stdout + r.stderr


def test_the_same_process_may_resume_after_an_interrupted_call(tmp_path):
    out = tmp_path / "ds"
    journal.start(out, {"seed": 1}, resume=False, generator=GEN)
    traj(out)
    journal.record(out, "a", [{"name": "t"}])
    assert journal.start(out, {"seed": 1}, resume=True, generator=GEN) == {"a": [{"name": "t"}]}


def test_other_options_are_named_with_a_count_of_the_rest(tmp_path):
    out = tmp_path / "ds"
    journal.start(out, {f"o{i}": i for i in range(8)}, resume=False, generator=GEN)
    with pytest.raises(ResumeError) as e:
        journal.start(out, {f"o{i}": -i - 1 for i in range(7)}, resume=True, generator=GEN)
    msg = str(e.value)
    assert "o0: 0 there, -1 now" in msg and "and 3 more" in msg
    with pytest.raises(ResumeError, match=r"o7: 7 there, <not set> now"):
        journal.start(out, {f"o{i}": i for i in range(7)}, resume=True, generator=GEN)
    with pytest.raises(ResumeError, match="another version of the writer"):
        journal.start(out, {f"o{i}": i for i in range(8)}, resume=True, generator="pignav_demo.test/2")
    out2 = tmp_path / "w"
    journal.start(out2, {"weights_sha256": "a" * 64}, resume=False, generator=GEN)
    with pytest.raises(ResumeError, match="weights changed"):
        journal.start(out2, {"weights_sha256": "b" * 64}, resume=True, generator=GEN)


@pytest.mark.parametrize("text, why", [("[1, 2]", "not a JSON object"), ("{not json", "not a JSON object"),
                                       ('{"generator": "someone/3", "options": {}}', "written by someone/3")])
def test_a_foreign_or_broken_dataset_json_is_refused_and_kept(tmp_path, text, why):
    out = tmp_path / "ds"
    out.mkdir()
    (out / "dataset.json").write_text(text)
    with pytest.raises(ResumeError, match=why):
        journal.start(out, {"seed": 1}, resume=True, generator=GEN)
    assert (out / "dataset.json").read_text() == text


def test_a_half_written_dataset_json_beside_its_journal_is_replaced(tmp_path):
    out = tmp_path / "ds"
    journal.start(out, {"seed": 1}, resume=False, generator=GEN)
    traj(out)
    journal.record(out, "a", [{"name": "t"}])
    (out / "dataset.json").write_text('{"gener')  # a kill while an older version wrote it in place
    assert journal.start(out, {"seed": 1}, resume=True, generator=GEN) == {"a": [{"name": "t"}]}
    assert not (out / "dataset.json").exists()


def test_a_finished_dataset_is_left_and_a_stale_journal_beside_it_removed(tmp_path):
    out = tmp_path / "ds"
    journal.start(out, {"seed": 1}, resume=False, generator=GEN)
    (out / "dataset.json").write_text(json.dumps({"generator": GEN, "options": {"seed": 1}, "num_frames": 3}))
    assert journal.start(out, {"seed": 1}, resume=True, generator=GEN) is None  # killed before finish(): done
    assert not (out / PROGRESS).exists() and (out / "dataset.json").exists()
    with pytest.raises(ResumeError, match="seed: 1 there, 2 now"):
        journal.start(out, {"seed": 2}, resume=True, generator=GEN)


def test_clean_unfinished_removes_only_unrecorded_folders_of_the_writers_pattern(tmp_path):
    for name in ["s0001_t00000", "s0001_t00001", "s12345_t123456", "mine"]:
        (tmp_path / name).mkdir()
    done = {"k": [{"name": "s0001_t00000"}]}
    assert journal.clean_unfinished(tmp_path, done, r"s\d{4,}_t\d{5,}") == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "s0001_t00000"]


def test_a_journal_from_before_the_generator_was_saved_is_resumed(tmp_path):
    out = tmp_path / "ds"
    (out / PROGRESS).mkdir(parents=True)
    (out / PROGRESS / "options.json").write_text(json.dumps({"seed": 1}))
    (out / PROGRESS / "a.json").write_text(json.dumps([{"name": "t"}]))
    traj(out)
    assert journal.start(out, {"seed": 1}, resume=True, generator=GEN) == {"a": [{"name": "t"}]}


def test_entries_a_machine_crash_can_leave_are_dropped_and_their_jobs_run_again(tmp_path):
    out = tmp_path / "ds"
    journal.start(out, {"seed": 1}, resume=False, generator=GEN)
    for name in ["ok", "lost", "blank", "empty"]:
        traj(out, name)
    (out / "blank" / "0.jpg").write_bytes(b"")  # written to the page cache only, then the machine went down
    for f in (out / "empty").iterdir():
        f.unlink()
    shutil.rmtree(out / "lost")
    for key, name in [("a", "ok"), ("b", "lost"), ("c", "blank"), ("d", "empty")]:
        journal.record(out, key, [{"name": name}])
    journal.record(out, "e", [])  # a rollout that handed over nowhere: finished, with no folders
    (out / PROGRESS / "f.json").write_text("")  # the entry itself never reached the disk
    (out / PROGRESS / "g.json").write_text('[{"name": "ok"}, {"na')
    done = journal.start(out, {"seed": 1}, resume=True, generator=GEN)
    assert done == {"a": [{"name": "ok"}], "e": []}
    assert sorted(p.name for p in (out / PROGRESS).glob("*.json")) == ["a.json", "e.json", "options.json"]
    assert journal.clean_unfinished(out, done, r"[a-z]+") == 2  # blank and empty: their jobs write them again
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["ok"]


def test_atomic_writes_leave_no_temporary_file(tmp_path):
    journal.write_text_atomic(tmp_path / "dataset.json", "{}\n")
    journal.write_text_atomic(tmp_path / "dataset.json", '{"a": 1}\n')
    assert [p.name for p in tmp_path.iterdir()] == ["dataset.json"]
    assert json.loads((tmp_path / "dataset.json").read_text()) == {"a": 1}
