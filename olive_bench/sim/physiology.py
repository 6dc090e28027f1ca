"""Ground-truth physiology: muscle demand, metabolic rate and fatigue of the simulated user.

The user has no muscles in the physics, only joint torques, so effort is computed at the joint
level with the terms of muscle-energetics models (Bhargava 2004, DOMAIN.md section 5):

    P_met = basal + s (sum_j m_j (h_act + h_maint) a_j + P+_j / eta+_j + |P-_j| / eta-) + (1 - s) N+ / 0.25

where a_j is the activation that joint j's muscles need for the user's own torque (net torque plus
co-contraction from reflexive feedback) relative to their capacity, m_j the muscle mass crossing the
joint, P+ and P- the positive and negative mechanical power of the user's own torque, eta+ = 0.25
(muscle; higher at knee and ankle, whose tendons recoil) and eta- = 1.2 (Margaria's efficiencies),
and s the calibration ``METABOLIC_SCALE``. N+ is the positive part of the net mechanical power of all
the user's joint torques, low-passed over ``NET_WORK_FILTER_S``, above the user's own net power in
unassisted level walking (``EffortModel.reference_net_power_w``): the energy the muscles put into the
body and do not take back, which tendons cannot return, beyond what level walking needs. Lifting the
body (stairs and slopes up) is such work, and muscle does it at 0.25 (``NET_WORK_EFFICIENCY``), not at the
joint terms' scaled efficiency. Assistance changes the user's own torque, hence every term.
Fatigue lowers capacity, so the same torque needs more activation, more EMG and more energy. The
hip's capacity depends on the torque's direction: its flexors are about half as strong as its extensors
(``HIP_FLEXION_NM_PER_KG``), so which phases assistance unloads changes what it saves.
"""

from __future__ import annotations

from typing import Final

import numpy as np
from mypy_extensions import mypyc_attr

from olive_bench.sim.kernels import kernels

