"""The simulated user: gait timing, foot placement on the real terrain, joint set-points, and the
user's own learned torque patterns, including how they come to rely on assistance.

Per control step (100 Hz) the planner gives, for the end of the coming control period:
  * the pelvis reference (forward position, height, pitch) followed by the pelvis guide;
  * each leg's ankle and foot-pitch target, from the planned footfalls, turned into hip, knee and
    ankle set-points by two-link inverse kinematics.
Footfalls are planned one step ahead on the actual terrain: one stair tread per step on stairs, a
step length from the user's speed and cadence elsewhere, never with the foot across a riser. Off
stairs each wanted step length varies from step to step (the user's ``step_length_cv``, drawn from
the session's seed), so that no two sessions walk identically and a zero-torque session is a typical
one, not a single locked pattern: without it the deterministic walker settled into a pattern whose
effort differed by up to 2.5 % from that of the same walk with a 1 % torque dither. Step timing does
not vary: a 1 % variation of step time made the walker stumble within a minute. Swing feet lift
clear of the highest surface between lift-off and landing.

Torques come from three parts, all applied inside MuJoCo: a PD servo per joint (the user's reflexive
feedback, whose effort counts as co-contraction), a body-weight-support feedforward from the planned
ground reaction (J^T F, the reaction aimed at a virtual pivot above the hips), and a learned feedforward
per gait mode, leg, joint and phase bin. The learned part is the user's motor memory: in practice it
absorbs the torque the servo had to add at that phase (fast, the user knows how to walk), with
forgetting, so that it settles where forgetting balances learning; and separately it learns, at the
user's ``adaptation_rate``, to expect the assistance felt at that phase and to stop producing that share
themselves.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Final

import numpy as np
from mypy_extensions import mypyc_attr

from olive_bench.sim.kernels import kernels
from olive_bench.sim.model import FOOT_SPHERE_RADIUS_M, GRAVITY_MPS2, PELVIS_TILT_RAD, BodyDims
from olive_bench.sim.terrain import GAIT_MODES, Terrain
from olive_bench.specs import SEGMENT_KINDS, UserSpec

_SLOPE, _STAIRS, _COBBLES = (SEGMENT_KINDS.index(k) for k in ("slope", "stairs", "cobbles"))
_STAIR_MODES: Final = (GAIT_MODES.index("stairs_up"), GAIT_MODES.index("stairs_down"))
_SLOPE_UP: Final = GAIT_MODES.index("slope_up")
_STAIRS_DOWN: Final = GAIT_MODES.index("stairs_down")
_RE_ANCHOR_AT_STRIKE_MODES: Final = (GAIT_MODES.index("stairs_up"), GAIT_MODES.index("slope_down"))
"""Gait modes whose footfalls are re-anchored at the planned strike even with the foot in the air
(``LATE_LANDING_UNTIL``)."""
PHASE_BINS: Final = 50
"""Phase resolution of the user's learned torque patterns (bins per stride)."""
MAX_PELVIS_VERTICAL_SPEED: Final = 0.3
"""Largest rate of the pelvis height reference (m/s): the body rises onto a higher foot gradually."""
PITCH_TIME_CONSTANT_S: Final = 0.4
"""Time constant of trunk lean changes between gait modes (s)."""
LOWERING_START: Final = 0.7
"""Swing phase from which the body is lowered towards a lower landing (stairs and slopes down)."""
DESCENT_AIM_SHORT_M: Final = 0.0
"""Going down stairs the swing foot aims this far behind its foothold: the leg's momentum carries it on."""
DESCENT_CARRY_UNTIL: Final = 0.7
"""Going down stairs the swing foot is carried forward over its tread until this fraction of the swing (from
pre-swing to the planned strike) and lowered from the start of the swing (``DESCENT_LOWER_FROM``), along
a line from its tread to the next plus the mode's clearance at mid-swing, never closer to the stairs below
it than that clearance. People's swing hip flexes to 35-40 deg going down (DOMAIN.md section 1). Until
2026-12-24 the foot was lifted above the tread it left and carried there until 0.45, then lowered: with
the foot far ahead of the hip and high, the swing hip flexed to 82 deg (P1), a hip flexor burst of up to
+1.7 Nm/kg at toe-off lifted the thigh, and a down flight cost more than an up flight (P1 7.6 against 4.7
W/kg gross, Older 13-14 against 5.3; people spend about a third as much going down as going up). With this
path P1's swing hip peaks at 48-54 deg in a down flight, which cost 5.8 W/kg on the effort model of the time
(Older 5.5). Carried until 0.8 instead, the foot lagged its path and P1's down flights cost 10 W/kg; carried
until 0.45 and lowered from 0.15 of the swing, the hip still peaked at 71 deg (7.0 W/kg). With it, a longer
foot lands close to the riser behind it (``REANCHOR_MAX_RISE_M``)."""
DESCENT_LOWER_FROM: Final = 0.0
"""Fraction of the swing from which the descending swing foot's path heads down (see ``DESCENT_CARRY_UNTIL``).
Before 2026-12-24 it was 0.45, with the foot first lifted above its tread and carried over it; with that
carry ending at 0.7 and the lowering from 0.45 the foot, lagging its path, came down on the nosing of the
tread above: with the re-anchoring at the foot's landing (``LATE_LANDING_UNTIL``) 8-26 of 27-29 such
footfalls a minute were still re-planned one tread up for P2, P4, P5, P6 and HeavyTall."""
FOOTHOLD_MARGIN_M: Final = 0.01
"""Clear flat surface a foothold needs beyond the foot's contact spheres, front and back (m)."""
RESET_LEAD_S: Final = 0.1
RESET_STEP_S: Final = 0.01
"""A reset follows the plan from ``RESET_LEAD_S`` before the start in steps of ``RESET_STEP_S`` (s) (the
control period), so that the start pose and joint rates are those of walking at the start instant, and
the trailing leg's swing begins from its stance pose and rates. Without it the swing began from a zero
pose at rest, 0.1 s after every reset the swing's clearance search raised P1's left knee set-point by
0.47 rad in one control period, and the hip servo gave 378 Nm (a metabolic rate of 112 W/kg)."""
LATE_LANDING_UNTIL: Final = 0.25
"""A foot still in the air at its planned heel strike is re-anchored where it lands, when it carries
``EARLY_STRIKE_LOAD_FRACTION`` of body weight, up to this phase of its cycle, instead of where it is at
the planned strike; on every kind of ground but a stair ascent, where the swing foot is placed onto its
tread by inverse kinematics (``_stair_swing_foot``), a slope descent and cobblestones
(``GaitPlanner._re_anchors_at_strike``).

Going down stairs the foot is often still above its tread at the planned heel strike (9-12 cm behind its
foothold on average, every user, ``benchmarks/torque_spikes.py`` on d64f848); re-anchored at the planned
strike, 14-28 of the 18-31 such footfalls of a minute were moved onto the tread above (+0.16 m), each with
a jump of the stance set-points of up to 0.9 rad of knee in one control period and hip torques of
300-1700 Nm. On level ground a late swing's foot (``swing_timing`` +0.03 and +0.04, P2 and P6, until
2026-12-23) was still 1-1.5 cm above the ground and 4 cm past its foothold at the planned strike, moving
forward: re-anchored there, every step moved the plan about 5 cm further on, and those users walked 9-11 %
faster than their preferred speed at about twice the net metabolic rate of the others
(``benchmarks/landing_shift.py``; figures in ``docs/simulator-changes.md``). Going up stairs, waiting for
the load made P6 climb at 0.29-0.40 m/s in its slowest 10 s instead of 0.53 m/s (``guide_catch.py``, three
seeds). On cobblestones it made HeavyTall (random torque) and Older (zero torque) fall once each in the
ten-minute walks of ``validate_sim.py`` section 2 (seed 0), where no walk fell before or falls without it.
On the 8 deg descent the foot touches down 4-8 % of a cycle after its planned strike; waiting for its
load there made up to 40 of a user's 35-51 descent landings of a minute lift off again within 0.1 s
(P1 36 of 40, P4 40 of 40, Hemiparetic 0 of 51), against 0-2 when re-anchored at the planned strike,
and P1's descent cost 5.43 W/kg against 4.77 over 70 s (zero torque, seed 0; ``benchmarks/torque_spikes.py``
counts these re-lifts; ``tests/test_slope_landings.py``)."""
SLOPE_UP_DESCENT_MPS: Final = 0.3
"""Going up a slope, from mid-swing the swing foot's lowest sole point stays at least this speed (m/s)
times the gait-clock time left to its planned strike above the surface (and no higher than the swing's
clearance demands): it comes down onto the rising ground from above, as on level ground. Without it the
joint-space swing path, shaped for level ground, cut into the incline 4-8 % of a cycle before the
planned strike, and when the clearance search stopped at ``_clearance_end`` its lift went in one control
period: the foot hit the slope at about 0.7 m/s and bounced. 255 of the nine users' 466 ascent landings
of a minute lifted off again within 0.1 s (P2 48 of 50, HeavyTall 44 of 45; zero torque, seed 0,
``benchmarks/torque_spikes.py --terrains slope``), against 13 of 443 with this rule, and the nine
users' hip torque spikes (above 4 Nm/kg) on the slope fell from 405 to 42 a minute. Measured on a first
form of the rule that began at 0.8 of the cycle: 0.2 and 0.15 m/s left P3, P5 and P6 bouncing (15-50
of 49-55 landings); with 0.4 the feet landed 1-3 cm past their footholds and eight users' spikes rose
to 13-57 a minute (1-15 at 0.3). A modelling choice, not a measured human value."""
MAX_REANCHOR_M: Final = 0.15
"""Largest correction of a footfall to where the foot really landed (m)."""
REANCHOR_THRESHOLD_M: Final = 0.01
REANCHOR_MAX_RISE_M: Final = 0.05
"""A descending footfall re-anchored where its foot landed may not rise by more than this above its plan
(m) unless the foot stands on the tread above (``REANCHOR_CONTACT_TOLERANCE_M``): a foot loaded on its own
tread whose pose one tread up only means that its heel's footprint (``_foot_pose_on_ground``) reaches the
riser behind it moves forward, in ``REANCHOR_STEP_M`` steps towards its planned x, to the first pose on its
own tread. Until 2026-12-24 the rule held for every landing, also for a foot that really came down on the
tread above: once a minute on the course P2's did, 0.39 m behind its foothold, the plan stayed on the tread
below, and the body fell further behind it at every step (p99 hip torque 453 Nm, 96 steps above 4 Nm/kg in
60 s, guide RMS 16.6 % BW, ``benchmarks/torque_spikes.py --terrains stairs,course``). Two other exceptions,
by the ankle's position, were tried and reverted (``docs/simulator-changes.md``). The tread above is the one
under the foot's own landed x (its full move back, up to ``MAX_REANCHOR_UP_M``), not the one under the
pose ``MAX_REANCHOR_M`` back: compared with the latter (3654a11, reverted), a foot straddling a landing's
edge, its contacts 28.5 cm up, was re-planned two treads up at every step, and Older stood still at the top
of a descent for the last 4 of 10 minutes under adversarial torque."""
REANCHOR_CONTACT_TOLERANCE_M: Final = 0.02
"""A descending foot stands on the tread above its plan, and is re-anchored there despite
``REANCHOR_MAX_RISE_M`` (by up to ``MAX_REANCHOR_UP_M``), when its contacts (their height weighted by their
normal forces, ``FootLoads.loads_and_heights``) are less than this (m) below that tread's surface. On stairs
with a 0.17 m rise a foot standing up there touches at +16.8 to +16.9 cm above its planned tread, a heel
against the riser behind its own tread at +2 to +12 cm. With 0.05 m a heel touching the riser at +11.7 cm
counted as standing up there: P5's down flights in section 5b's dither runs cost up to 11.4 W/kg (5.8-6.1
otherwise; ``benchmarks/stair_flights.py --seeds 0,1,2``)."""
MAX_REANCHOR_UP_M: Final = 0.60
"""Largest backward move (m) of a descending footfall re-anchored onto a tread above, to where its foot
stands (two treads; other re-anchorings move by at most ``MAX_REANCHOR_M``). With 0.30 m a foot that stood
two treads up was re-planned one tread up: Hemiparetic's down flight cost 20.0 W/kg in a stairs run (zero
torque, section 5b's seed 0), with each footfall of one leg re-planned 30 cm back at every step."""
REANCHOR_STEP_M: Final = 0.01
SWING_LIFT_RISE_PER_STEP, SWING_LIFT_FALL_PER_STEP = 1.5, 0.75
"""Largest change per control step of a level swing's clearance lift, in tries of the clearance search
(hip +0.02, knee +0.04 rad each): the lift follows the wanted number of tries at these rates, so that the
set-points do not kink where a sole point passes a riser or a stone (docs/simulator-changes.md)."""
STAIR_LIFT_RISE_M_PER_STEP, STAIR_LIFT_FALL_M_PER_STEP = 0.015, 0.008
"""Largest change per control step (m) of a stair swing's clearance lift (``_stair_swing_foot``)."""
STAIR_LIFT_TURN_M_PER_STEP2 = 0.008
"""Largest decrease per control step of the stair lift's per-step change (m): a rising lift turns to
falling over several steps (and rises above the wanted one meanwhile), not in one. A falling lift may
turn to rising at once (``STAIR_LIFT_RISE_M_PER_STEP``), which keeps the foot clear."""
STAIR_LIFT_FADE_FROM = 0.8
"""Fraction of a stair swing from which its clearance lift fades out (quintic, to none at the landing)."""
STAIR_REACH_SOFT_FROM = 0.95
"""Fraction of the leg's length beyond which a stair swing's ankle target is eased towards the hip
(``_within_reach``), so that it nears the inverse kinematics' reach limit (``IK_REACH``) smoothly: where
the target crossed that limit the knee's set-point kinked, 60 % of the kinks left in stair swings."""
IK_REACH: Final = 0.9995
"""Largest hip-to-ankle distance the inverse kinematics puts a leg at, as a fraction of its length."""
REANCHOR_BLEND_S: Final = 0.3
"""Time constant over which the pelvis reference blends onto a re-anchored plan (s)."""
EARLY_STRIKE_FROM: Final = 0.8
EARLY_STRIKE_BEFORE: Final = 0.9
EARLY_STRIKE_LOAD_FRACTION: Final = 0.2
"""A swing foot that carries more than this fraction of body weight between ``EARLY_STRIKE_FROM`` and
``EARLY_STRIKE_BEFORE`` of its planned cycle (terminal swing, more than 10 % of a cycle before its
planned strike) has landed: its step ends there, and the plan goes on from where and when the foot
came down, as a person's next step starts from the foot that met the ground early. Without it the
swing plan kept driving the planted leg towards a foothold further on: on the 8 deg ascent P5's
touches crept from 0.92 to 0.84 of the cycle, its steps shrank to 5 cm and its walk stalled at
0.08 m/s. Later touches are left to the planned strike, which follows within 100 ms: on level ground
P5's foot touches at 0.91-0.97 of its cycle, and ending those steps too (with the bound at 0.95)
nearly doubled P5's net metabolic rate on flat ground (1.99 to 3.95 W/kg over 30 s)."""
MAX_STEP_LENGTHENING_M: Final = 0.12
"""Largest increase of step length from one step to the next on level ground (m)."""
MAX_STEP_SHORTENING_M: Final = 0.25
APPROACH_STEPS: Final = 3
"""A walker adjusts its step length to arrive at a stair ascent (``APPROACH_TOE_GAP_M``) once the foothold
it aims for is at most this many of its steps ahead (plus half a step): ``GaitPlanner._approach_step``.
People regulate their step length over the last steps before stairs and obstacles they see coming
(unverified). The step change bounds (``MAX_STEP_LENGTHENING_M``, ``MAX_STEP_SHORTENING_M``) still apply."""
APPROACH_TOE_GAP_M: Final = 0.12
"""Gap (m) the approach leaves between the front of the last level foot (its ball sphere) and the first
riser of an ascent. Without the approach the last level foothold fell wherever the step cycle put it.
P1's flights (zero torque, stairs, 130 s, section 5b's seeds 0-2) cost 4.6-4.8 W/kg when that foot
stood 0.22-0.44 m behind the riser, and 5.6-8.2 W/kg in 7 of 24 flights: six with it 0.17 m behind, toe
against the riser, and one 0.47 m behind, from where the next foot landed on the first tread and the one
after on the same tread again. Which flights a run got changed with any small change of the walk, so a
single stairs run moved by up to 3 % under a 1 % torque dither. 0.12 m puts P1's ankle 0.30 m behind the
riser, inside the good range; with it all 24 flights cost 4.6-4.8 W/kg, and over the nine users and
those three seeds the stairs run's apparent change under the dither fell from 2.3 % to 1.2 % on
average (absolute). A modelling choice, not a measured human value."""
MAX_STEP_TIME_CHANGE_S: Final = 0.05
"""Largest change of step time from one step to the next (s), from the last step's actual time: after a
step that an early strike cut short, the next one is quick too (a recovery step). Steps lengthen back
faster after a step that ended on plan (``MAX_STEP_TIME_RECOVERY_S``)."""
MAX_STEP_TIME_RECOVERY_S: Final = 0.15
"""Largest lengthening of step time (s) after a step that ended on plan; after a step cut short by an
early strike it is ``MAX_STEP_TIME_CHANGE_S``. So one quick recovery step follows a stumble, and then the
user returns to their own cadence within two or three steps instead of 0.05 s per step. With the slow
return every early strike cut the recovering steps short again (a strike at 0.8-0.9 of a step shortens it
by about as much as 0.05 s at 0.3 s steps), and the walker could shuffle: P6 under the E2 extension pulse
(seed 3 of the personalisation sweep) took steps of 5-26 cm every 0.2-0.45 s, at 0.21-0.73 m/s and 5-11
W/kg net, for 80 s before it recovered. With 0.15 it walks at 1.37-1.39 m/s from the start. Under
adversarial torque the slowest 30 s window rose from 0.50 to 1.35 m/s (P6, flat), from 0.95 to 1.12 (P3,
flat) and from 0.36 to 0.69 (P1, course) (``benchmarks/robustness_cells.py``). A modelling bound, not a
measured human one.

Only within one gait mode: where the mode changes (onto or off stairs or a slope) step time still
lengthens by at most ``MAX_STEP_TIME_CHANGE_S`` a step, so a walker entering stairs, whose own stair
steps are slower, slows over a few steps rather than in one. With the quick return there too, P6 slowed
to 0.28-0.36 m/s in the slowest 10 s on stairs and HeavyTall to 0.09 m/s on the course (zero torque,
seeds 0-2, ``benchmarks/guide_catch.py``); with it only within a mode, 0.53 m/s for P6 and 0.46 for
HeavyTall. Over all 81 runs of stairs, course and slope the slowest windows rose from 0.28 to 0.33 m/s
(stairs) and 0.09 to 0.44 m/s (course); one run got slower by more than 0.05 m/s on stairs (HeavyTall,
seed 1: 0.51 to 0.33) and one on the course (Older, seed 0: 0.53 to 0.47)."""
MIN_STEP_TIME_FRACTION: Final = 0.5
"""No planned step is quicker than this fraction of the user's own step time for its gait mode. Without
the floor, steps that each end early ratchet down: under adversarial torque on the course P1's early
strikes came 0.13-0.17 s apart (94 in 28.8 s, against 3 at zero torque) until it fell at the first
stair riser. Quick recovery steps are needed, too: without them (the limit measured from the planned
step time) P5's steps on the 8 deg ascent shrank by 3 cm a step after its first early strike and its
walk stalled at 0.13 m/s, and with the floor at 0.8 P3, P5 and P6 stalled on flat ground under
adversarial torque (P3: steps of 5 cm every 0.28 s at 0.15 m/s for 10 min). At 0.5 and 0.6 all of
them walk; 0.5 gave the faster walks. A modelling bound, not a measured human one."""
PELVIS_LEAD: Final = 0.6
"""At a heel strike the pelvis is this fraction of the step from the trailing to the leading ankle."""
KNEE_REACH: Final = 0.992
"""Hip-to-ankle distance at mid-stance as a fraction of the straight leg: 14.5 deg of knee flexion
(2 acos(0.992)) with this model's thigh and shank, 0.245 and 0.246 of body height."""
SWING_CLEARANCE_M = (0.03, 0.07, 0.06, 0.04, 0.04)
"""Minimum sole clearance in swing, per gait mode (m), reached at mid-swing. People's minimum toe
clearance on level ground is 1-2 cm (SIM_NOTES.md); 3 cm is used on level ground near a change of
terrain (see ``STEADY_LEVEL_CLEARANCE_M`` for the rest): with 2 cm everywhere the walker stumbled on the
course's stair-top landing in 15 of 27 zero-torque runs of 40 s (9 users x 3 seeds), against 4 of 27
with 3 cm everywhere."""
STEADY_LEVEL_CLEARANCE_M: Final = 0.02
"""Swing clearance (m) on level ground with no change of ground within ``STEADY_MARGIN_M`` of the step:
people lift their feet higher near a change of ground they see coming or have just left. With it the
swing hip peak of steady level walking is about 40 deg (DOMAIN.md section 1)."""
STEADY_MARGIN_M: Final = 1.5
"""How far behind a level step's take-off and past its landing the ground must stay the same segment for
the steady clearance (m)."""
COBBLES_CLEARANCE_M: Final = 0.05
"""Minimum sole clearance in swing over cobblestones (m): people lift their feet higher on rough ground."""
STAIR_CADENCE_SCALE: Final = 0.78
"""Stair cadence relative to level cadence (about 90 vs 115 steps/min)."""
SLOPE_CADENCE_SCALE: Final = 0.95
SLOPE_STEP_SCALE: Final = 0.85
"""Step length on slopes relative to level ground (shorter steps up and down an incline)."""
BASE_LEARNING_RATE: Final = 0.06
"""Fraction of the servo torque at a phase moved into the learned feedforward per visit."""
PUSH_LEARNING_SCALE: Final = 0.1
"""Horizontal push learned per unit of the guide's forward force, relative to the torque learning rate."""
RETENTION_LOSS: Final = 1.0
"""Forgetting of the practised pattern per unit of its learning step. Each practice step first scales the
learned torques (and the push and lift) by ``1 - RETENTION_LOSS * step`` and then adds ``step`` times the
error, the retention-and-learning form of the state-space models of motor adaptation (Smith et al. 2006,
PLoS Biol 4:e179). A persistent error ``e`` then settles at ``e / RETENTION_LOSS``. With 1 the ratio of
learning to forgetting is that of the slow process quoted from that paper (retention 0.996, learning
0.004 per trial; not re-checked against the paper here). Without forgetting practice did not converge:
a joint servo in a closed chain (foot on the ground, pelvis on the guide) keeps an error that no learned
torque removes, and P1's hip pattern grew from 17 to 52 Nm RMS between one and three laps of practice."""
PIVOT_ABOVE_HIP: Final = 0.06
"""Height of the virtual pivot above the hips, as a fraction of body height (0.10 m for 1.65 m; this model's
whole-body centre of mass is 0.04 m above the hips for P1). In walking the ground reaction forces point
at a point above the centre of mass (Maus et al. 2010; Vielemeyer et al. 2023, PLoS ONE 18:e0292874); the
height is a modelling choice, not a measured value. Measured with ``benchmarks/validate_sim.py
--sections 1,3`` on P1 (pivot the same height for every user in these runs): smoothed late-stance hip
flexor moment peak 0.34 Nm/kg with the pivot at the hips, 0.43 at 0.10 m, 0.51 at 0.20 m (normative
0.62-1.19, DOMAIN.md section 2); section 3's assisted effort reduction 8.2, 12.1 and 5.5 % (bound 8 %).
0.06 trades the first against the second."""
LANDING_PITCH_RAD: Final = 0.15
"""Foot pitch (toe up) at heel strike on level ground."""
FOREFOOT_PITCH_RAD: Final = 0.2
"""On stairs the forefoot lands first (Riener 2002): foot pitch (toe down) at touch-down."""
TOE_OFF_PITCH_RAD: Final = -0.8
"""Foot pitch (toe down) at lift-off."""
HEEL_RISE_LEAD: Final = 0.25
"""The stance heel starts to rise this fraction of the gait cycle before toe-off (at 35 % of the cycle for a
stance fraction of 0.60; normative heel-off about 30-40 %, Perry and Burnfield 2010)."""
HEEL_RISE_EXPONENT: Final = 2.0
"""The heel rises as ``smooth5(u) ** HEEL_RISE_EXPONENT`` of the way from heel-off (u = 0) to toe-off (u = 1):
slowly at first, then quickly in pre-swing, so the hip keeps extending until about the other foot's heel
strike. Until 2026-12-24 the lead was 0.22 and the rise linear (exponent 1): P1's peak hip extension came
at 47 % of the cycle (``validate_sim.py`` section 1; normative 52-56 %). Measured with the pace regulator
(flat, zero torque, seed 0; P1's peak hip extension from ``benchmarks/gait_phases.py``, and the largest
mean landing shift of P1-P6 from ``benchmarks/landing_shift.py``, 40 s after 10 s), lead and exponent:
0.22 and 1: 45 %, 1.4 cm; 0.23 and 2: 49 %, 3.4 cm; 0.24 and 2: 49 %, 2.7 cm; 0.25 and 2: 49 %, 2.6 cm
(P4; Older 4.1 cm); 0.25 and 2.5: 49 %, 3.6 cm; 0.26 and 2.5: 49 %, 3.0 cm; 0.24 and 2.5: 49 %, 4.2 cm;
0.25 and 3: 49 %, 4.5 cm. A later heel rise lowers the pelvis in double support (P4's planned low
0.864 m against 0.873 with 0.26 and 2.5), so the swing foot touches down early, while the hip's late-swing
overshoot (``_HIP_OVERSHOOT_RAD``) still carries it forward: it lands past its foothold. This sagittal
model, with no pelvic rotation or obliquity, cannot keep the pelvis up."""
STAIR_HEEL_RISE = (0.22, 1.0)
"""Heel-rise lead and exponent on stairs: those of level ground until 2026-12-24. With the later rise of
level ground there, P1's descending feet were re-anchored one tread up (+0.16 m) at every footfall
(``tests/test_physics.py``), and its stair descent absorbed 1.19 m x body weight of work at the knees
in place of about one flight's 1.36 (``tests/test_lift_work.py``)."""
_TRUNK_LEAN_RAD = (0.0, 0.08, -0.03, 0.06, -0.04)
"""Extra forward lean of the pelvis per gait mode (rad)."""
_PITCH_REF_RAD: list[float] = [float(PELVIS_TILT_RAD) + lean for lean in _TRUNK_LEAN_RAD]
"""The pelvis pitch reference per gait mode (rad): ``PELVIS_TILT_RAD`` plus ``_TRUNK_LEAN_RAD``."""
_KNEE_PEAK_RAD: list[float] = np.radians([62.0, 95.0, 85.0, 66.0, 60.0]).tolist()
"""Peak swing knee flexion per gait mode (DOMAIN.md section 1: level 59-65 deg, stairs about 90-100).
Python floats, as are the angles below: a NumPy scalar would make the compiled code's arithmetic with
it NumPy's (the same values, at several hundred instructions an operation)."""
_HIP_OVERSHOOT_RAD: Final = float(np.radians(3.0))
"""Late-swing hip flexion beyond the landing angle."""
HIP_PEAK_PHASE: Final = 0.88
"""Phase of the swing hip's flexion peak, the same for every user (DOMAIN.md section 1: 87-90 %); the
gait trait ``swing_timing`` moves the knee's peak only. Until 2026-12-23 it moved the hip's too: P6's peak
at 0.92 left its hip retracting at the planned strike, 2 deg more flexed than its landing angle, and the
foot landed 5 cm past its foothold. Re-anchoring only once the foot is loaded (``LATE_LANDING_UNTIL``)
without this left P6 landing 4.8 cm past it at 4.26 W/kg net; with both, 1.2 cm at 2.98 W/kg (flat, zero
torque, 60 s; 4.84 W/kg before either)."""
_SWING_START_RATE = (4.0, 6.0, 2.0)
"""Largest joint rates (rad/s, hip, knee, ankle) carried from stance into the swing path."""
LANDING_BLEND_S: Final = 0.04
"""Time constant (s) over which a landing leg's set-points pass from the swing path's last set-points to
the stance pose. At the planned strike the stance pose (inverse kinematics from the pelvis reference)
differs from where the joint-space swing path ended (P1 on flat ground: hip +2.5 deg, knee +6.8 deg), and
a jump in one 10 ms period made the hip servo's rate term spike and the landed foot lift off again: on
flat ground (zero torque, 60 s each, ``benchmarks/torque_spikes.py``) within 100 ms of 463 of the nine
users' 1,022 landings, 239 of 1,016 with the blend (P1 66 of 114 to 0, P3 89 to 0, P5 61 to 0; P2 29 to
50, HeavyTall 86 of 103 to 101). The offset at landing decays exponentially. Only for a foot that has
already touched down (``GaitPlanner._loaded``): blending a foot still in the air at its planned strike
held it up, and P6 (which lands 1-6 % of a cycle late) lifted off again after 32 of 55 landings instead
of 1 in 30 s and stalled under one sweep profile. Not on stair treads: a stair swing is placed by the
same inverse kinematics as the stance that follows."""
_ANKLE_SWING_RAD: Final = float(np.radians(8.0))
"""Ankle dorsiflexion at mid-swing for toe clearance."""
_ANKLE_PUSH_OFF_RAD: Final = float(np.radians(-15.0))
"""Ankle plantarflexion at toe-off (DOMAIN.md section 1: -11 to -20 deg at 62-68 %)."""
_ZERO3 = (0.0, 0.0, 0.0)
_Joints = tuple[float, float, float]
"""Hip, knee, ankle angles (rad) or rates of one leg."""
_MAX_SETPOINT_RATE: Final = 8.0
"""Clip (rad per gait-clock second) of the set-point rates remembered as a swing's starting rates."""


