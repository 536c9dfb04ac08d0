"""Continuation of symmetric families (Section 4.2)."""
import numpy as np
import pytest

from conftest import DEG
from stridemap.solvers.continuation import symmetric_family


@pytest.mark.slow
def test_one_mps_family(scout2):
    fam = symmetric_family(scout2, 0.35, 1.0, thetadot_max=300 * DEG, max_points=200)
    assert len(fam.points) > 10
    assert all(p.residual < 1e-10 for p in fam.points)
    ds = [p for p in fam.points if p.stride.label == "double_stance"]
    assert ds and all(p.touchdown[0] > p.touchdown[1] for p in ds)   # gamma_b > gamma_f (Fig. 4.1)
    assert not any(p.stability.stable for p in fam.points)           # Fig. 4.6
    assert any(e.kind == "sequence" for e in fam.events)
    # pronking limit: equal angles as thetadot -> 0
    p0 = fam.points[0]
    assert abs(p0.touchdown[0] - p0.touchdown[1]) < 1 * DEG


def test_short_family_runs_and_is_continuous(scout2):
    fam = symmetric_family(scout2, 0.35, 3.0, thetadot_max=60 * DEG, max_points=6)
    th = fam.thetadot
    assert np.all(np.diff(th) > 0)
    assert fam.energy_range[0] < fam.energy_range[1]


def test_external_branch_at_one_mps(scout2, peer):
    """Fig. 4.1's external branch: front leg brought towards the COM (gamma_f < 0); found by the
    peer's scan at 60 deg/s and continued here in both directions."""
    start = (0.0, 47.2235093 * DEG, -29.2816360 * DEG, 60 * DEG)
    up = symmetric_family(scout2, 0.35, 1.0, start=start, direction=1, max_points=8)
    down = symmetric_family(scout2, 0.35, 1.0, start=start, direction=-1, max_points=4)
    assert np.all(np.diff(up.thetadot) > 0) and np.all(np.diff(down.thetadot) < 0)
    for p in up.points + down.points:
        assert p.touchdown[1] < 0 < p.touchdown[0] and p.residual < 1e-10
    ref = peer.newton_symmetric(0.35, 1.0, 60 * DEG, (0.0, 47.2 * DEG, -29.3 * DEG))
    assert np.max(np.abs(np.asarray(ref["touchdown"]) - up.points[0].touchdown)) < 1e-8


def test_stability_events_follow_the_verdict(scout2):
    """At 3 m/s the family turns stable near 250 deg/s and unstable again; every stability event
    names the new verdict and sits exactly where the verdict changes."""
    fam = symmetric_family(scout2, 0.35, 3.0, thetadot_max=300 * DEG, max_points=60)
    verdicts = [p.stability.verdict for p in fam.points]
    changes = [k for k in range(1, len(verdicts)) if verdicts[k] != verdicts[k - 1]]
    ev = [e for e in fam.events if e.kind == "stability"]
    assert [e.index for e in ev] == changes and len(changes) >= 2
    assert all(e.detail == f"becomes {verdicts[e.index]}" for e in ev)


def test_interrupt_keeps_the_completed_points(scout2):
    from stridemap.solvers.continuation import FamilyInterrupted
    seen = []

    def on_point(p):
        seen.append(p)
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(FamilyInterrupted) as info:
        symmetric_family(scout2, 0.35, 3.0, max_points=50, on_point=on_point)
    fam = info.value.family
    assert isinstance(info.value, KeyboardInterrupt)
    assert fam.interrupted and fam.points == seen and len(fam.points) == 3
    assert fam.stop_reason.startswith("interrupted")


def test_casadi_interrupt_is_an_interrupt_and_other_errors_pass(scout2):
    """CasADi reports a Ctrl-C inside its call as RuntimeError('KeyboardInterrupt')."""
    from stridemap.solvers.continuation import FamilyInterrupted

    def raiser(message):
        def progress(n):
            if n == 2:
                raise RuntimeError(message)
        return progress

    with pytest.raises(FamilyInterrupted) as info:
        symmetric_family(scout2, 0.35, 3.0, max_points=50, progress=raiser("KeyboardInterrupt"))
    assert len(info.value.family.points) == 2
    with pytest.raises(RuntimeError, match="something else") as info:
        symmetric_family(scout2, 0.35, 3.0, max_points=50, progress=raiser("something else"))
    assert not isinstance(info.value, KeyboardInterrupt)
