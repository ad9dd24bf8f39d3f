from cpidlm.data.summary import main, summarise


def test_summary_counts_every_split(capsys):
    text = summarise(["synthetic"], future=50, train_stride=5, eval_stride=5)
    rows = [r for r in text.splitlines() if r.startswith("| synthetic")]
    assert len(rows) == 3
    cells = [[c.strip() for c in r.strip("|").split("|")] for r in rows]
    assert sum(int(c[2]) for c in cells) == 60  # every synthetic platoon in one split
    # 6-vehicle platoons: five pair windows per platoon window
    assert all(int(c[4]) == 5 * int(c[5]) for c in cells)


def test_unknown_root_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("CPIDLM_DATA", str(tmp_path / "absent"))
    assert main(["ngsim_i80_platoons"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "data not found" in err


def test_unknown_data_config_is_one_line(capsys):
    assert main(["no_such_data"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no_such_data: no such data config; choose from" in err
