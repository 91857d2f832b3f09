"""The correspondence seed's published numbers (Tables I-III, Sec. III-B), to print next to ours.

The seed's Tables II and III do not say which arm they are for; they are shown against both of ours.
"""

from __future__ import annotations

SEED_RMSE_RAD: dict[str, dict[str, float]] = {  # Table I: kind -> arm -> test RMSE (LOOCV mean)
    "linear": {"left": 0.6430, "right": 0.6699},
    "krr-poly2": {"left": 0.5808, "right": 0.5840},
    "krr-rbf": {"left": 0.5788, "right": 0.6196},
    "svr-poly2": {"left": 0.6019, "right": 0.4863},
    "svr-poly3": {"left": 0.5716, "right": 0.4758},
    "svr-rbf": {"left": 0.4944, "right": 0.4567},
    "deep": {"left": 0.0735, "right": 0.0659},
}
SEED_EE_DISTANCE_M: dict[str, float] = {"linear": 0.3414, "svr-rbf": 0.2173, "deep": 0.0267}  # Table II
SEED_COSINES: dict[str, dict[str, float]] = {  # Table III: kind -> quaternion component -> cosine similarity
    "linear": {"x": 0.467, "y": 0.863, "z": 0.560, "w": 0.160},
    "svr-rbf": {"x": 0.628, "y": 0.876, "z": 0.785, "w": 0.428},
    "deep": {"x": 0.986, "y": 0.976, "z": 0.985, "w": 0.959},
}
SEED_LINEAR_VS_POLY_P_VALUE_BELOW = 1e-16  # Sec. III-B: "P-value < 10^-16", polynomial better


def seed_results() -> dict[str, float]:
    """The seed's numbers under ``seed_...`` keys, named like ours."""
    out: dict[str, float] = {}
    for kind, arms in SEED_RMSE_RAD.items():
        for side, value in arms.items():
            out[f"seed_{kind}_{side}_rmse_rad"] = value
    for kind, value in SEED_EE_DISTANCE_M.items():
        out[f"seed_{kind}_ee_distance_m"] = value
    for kind, components in SEED_COSINES.items():
        for component, value in components.items():
            out[f"seed_{kind}_cosine_q{component}"] = value
    out["seed_linear_vs_poly_p_value_below"] = SEED_LINEAR_VS_POLY_P_VALUE_BELOW
    return out
