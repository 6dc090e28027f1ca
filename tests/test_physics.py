"""Physics envelopes of the simulated user, fast versions of benchmarks/validate_sim.py.

Each test runs seconds of simulated walking; the full figures (10-minute robustness for every user,
terrain and torque condition, the personalisation sweep) come from ``benchmarks/validate_sim.py``.
Profiles here are binned on the gait planner's clock (``gait_phase``); validate_sim's section 1 bins
on the cycle from foot contact, tested in ``test_gait_events.py``.
"""

import numpy as np
import pytest

from olive_bench.agents.profiles import periodic_harmonics
from olive_bench.sim.gait_events import (
    CONTACT_THRESHOLD_N,
    circular_moving_average,
    landings_and_relifts,
    phase_binned_mean,
)
from olive_bench.sim.physiology import BASAL_W_PER_KG
from olive_bench.sim.simulator import CONTROL_PERIOD_S, GUIDE_SCALE_LEVEL, LEVEL_SETTLE_S, ExoSimulator

BINS = 50


def walk(user: str, terrain: str, seconds: float, policy=None, seed: int = 0,
         reanchor_observer=None) -> dict[str, np.ndarray]:
    """Roll the simulator; ``policy(out) -> command`` (fraction of the limit), zero torque by default;
    ``reanchor_observer``: the planner's (``GaitPlanner.reanchor_observer``), None for none."""
    sim = ExoSimulator(user, terrain)
    out = sim.reset(np.random.default_rng(seed))
    sim.planner.reanchor_observer = reanchor_observer
    rows: dict[str, list] = {k: [] for k in ("met", "hip_tau", "hip_q", "phase", "guide", "emg", "fall", "x", "exo",
                                              "terrain")}
    for _ in range(int(seconds / 0.01)):
        out = sim.step(np.zeros(2) if policy is None else policy(out))
        rows["met"].append(out.metabolic_rate)
        rows["hip_tau"].append(out.human_hip_torque)
        rows["hip_q"].append(out.joint_angle[:, 0])
        rows["phase"].append(out.gait_phase)
        rows["guide"].append(out.guide_force)
        rows["emg"].append(out.emg)
        rows["fall"].append(out.fall)
        rows["x"].append(out.com[0])
        rows["exo"].append(out.exo_torque)
        rows["terrain"].append(out.terrain)
    res = {k: np.asarray(v) for k, v in rows.items()}
    res["mass"] = np.array(sim.user.mass_kg)
    return res


def phase_average(values: np.ndarray, phase: np.ndarray, smooth: bool = True) -> np.ndarray:
    """(2, BINS) mean of (T, 2) ``values`` per gait-phase bin of each leg, smoothed by a circular
    3-bin (6 % of the cycle) moving average as normative gait curves are low-pass filtered."""
    out = np.array([phase_binned_mean(values[:, side], phase[:, side], BINS) for side in (0, 1)])
    return circular_moving_average(out, 3) if smooth else out


@pytest.fixture(scope="module")
def p1_flat() -> dict[str, np.ndarray]:
    return walk("P1", "flat", 30.0)


def test_unassisted_p1_walks_at_its_preferred_speed(p1_flat) -> None:
    x = p1_flat["x"][500:]
    speed = (x[-1] - x[0]) / (len(x) * 0.01)
    assert 1.1 < speed < 1.4  # P1 prefers 1.25 m/s
    assert not p1_flat["fall"].any()


def test_hip_kinematics_within_normative_bands(p1_flat) -> None:
    """DOMAIN.md section 1: peak extension -2 to -10 deg, peak flexion 34-37 deg (tolerance 6 deg)."""
    profile = np.degrees(phase_average(p1_flat["hip_q"][500:], p1_flat["phase"][500:]))
    for side in (0, 1):
        assert -16.0 <= profile[side].min() <= 4.0
        assert 28.0 <= profile[side].max() <= 45.0


def test_hip_extensor_moment_and_rms_near_normative(p1_flat) -> None:
    """Extensor peak of the phase-averaged hip moment in 0.5-1.2 Nm/kg, RMS below 0.6 Nm/kg."""
    m = p1_flat["mass"]
    profile = phase_average(p1_flat["hip_tau"][500:], p1_flat["phase"][500:]) / m
    for side in (0, 1):
        assert 0.5 <= -profile[side].min() <= 1.2
    rms = np.sqrt((p1_flat["hip_tau"][500:] ** 2).mean()) / m
    assert rms < 0.6


