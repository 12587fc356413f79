"""The comparison's run table names its verdict: success is the continuous-time outcome."""

from studies.compare.tables import runs_table


def test_the_runs_table_says_success_is_judged_in_continuous_time():
    tables = runs_table([], quick=True)
    assert [len(t.columns) for t in tables] == [10, 9]  # 16 columns, keyed by 3, split in two
    table = tables[0]
    assert "success (continuous time: dense + goal)" in table.columns
    assert "success (continuous time) where abcd wins x0" in table.columns
    assert "in tube at samples" in table.columns
    assert "Controller.guarantee 'sampled'" in table.note
