import numpy as np
import pytest

from geckoopt.gait import POSE_A_FIX, POSE_B_FIX, extreme_poses, reference_sequence


@pytest.mark.parametrize("q2,first", [(0.3, "A"), (0.0, "A"), (-0.2, "B")])
def test_sequence_follows_figure11_protocol(q2, first):
    refs = reference_sequence(70, q2, cycles=2)
    assert [r.name for r in refs] == ([first, "B" if first == "A" else "A"] * 2 + [first])
    (aA, fA), (aB, fB) = extreme_poses(70, q2)
    for r in refs:
        a, f = (aA, fA) if r.name == "A" else (aB, fB)
        assert np.array_equal(r.alpha_deg, a) and np.array_equal(r.fix, f)


def test_sequence_fixations_alternate_and_cover_all_feet():
    refs = reference_sequence(80, 0.1, cycles=3, start="B")
    for a, b in zip(refs, refs[1:]):
        assert np.array_equal(a.fix + b.fix, np.ones(4))
    assert tuple(refs[0].fix) == POSE_B_FIX and tuple(refs[1].fix) == POSE_A_FIX


def test_sequence_rejects_bad_input():
    with pytest.raises(ValueError):
        reference_sequence(80, 0.1, cycles=0)
    with pytest.raises(ValueError):
        reference_sequence(80, 0.1, start="C")
