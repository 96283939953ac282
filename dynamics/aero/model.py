"""The aerodynamic model of one airframe: body-axis forces and moments from the flow state.

``AeroModel(airframe)`` precomputes every geometric constant once; ``loads`` is scalar
``math`` arithmetic over them. Body components carry C_N = K_B sin(alpha_total) in the
crossflow plane at their X_B; every fin is evaluated on its own, with its local incidence
from the crossflow along its normal n_k (including the flow induced at its CP by q and r
about the CG and by the roll rate over its span), its deflection and cant, the smooth
fin-stall saturation, and slope K_T(B) (C_N_alpha)_1 at the current Mach. Summed over
N >= 3 fins this reproduces the N/2 projection of eq (35).

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

import math

from dynamics.aero.body import body_components, body_planform, body_volume
from dynamics.aero.controls import all_moving_hinge_arm, flap_hinge_coefficients
from dynamics.aero.fins import fin_geometry, projection, roll_slope_table, slope_table
from dynamics.rocket import Airframe

# Below this airspeed (m/s) the aerodynamic angles are undefined and all loads are zero
# (errata 16). Every load above it scales with V^2 (or V x rate), so it is continuous at 0.
V_MIN = 1e-6


class AeroModel:
    """Barrowman loads of ``airframe`` (no zero-lift drag model: cd0 is an input)."""

    def __init__(self, airframe: Airframe):
        self.airframe = airframe
        opts = airframe.aero
        d = airframe.diameter
        s_ref = airframe.reference_area
        self._d = d
        self._s = s_ref
        comps = body_components(airframe.body, d)
        self._kb_sum = sum(c.k_b for c in comps)
        self._kbx_sum = sum(c.k_b * c.x_cp for c in comps)
        plan_area, plan_x = body_planform(airframe.body)
        self._kv_area = opts.vortex_lift * plan_area  # K_v A_plan, eq (107)
        self._kv_x = plan_x
        self._cmq_body = 0.0
        if opts.body_pitch_damping > 0.0:  # eq (67)
            self._cmq_body = -opts.body_pitch_damping * body_volume(airframe.body) / (s_ref * d)
        self._stall = math.radians(opts.fin_stall_deg)
        self._tables = []
        self._roll_tables = []
        self._set_consts = []  # (k_tb, area, sum sin^2 sin(dihedral) y_cp)
        self._pitch_factors = []  # per set: K_T(B) times the sum of cos^2 phi
        self._fins = []  # per fin, file order
        self._hinge = []
        slices = []
        start = 0
        for j, fin in enumerate(airframe.fins):
            geom = fin_geometry(fin)
            table = slope_table(geom, s_ref, opts)
            self._tables.append(table)
            self._roll_tables.append(roll_slope_table(table, opts))
            pitch, yaw, _ = projection(geom)
            self._pitch_factors.append(geom.k_tb * pitch)  # for C_N_alpha and X_cp
            self._set_consts.append(
                (geom.k_tb, geom.area, yaw * math.sin(math.radians(fin.dihedral_deg)) * geom.y_cp)
            )
            resid = geom.roll_integral - geom.area * geom.y_cp**2
            cant = math.radians(fin.cant_deg)
            for phi in geom.azimuths:
                self._fins.append(
                    (
                        j,
                        math.cos(phi),
                        math.sin(phi),
                        geom.x_cp,
                        geom.y_cp,
                        resid,
                        cant,
                        geom.tau,
                        geom.area,
                    )
                )
                if fin.control == "all-moving":
                    self._hinge.append((1, all_moving_hinge_arm(geom, fin.hinge), 0.0, 0.0))
                elif fin.control == "flap":
                    cha, chd = flap_hinge_coefficients(fin.flap_chord_ratio)
                    scale = fin.flap_chord_ratio**2 * geom.int_c2  # integral c_f^2 dy
                    self._hinge.append((2, scale, cha, chd))
                else:
                    self._hinge.append((0, 0.0, 0.0, 0.0))
            slices.append((fin.name, slice(start, start + fin.count)))
            start += fin.count
        self._slices = tuple(slices)
        self.n_fins = start
        # per set, what ``_set_slopes`` needs; a finite-span roll slope is the set's own
        # slope rescaled (RollSlopeTable.value), so the slope is evaluated once for both
        self._slope_sources = [
            (table, k_tb, roll, roll.mode == "finite-span", table.ref_area, table.geom.area)
            for table, roll, (k_tb, _, _) in zip(
                self._tables, self._roll_tables, self._set_consts, strict=True
            )
        ]
        self._dihedral_sets = [(j, dih) for j, (_, _, dih) in enumerate(self._set_consts) if dih]

    def fin_slices(self) -> tuple[tuple[str, slice], ...]:
        """(fin set name, slice of the deflection tuple) for each fin set, in file order."""
        return self._slices

    def _set_slopes(self, mach: float) -> list[tuple[float, float, float]]:
        # per set: (K_T(B) (C_N_alpha)_1, the roll strip slope a_f, S K_T(B) (C_N_alpha)_1)
        # at this Mach
        out = []
        s_ref = self._s
        for table, k_tb, roll, finite_span, ref_area, area in self._slope_sources:
            value = table.value(mach)
            kf = k_tb * value
            a_f = value * ref_area / area if finite_span else roll.value(mach)
            out.append((kf, a_f, s_ref * kf))
        return out

    def loads(
        self,
        u: float,
        v: float,
        w: float,
        p: float,
        q: float,
        r: float,
        rho: float,
        mach: float,
        x_cg: float,
        cd0: float,
        deflections: tuple[float, ...],
    ) -> tuple[float, float, float, float, float, float]:
        """Body-axis forces (N) and moments about station ``x_cg`` (N m) from the air.

        (u, v, w) is the air-relative velocity in body FRD (m/s), (p, q, r) body rates
        (rad/s), ``cd0`` the zero-lift axial-force coefficient, ``deflections`` one angle
        (rad) per fin in file order (see ``fin_slices``); fixed fins ignore theirs.
        """
        v2 = u * u + v * v + w * w
        if v2 < V_MIN * V_MIN:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        vel = math.sqrt(v2)
        hr = 0.5 * rho
        s_ref = self._s
        qs = hr * v2 * s_ref
        fx = -qs * cd0
        # Body: q S K_B sin(alpha_t) along -(v, w)/V_c, i.e. -1/2 rho S K_B V (v, w).
        kb = hr * s_ref * vel
        fy = -kb * self._kb_sum * v
        fz = -kb * self._kb_sum * w
        # sum over components of (x_cg - X_B,i) times their forces
        kbm = kb * (self._kb_sum * x_cg - self._kbx_sum)
        my = kbm * w
        mz = -kbm * v
        mx = 0.0
        if self._kv_area > 0.0:
            # eq (107): K_v A_p/S sin^2(alpha_t) cos(alpha_t), with sin = V_c/V, cos = u/V
            vc = math.sqrt(v * v + w * w)
            kv = hr * self._kv_area * vc * u / vel
            vy, vz = -kv * v, -kv * w
            xv = x_cg - self._kv_x
            fy += vy
            fz += vz
            my -= xv * vz
            mz += xv * vy
        if self._cmq_body != 0.0:
            # q S d C_mq q_hat = rho V S d^2 C_mq q / 4 (errata 16: no division by V)
            kq = 0.25 * rho * vel * s_ref * self._d * self._d * self._cmq_body
            my += kq * q
            mz += kq * r
        if not self._fins:
            return fx, fy, fz, mx, my, mz
        slopes = self._set_slopes(mach)
        for j, dih in self._dihedral_sets:
            # eq (61) per set: L = q S d C_l_beta beta, beta ~ v/V
            mx += hr * vel * v * s_ref * slopes[j][0] * dih
        stall = self._stall
        inv_v = 1.0 / vel
        for (j, c, s, x_t, y_t, resid, cant, tau, area), delta in zip(
            self._fins, deflections, strict=True
        ):
            kf, a_f, skf = slopes[j]
            xb = x_cg - x_t  # body-x of the fin CP relative to the CG
            vn = w * c - v * s - xb * (q * c + r * s)
            sf = -vn * inv_v
            sf = 1.0 if sf > 1.0 else (-1.0 if sf < -1.0 else sf)
            # roll-induced incidence at the CP arm, scaled so the strip slope is a_f
            ap = -p * inv_v * y_t * a_f * area / skf
            a = tau * delta + cant + math.asin(sf) + ap
            # smooth stall: stall * tanh(a / stall), slope 1 at 0, never past the stall's force
            t = math.tanh(a / stall)
            f = qs * kf * stall * t
            fy -= f * s
            fz += f * c
            # errata 7: the strip roll moment is a_f integral c (r_t + y)^2 dy; the force at
            # Y_T carries a_f A_f Y_T^2 of it, this term the rest.
            mx += f * y_t - hr * vel * p * a_f * resid * (1.0 - t * t)
            my -= xb * f * c
            mz -= xb * f * s
        return fx, fy, fz, mx, my, mz

    def hinge_moments(
        self,
        u: float,
        v: float,
        w: float,
        p: float,
        q: float,
        r: float,
        rho: float,
        mach: float,
        x_cg: float,
        deflections: tuple[float, ...],
    ) -> tuple[float, ...]:
        """Hinge moment of every fin (N m), positive toward increasing deflection.

        All-moving fin: -(its normal force) x (CP aft of the hinge line). Flap: thin-airfoil
        q c_f^2 (C_h_alpha alpha_local + C_h_delta delta) integrated over the span.
        Fixed fins: 0.
        """
        v2 = u * u + v * v + w * w
        if v2 < V_MIN * V_MIN:
            return tuple(0.0 for _ in self._fins)
        vel = math.sqrt(v2)
        qbar = 0.5 * rho * v2
        slopes = self._set_slopes(mach)
        stall = self._stall
        out = []
        for (j, c, s, x_t, y_t, _, cant, tau, area), delta, (kind, h1, cha, chd) in zip(
            self._fins, deflections, self._hinge, strict=True
        ):
            if kind == 0:
                out.append(0.0)
                continue
            kf, a_f, skf = slopes[j]
            xb = x_cg - x_t
            vn = w * c - v * s - xb * (q * c + r * s)
            sf = min(1.0, max(-1.0, -vn / vel))
            ap = -p / vel * y_t * a_f * area / skf
            a_loc = cant + math.asin(sf) + ap
            if kind == 1:
                a = tau * delta + a_loc
                f = qbar * self._s * kf * stall * math.tanh(a / stall)
                out.append(-f * h1)
            else:
                out.append(qbar * h1 * (cha * a_loc + chd * delta))
        return tuple(out)

    def cn_alpha_total(self, mach: float) -> float:
        """Total pitch-plane C_N_alpha per rad (body plus fins with interference)."""
        total = self._kb_sum
        for table, factor in zip(self._tables, self._pitch_factors, strict=True):
            total += factor * table.value(mach)
        return total

    def x_cp(self, mach: float) -> float:
        """Station of the total centre of pressure (m from the nose tip), eq (55)."""
        num = self._kbx_sum
        den = self._kb_sum
        for table, factor in zip(self._tables, self._pitch_factors, strict=True):
            c = factor * table.value(mach)
            num += c * table.geom.x_cp
            den += c
        return num / den

    def static_margin(self, mach: float, x_cg: float) -> float:
        """Static margin in calibres, (X_cp - X_cg)/d, eq (57)."""
        return (self.x_cp(mach) - x_cg) / self._d
