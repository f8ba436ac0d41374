import numpy as np
import pytest

from stature.rules import RULE_NAMES, choose_rule, evaluate_rule, fit_all_rules, fit_rule

D = np.linspace(40.0, 600.0, 30)


@pytest.mark.parametrize("name,truth", [
    ("linear", lambda d: 1e-3 + 4e-6 * d),
    ("quadratic", lambda d: 1e-3 + 2e-6 * d + 5e-9 * d ** 2),
    ("cubic", lambda d: 1e-3 + 2e-6 * d - 5e-9 * d ** 2 + 1e-11 * d ** 3),
    ("exponential", lambda d: 1.2e-3 * np.exp(2.5e-3 * d)),
    ("linear-height", lambda d: 0.2 / (150.0 - 0.2 * d)),
])
def test_each_rule_recovers_its_own_curve_exactly(name, truth):
    fit = fit_rule(name, D, truth(D), size_m=0.2)
    assert fit["name"] == name and fit["n"] == len(D)
    d_new = np.array([55.0, 333.3, 590.0])
    np.testing.assert_allclose(evaluate_rule(fit, d_new), truth(d_new), rtol=1e-9)
    assert fit["rms"] < 1e-12 and fit["loo_rms"] < 1e-11


def test_linear_height_params_are_the_pixel_height_line():
    fit = fit_rule("linear-height", D, 0.2 / (150.0 - 0.2 * D), size_m=0.2)
    assert fit["params"]["a"] == pytest.approx(150.0) and fit["params"]["b"] == pytest.approx(-0.2)


def test_choice_by_leave_one_out_prefers_the_true_model_over_overfitting():
    rng = np.random.default_rng(1)
    truth = 0.2 / (150.0 - 0.2 * D)  # the pinhole law for an untilted camera
    cf = truth * (1 + 2e-3 * rng.standard_normal(len(D)))
    fits = fit_all_rules(D, cf, size_m=0.2)
    assert set(fits) == set(RULE_NAMES)
    best = choose_rule(fits)
    assert fits[best]["loo_rms"] == min(f["loo_rms"] for f in fits.values())
    assert fits["cubic"]["rms"] <= fits["linear"]["rms"]
    assert fits["linear"]["loo_rms"] > fits["linear-height"]["loo_rms"]
    for fit in fits.values():
        assert fit["loo_rms"] >= fit["rms"]


def test_leave_one_out_matches_explicit_refits():
    rng = np.random.default_rng(2)
    cf = 1e-3 + 3e-6 * D + 1e-5 * rng.standard_normal(len(D))
    for name in ("quadratic", "exponential", "linear-height"):
        fit = fit_rule(name, D, cf, size_m=0.2)
        errs = []
        for i in range(len(D)):
            keep = np.arange(len(D)) != i
            sub = fit_rule(name, D[keep], cf[keep], size_m=0.2)
            errs.append(cf[i] - evaluate_rule(sub, D[i]))
        assert fit["loo_rms"] == pytest.approx(np.sqrt(np.mean(np.square(errs))), rel=1e-6)


def test_evaluate_keeps_shape_and_refuses_unknown_rules():
    fit = fit_rule("linear", D, 1e-3 + 0 * D)
    assert np.shape(evaluate_rule(fit, 5.0)) == ()
    assert evaluate_rule(fit, np.ones((2, 3))).shape == (2, 3)
    with pytest.raises(ValueError, match="unknown function rule"):
        fit_rule("spline", D, D)
    with pytest.raises(ValueError, match="at least"):
        fit_rule("cubic", D[:5], D[:5])
    with pytest.raises(ValueError, match="size"):
        fit_rule("linear-height", D, 1e-3 + 0 * D)
    assert "linear-height" not in fit_all_rules(D, 1e-3 + 1e-6 * D)
