"""Deterministic random streams (orbit_dataset.rng).

The golden values below freeze the streams. They must never change for an
existing RNG_VERSION; if the construction changes on purpose, bump RNG_VERSION
(and SAMPLER_VERSION), then regenerate them with ``python tests/test_rng.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from orbit_dataset.errors import InvalidInputError, OrbitError
from orbit_dataset.rng import RNG_VERSION, RandomStream, check_seed, stream, stream_key

GOLDEN_KEY = [11320878111266594000, 2620506074798914248]
GOLDEN_RAW = [4611040637701211460, 18060325050342697376, 2793829819004455551]
GOLDEN_UNIFORM = [0.39534286923195705, 0.9780108412601374, 0.6509604455349521]
GOLDEN_NORMAL = [-0.5355155186781975, -1.6729424355735965, -1.4954033542315917]
GOLDEN_T = [-1.899149529451445, -1.1115260717288684, 0.2569218887901266]
GOLDEN_INTEGERS = [2, 1, 1, 5, 1]
GOLDEN_CHOICE, GOLDEN_SIGN = "c", 1


def _golden_draws():
    s = stream(2024, "golden")
    raw = [int(x) for x in s.raw(3)]
    uni = s.uniform(size=3).tolist()
    nor = s.normal(size=3).tolist()
    t = s.student_t(5, 1.5, size=3).tolist()
    ints = s.integers(0, 10, size=5).tolist()
    return raw, uni, nor, t, ints, s.choice("abc", [0.2, 0.3, 0.5]), s.sign()


def test_rng_version():
    assert RNG_VERSION == 1


def test_golden_stream():
    assert [int(x) for x in stream_key(2024, "golden")] == GOLDEN_KEY
    raw, uni, nor, t, ints, choice, sign = _golden_draws()
    assert raw == GOLDEN_RAW  # exact: integer words
    np.testing.assert_allclose(uni, GOLDEN_UNIFORM, rtol=0, atol=1e-15)
    np.testing.assert_allclose(nor, GOLDEN_NORMAL, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(t, GOLDEN_T, rtol=1e-12, atol=1e-14)
    assert ints == GOLDEN_INTEGERS and choice == GOLDEN_CHOICE and sign == GOLDEN_SIGN


def test_same_seed_and_name_reproduce_and_names_are_independent():
    a, b = stream(5, "x").uniform(size=100), stream(5, "x").uniform(size=100)
    np.testing.assert_array_equal(a, b)
    c, d = stream(5, "y").uniform(size=100), stream(6, "x").uniform(size=100)
    assert not np.any(a == c) and not np.any(a == d)
    # Draws are a single sequence: scalar draws equal the array draw, word by word.
    s = stream(5, "x")
    np.testing.assert_array_equal([s.uniform() for _ in range(100)], a)


def test_uniform_is_53_bit_and_in_range():
    s = stream(1, "u")
    u = s.uniform(size=20000)
    assert u.min() >= 0.0 and u.max() < 1.0
    assert np.all(u * 2.0**53 == np.floor(u * 2.0**53))
    assert s.words_used == 20000
    assert stats.kstest(u, "uniform").pvalue > 1e-3
    v = stream(1, "v").uniform(-3.0, 5.0, size=(10, 20))
    assert v.shape == (10, 20) and v.min() >= -3.0 and v.max() < 5.0


def test_normal_moments_and_ks():
    z = stream(2, "n").normal(size=100000)
    assert abs(z.mean()) < 0.02 and abs(z.std() - 1.0) < 0.01
    assert stats.kstest(z, "norm").pvalue > 1e-3
    w = stream(2, "m").normal(10.0, 3.0, size=50000)
    assert abs(w.mean() - 10.0) < 0.06 and abs(w.std() - 3.0) < 0.05
    assert np.all(np.isfinite(z))


def test_student_t_matches_distribution_and_consumes_df_plus_one_words():
    s = stream(3, "t")
    x = s.student_t(5, 1.5, size=40000)
    assert s.words_used == 40000 * 6
    assert stats.kstest(x, stats.t(df=5, scale=1.5).cdf).pvalue > 1e-3
    # variance of scale * t_5 is scale^2 * 5 / 3
    assert abs(x.var() / (1.5**2 * 5 / 3) - 1.0) < 0.08


def test_integers_choice_sign():
    s = stream(4, "c")
    k = s.integers(3, 7, size=8000)
    assert k.dtype == np.int64 and set(np.unique(k)) == {3, 4, 5, 6}
    assert np.all(np.abs(np.bincount(k - 3) / 8000 - 0.25) < 0.03)
    picks = [s.choice("abc", [0.2, 0.3, 0.5]) for _ in range(6000)]
    freq = {c: picks.count(c) / len(picks) for c in "abc"}
    assert abs(freq["a"] - 0.2) < 0.03 and abs(freq["b"] - 0.3) < 0.03 and abs(freq["c"] - 0.5) < 0.03
    assert s.choice(["only"]) == "only"
    assert [s.choice("ab", [0.0, 1.0]) for _ in range(50)] == ["b"] * 50
    signs = [s.sign() for _ in range(4000)]
    assert set(signs) == {-1, 1} and abs(np.mean(signs)) < 0.06
    assert isinstance(s.uniform(), float) and isinstance(s.integers(0, 2), int)


@pytest.mark.parametrize("seed", [-1, 2**64, 1.5, "3", True, None])
def test_bad_seed(seed):
    with pytest.raises(InvalidInputError, match="seed"):
        stream(seed, "x")


def test_seed_limits_and_numpy_ints():
    assert check_seed(np.int64(7)) == 7 and check_seed(2**64 - 1) == 2**64 - 1
    RandomStream(2**64 - 1, "edge").raw(1)


def test_bad_arguments():
    s = stream(0, "bad")
    with pytest.raises(InvalidInputError):
        stream(0, "")
    with pytest.raises(InvalidInputError, match="low <= high"):
        s.uniform(2.0, 1.0)
    with pytest.raises(InvalidInputError, match="std"):
        s.normal(0.0, -1.0)
    with pytest.raises(InvalidInputError, match="integer df"):
        s.student_t(2.5)
    with pytest.raises(InvalidInputError, match="low < high"):
        s.integers(3, 3)
    with pytest.raises(InvalidInputError, match="probabilities"):
        s.choice("ab", [0.5])
    with pytest.raises(InvalidInputError, match="at least one"):
        s.choice([])
    with pytest.raises(InvalidInputError, match="size"):
        s.uniform(size=-1)
    with pytest.raises(ValueError):  # errors are ValueErrors too
        s.raw(-1)
    with pytest.raises(OrbitError):
        s.normal(float("nan"))


def test_does_not_touch_numpy_global_or_generator(monkeypatch):
    np.random.seed(123)
    expected = np.random.random()
    np.random.seed(123)

    def forbidden(*args, **kwargs):
        raise AssertionError("rng must not use numpy Generator methods")

    monkeypatch.setattr(np.random, "default_rng", forbidden)
    monkeypatch.setattr(np.random, "Generator", forbidden)
    s = stream(9, "z")
    s.normal(size=10), s.student_t(5, size=3), s.uniform(size=4), s.choice("ab"), s.integers(0, 4)
    assert np.random.random() == expected


if __name__ == "__main__":  # regenerate the golden values (only after an intentional RNG_VERSION bump)
    print("GOLDEN_KEY =", [int(x) for x in stream_key(2024, "golden")])
    for name, value in zip(("RAW", "UNIFORM", "NORMAL", "T", "INTEGERS"), _golden_draws()):
        print(f"GOLDEN_{name} =", value)
    print("GOLDEN_CHOICE, GOLDEN_SIGN =", _golden_draws()[5:])