@mypyc_attr(serializable=True)
@dataclasses.dataclass
class Footfall:
    """A planned foot placement: heel-strike time (s), ankle position and foot pitch at foot-flat."""

    t: float
    x: float
    z: float
    pitch: float
    side: int
    mode: int
    early: bool = False
    """The step that ends at this footfall was cut short by the foot's early landing (``_strike_early``)."""


@mypyc_attr(serializable=True)
@dataclasses.dataclass
class SwingPath:
    """One leg's swing as fixed when it begins: the footfall it leaves, the joint angles (rad) and
    rates (rad/s per gait-clock second) it starts from, and its landing footfall and landing joint
    angles (rad), which change when the landing is re-planned mid-swing, and the sole clearance (m)
    wanted at mid-swing, which depends only on the two footfalls."""

    start: Footfall
    q0: tuple[float, float, float]
    v0: tuple[float, float, float]
    q1: tuple[float, float, float]
    landing: Footfall
    clearance_m: float


@mypyc_attr(serializable=True)
@dataclasses.dataclass(init=False)
class GaitTargets:
    """Set-points for the end of the coming control period (read-only by convention).

    Per-leg values are tuples of Python floats (or ints, bools), in (left, right) order: the simulator
    reads them as scalars every control step, which is cheaper than indexing small NumPy arrays. The
    initialiser is written out (``init=False``) so that mypyc compiles it: the one ``dataclasses``
    generates runs in the interpreter, about 15 000 instructions a control step."""

    pelvis: tuple[float, float, float]
    """Pelvis reference x (m), z (m), pitch (rad)."""
    pelvis_vel: tuple[float, float, float]
    """Its rate of change."""
    q: tuple[tuple[float, float, float], tuple[float, float, float]]
    """(2, 3) joint set-points [side][hip, knee, ankle] (rad)."""
    dq: tuple[tuple[float, float, float], tuple[float, float, float]]
    """(2, 3) joint set-point rates (rad/s)."""
    phase: tuple[float, float]
    """Gait phase of each leg in [0, 1), 0 at its heel strike."""
    stance: tuple[bool, bool]
    """Leg in stance."""
    mode: tuple[int, int]
    """Gait mode index of each leg's current stride."""
    heel_strike: tuple[bool, bool]
    """A heel strike happened in the coming control period."""
    weight_share: tuple[float, float]
    """Planned share of body weight on each leg."""
    cop: tuple[float, float]
    """Planned centre of pressure of each stance foot as a fraction of the way from heel to ball."""

    def __init__(self, pelvis: tuple[float, float, float], pelvis_vel: tuple[float, float, float],
                 q: tuple[tuple[float, float, float], tuple[float, float, float]],
                 dq: tuple[tuple[float, float, float], tuple[float, float, float]], phase: tuple[float, float],
                 stance: tuple[bool, bool], mode: tuple[int, int], heel_strike: tuple[bool, bool],
                 weight_share: tuple[float, float], cop: tuple[float, float]) -> None:
        self.pelvis, self.pelvis_vel, self.q, self.dq, self.phase = pelvis, pelvis_vel, q, dq, phase
        self.stance, self.mode, self.heel_strike = stance, mode, heel_strike
        self.weight_share, self.cop = weight_share, cop


