"""`covana validate` exits 0 when the covariance is right and 1 when it is wrong.

One small seeded campaign (the ballistic boost, 25 runs at a 20 Hz IMU, one process)
is run once and reused; the covariance it is judged against is the library's own
(consistent: exit 0) and the same analysis with every sigma scaled by 0.5 or by 2
(wrong: exit 1).  At 25 runs the 99.9 % NEES bounds are 1.64..4.88 around 3; the
campaign's NEES (seed 1) are 2.5-2.85, so halving the sigmas (x4: 10-11) or doubling
them (/4: 0.63-0.71) falls far outside, and the ratio intervals (about 0.67..1.8 s / sigma)
exclude 1 too.
"""

import dataclasses

import pytest

import covana.lincov.propagate as propagate
import covana.montecarlo.campaign as campaign
from covana.app.cli import main

ARGS = ["validate", "ballistic", "--imu", "dtg-t100", "--runs", "25", "--seed", "1", "--rate-hz", "20",
        "--workers", "1"]


@pytest.fixture(scope="module")
def one_campaign():
    """run_campaign, computing the campaign once for the whole module."""
    real = campaign.run_campaign
    memo = {}

    def cached(c, n_runs, **kw):
        key = (c, n_runs, kw.get("seed"))
        if key not in memo:
            memo[key] = real(c, n_runs, **kw)
        return memo[key]

    cached.memo = memo
    return cached


@pytest.fixture
def mc(monkeypatch, one_campaign):
    monkeypatch.setattr(campaign, "run_campaign", one_campaign)
    return one_campaign


def _scaled_analyse(monkeypatch, k):
    real = propagate.analyse

    def analyse(*a, **kw):
        an = real(*a, **kw)
        return dataclasses.replace(an, S=an.S * k, P_noise=an.P_noise * k**2)

    monkeypatch.setattr(propagate, "analyse", analyse)


def test_a_consistent_covariance_exits_0(mc, capsys):
    assert main(ARGS) == 0
    out = capsys.readouterr().out
    verdict = " ".join(out.rstrip().rsplit("\n\n", 1)[-1].split())  # the last paragraph, wrapped to COLUMNS
    assert "NEES" in out and verdict.endswith("the covariance matches the Monte Carlo")
    assert len(mc.memo) == 1


@pytest.mark.parametrize("k", [0.5, 2.0])
def test_a_wrong_covariance_exits_1(mc, monkeypatch, capsys, k):
    _scaled_analyse(monkeypatch, k)
    assert main(ARGS) == 1
    out = capsys.readouterr().out
    assert " NO" in out and "inconsistent: " in out.rstrip().rsplit("\n\n", 1)[-1]  # the verdict, wrapped
    assert len(mc.memo) == 1  # the same Monte Carlo as the consistent run


def test_json_format_has_the_same_exit_status(mc, monkeypatch, capsys):
    assert main(ARGS + ["--format", "json"]) == 0
    capsys.readouterr()
    _scaled_analyse(monkeypatch, 0.5)
    assert main(ARGS + ["--format", "json"]) == 1
    assert '"consistent": false' in capsys.readouterr().out
