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

from enum import IntEnum

import numpy as np
from numba import njit

from ..settings.sections import SimRadarSettings
from .dbscan import cluster_batch


# the sensor's geometry and noise: positions in the array the compiled kernel receives, by name
# (numba folds IntEnum members into constant indices: as fast as literal positions)
class GEOM(IntEnum):
    """Positions in the kernel's geometry array."""

    range_m = 0
    lead_width_m = 1
    lead_height_m = 2
    lane_half_width_m = 3
    height_m = 4
    pitch_rad = 5
    half_hfov_rad = 6
    half_vfov_rad = 7
    depth_noise_m = 8
    azimuth_noise_rad = 9
    altitude_noise_rad = 10
    velocity_noise_mps = 11


def radar_counts(r: SimRadarSettings, dt: float) -> tuple[int, int]:
    total = int(round(r.points_per_second * dt))
    n_lead = int(round(total * r.lead_hit_fraction))
    return n_lead, r.clutter_road + r.clutter_roadside + r.clutter_spurious


def sense(
    gap: np.ndarray, v_ego: np.ndarray, v_lead: np.ndarray, rng: np.random.Generator, r: SimRadarSettings, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(d_rel, v_rel, lead_seen) estimates for a batch of B vehicles."""
    rel_v = v_lead - v_ego
    in_view = (gap > 0) & (gap <= r.range_m)
    if r.mode == "ideal":
        return np.where(in_view, gap, r.range_m), np.where(in_view, rel_v, 0.0), in_view
    pts, vr, valid = detections(gap, v_ego, rel_v, in_view, rng, r, dt)
    return cluster_batch(pts, vr, valid, r.dbscan_eps, r.dbscan_min_samples, r.lane_half_width_m, 0.3, float(r.range_m))


_GEOMETRY: dict[tuple, np.ndarray] = {}


def geometry(r: SimRadarSettings) -> np.ndarray:
    """The ``sim.radar`` settings as the kernel's array (``GEOM`` order), built once per setting."""
    raw = (
        r.range_m,
        r.lead_width_m,
        r.lead_height_m,
        r.lane_half_width_m,
        r.height_m,
        r.pitch_deg,
        r.horizontal_fov_deg,
        r.vertical_fov_deg,
        r.depth_noise_m,
        r.azimuth_noise_deg,
        r.altitude_noise_deg,
        r.velocity_noise_mps,
    )
    if raw not in _GEOMETRY:
        by_name = {
            "range_m": r.range_m,
            "lead_width_m": r.lead_width_m,
            "lead_height_m": r.lead_height_m,
            "lane_half_width_m": r.lane_half_width_m,
            "height_m": r.height_m,
            "pitch_rad": np.deg2rad(r.pitch_deg),
            "half_hfov_rad": np.deg2rad(r.horizontal_fov_deg) / 2,
            "half_vfov_rad": np.deg2rad(r.vertical_fov_deg) / 2,
            "depth_noise_m": r.depth_noise_m,
            "azimuth_noise_rad": np.deg2rad(r.azimuth_noise_deg),
            "altitude_noise_rad": np.deg2rad(r.altitude_noise_deg),
            "velocity_noise_mps": r.velocity_noise_mps,
        }
        _GEOMETRY[raw] = np.array([by_name[f.name] for f in GEOM], dtype=np.float64)
    return _GEOMETRY[raw]


def detections(gap, v_ego, rel_v, in_view, rng: np.random.Generator, r: SimRadarSettings, dt: float):
    """One step of radar returns for B vehicles: points (B x P x 3, Cartesian, z from the road),
    radial velocities (B x P) and which returns are real detections (B x P).

    All randomness of the step comes from two draws (uniforms and standard normals) so that a
    single vehicle costs two generator calls; the geometry runs compiled (``_synthesize``).
    """
    B = gap.shape[0]
    n_lead, _ = radar_counts(r, dt)
    nr, ns, nsp = r.clutter_road, r.clutter_roadside, r.clutter_spurious
    u = rng.random((B, 2 * n_lead + 2 * nr + 4 * ns + 4 * nsp))
    g = rng.standard_normal((B, n_lead + nr + ns + nsp, 4))
    geom = geometry(r)
    return _synthesize(
        np.asarray(gap, np.float64),
        np.asarray(v_ego, np.float64),
        np.asarray(rel_v, np.float64),
        in_view,
        u,
        g,
        n_lead,
        nr,
        ns,
        nsp,
        geom,
    )


@njit(cache=True)
def _synthesize(gap, v_ego, rel_v, in_view, u, g, n_lead, nr, ns, nsp, geom):
    rng_m, lead_w, lead_h, lane = (
        geom[GEOM.range_m],
        geom[GEOM.lead_width_m],
        geom[GEOM.lead_height_m],
        geom[GEOM.lane_half_width_m],
    )
    h, pitch, hfov, vfov = geom[GEOM.height_m], geom[GEOM.pitch_rad], geom[GEOM.half_hfov_rad], geom[GEOM.half_vfov_rad]
    sd_depth, sd_az, sd_alt, sd_vel = (
        geom[GEOM.depth_noise_m],
        geom[GEOM.azimuth_noise_rad],
        geom[GEOM.altitude_noise_rad],
        geom[GEOM.velocity_noise_mps],
    )
    B = gap.shape[0]
    P = n_lead + nr + ns + nsp
    pts = np.empty((B, P, 3))
    vr = np.empty((B, P))
    valid = np.empty((B, P), dtype=np.bool_)
    for b in range(B):
        k = 0  # next uniform
        for i in range(P):
            if i < n_lead:  # the lead's rear: a plane at the gap, width x height, z from the road
                x = gap[b]
                y = -lead_w / 2 + lead_w * u[b, k]
                z = 0.3 + (lead_h - 0.3) * u[b, k + 1]
                vel = rel_v[b]
                k += 2
            elif i < n_lead + nr:  # road returns: on the ground, static
                x = 3.0 + (rng_m - 3.0) * u[b, k]
                y = -2 * lane + 4 * lane * u[b, k + 1]
                z = 0.0
                vel = -v_ego[b]
                k += 2
            elif i < n_lead + nr + ns:  # roadside reflections: static, outside the lane
                x = 2.0 + 58.0 * u[b, k]
                side = -1.0 if u[b, k + 1] < 0.5 else 1.0
                y = side * (lane + 1.0 + 3.0 * u[b, k + 2])
                z = u[b, k + 3]
                vel = -v_ego[b]
                k += 4
            else:  # spurious
                x = 1.0 + (rng_m - 1.0) * u[b, k]
                y = -15.0 + 30.0 * u[b, k + 1]
                z = 3.0 * u[b, k + 2]
                vel = -30.0 + 60.0 * u[b, k + 3]
                k += 4
            z -= h  # relative to the sensor
            # spherical measurement with noise, in the sensor's own (pitched-up) frame
            depth = np.sqrt(x * x + y * y + z * z) + sd_depth * g[b, i, 0]
            az = np.arctan2(y, x) + sd_az * g[b, i, 1]
            alt = np.arctan2(z, np.sqrt(x * x + y * y)) - pitch + sd_alt * g[b, i, 2]
            vr[b, i] = vel * np.cos(az) * np.cos(alt) + sd_vel * g[b, i, 3]
            valid[b, i] = (
                (depth > 0.5)
                and (depth <= rng_m)
                and (abs(az) <= hfov)
                and (abs(alt) <= vfov)
                and (i >= n_lead or in_view[b])
            )
            alt_w = alt + pitch  # back to Cartesian, z from the road again
            pts[b, i, 0] = depth * np.cos(alt_w) * np.cos(az)
            pts[b, i, 1] = depth * np.cos(alt_w) * np.sin(az)
            pts[b, i, 2] = depth * np.sin(alt_w) + h
    return pts, vr, valid
