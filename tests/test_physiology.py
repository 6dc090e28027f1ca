"""The effort model (``olive_bench.sim.physiology``): the direction-dependent hip capacity, fatigue, and
the cost of the joints' net positive work."""

from __future__ import annotations

import numpy as np
import pytest

from olive_bench.sim.physiology import (
    HIP_EXTENSION_NM_PER_KG,
    HIP_FLEXION_NM_PER_KG,
    KNEE_ANKLE_CAPACITY_NM_PER_KG,
    METABOLIC_SCALE,
    NET_WORK_EFFICIENCY,
    NET_WORK_FILTER_S,
    EffortModel,
)

MASS_KG = 70.0
N = 10  # physics steps in one control period


def hip_only(hip_nm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, 2, 3) torques with ``hip_nm`` at both hips, no reflexive part, no motion."""
    tau = np.zeros((N, 2, 3))
    tau[:, :, 0] = hip_nm
    return tau, np.zeros_like(tau), np.zeros_like(tau)


@pytest.mark.parametrize("sex", ["female", "male"])
def test_flexing_the_hip_needs_more_activation_than_extending_it(sex: str) -> None:
    """The same 30 Nm at the hip activates the flexors by the ratio of the two capacities more."""
    rate_f, a_flex, _ = EffortModel(MASS_KG, (1.0, 1.0), 0.0, sex).step(*hip_only(30.0), 0.01)
    rate_e, a_ext, _ = EffortModel(MASS_KG, (1.0, 1.0), 0.0, sex).step(*hip_only(-30.0), 0.01)
    assert a_flex[:, 0] == pytest.approx(30.0 / (HIP_FLEXION_NM_PER_KG[sex] * MASS_KG))
    assert a_ext[:, 0] == pytest.approx(30.0 / (HIP_EXTENSION_NM_PER_KG[sex] * MASS_KG))
    assert a_flex[0, 0] / a_ext[0, 0] == pytest.approx(HIP_EXTENSION_NM_PER_KG[sex] / HIP_FLEXION_NM_PER_KG[sex])
    assert rate_f > rate_e  # more activation, more heat; no motion, so no work in either


def test_hip_flexors_are_about_half_as_strong_as_extensors() -> None:
    """The source's ratios: 0.55 for women, 0.45 for men; extension 2.5 and 3.0 Nm/kg."""
    for sex, ratio in (("female", 0.55), ("male", 0.45)):
        assert HIP_FLEXION_NM_PER_KG[sex] / HIP_EXTENSION_NM_PER_KG[sex] == pytest.approx(ratio)
    assert HIP_EXTENSION_NM_PER_KG["female"] < HIP_EXTENSION_NM_PER_KG["male"]


def test_knee_and_ankle_capacities_do_not_depend_on_direction() -> None:
    model = EffortModel(MASS_KG, (1.0, 0.5), 0.0, "male")
    np.testing.assert_array_equal(model.capacity_flexing[:, 1:], model.capacity_extending[:, 1:])
    np.testing.assert_allclose(model.capacity_flexing[:, 1:], np.outer([1.0, 0.5], KNEE_ANKLE_CAPACITY_NM_PER_KG * MASS_KG))
    assert model.capacity_extending[1, 0] == pytest.approx(0.5 * HIP_EXTENSION_NM_PER_KG["male"] * MASS_KG)


def test_unknown_sex_names_the_valid_choices() -> None:
    with pytest.raises(ValueError, match="unknown sex 'other'; valid: female, male"):
        EffortModel(MASS_KG, (1.0, 1.0), 0.0, "other")


def test_no_fatigue_accrues_without_a_reference_activation() -> None:
    """The practice walk that measures the reference runs with none: no fatigue, whatever the rate."""
    model = EffortModel(MASS_KG, (1.0, 1.0), 1.0, "male")
    assert model.reference_activation is None
    for _ in range(100):
        model.step(*hip_only(40.0), 0.01)
    np.testing.assert_array_equal(model.fatigue, [0.0, 0.0])
    assert model.mean_activation > 0.0


def test_fatigue_accrues_at_the_trait_rate_at_the_reference_activation() -> None:
    """At the reference activation a side gains fatigue_rate_per_hour per hour; at twice it, twice that."""
    rate_per_hour, dt = 0.36, 0.01
    probe = EffortModel(MASS_KG, (1.0, 1.0), rate_per_hour, "female")
    probe.step(*hip_only(30.0), dt)
    for multiple in (1.0, 2.0):
        model = EffortModel(MASS_KG, (1.0, 1.0), rate_per_hour, "female")
        model.reference_activation = probe.mean_activation / multiple
        model.step(*hip_only(30.0), dt)
        np.testing.assert_allclose(model.fatigue, multiple * rate_per_hour / 3600.0 * dt, rtol=1e-12)


def test_the_fatigue_reference_is_the_users_own_unassisted_level_walking() -> None:
    """After a reset the reference is the mean activation of the user's practised walk on flat ground, on
    every terrain; a fresh zero-torque walk on flat ground works the muscles that hard (within 10 %), so
    fatigue accrues there at about the user's trait rate."""
    from olive_bench.sim.simulator import ExoSimulator

    sim = ExoSimulator("P1", "flat")
    sim.reset(np.random.default_rng(0))
    reference = sim.effort.reference_activation
    assert reference is not None and 0.05 < reference < 0.6
    stairs = ExoSimulator("P1", "stairs")
    stairs.reset(np.random.default_rng(0))
    assert stairs.effort.reference_activation == reference
    activation = []
    for k in range(2000):
        sim.step(np.zeros(2))
        if k >= 500:
            activation.append(sim.effort.mean_activation)
    assert np.mean(activation) == pytest.approx(reference, rel=0.10)
    expected = sim.user.physiology.fatigue_rate_per_hour * 20.0 / 3600.0  # 20 s at about the reference
    np.testing.assert_allclose(sim.effort.fatigue, expected, rtol=0.15)