def test_hip_flexor_moment_near_normative(p1_flat) -> None:
    """DOMAIN.md section 2: the late-stance hip flexor moment peaks at 0.5-1.2 Nm/kg (searched over
    30-70 % of the cycle, so a heel-strike transient cannot stand in for it)."""
    profile = phase_average(p1_flat["hip_tau"][500:], p1_flat["phase"][500:]) / p1_flat["mass"]
    late_stance = slice(int(0.3 * BINS), int(0.7 * BINS))
    for side in (0, 1):
        assert 0.5 <= profile[side, late_stance].max() <= 1.2


def test_stance_hips_not_the_guide_balance_the_trunk_on_level_ground(p1_flat) -> None:
    """On level ground the guide's pitch servo keeps a tenth of its gains and the stance hips hold the
    trunk (``GUIDE_SCALE_LEVEL``): its pitch moment stays small (20 Nm RMS when it balanced the trunk)."""
    pitch_rms = np.sqrt((p1_flat["guide"][500:, 2] ** 2).mean())
    assert pitch_rms < 5.0, pitch_rms


def test_guide_pitch_servo_is_full_on_slopes_and_a_tenth_on_level_ground() -> None:
    """The scale follows the legs' gait modes: full while a leg walks the ramp, a tenth after a second
    of level walking (``LEVEL_SETTLE_S``)."""
    sim = ExoSimulator("P1", "slope")
    sim.reset(np.random.default_rng(0))
    modes: list[int] = []
    pitch_act, full = int(sim.h.act_guide[2]), float(sim.gains.guide_kp[2])
    scale, level_for = [], []
    run = LEVEL_SETTLE_S  # the session starts as if settled on level ground
    for _ in range(2000):
        sim.step(np.zeros(2))
        assert sim.last_targets is not None
        modes.append(max(sim.last_targets.mode))
        scale.append(round(float(sim.model.actuator_gainprm[pitch_act, 0]) / full, 9))
        level_for.append(run)
        run = run + CONTROL_PERIOD_S if modes[-1] == 0 else 0.0
    on_ramp = [s for s, m in zip(scale, modes) if m > 0]
    settled = [s for s, m, r in zip(scale, modes, level_for) if m == 0 and r >= LEVEL_SETTLE_S + 1e-9]
    assert on_ramp and set(on_ramp) == {1.0}
    assert settled and set(settled) == {GUIDE_SCALE_LEVEL[2]}


@pytest.mark.parametrize("user", ["P1", "P5"])
def test_a_reset_starts_mid_stride_without_a_torque_spike(user: str, p1_flat) -> None:
    """The first half second after a reset is no harsher than walking: before the reset followed the plan
    from 0.1 s before the start (``RESET_LEAD_S``), the trailing leg's swing began from a zero pose at
    rest, and 0.07-0.1 s after every reset the hip servo gave 360-380 Nm (about 100 W/kg). Since the trunk
    balance runs at every physics step, P1's largest metabolic rate in the first half second (14.7 W/kg,
    at the first footfall; 12.8 before the calibration went from 0.25 to 0.29) is within 2 % of its
    largest in walking (14.5 W/kg); the bound allows 10 %."""
    run = p1_flat if user == "P1" else walk(user, "flat", 8.0)
    start, walking = slice(0, 50), slice(200, 800)
    torque = np.abs(run["hip_tau"]).max(axis=1)
    assert torque[start].max() <= torque[walking].max()
    assert run["met"][start].max() <= 1.1 * run["met"][walking].max()


def test_guide_carries_little_weight_on_level_ground(p1_flat) -> None:
    weight = p1_flat["mass"] * 9.81
    vertical_rms = np.sqrt((p1_flat["guide"][500:, 1] ** 2).mean())
    assert vertical_rms < 0.10 * weight


def test_unassisted_metabolic_rate_is_physiological(p1_flat) -> None:
    gross = p1_flat["met"][500:].mean()
    assert 3.0 < gross < 4.5  # W/kg, level walking at 1.25 m/s (DOMAIN.md section 5)


@pytest.mark.parametrize("terrain", ["slope", "uneven"])
def test_guide_carries_little_weight_on_slope_and_cobbles(terrain: str) -> None:
    run = walk("P1", terrain, 30.0)
    assert not run["fall"].any()
    assert np.sqrt((run["guide"][300:, 1] ** 2).mean()) < 0.10 * run["mass"] * 9.81


@pytest.mark.parametrize("terrain", ["flat", "slope", "stairs", "uneven", "course"])
def test_random_torque_never_makes_nan_or_falls(terrain: str) -> None:
    rng = np.random.default_rng(1)
    run = walk("P2", terrain, 20.0, policy=lambda out: rng.uniform(-1, 1, 2))
    assert np.isfinite(run["met"]).all() and np.isfinite(run["emg"]).all()
    assert not run["fall"].any()