BASAL_W_PER_KG: Final = 1.2
"""Resting metabolic rate (W/kg), Bhargava 2004."""
HEAT_W_PER_KG_MUSCLE: Final = 180.0
"""Activation plus maintenance heat at full activation (W per kg of muscle): (40+133)/2 + (74+111)/2."""
ETA_POSITIVE: Final = np.array([0.25, 0.7, 0.8])
"""Apparent efficiency of positive work at hip, knee, ankle. Muscle alone gives 0.25 (Margaria); knee
and ankle positive work in walking is largely elastic recoil of the patellar and Achilles tendons,
whose apparent efficiency is higher (Sawicki and Ferris 2008 report 0.35-0.6 at the ankle; unverified)."""
ETA_NEGATIVE: Final = 1.2
KNEE_ANKLE_CAPACITY_NM_PER_KG: Final = np.array([2.4, 2.0])
"""Maximal knee and ankle torque per kg body mass for strength 1, in either direction (unverified typical
values). The hip's capacity depends on the direction (next two)."""
HIP_EXTENSION_NM_PER_KG: Final = {"female": 2.5, "male": 3.0}
"""Maximal hip extension torque per kg body mass for strength 1, by sex: isokinetic peak torque at
30 deg/s of young adults, about 3.0 (men) and 2.5 (women) Nm/kg (Kim and Jee 2018, J Int Acad Phys Ther
Res 9:1426, abstract: "about three times" and "2.5 times the body weight" in relative strength)."""
HIP_FLEXION_NM_PER_KG: Final = {"female": 2.5 * 0.55, "male": 3.0 * 0.45}
"""Maximal hip flexion torque per kg body mass for strength 1, by sex: the same study's hip
flexion-to-extension strength ratios, 0.55 (women) and 0.45 (men), times the extension capacity. The hip
flexors are about half as strong as the extensors, so the same torque costs a flexor more activation."""
MUSCLE_MASS_FRACTION: Final = np.array([0.070, 0.030, 0.012])
"""Muscle mass acting at hip, knee and ankle per leg as a fraction of body mass: gluteals, iliopsoas,
adductors and hamstrings at the hip; vasti at the knee; triceps surae at the ankle (unverified)."""
COCONTRACTION_GAIN: Final = 0.3
"""Antagonist activation per unit of reflexive (servo) torque, relative to the agonist's."""
FATIGUE_CAPACITY_SHARE: Final = 0.5
"""Share of fatigue that lowers torque capacity (the rest shows only in EMG amplitude)."""
FATIGUE_RECOVERY_PER_S: Final = 1.0 / 1800.0
"""Relative recovery rate of fatigue (1/s)."""
METABOLIC_SCALE: Final = 0.29
"""Calibration of the joint terms (heat and joint work; not the net-work term, see
``NET_WORK_EFFICIENCY``): the joint-level model above, driven by the simulated user's tracking torques,
overstates muscle work about four-fold (reflexive corrections do positive and negative work that real
muscles partly store elastically). The scale brings unassisted level walking of the reference user P1 at
1.25 m/s to about 3.5 W/kg gross (DOMAIN.md section 5; measured 3.2-4.0 W/kg in the literature). It
scales every joint term alike. History: 0.2 until the landing blend (``human.LANDING_BLEND_S``) removed
the set-point jumps at landing (P1 then 3.02 W/kg gross at 0.2); 0.25 until the trunk balance ran at every
physics step (``trunk_balance.py``) and halved the hip torque's chatter; 0.29 until the net-work term was added
(9d11c22), which then charged all of the net power: P1's flat walk (zero torque, 60 s after 10 s, session
seed [0, 0]) cost 4.08 W/kg gross at 0.29 and 3.52 at 0.2, of which the net-work term was 0.86; 0.2 until
the term charged only the net power above level walking's (``EffortModel.reference_net_power_w``): P1's
flat walk now costs 3.39 W/kg gross (``python benchmarks/effort_parts.py``: zero torque, 40 s after 10 s,
seed 0), of which the net-work term is 0.08."""
NET_WORK_EFFICIENCY: Final = 0.25
"""Efficiency of the net positive work of the user's joints (Margaria's muscle efficiency): charged at
``(1 - METABOLIC_SCALE) / NET_WORK_EFFICIENCY`` on top of the scaled joint terms, so that in all it costs
``1 / NET_WORK_EFFICIENCY`` at the hip. Without this term P1 climbed stairs (0.25 m/s of rise, 2.45 W/kg
of potential energy) at 4.7 W/kg gross, about level walking's cost, and a down flight cost more than an up
flight; people spend 10-12 W/kg gross climbing at that rate (about 2.5 W/kg of lift at 0.25) and a third
to a half of that going down (Bassett 1997: 8.6 and 2.9 METs; Teh and Aziz 2002: 9.6 and 4.9 METs). With it P1's
up flights cost 10.5 W/kg and its down flights 4.5 at 9d11c22, and 10.1 and 5.8 since the term charges only
the net power above level walking's (below) and ``METABOLIC_SCALE`` is 0.29 again
(``tests/test_physics.py::test_stairs_up_and_down_cost_what_people_spend``).

Only the net power above the user's own in unassisted level walking is charged
(``EffortModel.reference_net_power_w``). On level ground the simulated body's net joint work (0.27 W/kg
for P1) makes up what its contacts and joint damping dissipate, and the exoskeleton's positive work
replaced it one for one: charged in full, each watt of hip assistance saved 3.9 W of metabolic power
(F2 on P1: +0.191 W/kg of assistance, net-work term 0.858 to 0.250 W/kg, joint terms 2.660 to 2.519),
and flat-ground assistance saved 29 % at the validation's gains (section 3), above the 9-26 % that hip
exoskeletons are reported to save (DOMAIN.md section 2)."""
NET_WORK_FILTER_S: Final = 2.0
"""Time constant (s) of the low-pass filter on the net joint power (about two strides): the within-stride
swings of the net power, energy the legs store and give back, cancel; the net inflow stays."""
ACTIVATION_CAP: Final = 1.5
"""Upper bound of a joint's activation (agonist plus co-contraction) relative to its capacity."""
ACTIVATION_EXPONENT: Final = 3.0
"""Heat grows faster than linearly with activation (recruitment of costlier fast fibres); optimal-control
gait models use exponents of 2 to 3 (unverified)."""


_INV_ETA_POSITIVE: Final = 1.0 / ETA_POSITIVE
_NET_WORK_COST: Final = (1.0 - METABOLIC_SCALE) / NET_WORK_EFFICIENCY


