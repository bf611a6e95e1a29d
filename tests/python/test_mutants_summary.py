"""scripts/mutants_summary.py: missed mutants told apart as documented
equivalents or not (the verdict scripts/mutants.sh exits with)."""

import importlib.util
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("mutants_summary", ROOT / "scripts" / "mutants_summary.py")
summary = importlib.util.module_from_spec(spec)
spec.loader.exec_module(summary)


def test_names_lose_line_and_column_only():
    assert summary.name_of("core/src/model.rs:43:17: replace < with <= in guard_dx") == \
        "core/src/model.rs: replace < with <= in guard_dx"
    # A description with colons of its own keeps them.
    assert summary.name_of("core/src/a.rs:1:2: replace f -> Vec<u8> with vec![]") == \
        "core/src/a.rs: replace f -> Vec<u8> with vec![]"


def test_a_documented_name_counts_at_most_its_count():
    known = {"core/src/x.rs: replace > with >= in f": (1, "why")}
    missed = ["core/src/x.rs:3:4: replace > with >= in f",
              "core/src/x.rs:9:4: replace > with >= in f",
              "core/src/x.rs:5:1: replace < with <= in f"]
    documented, others = summary.classify(missed, known)
    assert documented == missed[:1]
    assert others == missed[1:]


def test_the_equivalents_file_parses_and_names_real_files():
    known = summary.equivalents()
    assert len(known) >= 10
    for name, (count, why) in known.items():
        path = name.split(":", 1)[0]
        assert (ROOT / path).is_file(), name
        assert count >= 1 and why


def test_the_exit_status_is_the_verdict(tmp_path, capsys):
    out = tmp_path / "mutants.out"
    out.mkdir()
    (out / "caught.txt").write_text("core/src/model.rs:1:1: replace a with b\n")
    (out / "missed.txt").write_text("core/src/model.rs:43:17: replace < with <= in guard_dx\n")
    assert summary.main(["x", str(out)]) == 0
    assert "Missed outside the documented equivalents: 0" in capsys.readouterr().out
    (out / "missed.txt").write_text("core/src/model.rs:43:17: replace < with <= in guard_dx\n"
                                    "core/src/model.rs:50:1: replace process -> State with Default::default()\n")
    assert summary.main(["x", str(out)]) == 1
    text = capsys.readouterr().out
    assert "Missed outside the documented equivalents: 1" in text
    assert "| `core/src/model.rs` | 1 | 2 | 1 | 0 | 0 |" in text


def test_functions_of_every_kind_of_mutant():
    f = summary.function_of
    assert f("core/src/a.rs:1:2: replace > with >= in Ekf::update") == ("core/src/a.rs", "Ekf::update")
    assert f("core/src/a.rs:1:2: replace levenshtein -> usize with 0") == ("core/src/a.rs", "levenshtein")
    assert f("core/src/a.rs:1:2: replace Monitor::reset with ()") == ("core/src/a.rs", "Monitor::reset")
    assert f("core/src/a.rs:1:2: delete match arm Y::Null in entries") == ("core/src/a.rs", "entries")
    assert f("core/src/a.rs:1:2: replace match guard p.is_empty() with true in flatten") == \
        ("core/src/a.rs", "flatten")


def test_a_later_run_supersedes_the_functions_it_covers(tmp_path, capsys):
    old, new = tmp_path / "old", tmp_path / "new"
    old.mkdir()
    new.mkdir()
    (old / "caught.txt").write_text("core/src/m.rs:1:1: replace + with - in g\n")
    (old / "missed.txt").write_text("core/src/m.rs:9:9: delete - in f\ncore/src/m.rs:3:3: replace * with / in f\n")
    (new / "caught.txt").write_text("core/src/m.rs:8:8: replace * with / in f\n")
    rows, missed = summary.read([old, new])
    # f's two old results are gone; g's stays.
    assert missed == []
    assert rows["core/src/m.rs"]["caught"] == 2
    assert summary.main(["x", str(old), str(new)]) == 0
    # In the other order the old run wins f back.
    rows, missed = summary.read([new, old])
    assert len(missed) == 2
    capsys.readouterr()