def test_assistance_lowers_effort_and_resistance_raises_it(p1_flat) -> None:
    """A profile proportional to the user's own hip moment (its first 8 harmonics, peak 0.2 Nm/kg) lowers
    net metabolic effort, the negated profile raises it, and mean EMG moves the same way."""
    m = float(p1_flat["mass"])
    raw = phase_average(p1_flat["hip_tau"][500:], p1_flat["phase"][500:], smooth=False)
    bio = periodic_harmonics(raw, 8)
    profile = bio * (0.2 * m / np.abs(bio).max()) / 15.0  # fraction of the 15 Nm limit

    def follow(sign: float):
        def policy(out):
            b = np.minimum((out.gait_phase * BINS).astype(int), BINS - 1)
            return sign * profile[[0, 1], b]
        return policy

    def net(run):
        return run["met"][2000:].mean() - BASAL_W_PER_KG

    zero = walk("P1", "flat", 40.0)
    assist = walk("P1", "flat", 40.0, follow(1.0))
    resist = walk("P1", "flat", 40.0, follow(-1.0))
    reduction = 100 * (net(zero) - net(assist)) / net(zero)
    increase = 100 * (net(resist) - net(zero)) / net(zero)
    assert reduction >= 5.0, reduction  # the full-length check (>= 8 %) is in benchmarks/validate_sim.py
    assert increase > 0.0, increase
    assert assist["emg"][2000:].mean() < zero["emg"][2000:].mean() < resist["emg"][2000:].mean()


def test_fatigue_raises_emg_for_the_same_work() -> None:
    sim = ExoSimulator("P4", "flat")
    sim.reset(np.random.default_rng(0))
    sim.effort.fatigue_rate_per_hour = 30.0  # an hour of fatigue in two minutes of simulation
    early, late = [], []
    for i in range(6000):
        out = sim.step(np.zeros(2))
        if 500 <= i < 1500:
            early.append((out.emg.mean(), np.abs(out.human_hip_torque).mean()))
        if i >= 5000:
            late.append((out.emg.mean(), np.abs(out.human_hip_torque).mean()))
    (e0, t0), (e1, t1) = np.mean(early, axis=0), np.mean(late, axis=0)
    assert e1 > 1.1 * e0
    assert abs(t1 - t0) < 0.1 * t0  # same torque, more EMG


def test_sessions_differ_in_walking_not_only_in_sensor_noise() -> None:
    """Zero torque from two seeds: the user's step lengths vary by their step_length_cv, so the body's
    own trajectory differs (a seed drives more than the sensor noise), by about the trait's size."""
    ends, lengths = [], []
    for seed in (0, 1):
        sim = ExoSimulator("P1", "flat")
        sim.reset(np.random.default_rng(seed))
        for _ in range(1000):
            out = sim.step(np.zeros(2))
        ends.append(float(out.com[0]))
        xs = [f.x for f in sim.planner.footfalls]
        lengths.append(np.diff(xs))
    assert abs(ends[0] - ends[1]) > 1e-3
    nominal = sim.planner.level_step_m
    for steps in lengths:
        assert np.all(np.abs(steps / nominal - 1.0) < 0.25)  # varied, never wildly
    assert not np.allclose(lengths[0][-3:], lengths[1][-3:])


def test_p5_keeps_walking_up_and_down_the_slope() -> None:
    """Going uphill the ground meets the swing foot early. Before steps ended at such a touch, P5's
    steps shrank to 5 cm on the 8 deg ramp and the walk stalled at 0.08 m/s (no fall)."""
    run = walk("P5", "slope", 40.0)
    assert not run["fall"].any()
    x = run["x"]
    speeds = [(x[k + 1000] - x[k]) / 10.0 for k in range(0, len(x) - 1000, 1000)]  # 10 s windows
    assert min(speeds) > 0.8, speeds  # P5 walks 1.35 m/s on level ground


def test_p1_climbs_the_course_stairs_under_adversarial_torque() -> None:
    """validate_sim's cell robust/P1/course/adversarial, first session (seed [2489011676, 0]): full
    torque against the user's hip moment makes nearly every swing foot meet the ground early. Without
    MIN_STEP_TIME_FRACTION the shortened steps ratcheted down and P1 fell at 28.8 s, at the first
    stair riser (CoM 25.9 m). Now it walks on, slowed (10 s windows of 0.44-0.97 m/s; 51 m in 66 s)."""
    run = walk("P1", "course", 66.0, policy=lambda out: -np.sign(out.human_hip_torque), seed=[2489011676, 0])
    assert not run["fall"].any()
    assert run["x"][-1] > 32.0  # up and down both stair flights (risers from 25.0 m, the last tread ends at 31.5 m)