@mypyc_attr(serializable=True)
class EffortModel:
    """Metabolic rate, activations and fatigue of one user."""

    def __init__(self, mass_kg: float, strength: tuple[float, float], fatigue_rate_per_hour: float,
                 sex: str) -> None:
        if sex not in HIP_EXTENSION_NM_PER_KG:
            raise ValueError(f"unknown sex {sex!r}; valid: {', '.join(sorted(HIP_EXTENSION_NM_PER_KG))}")
        self.mass_kg = mass_kg
        s = np.asarray(strength, dtype=float)[:, None]  # (2, 1)
        knee_ankle = s * (KNEE_ANKLE_CAPACITY_NM_PER_KG * mass_kg)  # (2, 2)
        flexing = np.hstack([s * HIP_FLEXION_NM_PER_KG[sex] * mass_kg, knee_ankle])
        extending = np.hstack([s * HIP_EXTENSION_NM_PER_KG[sex] * mass_kg, knee_ankle])
        self.capacity_flexing = flexing
        """(2, 3) Nm: capacity of each side's hip, knee and ankle for a flexing (positive) torque."""
        self.capacity_extending = extending
        """(2, 3) Nm: the same for an extending (negative) torque; only the hip's differs."""
        self._capacity_rows = (flexing.tolist(), extending.tolist())
        self.muscle_kg = MUSCLE_MASS_FRACTION * mass_kg  # (3,)
        self.fatigue_rate_per_hour = fatigue_rate_per_hour
        self.fatigue = np.zeros(2)
        self.reference_activation: float | None = None
        """Mean activation (over joints, sides and time) of this user's own unassisted level walking: fatigue
        accrues at ``fatigue_rate_per_hour`` when a side's mean activation equals it, and in proportion
        otherwise. None (the default, and during the practice walk that measures it): no fatigue accrues.
        The simulator sets it from the user's practised level-walking memory at every reset."""
        self.mean_activation = 0.0
        """Mean activation over joints, sides and physics steps of the last control period."""
        self.net_power_w = 0.0
        """Net mechanical power of the user's joint torques (W, all joints and sides), low-passed over
        ``NET_WORK_FILTER_S``; zero at a reset, so the first seconds of a session cost a little less."""
        self.net_work_rate = 0.0
        """Metabolic rate (W/kg) of the net-work term in the last control period (part of ``step``'s rate)."""
        self.reference_net_power_w = 0.0
        """Mean of ``net_power_w`` (W) in this user's own unassisted level walking: the net-work term charges
        only the low-passed net power above it. Zero (the default, and during the practice walk that
        measures it): all of it is charged. The simulator sets it from the user's practised level-walking
        memory at every reset, with ``reference_activation``."""

    def reset(self) -> None:
        self.fatigue[:] = 0.0
        self.net_power_w = 0.0

    def step(self, tau: np.ndarray, tau_servo: np.ndarray, omega: np.ndarray, dt: float
             ) -> tuple[float, np.ndarray, np.ndarray]:
        """Advance one control period.

        Args:
            tau: (n, 2, 3) the user's own joint torques per physics step (Nm), flexion positive.
            tau_servo: (n, 2, 3) the reflexive part of ``tau`` (Nm).
            omega: (n, 2, 3) joint angular velocities (rad/s).
            dt: control period (s).

        Returns:
            metabolic rate (W/kg), mean activation (2, 3) of the net torque's agonists, and mean
            co-contraction activation (2, 3).
        """
        rate, mean_net, mean_cc, power_sum = self._joint_terms(tau, tau_servo, omega, dt)
        net_power = power_sum / tau.shape[0]  # W, over joints and sides
        return rate + self._net_work_rate(net_power, dt), mean_net, mean_cc

    def _joint_terms(self, tau: np.ndarray, tau_servo: np.ndarray, omega: np.ndarray, dt: float
                     ) -> tuple[float, np.ndarray, np.ndarray, float]:
        """``step`` without the net-work term (basal plus the scaled joint terms), in the compiled kernel
        where it is built, else in ``_step_reference``; advances fatigue. Also returns the joint power
        ``tau * omega`` summed over steps, sides and joints (W), as ``np.add.reduce(tau * omega, axis=None)``."""
        n = tau.shape[0]
        if kernels is not None:
            mean_net, mean_cc = np.empty((2, 3)), np.empty((2, 3))
            heat_dot, positive, negative, side_a0, side_a1, power_sum = kernels.effort(
                tau, tau_servo, omega, self.capacity_flexing, self.capacity_extending, self.fatigue,
                self.muscle_kg, _INV_ETA_POSITIVE, FATIGUE_CAPACITY_SHARE, COCONTRACTION_GAIN, ACTIVATION_CAP,
                mean_net, mean_cc)
            rate = BASAL_W_PER_KG + METABOLIC_SCALE * (HEAT_W_PER_KG_MUSCLE * heat_dot + positive
                                                       - negative / ETA_NEGATIVE) / (n * self.mass_kg)
            self._update_fatigue(side_a0, side_a1, dt)
            return rate, mean_net, mean_cc, power_sum
        return self._step_reference(tau, tau_servo, omega, dt)

    def _net_work_rate(self, net_power_w: float, dt: float) -> float:
        """Advance the low-passed net joint power by one period at ``net_power_w`` (W, the period's mean
        over joints and sides) and return the metabolic rate (W/kg) of its part above
        ``reference_net_power_w``."""
        self.net_power_w += (net_power_w - self.net_power_w) * (dt / NET_WORK_FILTER_S)
        self.net_work_rate = _NET_WORK_COST * max(self.net_power_w - self.reference_net_power_w, 0.0) / self.mass_kg
        return self.net_work_rate

    def _step_reference(self, tau: np.ndarray, tau_servo: np.ndarray, omega: np.ndarray, dt: float
                        ) -> tuple[float, np.ndarray, np.ndarray, float]:
        """``step``'s joint terms in NumPy: the reference that the compiled kernel reproduces."""
        n = tau.shape[0]
        add = np.add.reduce  # the reductions of ndarray.sum / .mean without their Python wrappers
        fat0, fat1 = self.fatigue.tolist()
        # (2, 3) inverse capacities (1/Nm) for flexing and extending torques, lowered by fatigue, in
        # scalar arithmetic (six values each)
        inv_flex, inv_ext = (np.array([[1.0 / (c * (1.0 - FATIGUE_CAPACITY_SHARE * f)) for c in row]
                                       for row, f in zip(rows, (fat0, fat1))])
                             for rows in self._capacity_rows)
        a_net = np.abs(tau) * np.where(tau > 0.0, inv_flex, inv_ext)
        # co-contraction recruits both muscle groups of a joint: the mean of their inverse capacities
        a = np.abs(tau_servo) * (COCONTRACTION_GAIN * 0.5 * (inv_flex + inv_ext))
        a += a_net
        np.minimum(a, ACTIVATION_CAP, out=a)
        cubes = add((a * a * a).reshape(-1, 3), axis=0)  # a ** ACTIVATION_EXPONENT, summed over steps, sides
        heat = HEAT_W_PER_KG_MUSCLE * float(cubes @ self.muscle_kg)
        power = (tau * omega).reshape(-1, 3)
        positive = float(add(np.maximum(power, 0.0), axis=0) @ _INV_ETA_POSITIVE)
        negative = float(add(np.minimum(power, 0.0), axis=None))
        rate = BASAL_W_PER_KG + METABOLIC_SCALE * (heat + positive - negative / ETA_NEGATIVE) / (n * self.mass_kg)
        mean_a = add(a, axis=0) / n  # (2, 3)
        mean_net = add(a_net, axis=0) / n
        side_a0, side_a1 = (add(mean_a, axis=1) / 3).tolist()  # mean over joints, per side
        self._update_fatigue(side_a0, side_a1, dt)
        return rate, mean_net, mean_a - mean_net, float(add(tau * omega, axis=None))

    def _update_fatigue(self, side_a0: float, side_a1: float, dt: float) -> None:
        """Record the period's mean activation and advance fatigue, from each side's mean activation."""
        self.mean_activation = 0.5 * (side_a0 + side_a1)
        ref = self.reference_activation
        if ref is not None:
            fat0, fat1 = self.fatigue.tolist()
            self.fatigue[0] = self._next_fatigue(fat0, side_a0 / ref, dt)
            self.fatigue[1] = self._next_fatigue(fat1, side_a1 / ref, dt)

    def _next_fatigue(self, fatigue: float, load: float, dt: float) -> float:
        """One side's fatigue after ``dt`` (s) at relative activation ``load``, kept on [0, 0.6]."""
        rise = self.fatigue_rate_per_hour / 3600.0 * load
        f = fatigue + dt * (rise - FATIGUE_RECOVERY_PER_S * fatigue * 0.1)
        return min(max(f, 0.0), 0.6)