def knee_power(power_w: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, 2, 3) inputs with a 10 Nm knee torque on each side turning at the rate that gives ``power_w`` (W)
    over both knees."""
    tau = np.zeros((N, 2, 3))
    tau[:, :, 1] = 10.0
    omega = np.zeros_like(tau)
    omega[:, :, 1] = power_w / 20.0
    return tau, np.zeros_like(tau), omega


def test_net_positive_work_costs_muscle_efficiency_in_all() -> None:
    """Steady net positive power P at the joints settles, after a few filter time constants, at an extra
    (1 - METABOLIC_SCALE) P / NET_WORK_EFFICIENCY over the scaled joint terms; net negative power costs
    nothing extra; a reset clears the filter."""
    p_w = 140.0  # 2 W/kg of lift for 70 kg
    model, joint_only = EffortModel(MASS_KG, (1.0, 1.0), 0.0, "male"), EffortModel(MASS_KG, (1.0, 1.0), 0.0, "male")
    periods = int(6 * NET_WORK_FILTER_S / 0.01)
    for _ in range(periods):
        rate, _, _ = model.step(*knee_power(p_w), 0.01)
        joint, _, _, _ = joint_only._joint_terms(*knee_power(p_w), 0.01)
    expected = (1.0 - METABOLIC_SCALE) * p_w / NET_WORK_EFFICIENCY / MASS_KG
    assert rate - joint == pytest.approx(expected, rel=0.01)  # 1 - exp(-6) of the way there
    assert model.net_power_w == pytest.approx(p_w, rel=0.01)
    for _ in range(periods):
        rate, _, _ = model.step(*knee_power(-p_w), 0.01)
        joint, _, _, _ = joint_only._joint_terms(*knee_power(-p_w), 0.01)
    assert rate == pytest.approx(joint)
    model.reset()
    assert model.net_power_w == 0.0


def test_only_net_power_above_the_level_walking_reference_costs_extra() -> None:
    """With ``reference_net_power_w`` set, steady net power P costs (1 - METABOLIC_SCALE) (P - reference) /
    NET_WORK_EFFICIENCY over the joint terms, and nothing extra at or below the reference."""
    p_w, reference_w = 140.0, 35.0
    model = EffortModel(MASS_KG, (1.0, 1.0), 0.0, "male")
    model.reference_net_power_w = reference_w
    for power, extra_w in ((p_w, p_w - reference_w), (reference_w, 0.0), (0.5 * reference_w, 0.0)):
        model.reset()
        for _ in range(int(8 * NET_WORK_FILTER_S / 0.01)):
            rate, _, _ = model.step(*knee_power(power), 0.01)
        joint, _, _, _ = EffortModel(MASS_KG, (1.0, 1.0), 0.0, "male")._joint_terms(*knee_power(power), 0.01)
        expected = (1.0 - METABOLIC_SCALE) * extra_w / NET_WORK_EFFICIENCY / MASS_KG
        assert rate - joint == pytest.approx(expected, rel=0.01, abs=1e-3)


def test_the_net_work_reference_is_the_users_own_unassisted_level_walking() -> None:
    """After a reset the reference is the mean low-passed net joint power of the user's practised walk on
    flat ground, on every terrain (positive: the simulated body dissipates energy that the joints make up);
    a fresh zero-torque walk on flat ground puts in about that much, so the net-work term costs little
    there (P1, 5-30 s from seed 0: reference 15.2 W, 0.26 W/kg; the term's mean 0.09 W/kg, where charging
    all of the net power would cost 0.76)."""
    from olive_bench.sim.simulator import ExoSimulator

    sim = ExoSimulator("P1", "flat")
    sim.reset(np.random.default_rng(0))
    reference = sim.effort.reference_net_power_w
    assert 0.05 * sim.effort.mass_kg < reference < 0.6 * sim.effort.mass_kg
    stairs = ExoSimulator("P1", "stairs")
    stairs.reset(np.random.default_rng(0))
    assert stairs.effort.reference_net_power_w == reference
    net_rate: list[float] = []  # the model's own net-work term, per control period (W/kg)
    net_power = []
    for k in range(3000):
        sim.step(np.zeros(2))
        net_rate.append(sim.effort.net_work_rate)
        if k >= 500:
            net_power.append(sim.effort.net_power_w)
    assert len(net_rate) == 3000
    assert np.mean(net_power) == pytest.approx(reference, rel=0.25)
    assert np.mean(net_rate[500:]) < 0.25  # W/kg


def test_the_net_work_filter_lags_by_its_time_constant() -> None:
    """One time constant after a step of net power the filter holds 1 - 1/e of it (the period is 10 ms)."""
    model = EffortModel(MASS_KG, (1.0, 1.0), 0.0, "female")
    for _ in range(int(NET_WORK_FILTER_S / 0.01)):
        model.step(*knee_power(100.0), 0.01)
    assert model.net_power_w == pytest.approx(100.0 * (1.0 - np.exp(-1.0)), rel=0.01)
