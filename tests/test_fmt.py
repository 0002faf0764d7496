"""One number format (issue 26 item 4): the error at 2 significant digits and the value to the
same decimal place; zero, nan and inf errors and non-finite values said in words."""
import math

import pytest

from lmpgran import fmt
from lmpgran.stats import Estimate


@pytest.mark.parametrize("value, error, text", [
    (0.7827, 0.0009721, "0.78270 ± 0.00097"),  # the example
    (1.0, 0.003226, "1.0000 ± 0.0032"),
    (0.26, 0.0996, "0.26 ± 0.10"),  # the rounded error carries into the next decade
    (0.3853, 0.003748, "0.3853 ± 0.0037"),
    (27.5, 1.234, "27.5 ± 1.2"),
    (12346.0, 678.0, "12350 ± 680"),  # digits finer than the error's are zeros
    (-0.0123, 0.00045, "-0.01230 ± 0.00045"),
    (1.234e-7, 5.6e-9, "(1.234 ± 0.056)e-07"),
    (1.6e11, 3.0e9, "(1.600 ± 0.030)e+11"),
])
def test_error_at_two_significant_digits(value, error, text):
    assert fmt.estimate(value, error) == text


def test_errors_without_a_size_are_said_in_words():
    assert fmt.estimate(0.7827, 0.0) == "0.7827 ± 0"
    assert fmt.estimate(0.7827, math.inf) == "0.7827 ± inf"
    assert fmt.estimate(0.7827, math.nan) == "0.7827 (no error bar)"
    assert fmt.estimate(math.nan, 0.1) == fmt.NOT_DETERMINED
    assert fmt.estimate(math.inf, 0.1) == fmt.NOT_DETERMINED
    assert fmt.number(math.nan) == fmt.NOT_DETERMINED and fmt.number(0.001871) == "0.001871"


def test_a_negative_error_is_its_size():
    assert fmt.estimate(0.5, -0.012) == fmt.estimate(0.5, 0.012) == "0.500 ± 0.012"


def test_estimates_print_by_the_rule():
    e = Estimate(0.7827, 0.0009721, 2.0, 50.0)
    assert f"{e}".startswith("0.78270 ± 0.00097 (g=2, n_eff=50)")


def test_csv_summaries_round_by_the_same_rule():
    import pandas as pd

    table = pd.DataFrame({"I": [0.01, 0.1], "mu": [0.2679123, 0.386], "mu_err": [0.001871, 0.0],
                          "mu_n_eff": [50.3, 12.0], "label": ["a", "b"]})
    out = fmt.round_table(table)
    assert out["mu"].tolist() == [0.2679, 0.386] and out["mu_err"].tolist() == [0.0019, 0.0]
    assert out["I"].tolist() == [0.01, 0.1] and out["mu_n_eff"].tolist() == [50.3, 12.0]  # no error column
    assert fmt.rounded(0.7827, 0.0009721) == (0.7827, 0.00097)
    assert fmt.rounded(0.7827, float("nan"))[0] == 0.7827
