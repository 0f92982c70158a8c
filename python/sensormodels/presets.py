"""The settings the project starts from, each default written once: nav2's and ROS 1's AMCL
defaults, this project's tracking settings, and its global-start overrides.

The module imports nothing of the package, so that every module can take its defaults from here.
A preset is a parameter document in nav2's vocabulary (``z_hit``, ``sigma_hit``,
``laser_likelihood_max_dist``, ``alpha1`` .. ``alpha4``, ``max_beams``, ...) plus this project's
``tempering``; :func:`sensormodels.io.amcl.read_amcl` turns one, or a file, into the parameter
objects of the models. A preset holds the values of both laser models, so it serves either;
its ``laser_model_type`` is the one it gives when none is asked for, and :data:`NAMED` gives each
named preset's document per model.
"""

from __future__ import annotations

from typing import Any

#: The width of the beam model's p_max, the lecture's narrow uniform below max_range, metres.
Z_SMALL = 0.05

#: nav2_amcl's defaults (nav2_amcl/src/amcl_node.cpp, declare_parameter): the beam weights sum
#: to 1.1; no tempering (nav2 has none).
NAV2: dict[str, Any] = {
    "laser_model_type": "likelihood_field",
    "z_hit": 0.5,
    "z_short": 0.05,
    "z_max": 0.05,
    "z_rand": 0.5,
    "sigma_hit": 0.2,
    "lambda_short": 0.1,
    "laser_likelihood_max_dist": 2.0,
    "alpha1": 0.2,
    "alpha2": 0.2,
    "alpha3": 0.2,
    "alpha4": 0.2,
    "max_beams": 60,
    "update_min_d": 0.25,
    "update_min_a": 0.2,
    "recovery_alpha_slow": 0.0,
    "recovery_alpha_fast": 0.0,
    "tempering": 1.0,
    "beam_skip_distance": 0.5,
    "beam_skip_threshold": 0.3,
    "beam_skip_error_threshold": 0.9,
}

#: nav2_amcl's initial pose spread (x, y, yaw standard deviations: initial_cov 0.5^2, 0.5^2,
#: (pi / 12)^2), for a start from a given pose.
NAV2_INITIAL_SD = (0.5, 0.5, 0.2617993877991494)

#: ROS 1 amcl's defaults (amcl_node.cpp, laser_* and odom_* parameters): the beam weights sum
#: to 1.15.
ROS1: dict[str, Any] = NAV2 | {
    "z_hit": 0.95,
    "z_short": 0.1,
    "z_max": 0.05,
    "z_rand": 0.05,
    "max_beams": 30,
    "update_min_d": 0.2,
    "update_min_a": 0.5235987755982988,  # pi / 6
}

#: The filter's settings when the caller gives none: the likelihood field of [PR] Table 6.3 at
#: sigma 0.1 m (the beam model at nav2's weights); motion noise for logs of ~1 m between scans
#: (the embedded Intel log: odometry off by a median 5 cm and 0.045 rad a step); every beam
#: (max_beams 0), tempered to 0.15 (about 27 independent beams of 180) against the correlation
#: of neighbouring beams.
TRACKING: dict[str, Any] = NAV2 | {
    "z_hit": 0.9,
    "z_rand": 0.1,
    "sigma_hit": 0.1,
    "laser_likelihood_max_dist": 1.0,
    "alpha1": 0.1,
    "alpha2": 0.005,
    "alpha3": 0.01,
    "alpha4": 0.01,
    "max_beams": 0,
    "tempering": 0.15,
}
#: The beam model's values of :data:`TRACKING`: nav2's (the field's z_hit / z_rand / sigma_hit
#: above are distances to walls, not range errors).
TRACKING_BEAM: dict[str, Any] = TRACKING | {k: NAV2[k] for k in ("z_hit", "z_rand", "sigma_hit")}

#: Overrides for a global start (the demo, docs/localization.py): odometry noise wide enough to
#: find the robot anywhere; 90 beams tempered to 0.2 (the weight of 18 independent beams).
#: 60 beams at 0.3 lost the robot along the Intel log's last corridor on most seeds (0.5-0.9 m
#: for a few scans; median RMSE after first within 4.6 cm, 3 of 10 seeds above 5 cm); 90 beams
#: 4.1 cm, 2 above.
GLOBAL_START: dict[str, Any] = {
    "alpha1": 0.1,
    "alpha2": 0.05,
    "alpha3": 0.1,
    "alpha4": 0.05,
    "max_beams": 90,
    "tempering": 0.2,
}

#: KLD sampling for a global start (``KLDSampling(**GLOBAL_KLD)``): nav2's, but never fewer than
#: 3,000 particles (nav2: 500).
#: Annealing keeps the cloud about 2 m long in the Intel log's last corridor (1 m between
#: scans), and the 1,500 particles KLD then keeps sample the scan's narrow peak too sparsely:
#: on seed 5 the best of them sat 0.68 m ahead of the reference at the last scan. With 3,000,
#: 3 of 3 seeds tried stayed within to the end, against 1 of 3 with 500.
GLOBAL_KLD: dict[str, Any] = {"min_particles": 3000}

#: The presets a parameter argument may name instead of a file, each by laser model type.
NAMED: dict[str, dict[str, dict[str, Any]]] = {
    "nav2-defaults": {"likelihood_field": NAV2, "beam": NAV2},
    "ros1-defaults": {"likelihood_field": ROS1, "beam": ROS1},
    "sensormodels-defaults": {"likelihood_field": TRACKING, "beam": TRACKING_BEAM},
}