def rot(v: tuple[float, float], ang: float) -> tuple[float, float]:
    """Rotate a sagittal vector (x, z) by ``ang`` (rad, positive lifts the toe of a forward vector)."""
    c, s = math.cos(ang), math.sin(ang)
    return v[0] * c - v[1] * s, v[0] * s + v[1] * c


def rot_pair(a: tuple[float, float], b: tuple[float, float], ang: float
             ) -> tuple[tuple[float, float], tuple[float, float]]:
    """``rot(a, ang)`` and ``rot(b, ang)`` with one cosine and one sine (the same values as two calls)."""
    c, s = math.cos(ang), math.sin(ang)
    return (a[0] * c - a[1] * s, a[0] * s + a[1] * c), (b[0] * c - b[1] * s, b[0] * s + b[1] * c)


def _rates(now: Sequence[float], before: Sequence[float], dt: float) -> tuple[float, float, float]:
    """Rates of change (unit/s) of three values from ``before`` to ``now`` over ``dt`` (s)."""
    return (now[0] - before[0]) / dt, (now[1] - before[1]) / dt, (now[2] - before[2]) / dt


def _linspace8(a: float, b: float) -> list[float]:
    """``np.linspace(a, b, 8).tolist()`` in scalar arithmetic, to the bit: ``a + k (b - a) / 7``, the last
    point ``b`` itself (NumPy's order of operations; ``(k / 7) (b - a) + a`` where the step is zero)."""
    delta = b - a
    step = delta / 7
    if step == 0.0:
        return [(k / 7) * delta + a for k in range(7)] + [b]
    return [k * step + a for k in range(7)] + [b]


