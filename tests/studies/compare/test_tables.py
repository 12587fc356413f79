"""The comparison's run table names its verdict: success is the continuous-time outcome."""

from studies.compare.tables import runs_table


def test_the_runs_table_says_success_is_judged_in_continuous_time():
    table = runs_table([], quick=True)
    assert "success (continuous time: dense + goal)" in table.columns
    assert "success (continuous time) where abcd wins x0" in table.columns
    assert "in tube at samples" in table.columns
    assert "Controller.guarantee 'sampled'" in table.note