@pytest.mark.parametrize("user", ["P1", "P4"])
def test_a_foot_going_down_stairs_lands_on_its_own_tread(user: str) -> None:
    """Going down, the swing foot is carried forward and down onto its tread (``DESCENT_CARRY_UNTIL``)
    and re-anchored where it lands (``LATE_LANDING_UNTIL``). Before, P1's foot was re-anchored at the
    planned strike while still in the air, about 10 cm behind its foothold, and 24 of 27 descending
    footfalls a minute were re-planned one tread up (+0.16 m), with hip torques of up to 760 Nm
    (``benchmarks/torque_spikes.py --users P1 --terrains stairs`` on d64f848). P4's longer foot, coming
    down with the forward-and-down swing, lands with its heel within 2 cm of the riser behind it, where
    the foot's resting pose is one tread up: 21 of 26 of its descending footfalls a minute were re-planned
    up before ``REANCHOR_MAX_RISE_M`` kept a landed foot on its own tread."""
    from olive_bench.sim import human

    moves: list[tuple[int, float]] = []

    def recording(planned: human.Footfall, now: human.Footfall, landed_dx: float) -> None:
        moves.append((planned.mode, now.z - planned.z))

    run = walk(user, "stairs", 25.0, reanchor_observer=recording)
    down = [dz for mode, dz in moves if mode == human.GAIT_MODES.index("stairs_down")]
    assert len(down) >= 8  # the descent starts after about 10 s
    assert max(down) < 0.05  # never one tread (0.17 m) up
    assert not run["fall"].any()


def test_stairs_up_and_down_cost_what_people_spend() -> None:
    """Measured gross costs of stairs: up 8.6 METs and down 2.9 METs at 70 steps/min (Bassett 1997, Med Sci
    Sports Exerc 29:1250), up 9.6 and down 4.9 METs self-paced (Teh and Aziz 2002, Med Sci Sports Exerc
    34:695); at 1.17 W/kg per MET, up 10.1-11.2 and down 3.4-5.7 W/kg, up 2.0-3.0 times down. P1's up
    flights cost what Bassett's subjects spent and its down flights what Teh and Aziz's did, so its ratio
    (1.75) is below both studies': the ratio's bound, 1.6, catches what this test was written for (a down
    flight costing about as much as an up flight; ``physiology.NET_WORK_EFFICIENCY``). The swing hip
    flexes to 35-40 deg going down (DOMAIN.md section 1; ``human.DESCENT_CARRY_UNTIL``). Before 9d11c22
    P1's down flights cost more than its up flights (7.6 against 4.7 W/kg gross) and its swing hip flexed
    to 82 deg going down. Now (seed 0, 100 s, from 10 s on): up 10.1, down 5.8 W/kg (1.75 times); the hip
    peaks at 54 deg on the down flights."""
    run = walk("P1", "stairs", 100.0)
    assert not run["fall"].any()
    later = slice(1000, None)
    met, hip, terrain = run["met"][later], run["hip_q"][later], run["terrain"][later]
    up, down = met[terrain == "stairs_up"].mean(), met[terrain == "stairs_down"].mean()
    hip_peak_down = hip[terrain == "stairs_down"].max()
    assert 8.0 < up < 13.0  # W/kg gross: climbing 0.25 m/s of rise at 0.25 efficiency plus walking
    assert 3.0 < down < 6.5
    assert up > 1.6 * down
    assert np.degrees(hip_peak_down) < 60.0


@pytest.mark.parametrize("user", ["P1", "P5"])
def test_a_landed_foot_stays_on_the_ground(user: str) -> None:
    """After a landing (the foot's contact force above 20 N after at least 100 ms in the air) the foot
    stays loaded for the next 100 ms: the stance set-points take over from the swing's last set-points
    over ``LANDING_BLEND_S``. When they jumped in one control period (3959096), P1's foot lifted off
    again after 21 of the 34 landings this test counts and P5's after 16 of 34; with the blend none."""
    sim = ExoSimulator(user, "flat")
    sim.reset(np.random.default_rng(0))
    loaded = np.empty((2000, 2), dtype=bool)
    for k in range(len(loaded)):
        out = sim.step(np.zeros(2))
        assert not out.fall
        loaded[k] = np.asarray(sim._foot_loads(sim.data)) > CONTACT_THRESHOLD_N
    landings, lifted = landings_and_relifts(loaded, first=210, airborne_steps=10, hold_steps=10)
    assert landings >= 30  # about 20 s of walking, two feet
    assert lifted <= 0.1 * landings
