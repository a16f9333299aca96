"""op.refine_motion: Sampson-error refinement of (R, unit t) with its covariance, on synthetic
scenes with known ground truth."""

import math

import numpy as np
import pytest

import omnipolar as op
from conftest import CAMERAS, rotation

# Until omnipolar/__init__.py re-exports it, the binding lives in the extension module.
refine_motion = getattr(op, "refine_motion", None) or op._core.refine_motion
sampson_error_px = getattr(op, "sampson_error_px", None) or op._core.sampson_error_px


def rotation_error_deg(A, B):
    return math.degrees(math.acos(np.clip((np.trace(A @ B.T) - 1) / 2, -1, 1)))


def angle_deg(a, b):
    return math.degrees(math.atan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b)))


def unit_motion(motion):
    R, t = motion
    return R, t / np.linalg.norm(t)


@pytest.mark.parametrize("name", sorted(CAMERAS))
def test_converges_to_the_truth_on_exact_pixels(name, motion):
    cam = CAMERAS[name]()
    R, t = motion
    s = op.synthetic_scene(cam, cam, R, t, num_points=60, seed=4)
    R_true, t_true = unit_motion(motion)
    start_R = rotation([0.3, 1, -0.5], math.radians(3)) @ R_true
    start_t = rotation(np.cross(t_true, [0.2, -0.4, 1]), math.radians(8)) @ t_true
    r = refine_motion(start_R, start_t, s["u1"], s["u2"], cam, cam)
    assert r["converged"]
    # Exact pixels: the minimum is the truth, to the solver's tolerances.
    assert rotation_error_deg(r["R"], R_true) < 1e-7
    assert angle_deg(r["t"], t_true) < 1e-7
    assert np.abs(r["residuals_px"]).max() < 1e-8
    assert r["R"].shape == r["E"].shape == (3, 3) and r["t"].shape == (3,)
    assert r["covariance"].shape == (5, 5) and r["residuals_px"].shape == (60,)
    np.testing.assert_allclose(r["E"], op.essential_from_motion(r["R"], r["t"]), atol=1e-15)
    np.testing.assert_allclose(r["covariance"], r["covariance"].T, rtol=1e-9, atol=0)
    B = r["translation_basis"]
    np.testing.assert_allclose(B.T @ B, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(B.T @ r["t"], 0, atol=1e-12)
    assert r["iterations"] > 0 and r["time_ms"] > 0


def test_after_robust_e_the_error_is_within_the_predicted_sigma(motion):
    """The pipeline on noise and outliers: robust E, then refinement over all matches from its
    inliers with inlier selection. Over 30 scenes the RMS errors match the predicted sigmas (the
    C++ test checks the covariance over 500 trials; this checks the binding's units, degrees,
    and the scaling by the estimated sigma), and the selection finds the true inliers."""
    cam = CAMERAS["hyperbolic"]()
    R, t = motion
    R_true, t_true = unit_motion(motion)
    rot, rot_pred, trans, trans_pred, sigmas, recall, precision = ([] for _ in range(7))
    for seed in range(30):
        s = op.synthetic_scene(
            cam,
            cam,
            R,
            t,
            num_points=150,
            noise_px=0.5,
            outlier_fraction=0.3,
            seed=seed,
            image_size=(1024, 1024),
        )
        e = op.estimate_essential_robust(s["u1"], s["u2"], cam, cam, threshold_px=2.0, seed=seed)
        r = refine_motion(
            e["R"],
            e["t"],
            s["u1"],
            s["u2"],
            cam,
            cam,
            inlier_threshold_sigma=3.0,
            inliers=e["inliers"],
        )
        assert r["converged"] and r["selection_rounds"] >= 1
        assert r["inliers"].dtype == bool and r["inliers"].shape == (150,)
        assert r["num_inliers"] == r["inliers"].sum()
        rot.append(rotation_error_deg(r["R"], R_true))
        trans.append(angle_deg(r["t"], t_true))
        rot_pred.append(r["sigma_rotation_deg"])
        trans_pred.append(r["sigma_translation_deg"])
        sigmas.append(r["sigma_px"])
        truth = s["inlier"]
        recall.append((r["inliers"] & truth).sum() / truth.sum())
        precision.append((r["inliers"] & truth).sum() / r["inliers"].sum())

    # 30 scenes: the RMS of a 2-3 dof error has <= 13 % relative sd; 40 % is 3 sd.
    def rms_ratio(errors, predicted):
        return np.sqrt(np.mean(np.square(errors)) / np.mean(np.square(predicted)))

    assert rms_ratio(rot, rot_pred) == pytest.approx(1, abs=0.4)
    assert rms_ratio(trans, trans_pred) == pytest.approx(1, abs=0.4)
    # The robust estimate of the noise (1.4826 median |r|, ~100 inliers a scene: ~1.5 % sd).
    assert np.mean(sigmas) == pytest.approx(0.5, rel=0.05)
    # 3 sigma keeps 99.7 % of the inliers; outliers pass only where they lie on the surface.
    assert np.mean(recall) > 0.99 and np.mean(precision) > 0.99


def test_sampson_error_px_is_the_refined_residual(motion):
    cam1, cam2 = CAMERAS["elliptic"](), CAMERAS["unified"]()
    R, t = motion
    s = op.synthetic_scene(cam1, cam2, R, t, num_points=40, noise_px=0.5, seed=5)
    r = refine_motion(R, t / np.linalg.norm(t), s["u1"], s["u2"], cam1, cam2)
    e = sampson_error_px(r["R"], r["t"], s["u1"], s["u2"], cam1, cam2)
    np.testing.assert_allclose(e, r["residuals_px"], rtol=1e-12, atol=1e-15)
    exact = sampson_error_px(R, 5 * t, s["u1_true"], s["u2_true"], cam1, cam2)
    assert np.abs(exact).max() < 1e-8  # exact pixels lie on the constraint; t is a direction
    off = s["u1"].copy()
    off[2] = [-9000.0, 0.0]  # off the elliptic mirror (the unified model with xi < 1 has no edge)
    e_off = sampson_error_px(R, t, off, s["u2"], cam1, cam2)
    assert np.isnan(e_off[2]) and np.isfinite(np.delete(e_off, 2)).all()
    with pytest.raises(ValueError, match="same number of rows"):
        sampson_error_px(R, t, s["u1"], s["u2"][:3], cam1, cam2)
    with pytest.raises(ValueError, match="finite"):
        bad = s["u1"].copy()
        bad[0, 0] = np.nan
        sampson_error_px(R, t, bad, s["u2"], cam1, cam2)


def test_inliers_restrict_the_fit_without_selection(motion):
    cam = CAMERAS["parabolic"]()
    R, t = motion
    s = op.synthetic_scene(
        cam, cam, R, t, num_points=60, noise_px=0.5, outlier_fraction=0.2, seed=8
    )
    R0, t0 = unit_motion(motion)
    a = refine_motion(R0, t0, s["u1"], s["u2"], cam, cam, inliers=s["inlier"])
    b = refine_motion(R0, t0, s["u1"][s["inlier"]], s["u2"][s["inlier"]], cam, cam)
    np.testing.assert_array_equal(a["inliers"], s["inlier"])
    assert a["selection_rounds"] == 0
    np.testing.assert_allclose(a["R"], b["R"], atol=1e-12)
    np.testing.assert_allclose(a["covariance"], b["covariance"], rtol=1e-6)
    np.testing.assert_allclose(a["residuals_px"][s["inlier"]], b["residuals_px"], atol=1e-12)
    assert a["residuals_px"].shape == (60,)
    assert np.all(a["leverage"][~s["inlier"]] == 0)
    assert a["leverage"].sum() == pytest.approx(5.0, abs=1e-6)


def test_sigma_px_scales_the_covariance(motion):
    cam = CAMERAS["parabolic"]()
    R, t = motion
    s = op.synthetic_scene(cam, cam, R, t, num_points=80, noise_px=0.3, seed=2)
    R0, t0 = unit_motion(motion)
    a = refine_motion(R0, t0, s["u1"], s["u2"], cam, cam, sigma_px=1.0)
    b = refine_motion(R0, t0, s["u1"], s["u2"], cam, cam, sigma_px=2.0)
    assert a["sigma_px"] == 1.0 and b["sigma_px"] == 2.0
    np.testing.assert_allclose(b["covariance"], 4 * a["covariance"], rtol=1e-9)
    assert b["sigma_rotation_deg"] == pytest.approx(2 * a["sigma_rotation_deg"], rel=1e-9)
    # Without sigma_px: the residuals' RMS over N - 5 dof.
    c = refine_motion(R0, t0, s["u1"], s["u2"], cam, cam)
    assert c["sigma_px"] == pytest.approx(np.sqrt(np.sum(c["residuals_px"] ** 2) / 75), rel=1e-12)
    assert c["cost"] == pytest.approx(0.5 * np.sum(c["residuals_px"] ** 2), rel=1e-9)


@pytest.fixture
def scene(motion):
    cam = CAMERAS["hyperbolic"]()
    R, t = motion
    return cam, op.synthetic_scene(cam, cam, R, t, num_points=20, seed=1), unit_motion(motion)


@pytest.mark.parametrize(
    "change, says",
    [
        (lambda a: a.update(u2=a["u2"][:19]), "same number of rows, got 20 and 19"),
        (lambda a: a.update(u1=a["u1"][:4], u2=a["u2"][:4]), ">= 5 pairs"),
        (lambda a: a.update(u1=np.hstack([a["u1"], a["u1"][:, :1]])), "u1"),
        (lambda a: a["u1"].__setitem__((3, 1), np.nan), "u1 must be finite"),
        (lambda a: a["u2"].__setitem__(7, [-4000.0, 10.0]), "u2[7]"),
        (lambda a: a.update(t=300 * a["t"]), "t must be a unit vector"),
        (lambda a: a.update(t=np.array([np.nan, 0, 1])), "t must be finite"),
        (lambda a: a.update(R=2 * a["R"]), "R"),
        (lambda a: a.update(R=np.eye(2)), "R"),
        (lambda a: a.update(loss="l1"), "loss must be 'none', 'huber' or 'cauchy', got 'l1'"),
        (lambda a: a.update(loss="huber", loss_scale_px=0.0), "loss_scale_px"),
        (lambda a: a.update(sigma_px=-1.0), "sigma_px"),
        (lambda a: a.update(max_iterations=0), "max_iterations"),
        (lambda a: a.update(inlier_threshold_sigma=-3.0), "inlier_threshold_sigma"),
        (lambda a: a.update(inliers=np.ones(19, bool)), "one flag per pair (20), got 19"),
        (
            lambda a: a.update(inliers=np.ones(20)),
            "inliers must be a 1-D bool array, got dtype float64",
        ),
        (lambda a: a.update(inliers=np.arange(20) < 4), ">= 5 pairs"),
    ],
)
def test_bad_input_is_a_value_error(scene, change, says):
    cam, s, (R, t) = scene
    args = dict(
        R=R,
        t=t,
        u1=s["u1"].copy(),
        u2=s["u2"].copy(),
        loss="none",
        loss_scale_px=1.0,
        sigma_px=None,
        max_iterations=50,
        inlier_threshold_sigma=None,
        inliers=None,
    )
    change(args)
    with pytest.raises(ValueError) as error:
        refine_motion(
            args["R"],
            args["t"],
            args["u1"],
            args["u2"],
            cam,
            cam,
            loss=args["loss"],
            loss_scale_px=args["loss_scale_px"],
            sigma_px=args["sigma_px"],
            max_iterations=args["max_iterations"],
            inlier_threshold_sigma=args["inlier_threshold_sigma"],
            inliers=args["inliers"],
        )
    assert says in str(error.value)