def bounded_step(wanted: float, last_len: float) -> float:
    """The step length (m) nearest ``wanted`` (m) that the step-change bounds allow after a step of
    ``last_len`` (m) (``MAX_STEP_SHORTENING_M``, ``MAX_STEP_LENGTHENING_M``)."""
    return min(max(wanted, last_len - MAX_STEP_SHORTENING_M), last_len + MAX_STEP_LENGTHENING_M)


def bounded_follow(wanted: float, held: float, rise: float, fall: float) -> float:
    """``wanted``, reached from ``held`` by a change of at most ``rise`` up or ``fall`` down (one step)."""
    return min(max(wanted, held - fall), held + rise)


def smooth5(u: float) -> float:
    """Quintic ease from 0 to 1 on u in [0, 1] (zero slope and curvature at both ends)."""
    u = min(max(u, 0.0), 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def _hermite(u: float, p0: float, v0: float, p1: float, v1: float, duration: float) -> float:
    """Cubic Hermite from (p0, v0) to (p1, v1) over ``duration`` (s), at u in [0, 1]."""
    u = min(max(u, 0.0), 1.0)
    u2, u3 = u * u, u * u * u
    return ((2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * duration * v0
            + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * duration * v1)


def _via_peak(phase: float, start: float, at: float, p0: float, v0: float, peak: float, p1: float, stride_s: float
              ) -> float:
    """From (p0, v0) at phase ``start`` to ``peak`` at rest at phase ``at``, then to ``p1`` at rest at 1."""
    if phase < at:
        return _hermite((phase - start) / (at - start), p0, v0, peak, 0.0, (at - start) * stride_s)
    return _hermite((phase - at) / (1.0 - at), peak, 0.0, p1, 0.0, (1.0 - at) * stride_s)


@mypyc_attr(serializable=True)
class GaitPlanner:
    """Plans footfalls and produces joint and pelvis set-points for one user on one terrain."""

    def __init__(self, user: UserSpec, dims: BodyDims, terrain: Terrain, total_mass_kg: float) -> None:
        self.user, self.dims, self.terrain = user, dims, terrain
        self.total_mass_kg = total_mass_kg
        self._landed_n = EARLY_STRIKE_LOAD_FRACTION * total_mass_kg * GRAVITY_MPS2
        """A foot carrying more than this (N) has landed (``_strike_early``, ``LATE_LANDING_UNTIL``)."""
        self.early_strikes = 0
        """Steps ended early by a swing foot's landing (``EARLY_STRIKE_LOAD_FRACTION``), since construction."""
        self.reanchor_observer: Callable[[Footfall, Footfall, float], None] | None = None
        """Called after every look at a landed foot (``_reanchor``) with a copy of the footfall as it was
        planned, the footfall as it is now (moved or not), and where the ankle landed relative to its planned
        place (m, forward positive). None (the default): nothing is called. For measurements and tests, which
        cannot wrap the planner's methods where it runs compiled (``olive_bench/native.py``)."""
        g = user.gait
        self.level_step_s = 60.0 / g.cadence_spm
        self.level_step_m = g.speed_mps * self.level_step_s
        self.pace = 1.0
        """Multiple of ``level_step_m`` that the user wants on level ground (set by the pace regulator)."""
        self.stance_fraction = g.stance_fraction
        self._preswing_start = g.stance_fraction - 0.1
        # the user's own swing timing: when the knee reaches its swing peak; the hip's peak stays at
        # HIP_PEAK_PHASE for everyone (see there)
        self._knee_peak_phase = 0.72 + g.swing_timing
        self._hip_peak_phase = HIP_PEAK_PHASE
        self._clearance_end = 0.94 + max(g.swing_timing, 0.0)
        """Phase at which the wanted swing clearance has fallen to zero, later for a later swing: with 0.94
        for everyone, users whose swing is 3-4 % late stumbled on the slope ascent and slowed to a near
        stop (zero torque, 40 s: P2 in 2 and P6 in 3 of 3 seeds)."""
        self.asymmetry = g.step_asymmetry
        self.step_length_cv = g.step_length_cv
        self._variability_rng = np.random.default_rng(0)
        """Draws each step's length variation; a session's own stream is given to ``reset``."""
        # sole points relative to the ankle in the foot frame (x forward, z up)
        self.heel = (dims.heel_x_m, -dims.sole_z_m)
        self.ball = (dims.ball_x_m, -dims.sole_z_m)
        self._candidate_dx = np.arange(0.2, 1.3 * self.level_step_m + 0.3, 0.01)
        # a clear margin around the foot's spheres, smaller for a foot too long for the treads
        span = self.ball[0] - self.heel[0] + 2 * FOOT_SPHERE_RADIUS_M
        treads = terrain.tread_m[terrain.tread_m > 0]
        room = 0.5 * (float(treads.min()) - span) - 0.008 if treads.size else FOOTHOLD_MARGIN_M
        margin = FOOT_SPHERE_RADIUS_M + min(FOOTHOLD_MARGIN_M, max(room, 0.002))
        self._spread = terrain.window_spread(self.heel[0] - margin, self.ball[0] + margin)
        rough = (terrain.kind_code == _SLOPE) | (terrain.kind_code == _COBBLES)
        self._foothold_ok = (self._spread < 0.005) | rough[None, :]
        """(2, n) per terrain sample and foot line: may the ankle be placed there."""
        self._foothold_ok_bytes = (bytes(self._foothold_ok[0].tolist()), bytes(self._foothold_ok[1].tolist()))
        self._candidate_dx_list: list[float] = self._candidate_dx.tolist()
        """Both, for the scalar search of ``_plan_next``."""
        front = self.ball[0] + FOOT_SPHERE_RADIUS_M + APPROACH_TOE_GAP_M
        self._approach_x = [sp.x0 - front for sp in terrain.spans
                            if sp.segment.kind == "stairs" and sp.segment.rise_m > 0]
        """Lap positions (m) of the last level foothold before each stair ascent (``APPROACH_TOE_GAP_M``)."""
        self.footfalls: list[Footfall] = []
        self._z_ref = 0.0
        self._pitch = math.nan
        self._x_offset = 0.0
        self._prev_q: tuple[tuple[float, float, float], ...] | None = None
        """Joint set-points (rad) of the previous control step; None right after a reset."""
        self._prev_pelvis: list[float] = [0.0, 0.0, 0.0]
        """Pelvis reference (m, m, rad) of the previous control step."""
        self._swing: list[SwingPath | None] = [None, None]
        self._swing_lift: list[float] = [0.0, 0.0]
        self._swing_lift_path: list[SwingPath | None] = [None, None]
        """Clearance lift (tries) of each leg's level swing, and the swing path it was held for."""
        self._stair_lift: list[float] = [0.0, 0.0]
        self._stair_lift_of: list[Footfall | None] = [None, None]
        """Clearance lift (m) of each leg's stair swing, and the footfall that swing started from."""
        self._last_q: list[tuple[float, float, float]] = [_ZERO3, _ZERO3]
        """Joint set-points (rad) of the previous control step, per side."""
        self._landing_offset: list[_Joints] = [_ZERO3, _ZERO3]
        """Per side, what is left of the landing's set-point offset (rad; ``LANDING_BLEND_S``)."""
        self._rate_source: tuple[list[_Joints], tuple[_Joints, ...], float] | None = None
        """The last two set-points (2, 3) (rad) and the gait-clock time (s) between them, for _last_rates."""

    # ------------------------------------------------------------------ footfall planning
    def _step_duration(self, mode: int, side: int) -> float:
        scale = 1.0 if mode in (0,) else (STAIR_CADENCE_SCALE if mode in (1, 2) else SLOPE_CADENCE_SCALE)
        asym = 0.5 * self.asymmetry * (1.0 if side == 1 else -1.0)
        return self.level_step_s / scale * (1.0 + asym)

    def _foot_pose_on_ground(self, x: float, side: int) -> tuple[float, float]:
        """Ankle height (m) and foot pitch (rad) for a foot with its ankle at ``x`` resting on the surface."""
        hx, bx = x + self.heel[0], x + self.ball[0]
        hz, bz = self.terrain.height(hx, side), self.terrain.height(bx, side)
        # on cobbles, rest on the highest point under each sphere's footprint
        r = 0.02
        hz = max(hz, self.terrain.max_height(hx - r, hx + r, side))
        bz = max(bz, self.terrain.max_height(bx - r, bx + r, side))
        pitch = math.atan2(bz - hz, bx - hx)
        pitch = max(min(pitch, 0.2), -0.2)
        _, pz = rot(self.heel, pitch)
        return hz - pz, pitch

    def _plan_next(self) -> None:
        """Plan the next footfall: the valid foothold nearest the wanted step length.

        A foothold is valid unless the foot (plus 3 cm each end) would straddle a stair edge. On
        stairs the wanted step is one tread; elsewhere the user's step length (shorter on slopes),
        changed gradually from the last step.

        The search runs over the candidate steps one by one in scalar arithmetic (about a quarter of the
        time of NumPy's calls on the arrays of some hundred candidates: 0.6 % of a flat-ground step against
        2.3 % in profiles of both, 2026-12-25); ``_plan_next_reference`` is the same
        search in NumPy, which it reproduces to the bit (``tests/test_gait_planner_search.py``).
        """
        prev = self.footfalls[-1]
        side = 1 - prev.side
        terrain = self.terrain
        kinds, treads = terrain.kind_bytes, terrain.tread_list
        prev_kind = kinds[terrain.index_of(prev.x)]
        last_len = prev.x - self.footfalls[-2].x
        wanted, slope = self._wanted_steps(prev.x, last_len, prev_kind, kinds[terrain.index_of(
            prev.x + 2.0 * self.level_step_m)])
        level = bounded_step(wanted, last_len)
        # want: one tread onto stairs, else one tread from stairs, else the slope's or the level step
        from_stairs = treads[terrain.index_of(prev.x)] if prev_kind == _STAIRS else -1.0
        ok = self._foothold_ok_bytes[side]
        errors: list[float] = []
        j, least = -1, math.inf
        for k, dx in enumerate(self._candidate_dx_list):
            i = terrain.index_of(prev.x + dx)
            kind = kinds[i]
            want = treads[i] if kind == _STAIRS else from_stairs if from_stairs >= 0.0 else (
                slope if kind == _SLOPE else level)
            error = abs(dx - want)
            errors.append(error)
            if ok[i] and error < least:
                j, least = k, error
        if j < 0:  # no clean foothold (a foot longer than the tread): least overhang
            j = self._least_overhang(prev.x, side, errors)
        best = prev.x + self._candidate_dx_list[j]
        self._place_next(prev, side, best, any(kinds[terrain.index_of(x)] == _STAIRS
                                               for x in _linspace8(prev.x, best)))

    def _wanted_steps(self, x: float, last_len: float, kind_here: int, kind_ahead: int) -> tuple[float, float]:
        """The wanted level step (before the step-change bounds; after the approach to a stair ascent) and
        the bounded slope step (m), from a foot at ``x`` after a step of ``last_len`` (m), on ground of
        kind ``kind_here`` with ``kind_ahead`` two level steps ahead; draws the step's variation."""
        # the person's own stride-to-stride variation of the wanted length (+/- 3 standard deviations), not
        # where the ground changes within two steps: there people place their feet by sight
        vary = 1.0 + self.step_length_cv * min(max(float(self._variability_rng.standard_normal()), -3.0), 3.0)
        if kind_ahead != kind_here:
            vary = 1.0
        wanted = self.level_step_m * self.pace * vary
        if kind_here != _STAIRS:
            wanted = self._approach_step(x, wanted, last_len)
        return wanted, bounded_step(self.level_step_m * SLOPE_STEP_SCALE * vary, last_len)

    def _least_overhang(self, x: float, side: int, errors: list[float]) -> int:
        """Index of the candidate step from a foot at ``x`` (m) with the least foot overhang (the spread of
        the surface under the foot, plus a tenth of its step-length ``errors``), the first of equals."""
        spread = self._spread[side, self.terrain.index(x + self._candidate_dx)].tolist()
        j, least = 0, math.inf
        for k, (s, e) in enumerate(zip(spread, errors)):
            v = s + 0.1 * e
            if v < least:
                j, least = k, v
        return j

    def _plan_next_reference(self) -> None:
        """``_plan_next`` in NumPy over all candidates at once: the reference it reproduces."""
        prev = self.footfalls[-1]
        side = 1 - prev.side
        terrain = self.terrain
        prev_i = int(terrain.index(np.array([prev.x]))[0])
        last_len = prev.x - self.footfalls[-2].x
        xs = prev.x + self._candidate_dx
        idx = terrain.index(xs)
        kinds = terrain.kind_code[idx]
        ahead = int(terrain.kind_code[terrain.index(np.array([prev.x + 2.0 * self.level_step_m]))[0]])
        wanted, slope = self._wanted_steps(prev.x, last_len, int(terrain.kind_code[prev_i]), ahead)
        level = bounded_step(wanted, last_len)
        want = np.where(kinds == _SLOPE, slope, level)
        if terrain.kind_code[prev_i] == _STAIRS:
            want[:] = terrain.tread_m[prev_i]
        want = np.where(kinds == _STAIRS, terrain.tread_m[idx], want)
        error = np.abs(self._candidate_dx - want)
        score = np.where(self._foothold_ok[side, idx], error, np.inf)
        j = int(np.argmin(score))
        if not math.isfinite(score[j]):  # no clean foothold (a foot longer than the tread): least overhang
            j = int(np.argmin(self._spread[side, idx] + 0.1 * error))
        best = float(xs[j])
        between = terrain.kind_code[terrain.index(np.linspace(prev.x, best, 8))]
        self._place_next(prev, side, best, bool((between == _STAIRS).any()))

    def _place_next(self, prev: Footfall, side: int, best: float, stairs_between: bool) -> None:
        """Append the footfall of leg ``side`` at ``best`` (m) after ``prev``: its pose on the ground, gait
        mode (``stairs_between``: stairs under the step's path) and time."""
        terrain = self.terrain
        z, pitch = self._foot_pose_on_ground(best, side)
        dz = z - prev.z
        label = terrain.label_at(0.5 * (best + prev.x))
        stepping = stairs_between and abs(dz) > 0.05
        if stepping and dz > 0:
            mode = GAIT_MODES.index("stairs_up")
        elif stepping:
            mode = GAIT_MODES.index("stairs_down")
        elif label in ("slope_up", "slope_down"):
            mode = GAIT_MODES.index(label)
        else:
            mode = GAIT_MODES.index("level")
        # step time, too, changes gradually (slowly after a step cut short), but never below
        # MIN_STEP_TIME_FRACTION of the user's own
        own = self._step_duration(mode, side)
        last_dt = prev.t - self.footfalls[-2].t
        quick_return = mode == prev.mode and not prev.early
        lengthen = MAX_STEP_TIME_RECOVERY_S if quick_return else MAX_STEP_TIME_CHANGE_S
        dt = min(max(own, last_dt - MAX_STEP_TIME_CHANGE_S), last_dt + lengthen)
        self.footfalls.append(Footfall(prev.t + max(dt, MIN_STEP_TIME_FRACTION * own), best, z, pitch, side, mode))

    def _approach_step(self, x: float, wanted: float, last_len: float) -> float:
        """Wanted level step length (m) from a foot at ``x`` (m) after a step of ``last_len`` (m).

        ``wanted`` unless a stair ascent's approach foothold (``APPROACH_TOE_GAP_M``) is at most
        ``APPROACH_STEPS`` + 0.5 of the user's steps ahead. Then the steps the change bounds would give
        anyway (lengthening or shortening from ``last_len`` towards ``wanted``) are counted up to the one
        that misses that foothold by the least per step, and what they miss it by is shared out over them.
        """
        step = self.level_step_m * self.pace
        lap = self.terrain.lap_m
        for target in self._approach_x:
            left = (target - x) % lap
            if not 0.5 * step < left <= (APPROACH_STEPS + 0.5) * step:
                continue
            length, reach = last_len, 0.0
            count, miss = 0, math.inf
            for k in range(1, 4 * APPROACH_STEPS):
                length = bounded_step(wanted, length)
                reach += length
                if abs(left - reach) / k < abs(miss) / max(count, 1):
                    count, miss = k, left - reach
                if reach > left + step:
                    break
            return bounded_step(wanted, last_len) + miss / count
        return wanted

    def reset(self, x0: float, rng: np.random.Generator | None = None) -> GaitTargets:
        """Start walking with the pelvis at ``x0`` (m) at the instant of a right heel strike.

        ``rng`` draws the step-length variation of the coming steps (None: keep the current stream).
        """
        if rng is not None:
            self._variability_rng = rng
        L = self.level_step_m * self.pace
        t_left = -self._step_duration(0, 0)
        self.footfalls = []
        for t, x, side in ((t_left - self._step_duration(0, 1), x0 - 1.5 * L, 1), (t_left, x0 - 0.5 * L, 0),
                           (0.0, x0 + 0.5 * L, 1)):
            z, pitch = self._foot_pose_on_ground(x, side)
            self.footfalls.append(Footfall(t, x, z, pitch, side, 0))
        self._prev_q = None
        self._z_ref = math.nan
        self._pitch = math.nan
        self._x_offset = 0.0
        self._swing = [None, None]
        self._swing_lift, self._swing_lift_path = [0.0, 0.0], [None, None]
        self._stair_lift, self._stair_lift_of = [0.0, 0.0], [None, None]
        self._stair_lift_rate = [0.0, 0.0]
        self._landing_due: list[Footfall | None] = [None, None]
        self._last_q = [_ZERO3, _ZERO3]
        self._landing_offset = [_ZERO3, _ZERO3]
        self._rate_source = None
        self._ensure(0.0)
        # follow the plan for the last RESET_LEAD_S before the start: the leg about to swing (the left,
        # at the end of its stance) starts its swing path from its stance pose and rates, as in walking
        n = round(RESET_LEAD_S / RESET_STEP_S)
        for k in range(n, 0, -1):
            targets = self.targets(-k * RESET_STEP_S, RESET_STEP_S)
        return targets

    def shift(self, dx: float) -> None:
        """Move every planned footfall by ``dx`` (m): the walker was moved back by one lap."""
        for f in self.footfalls:
            f.x += dx
        self._prev_pelvis[0] += dx

    def _ensure(self, t: float) -> None:
        while self.footfalls[-1].t < t + 2.0 * self.level_step_s / STAIR_CADENCE_SCALE:
            self._plan_next()
        # keep a few past footfalls: the last two of each side are needed
        while len(self.footfalls) > 8 and self.footfalls[3].t < t:
            self.footfalls.pop(0)

    # ------------------------------------------------------------------ set-points
    def _leg_index(self, t: float, side: int) -> int:
        """Index of the latest footfall of ``side`` at or before ``t``."""
        for i in range(len(self.footfalls) - 1, -1, -1):
            f = self.footfalls[i]
            if f.side == side and f.t <= t + 1e-9:
                return i
        raise RuntimeError("gait plan lost track of a leg")

    def _next_same_side_index(self, i: int) -> int:
        """Index of the next footfall of footfall ``i``'s side."""
        side = self.footfalls[i].side
        for k in range(i + 1, len(self.footfalls)):
            if self.footfalls[k].side == side:
                return k
        raise RuntimeError("gait plan ran out of footfalls")

    def _next_same_side(self, i: int) -> Footfall:
        return self.footfalls[self._next_same_side_index(i)]

    def _stance_foot(self, f: Footfall, phase: float, side: int) -> tuple[float, float, float, float]:
        """Ankle (x, z), foot pitch and centre of pressure (heel 0 to ball 1) of a stance foot at ``phase``."""
        beta = self.stance_fraction
        lead, exponent = STAIR_HEEL_RISE if f.mode in _STAIR_MODES else (HEEL_RISE_LEAD, HEEL_RISE_EXPONENT)
        load_end, heel_off = 0.08, beta - lead
        if load_end <= phase < heel_off:  # foot flat
            return f.x, f.z, f.pitch, (phase - load_end) / (heel_off - load_end)
        if phase < load_end and f.mode not in _STAIR_MODES:  # heel rocker: landing pitch to foot-flat
            hx, hz = rot(self.heel, f.pitch)
            p = f.pitch + LANDING_PITCH_RAD * (1.0 - smooth5(phase / load_end))
            vx, vz = rot(self.heel, p)
            return (f.x + hx) - vx, (f.z + hz) - vz, p, 0.0
        # the foot turns about the ball: forefoot strike on stairs (the heel lowers), or heel-off to toe-off
        bx, bz = rot(self.ball, f.pitch)
        if phase < load_end:
            p = f.pitch - FOREFOOT_PITCH_RAD * (1.0 - smooth5(phase / load_end))
        else:
            u = smooth5((phase - heel_off) / (beta - heel_off)) ** exponent
            p = f.pitch + (TOE_OFF_PITCH_RAD - f.pitch) * u
        vx, vz = rot(self.ball, p)
        return (f.x + bx) - vx, (f.z + bz) - vz, p, 1.0

    def _hip_height(self, x_hip: float, feet: list[tuple[float, float]]) -> float:
        """Highest hip (m) that the stance ankles ``feet`` reach with the knee at ``KNEE_REACH``."""
        reach = KNEE_REACH * self.dims.leg_m
        z = math.inf
        for ax, az in feet:
            dx = x_hip - ax
            z = min(z, az + math.sqrt(max(reach * reach - dx * dx, 0.25 * reach * reach)))
        return z

    def _landing_joints(self, nxt: Footfall) -> tuple[float, float, float]:
        """Joint angles (rad) at the heel strike of ``nxt``, with the hip where it will be then."""
        i = self.footfalls.index(nxt)
        other = self.footfalls[i - 1]
        after = self._next_same_side(i - 1)
        x_hip = other.x + PELVIS_LEAD * (nxt.x - other.x)
        ax, az, p, _ = self._stance_foot(nxt, 0.0, nxt.side)
        oph = (nxt.t - other.t) / (after.t - other.t)
        ox, oz, _, _ = self._stance_foot(other, min(oph, self.stance_fraction - 1e-6), other.side)
        z_hip = self._hip_height(x_hip, [(ax, az), (ox, oz)])
        return self._ik((x_hip, z_hip), (ax, az), p, self._pitch_ref(nxt.mode))

    @staticmethod
    def _pitch_ref(mode: int) -> float:
        return _PITCH_REF_RAD[mode]

    def _swing_joints(self, side: int, f: Footfall, nxt: Footfall, phase: float, hip: tuple[float, float],
                      pelvis_pitch: float, felt_hip: tuple[float, float], felt_pitch: float
                      ) -> tuple[float, float, float]:
        """Hip, knee and ankle set-points (rad) from pre-swing to landing: a joint-space path in gait phase.

        From the stance pose at ``PRESWING_START`` (about the other foot's heel strike) the knee flexes
        to its peak at 72 % of the cycle, the ankle plantarflexes for push-off then dorsiflexes for
        clearance, and the hip flexes to a peak at 88 % (DOMAIN.md section 1), ending in the landing
        pose of the next footfall. Wherever a sole point would come closer to the surface than the
        mode's clearance (highest at mid-swing, none from ``_clearance_end``), hip and knee flex further;
        going up a slope they also keep the foot coming down from above (``SLOPE_UP_DESCENT_MPS``).

        The clearance search places the leg on the pelvis the user feels, ``felt_hip`` (x, z in m) and
        ``felt_pitch`` (rad), not on the planned ``hip`` and ``pelvis_pitch``: a pelvis that sags or pitches
        forward below its plan lowers the foot with it, and the leg flexes further to clear.
        """
        path = self._swing[side]
        if path is None or path.start is not f or path.landing is not nxt:
            q1 = self._landing_joints(nxt)
            if path is not None and path.start is f:  # the landing moved mid-swing: keep the start
                path = SwingPath(f, path.q0, path.v0, q1, nxt, self._swing_clearance(f, nxt))
            else:
                v0 = tuple(min(max(v, -r), r) for v, r in zip(self._last_rates(side), _SWING_START_RATE))
                path = SwingPath(f, self._last_q[side], v0, q1, nxt,  # type: ignore[arg-type]
                                 self._swing_clearance(f, nxt))
            self._swing[side] = path
        q0, v0, q1 = path.q0, path.v0, path.q1
        stride = nxt.t - f.t
        p0 = self._preswing_start
        hq = _via_peak(phase, p0, self._hip_peak_phase, q0[0], v0[0], q1[0] + _HIP_OVERSHOOT_RAD, q1[0], stride)
        k_peak = max(_KNEE_PEAK_RAD[nxt.mode], q0[1] + 0.2)
        kq = _via_peak(phase, p0, self._knee_peak_phase, q0[1], v0[1], k_peak, q1[1], stride)
        if phase < 0.62:
            aq = _hermite((phase - p0) / (0.62 - p0), q0[2], v0[2], _ANKLE_PUSH_OFF_RAD, 0.0, (0.62 - p0) * stride)
        else:
            aq = _via_peak(phase, 0.62, 0.76, _ANKLE_PUSH_OFF_RAD, 0.0, _ANKLE_SWING_RAD, q1[2], stride)
        lift_off = self.stance_fraction
        tries = 0
        if lift_off + 0.01 < phase < self._clearance_end - 0.02:
            clearance = path.clearance_m * math.sin(math.pi * (phase - lift_off) / (self._clearance_end - lift_off))
            while tries < 12 and self._sole_gap(felt_hip, felt_pitch, hq + 0.02 * tries, kq + 0.04 * tries, aq,
                                                 side) < clearance:
                tries += 1
        # the lift follows the wanted one at bounded rates, so that the set-points do not kink
        held = self._swing_lift[side] if path is self._swing_lift_path[side] else 0.0
        lift = bounded_follow(float(tries), held, SWING_LIFT_RISE_PER_STEP, SWING_LIFT_FALL_PER_STEP)
        self._swing_lift[side], self._swing_lift_path[side] = lift, path
        hq += 0.02 * lift
        kq += 0.04 * lift
        if nxt.mode == _SLOPE_UP and phase > 0.5 * (lift_off + self._clearance_end):
            want = min(SLOPE_UP_DESCENT_MPS * (1.0 - phase) * stride, path.clearance_m)
            hq, kq = self._lift_to_gap(hip, pelvis_pitch, hq, kq, aq, side, want)
        return hq, kq, aq

    def _lift_to_gap(self, hip: tuple[float, float], pelvis_pitch: float, hq: float, kq: float, aq: float,
                     side: int, want: float) -> tuple[float, float]:
        """Hip and knee set-points (rad) flexed, in the clearance search's 1:2 ratio but by a continuous
        amount, until the leg's lowest sole point is ``want`` (m) above the surface (``_sole_gap``);
        unchanged where it already is. Two secant steps of at most 0.24 rad of hip each."""
        for _ in range(2):
            g0 = self._sole_gap(hip, pelvis_pitch, hq, kq, aq, side)
            if g0 >= want - 1e-4:
                break
            g1 = self._sole_gap(hip, pelvis_pitch, hq + 0.02, kq + 0.04, aq, side)
            if g1 <= g0:
                break
            n = min((want - g0) / (g1 - g0), 12.0)
            hq += 0.02 * n
            kq += 0.04 * n
        return hq, kq

    def _swing_clearance(self, f: Footfall, nxt: Footfall) -> float:
        """Sole clearance (m) wanted at mid-swing from footfall ``f`` to ``nxt``: over stones when either
        foothold is on them; at a change of gait mode the higher of the two modes' demands; on level
        ground well away from any change of ground, ``STEADY_LEVEL_CLEARANCE_M``."""
        span_at = self.terrain.span_at
        here, there = span_at(f.x).segment, span_at(nxt.x).segment
        if "cobbles" in (here.kind, there.kind):
            return COBBLES_CLEARANCE_M
        if (f.mode == nxt.mode == 0 and here is there and here is span_at(nxt.x + STEADY_MARGIN_M).segment
                and here is span_at(f.x - STEADY_MARGIN_M).segment):
            return STEADY_LEVEL_CLEARANCE_M  # the foot skims level ground it has walked on and will walk on
        return max(SWING_CLEARANCE_M[nxt.mode], SWING_CLEARANCE_M[f.mode])

    def _stair_swing_foot(self, side: int, f: Footfall, nxt: Footfall, phase: float) -> tuple[float, float, float]:
        """Ankle (x, z) and foot pitch of a foot stepping from one tread to another.

        A Cartesian path from the pre-swing pose to the next tread: up before forward when climbing,
        forward and down at once when descending (``DESCENT_CARRY_UNTIL``), lifted further wherever a sole
        point would come closer to the stairs than the mode's clearance (1 cm when climbing). The lift
        follows the wanted one at bounded rates (``STAIR_LIFT_RISE_M_PER_STEP``, ``..._FALL_...``) and
        fades out from ``STAIR_LIFT_FADE_FROM`` of the swing, so that it never jumps between control steps.
        """
        p0 = self._preswing_start
        x0, z0, pitch0, _ = self._stance_foot(f, p0, side)
        x1, z1, pitch1, _ = self._stance_foot(nxt, 0.0, side)  # the forefoot-strike pose
        s = (phase - p0) / (1.0 - p0)
        clearance = SWING_CLEARANCE_M[nxt.mode]
        if z1 >= z0:  # climbing: lift, carry, place
            top = z1 + clearance
            sx = smooth5((s - 0.2) / 0.65)
            z = z0 + (top - z0) * smooth5(s / 0.55) if s < 0.7 else top + (z1 - top) * smooth5((s - 0.7) / 0.28)
            margin = 0.01
        else:  # descending: forward and down at once, aiming short of the tread's centre
            x1 -= DESCENT_AIM_SHORT_M
            sx = smooth5(s / DESCENT_CARRY_UNTIL)
            lower = DESCENT_LOWER_FROM
            z = z0 + (z1 - z0) * smooth5((s - lower) / (0.98 - lower)) + clearance * math.sin(math.pi * min(s, 1.0))
            margin = clearance
        x = x0 + (x1 - x0) * sx
        p = pitch0 + (pitch1 - pitch0) * smooth5(s / 0.5)
        wanted = 0.0
        if s < 0.9:
            for pt in (self.heel, self.ball):
                px, pz = rot(pt, p)
                floor = self.terrain.max_height(x + px - 0.02, x + px + 0.02, side) + (margin if s > 0.1 else -0.02)
                wanted = max(wanted, floor - pz - z)
        # the lift follows the wanted one at bounded rates and fades out before the landing
        same = self._stair_lift_of[side] is f
        held, rate = (self._stair_lift[side], self._stair_lift_rate[side]) if same else (0.0, 0.0)
        fall = min(STAIR_LIFT_FALL_M_PER_STEP, STAIR_LIFT_TURN_M_PER_STEP2 - rate)
        lift = max(bounded_follow(wanted, held, STAIR_LIFT_RISE_M_PER_STEP, fall), 0.0)
        self._stair_lift[side], self._stair_lift_rate[side], self._stair_lift_of[side] = lift, lift - held, f
        return x, z + lift * (1.0 - smooth5((s - STAIR_LIFT_FADE_FROM) / (1.0 - STAIR_LIFT_FADE_FROM))), p

    def _sole_gap(self, hip: tuple[float, float], pelvis_pitch: float, hq: float, kq: float, aq: float, side: int) -> float:
        """Smallest height (m) of the heel and ball sole points above the surface for a leg pose."""
        lt, ls = self.dims.thigh_m, self.dims.shank_m
        thigh = hq - pelvis_pitch
        shank = thigh - kq
        ax = hip[0] + lt * math.sin(thigh) + ls * math.sin(shank)
        az = hip[1] - lt * math.cos(thigh) - ls * math.cos(shank)
        pitch = aq + shank
        gap = math.inf
        for px, pz in rot_pair(self.heel, self.ball, pitch):
            gap = min(gap, az + pz - self.terrain.height(ax + px, side))
        return gap

    def _within_reach(self, hip: tuple[float, float], ankle: tuple[float, float]) -> tuple[float, float]:
        """``ankle`` (x, z in m) moved towards ``hip`` so that its distance from it eases (tanh) from
        ``STAIR_REACH_SOFT_FROM`` to at most ``IK_REACH`` of the leg's length; nearer targets are kept."""
        leg = self.dims.thigh_m + self.dims.shank_m
        dx, dz = ankle[0] - hip[0], ankle[1] - hip[1]
        dist, soft = math.hypot(dx, dz), STAIR_REACH_SOFT_FROM * leg
        if dist <= soft:
            return ankle
        band = (IK_REACH - STAIR_REACH_SOFT_FROM) * leg
        scale = (soft + band * math.tanh((dist - soft) / band)) / dist
        return hip[0] + scale * dx, hip[1] + scale * dz

    def _ik(self, hip: tuple[float, float], ankle: tuple[float, float], pitch: float, pelvis_pitch: float
            ) -> tuple[float, float, float]:
        """Hip flexion, knee flexion and ankle dorsiflexion (rad) that put the ankle at ``ankle``."""
        lt, ls = self.dims.thigh_m, self.dims.shank_m
        dx, dz = ankle[0] - hip[0], ankle[1] - hip[1]
        dist = math.hypot(dx, dz)
        dist = min(max(dist, 0.35 * (lt + ls)), IK_REACH * (lt + ls))
        leg = math.atan2(dx, -dz)  # forward angle of the hip-ankle line from vertical
        a_t = math.acos(max(-1.0, min(1.0, (lt * lt + dist * dist - ls * ls) / (2 * lt * dist))))
        a_s = math.acos(max(-1.0, min(1.0, (ls * ls + dist * dist - lt * lt) / (2 * ls * dist))))
        thigh = leg + a_t
        shank = leg - a_s
        return thigh + pelvis_pitch, thigh - shank, pitch - shank

    def _latest_index(self, t: float) -> int:
        """Index of the latest footfall (either side) at or before ``t``."""
        k = len(self.footfalls) - 1
        while self.footfalls[k].t > t:
            k -= 1
        return k

    def _pelvis_x(self, t: float) -> float:
        """Planned pelvis forward position (m) at ``t``: at each heel strike PELVIS_LEAD of the way from
        the trailing to the leading foot, linear in time in between."""
        k = self._latest_index(t)
        f0, f1, f2 = self.footfalls[k - 1], self.footfalls[k], self.footfalls[k + 1]
        m0, m1 = f0.x + PELVIS_LEAD * (f1.x - f0.x), f1.x + PELVIS_LEAD * (f2.x - f1.x)
        return m0 + (m1 - m0) * (t - f1.t) / (f2.t - f1.t)

    def _strike_early(self, tt: float, leg_i: list[int], foot_loads: Sequence[float]) -> bool:
        """Move the planned strike of a swing foot loaded in terminal swing to gait-clock time ``tt``;
        True if the plan changed (the re-anchoring in ``targets`` then moves the foothold to the foot)."""
        for side in (0, 1):
            if foot_loads[side] <= self._landed_n:
                continue
            i = leg_i[side]
            f = self.footfalls[i]
            j = self._next_same_side_index(i)
            nxt = self.footfalls[j]
            ph = (tt - f.t) / (nxt.t - f.t)
            if not EARLY_STRIKE_FROM <= ph < EARLY_STRIKE_BEFORE or nxt.mode in _STAIR_MODES:
                continue
            before = self._pelvis_x(tt)
            nxt.t = tt
            nxt.early = True
            del self.footfalls[j + 1:]
            self._ensure(tt)
            self._x_offset += before - self._pelvis_x(tt)  # no jump in the pelvis reference
            self.early_strikes += 1
            return True
        return False

    def _reanchor(self, i: int, actual_ankle_x: float, phase: float, contact_z: float = math.nan) -> None:
        """``_move_to_landing``, then the ``reanchor_observer`` where one is set."""
        observer = self.reanchor_observer
        if observer is None:
            self._move_to_landing(i, actual_ankle_x, phase, contact_z)
            return
        f = self.footfalls[i]
        planned = dataclasses.replace(f)
        planned_x = self._stance_foot(f, phase, f.side)[0]
        self._move_to_landing(i, actual_ankle_x, phase, contact_z)
        observer(planned, f, actual_ankle_x - planned_x)

    def _move_to_landing(self, i: int, actual_ankle_x: float, phase: float, contact_z: float = math.nan) -> None:
        """A foot landed away from its plan: move footfall ``i`` to where it is and plan anew from it.

        ``contact_z`` (m) is the height at which the foot touches the ground (its contacts' mean, weighted
        by their normal forces; NaN if unknown): a descending foot whose pose one tread up only reflects
        its heel's footprint reaching the riser behind it stays on its own tread
        (``REANCHOR_MAX_RISE_M``), unless it really stands up there (``REANCHOR_CONTACT_TOLERANCE_M``)."""
        f = self.footfalls[i]
        planned_x, _, _, _ = self._stance_foot(f, phase, f.side)
        wanted = actual_ankle_x - planned_x
        shift = min(max(wanted, -MAX_REANCHOR_M), MAX_REANCHOR_M)
        z, pitch = self._foot_pose_on_ground(f.x + shift, f.side)
        if f.mode == _STAIRS_DOWN and z > f.z + REANCHOR_MAX_RISE_M:
            up_shift = min(max(wanted, -MAX_REANCHOR_UP_M), 0.0)
            z_up, pitch_up = self._foot_pose_on_ground(f.x + up_shift, f.side)
            raised_surface = self.terrain.height(f.x, f.side) + (z_up - f.z)
            if z_up > f.z + REANCHOR_MAX_RISE_M and contact_z > raised_surface - REANCHOR_CONTACT_TOLERANCE_M:
                shift, z, pitch = up_shift, z_up, pitch_up
            else:
                while shift < 0.0 and z > f.z + REANCHOR_MAX_RISE_M:
                    shift = min(shift + REANCHOR_STEP_M, 0.0)
                    z, pitch = self._foot_pose_on_ground(f.x + shift, f.side)
        if abs(shift) < REANCHOR_THRESHOLD_M:
            return
        f.x += shift
        f.z, f.pitch = z, pitch
        del self.footfalls[i + 1:]
        self._ensure(f.t)

    def targets(self, t: float, dt: float, dt_real: float | None = None,
                actual_ankle_x: Sequence[float] | None = None,
                foot_loads: Sequence[float] | None = None,
                foot_contact_z: Sequence[float] | None = None,
                actual_pelvis: Sequence[float] | None = None) -> GaitTargets:
        """Set-points for gait-clock time ``t + dt`` (s), and the gait events between ``t`` and ``t + dt``.

        The gait clock may run faster or slower than real time (``dt`` against ``dt_real``, the real
        control period), so that the plan waits for a body that fell behind it, as a person would.
        ``actual_ankle_x`` (2,) (m), where the ankles really are: a foot that lands away from its plan
        moves the plan (people place their next step from where their foot is, not where it was meant
        to be). ``foot_loads`` (2,) (N), each foot's ground contact force: a swing foot loaded early in
        terminal swing ends its step now (``EARLY_STRIKE_LOAD_FRACTION``), and a foot going down stairs
        that is not yet loaded at its planned strike is re-anchored when it is (``LATE_LANDING_UNTIL``).
        ``foot_contact_z`` (2,) (m), the height at which each foot touches the ground (NaN where it does
        not): a descending foot re-anchored onto the tread above only if it stands there
        (``REANCHOR_CONTACT_TOLERANCE_M``). ``actual_pelvis`` (3,), the pelvis's forward position and height
        (m) and pitch (rad) at the start of the period: a joint-space swing clears the ground from the lower
        of the planned and the actual pelvis height and the more forward of the two pitches
        (``_swing_joints``; the forward position stays the planned one), so that a pelvis sagging below its
        plan does not put the swing foot on the ground; one above its plan is not counted on.

        Per-leg values are Python floats until the returned ``GaitTargets`` is built: this runs every
        control step, and scalar arithmetic on two legs is much cheaper than NumPy calls on (2,) arrays.
        """
        dt_real = dt if dt_real is None else dt_real
        self._ensure(t + dt)
        tt = t + dt
        leg_i = [self._leg_index(tt, 0), self._leg_index(tt, 1)]
        if foot_loads is not None and self._strike_early(tt, leg_i, foot_loads):
            leg_i = [self._leg_index(tt, 0), self._leg_index(tt, 1)]
        if actual_ankle_x is not None:
            replanned = False
            for side in (0, 1):
                i = self._leg_index(tt, side) if replanned else leg_i[side]
                f = self.footfalls[i]
                loaded = self._loaded(foot_loads, side)
                if t < f.t <= tt and not loaded and not self._re_anchors_at_strike(f):
                    self._landing_due[side] = f  # still in the air: re-anchor it where it lands
                    continue
                due = self._landing_due[side] is f
                if due:
                    phase_now = (tt - f.t) / (self._next_same_side(i).t - f.t)
                    if phase_now > LATE_LANDING_UNTIL:
                        self._landing_due[side] = None
                        continue
                if t < f.t <= tt or (due and loaded):
                    self._landing_due[side] = None
                    before = self._pelvis_x(tt)
                    self._reanchor(i, float(actual_ankle_x[side]), phase_now if due else 0.0,
                                   math.nan if foot_contact_z is None else float(foot_contact_z[side]))
                    self._x_offset += before - self._pelvis_x(tt)  # no jump in the pelvis reference
                    replanned = True  # footfalls after i (and old ones) may have changed: look up again
            if replanned:
                leg_i = [self._leg_index(tt, 0), self._leg_index(tt, 1)]
        beta = self.stance_fraction
        phase = [0.0, 0.0]
        stance = [False, False]
        mode = [0, 0]
        strike = [False, False]
        cop = [0.0, 0.0]
        feet: list[tuple[float, float, float] | None] = [None, None]
        legs: list[tuple[Footfall, Footfall]] = []
        for side in (0, 1):
            i = leg_i[side]
            f = self.footfalls[i]
            nxt = self._next_same_side(i)
            legs.append((f, nxt))
            ph = (tt - f.t) / (nxt.t - f.t)
            phase[side] = ph
            strike[side] = t < f.t <= tt
            if ph < beta:
                ax, az, p, cx = self._stance_foot(f, ph, side)
                stance[side] = True
                mode[side] = f.mode
                cop[side] = cx
                feet[side] = (ax, az, p)
            else:
                mode[side] = nxt.mode

        f1 = self.footfalls[self._latest_index(tt)]
        self._x_offset *= math.exp(-dt_real / REANCHOR_BLEND_S)
        x_ref = self._pelvis_x(tt) + self._x_offset
        # pelvis height: as high as the stance legs reach, smoothed
        z_cand = self._hip_height(x_ref, [(ft[0], ft[1]) for ft in feet if ft is not None])
        # landing lower than the support ankle (a step down, or the support heel already rising): lower
        # the body on the support leg before the swing foot lands, so the landing leg is not asked to
        # drop the body all at once
        for side in (0, 1):
            nxt = legs[side][1]
            support = feet[1 - side]
            if feet[side] is None and phase[side] > LOWERING_START and support is not None and nxt.z < support[1] - 0.03:
                ax, az, _, _ = self._stance_foot(nxt, 0.0, side)
                z_land = self._hip_height(x_ref, [(ax, az)])
                if z_land < z_cand:
                    z_cand += (z_land - z_cand) * smooth5((phase[side] - LOWERING_START) / (1.0 - LOWERING_START))
        if not math.isfinite(z_cand):
            z_cand = self._z_ref
        if not math.isfinite(self._z_ref):
            self._z_ref = z_cand
        alpha = 1.0 - math.exp(-dt_real / 0.04)
        dz = alpha * (z_cand - self._z_ref)
        limit = MAX_PELVIS_VERTICAL_SPEED * dt_real
        self._z_ref += min(max(dz, -limit), limit)
        # the trunk's lean changes smoothly between gait modes
        target_pitch = self._pitch_ref(int(f1.mode))
        if not math.isfinite(self._pitch):
            self._pitch = target_pitch
        self._pitch += (1.0 - math.exp(-dt_real / PITCH_TIME_CONSTANT_S)) * (target_pitch - self._pitch)
        pitch_ref = self._pitch
        hip = (x_ref, self._z_ref)
        felt_hip, felt_pitch = (hip, pitch_ref) if actual_pelvis is None else (
            (x_ref, min(self._z_ref, actual_pelvis[1])), max(pitch_ref, actual_pelvis[2]))
        q: list[tuple[float, float, float]] = [_ZERO3, _ZERO3]
        for side in (0, 1):
            ft = feet[side]
            if ft is not None and phase[side] < self._preswing_start:
                q[side] = self._blend_landing(side, self._ik(hip, (ft[0], ft[1]), ft[2], pitch_ref),
                                              legs[side][0].mode, self._loaded(foot_loads, side), dt_real)
                self._swing[side] = None
            else:
                f, nxt = legs[side]
                if nxt.mode in _STAIR_MODES:
                    ax, az, p = self._stair_swing_foot(side, f, nxt, phase[side])
                    q[side] = self._ik(hip, self._within_reach(hip, (ax, az)), p, pitch_ref)
                else:
                    q[side] = self._swing_joints(side, f, nxt, phase[side], hip, pitch_ref, felt_hip, felt_pitch)
        prev_q = self._prev_q
        if prev_q is not None:  # the rates are only worked out when a swing starts (_last_rates)
            self._rate_source = (q, prev_q, dt)
        self._last_q = q

        # weight share: transfer to the leading leg over double support
        share = [1.0 if st else 0.0 for st in stance]
        if stance[0] and stance[1]:
            lead = 0 if phase[0] < phase[1] else 1
            ds = max(beta - 0.5, 0.05)
            w = min(phase[lead] / ds, 1.0)
            share[lead], share[1 - lead] = w, 1.0 - w

        pelvis = (x_ref, self._z_ref, pitch_ref)
        if prev_q is None:
            dq = (_ZERO3, _ZERO3)
            dp = ((self._pelvis_x(tt + 0.01) - self._pelvis_x(tt)) / 0.01, 0.0, 0.0)
        else:
            dq = (_rates(q[0], prev_q[0], dt_real), _rates(q[1], prev_q[1], dt_real))
            dp = _rates(pelvis, self._prev_pelvis, dt_real)
        self._prev_q = q_out = (q[0], q[1])
        self._prev_pelvis = list(pelvis)
        return GaitTargets(pelvis, dp, q_out, dq, (phase[0] % 1.0, phase[1] % 1.0), (stance[0], stance[1]),
                           (mode[0], mode[1]), (strike[0], strike[1]), (share[0], share[1]), (cop[0], cop[1]))

    def _re_anchors_at_strike(self, f: Footfall) -> bool:
        """Whether footfall ``f`` is re-anchored at its planned strike even with the foot still in the air
        (``LATE_LANDING_UNTIL``): in the modes of ``_RE_ANCHOR_AT_STRIKE_MODES``, and on cobblestones (the
        segment under the foothold, as ``_swing_clearance`` reads it)."""
        return f.mode in _RE_ANCHOR_AT_STRIKE_MODES or self.terrain.span_at(f.x).segment.kind == "cobbles"

    def _loaded(self, foot_loads: Sequence[float] | None, side: int) -> bool:
        """Whether foot ``side`` carries more than ``_landed_n`` (N); True where no loads are given."""
        return foot_loads is None or foot_loads[side] > self._landed_n

    def _blend_landing(self, side: int, stance: _Joints, mode: int, loaded: bool, dt_real: float) -> _Joints:
        """The stance set-points ``stance`` (rad) of leg ``side`` plus what is left of its landing offset:
        at the first stance step after a joint-space swing, if the foot is already ``loaded`` (it touched
        down before its planned strike), the offset is the swing's last set-point minus the stance pose,
        then it decays with ``LANDING_BLEND_S`` (``dt_real``: the control period, s). A foot still in the
        air at its planned strike gets the stance pose at once, which reaches for the ground."""
        if self._swing[side] is not None:  # the leg's planned stance starts in this control step
            blend = loaded and mode not in _STAIR_MODES
            off = tuple(a - b for a, b in zip(self._last_q[side], stance)) if blend else _ZERO3
        else:
            decay = math.exp(-dt_real / LANDING_BLEND_S)
            off = tuple(o * decay for o in self._landing_offset[side])
        self._landing_offset[side] = off  # type: ignore[assignment]
        return tuple(a + o for a, o in zip(stance, off))  # type: ignore[return-value]

    def _last_rates(self, side: int) -> tuple[float, float, float]:
        """Rates of ``side``'s set-points over the last control step (rad per gait-clock second), clipped
        to +/- ``_MAX_SETPOINT_RATE``; zero until two steps have been planned since the reset."""
        if self._rate_source is None:
            return _ZERO3
        q, q_prev_all, dt = self._rate_source
        q1, q_prev, lim = q[side], q_prev_all[side], _MAX_SETPOINT_RATE
        return (min(max((q1[0] - q_prev[0]) / dt, -lim), lim), min(max((q1[1] - q_prev[1]) / dt, -lim), lim),
                min(max((q1[2] - q_prev[2]) / dt, -lim), lim))

    # ------------------------------------------------------------------ feedforward
    def support_torques(self, targets: GaitTargets, q: Sequence[Sequence[float]], pelvis: Sequence[float],
                        push: float, lift: float) -> list[list[float]]:
        """(2, 3) joint torques (Nm) that hold body weight through the stance legs (J^T F, planar).

        Each stance leg's planned ground reaction points at a virtual pivot ``PIVOT_ABOVE_HIP`` above the
        hips, which gives the leading leg a hip extensor and the trailing leg a flexor moment. Computed in
        the body's actual configuration (joint angles ``q`` (2, 3), pelvis x, z, pitch),
        so that a crouched leg pushes harder, as weight bearing needs. ``push`` and ``lift`` (N) are
        extra forward and upward ground reactions shared by the stance legs.
        """
        lt, ls = self.dims.thigh_m, self.dims.shank_m
        hip_x, hip_z = float(pelvis[0]), float(pelvis[1])
        pivot_z = hip_z + PIVOT_ABOVE_HIP * self.dims.height_m
        out = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        weight = self.total_mass_kg * GRAVITY_MPS2
        shares, cops = targets.weight_share, targets.cop
        for side in (0, 1):
            w = shares[side]
            if w <= 0.0:
                continue
            hq, kq, aq = q[side]
            thigh = hq - pelvis[2]
            shank = thigh - kq
            knee_x, knee_z = hip_x + lt * math.sin(thigh), hip_z - lt * math.cos(thigh)
            ankle_x, ankle_z = knee_x + ls * math.sin(shank), knee_z - ls * math.cos(shank)
            (hx, hz), (bx, bz) = rot_pair(self.heel, self.ball, aq + shank)
            c = cops[side]
            px, pz = ankle_x + hx + c * (bx - hx), ankle_z + hz + c * (bz - hz)
            fz = w * (weight + lift)
            # the ground reaction points from the centre of pressure towards the virtual pivot above the hips
            fx = fz * (hip_x - px) / max(pivot_z - pz, 0.3) + w * push
            m_hip = (pz - hip_z) * fx - (px - hip_x) * fz
            m_knee = (pz - knee_z) * fx - (px - knee_x) * fz
            m_ankle = (pz - ankle_z) * fx - (px - ankle_x) * fz
            out[side] = [m_hip, -m_knee, m_ankle]
        return out


def phase_bins(phase: Sequence[float]) -> tuple[int, int]:
    """Index (0 to ``PHASE_BINS - 1``) of the phase bin of each leg's gait phase (2,) in [0, 1)."""
    last = PHASE_BINS - 1
    return min(int(phase[0] * PHASE_BINS), last), min(int(phase[1] * PHASE_BINS), last)


@mypyc_attr(serializable=True)
class MotorMemory:
    """The user's learned feedforward torques and their expectation of the assistance.

    ``base``: (modes, 2, 3, PHASE_BINS) torques (Nm) the user produces at each phase of each gait mode,
    learned once by practice (unassisted walking) and then habitual.
    ``push``, ``lift``: (modes,) extra forward and upward ground reaction (N) the user produces in each
    gait mode, learned with ``base`` so that the pelvis guide carries nothing on average.
    ``expected_exo``: (modes, 2, PHASE_BINS) hip assistance (Nm) the user has learned to expect and
    no longer produces themselves; it keeps adapting during every session at ``adaptation_rate``.
    ``pace_step`` and ``pace_push``: the user's level-ground step length as a multiple of their planned
    one (at most 1) and their extra level-ground push (N, at least 0), by which they keep walking at
    their preferred speed; both keep adapting during every session (``ExoSimulator._keep_pace``).
    """

    def __init__(self, adaptation_rate: float) -> None:
        n = len(GAIT_MODES)
        self.base = np.zeros((n, 2, 3, PHASE_BINS))
        self.push = np.zeros(n)
        self.lift = np.zeros(n)
        self.expected_exo = np.zeros((n, 2, PHASE_BINS))
        self.pace_step = 1.0
        self.pace_push = 0.0
        self.adaptation_rate = adaptation_rate
        self.warmup_falls = 0
        """Falls during the practice walk that produced this memory (0 for a healthy simulated user)."""
        self.reference_activation = math.nan
        """Mean muscle activation (over joints, sides and time) in the settled last part of that practice
        walk, ``EffortModel.mean_activation``; on level ground it is the user's fatigue reference."""
        self.reference_net_power_w = math.nan
        """Mean low-passed net power of the user's joints (W, ``EffortModel.net_power_w``) over the same part
        of that walk; on level ground it is the net-work term's reference."""

    def copy_from(self, other: MotorMemory) -> None:
        self.base[:] = other.base
        self.push[:] = other.push
        self.lift[:] = other.lift
        self.expected_exo[:] = other.expected_exo
        self.pace_step, self.pace_push = other.pace_step, other.pace_push

    def feedforward(self, mode: Sequence[int], phase: Sequence[float]) -> list[list[float]]:
        """(2, 3) learned torques (Nm) at the legs' current mode (2,) and phase (2,)."""
        if kernels is not None:
            bin_left, bin_right = phase_bins(phase)
            return kernels.memory_feedforward(self.base, self.expected_exo, mode[0], mode[1], bin_left, bin_right)
        return self._feedforward_reference(mode, phase)

    def _feedforward_reference(self, mode: Sequence[int], phase: Sequence[float]) -> list[list[float]]:
        """``feedforward`` in NumPy: the reference that the compiled kernel reproduces."""
        out = []
        for side, (m, b) in enumerate(zip(mode, phase_bins(phase))):
            hip, knee, ankle = self.base[m, side, :, b].tolist()
            out.append([hip - float(self.expected_exo[m, side, b]), knee, ankle])
        return out

    def adapt(self, mode: Sequence[int], phase: Sequence[float], exo: np.ndarray | Sequence[float]) -> None:
        """Learn to expect the mean assistance ``exo`` (2,) (Nm) felt in one control period."""
        # about two visits per bin per stride: half the per-stride rate each visit
        gain = 0.5 * self.adaptation_rate
        if kernels is not None:
            bin_left, bin_right = phase_bins(phase)
            kernels.memory_adapt(self.expected_exo, mode[0], mode[1], bin_left, bin_right, gain, float(exo[0]),
                                 float(exo[1]))
        else:
            self._adapt_reference(mode, phase, exo, gain)

    def _adapt_reference(self, mode: Sequence[int], phase: Sequence[float], exo: np.ndarray | Sequence[float],
                         gain: float) -> None:
        """``adapt`` in NumPy at learning ``gain``: the reference that the compiled kernel reproduces."""
        expected = self.expected_exo
        for side, (m, b) in enumerate(zip(mode, phase_bins(phase))):
            felt = expected[m, side, b]
            expected[m, side, b] = felt + gain * (exo[side] - felt)

    def practise(self, mode: Sequence[int], phase: Sequence[float], servo: np.ndarray, guide_push: float,
                 guide_lift: float, guide_pitch: float, weight_share: Sequence[float], rate: float) -> None:
        """Fold the mean servo torque (2, 3) (Nm) into the habitual pattern at learning ``rate``, with
        forgetting (``RETENTION_LOSS``), so that practice settles on a fixed point.

        ``guide_push`` and ``guide_lift`` are the pelvis guide's mean forward and upward force (N): the
        user learns to push that much harder (or softer) so that walking needs no help from the guide.
        ``guide_pitch`` (Nm, positive tilting the pelvis forward) is the guide's moment on the trunk:
        the stance hips learn to produce it themselves, in proportion to ``weight_share`` (2,), as a
        flexion torque of the stance hip tilts the pelvis forward.
        """
        modes, phases, shares = np.asarray(mode), np.asarray(phase), np.asarray(weight_share)
        servo = servo.copy()
        servo[:, 0] += shares * guide_pitch
        b = np.minimum((phases * PHASE_BINS).astype(np.int64), PHASE_BINS - 1)
        sides = (0, 1)
        for db, w in ((0, 0.5), (-1, 0.25), (1, 0.25)):
            bb = (b + db) % PHASE_BINS
            step = rate * w
            kept = (1.0 - RETENTION_LOSS * step) * self.base[modes, sides, :, bb]
            self.base[modes, sides, :, bb] = kept + step * servo
        step = 0.5 * rate * PUSH_LEARNING_SCALE
        self.push[modes] = (1.0 - RETENTION_LOSS * step) * self.push[modes] + step * guide_push
        self.lift[modes] = (1.0 - RETENTION_LOSS * step) * self.lift[modes] + step * guide_lift
