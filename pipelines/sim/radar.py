"""A front radar and the lead estimate the agent sees (paper: DBSCAN + representative point).

Per simulation step the radar returns ``points_per_second x dt`` detections
(depth, azimuth, altitude, radial velocity). A share lands on the lead's rear
(when it is within range and field of view), with Gaussian noise in each
spherical coordinate; the rest is clutter: road returns (on the ground, static),
roadside reflections (static, outside the lane) and spurious points.

DBSCAN clusters the detections in Cartesian space. How clutter is told apart: a
cluster counts as the lead when its centroid lies inside the ego lane
(``|y| <= lane_half_width``) and above the road surface (``z >= 0.3 m``); road
returns fail the height gate, roadside reflections the lane gate and spurious
points are too sparse to form clusters. The representative point is the mean of
the lead clusters' centroids (paper Eq. average membership); a single detection
is used directly. Its forward distance is ``d_rel`` and the mean radial velocity
of its points ``v_rel``. With no lead cluster the estimate reads "nothing ahead":
``d_rel = range``, ``v_rel = 0``. ``mode: ideal`` returns the ground truth.
"""

from __future__ import annotations

import numpy as np

from .dbscan import cluster_batch


def radar_counts(r: dict, dt: float) -> tuple[int, int]:
    total = int(round(r["points_per_second"] * dt))
    n_lead = int(round(total * r["lead_hit_fraction"]))
    return n_lead, r["clutter_road"] + r["clutter_roadside"] + r["clutter_spurious"]


def sense(gap: np.ndarray, v_ego: np.ndarray, v_lead: np.ndarray, rng: np.random.Generator, r: dict,
          dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(d_rel, v_rel, lead_seen) estimates for a batch of B vehicles."""
    B = gap.shape[0]
    rel_v = v_lead - v_ego
    in_view = (gap > 0) & (gap <= r["range_m"])
    if r["mode"] == "ideal":
        return np.where(in_view, gap, r["range_m"]), np.where(in_view, rel_v, 0.0), in_view
    n_lead, n_clutter = radar_counts(r, dt)
    h = r["height_m"]
    # lead rear: a plane at the gap, width x height; z measured from the road
    ly = rng.uniform(-r["lead_width_m"] / 2, r["lead_width_m"] / 2, (B, n_lead))
    lz = rng.uniform(0.3, r["lead_height_m"], (B, n_lead))
    lx = np.broadcast_to(gap[:, None], (B, n_lead))
    lvel = np.broadcast_to(rel_v[:, None], (B, n_lead))
    # clutter, static world: radial velocity -v_ego (projected)
    nr, ns, nsp = r["clutter_road"], r["clutter_roadside"], r["clutter_spurious"]
    cx = np.concatenate([rng.uniform(3, r["range_m"], (B, nr)), rng.uniform(2, 60, (B, ns)),
                         rng.uniform(1, r["range_m"], (B, nsp))], axis=1)
    side = np.where(rng.uniform(size=(B, ns)) < 0.5, -1.0, 1.0)
    cy = np.concatenate([rng.uniform(-r["lane_half_width_m"] * 2, r["lane_half_width_m"] * 2, (B, nr)),
                         side * (r["lane_half_width_m"] + rng.uniform(1.0, 4.0, (B, ns))),
                         rng.uniform(-15, 15, (B, nsp))], axis=1)
    cz = np.concatenate([np.zeros((B, nr)), rng.uniform(0.0, 1.0, (B, ns)), rng.uniform(0, 3, (B, nsp))], axis=1)
    cvel = np.concatenate([np.broadcast_to(-v_ego[:, None], (B, nr + ns)),
                           rng.uniform(-30, 30, (B, nsp))], axis=1)
    x = np.concatenate([lx, cx], axis=1)
    y = np.concatenate([ly, cy], axis=1)
    z = np.concatenate([lz, cz], axis=1) - h  # relative to the sensor
    vel = np.concatenate([lvel, cvel], axis=1)
    # spherical measurement with noise (the sensor's own frame, pitched up)
    depth = np.sqrt(x * x + y * y + z * z)
    az = np.arctan2(y, x)
    alt = np.arctan2(z, np.hypot(x, y)) - np.deg2rad(r["pitch_deg"])
    P = x.shape[1]
    depth = depth + rng.normal(0, r["depth_noise_m"], (B, P))
    az = az + np.deg2rad(rng.normal(0, r["azimuth_noise_deg"], (B, P)))
    alt = alt + np.deg2rad(rng.normal(0, r["altitude_noise_deg"], (B, P)))
    vr = vel * np.cos(az) * np.cos(alt) + rng.normal(0, r["velocity_noise_mps"], (B, P))
    valid = (depth > 0.5) & (depth <= r["range_m"]) & (np.abs(np.rad2deg(az)) <= r["horizontal_fov_deg"] / 2) \
        & (np.abs(np.rad2deg(alt)) <= r["vertical_fov_deg"] / 2)
    valid[:, :n_lead] &= in_view[:, None]
    # back to Cartesian, z from the road again
    alt_w = alt + np.deg2rad(r["pitch_deg"])
    px = depth * np.cos(alt_w) * np.cos(az)
    py = depth * np.cos(alt_w) * np.sin(az)
    pz = depth * np.sin(alt_w) + h
    pts = np.stack([px, py, pz], axis=-1)
    return cluster_batch(pts, vr, valid, r["dbscan_eps"], r["dbscan_min_samples"], r["lane_half_width_m"], 0.3,
                         float(r["range_m"]))
